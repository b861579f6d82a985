// The version string of the native core.
#include "kagami/version.hpp"

namespace kagami {
const char* version() { return "0.1.0"; }
}  // namespace kagami

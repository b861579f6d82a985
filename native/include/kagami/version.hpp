// The version of the Kagami native core, shared by the CLI, the Python module and the files it
// writes.
#pragma once

namespace kagami {
const char* version();
}  // namespace kagami

// Forward kinematics is header-only (templated); this file instantiates the double version once.
#include "kagami/kinematics.hpp"

namespace kagami {
template void forward_kinematics<double>(const Model&, const PoseT<double>&, KinematicsT<double>&);
}  // namespace kagami

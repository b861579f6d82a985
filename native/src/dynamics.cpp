// RNEA and the finite-difference state are header-only (templated); the double versions are
// instantiated here once so most users link them instead of compiling them.
#include "kagami/dynamics.hpp"

namespace kagami {
template struct DynamicsDataT<double>;
template void rnea<double>(const Model&, DynamicsDataT<double>&, const VectorX<double>&,
                           const VectorX<double>&, const VectorX<double>&);
template void finite_difference_state<double>(const Model&, const PoseT<double>&,
                                              const PoseT<double>&, const PoseT<double>&, double,
                                              VectorX<double>&, VectorX<double>&, VectorX<double>&);
}  // namespace kagami

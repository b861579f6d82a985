// Python bindings of the core's solver part (filled in as the part lands).
#include "bindings.hpp"

namespace kagami::python {
void bind_solver(pybind11::module_& m) { (void)m; }
}  // namespace kagami::python

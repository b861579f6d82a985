// Python bindings of the core's body part (filled in as the part lands).
#include "bindings.hpp"

namespace kagami::python {
void bind_body(pybind11::module_& m) { (void)m; }
}  // namespace kagami::python

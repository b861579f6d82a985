// Fuzz target: a body (the shot's "body" object, also what the Python module's body readers
// take): read, checked for a usable model (finite masses and inertias), written and read back.
#include <cmath>

#include "fuzz_input.hpp"
#include "kagami/body.hpp"
#include "kagami/motion.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = kagami_fuzz::write_input(data, size, "body.json");
  try {
    const nlohmann::json document = kagami::read_json_file(path);
    const kagami::Model model = kagami::body_from_json(document);
    for (const kagami::Link& link : model.links) {
      if (!(std::isfinite(link.mass) && link.mass > 0 && link.inertia.allFinite() &&
            link.com.allFinite())) {
        std::fprintf(stderr, "link %s: mass %g, inertia not finite\n", link.name.c_str(),
                     link.mass);
        std::abort();
      }
    }
    const kagami::Model again = kagami::body_from_json(kagami::body_to_json(model));
    if (again.size() != model.size() || again.nq != model.nq) std::abort();
  } catch (const kagami::BodyError& e) {
    kagami_fuzz::check_message(e.what());
  } catch (const kagami::MotionError& e) {  // not JSON at all: read_json_file's message
    kagami_fuzz::check_message(e.what());
  }
  return 0;
}

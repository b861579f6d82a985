// Fuzz target: a motion file (kagami-motion/1) as kagami-eval and kagami-overlay read it, through
// the tiny sample's body; a motion that reads must also write and read back.
#include "fuzz_input.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"

namespace {

const kagami::Model& sample_body() {
  static const kagami::Model body = kagami::body_from_json(
      kagami::read_json_file(std::string(KAGAMI_SOURCE_DIR) + "/samples/tiny/shot.json")["body"]);
  return body;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sample_body();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = kagami_fuzz::write_input(data, size, "motion.json");
  kagami::Motion motion;
  try {
    motion = kagami::read_motion(path, sample_body());
  } catch (const kagami::MotionError& e) {
    kagami_fuzz::check_message(e.what());
    return 0;
  }
  // What was read is a motion the tools can write again.
  const std::string again = (kagami_fuzz::scratch_dir() / "motion-again.json").string();
  kagami::write_motion(again, sample_body(), motion);
  const kagami::Motion reread = kagami::read_motion(again, sample_body());
  if (reread.frames.size() != motion.frames.size()) std::abort();
  return 0;
}

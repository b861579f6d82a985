// Fuzz target: a landmarks file (kagami-landmarks/1) as kagami-solve and the add-on's Auto Pose
// read it; what reads must also write and read back with the same frames.
#include "fuzz_input.hpp"
#include "kagami/landmarks.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = kagami_fuzz::write_input(data, size, "landmarks.json");
  kagami::Landmarks landmarks;
  try {
    landmarks = kagami::read_landmarks(path);
  } catch (const kagami::LandmarksError& e) {
    kagami_fuzz::check_message(e.what());
    return 0;
  }
  const std::string again = (kagami_fuzz::scratch_dir() / "landmarks-again.json").string();
  kagami::write_landmarks(again, landmarks);
  const kagami::Landmarks reread = kagami::read_landmarks(again);
  if (reread.frames.size() != landmarks.frames.size()) std::abort();
  for (size_t i = 0; i < landmarks.frames.size(); ++i) {
    if (reread.frames[i].frame != landmarks.frames[i].frame) std::abort();
  }
  return 0;
}

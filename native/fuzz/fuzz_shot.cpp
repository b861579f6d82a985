// Fuzz target: a shot file through what kagami-solve does before solving (load_shot, then the
// settings a solve would use). The scratch folder holds image sequences the shot can name as
// footage ("seq320x240/%04d.pgm", "seq640x480/%04d.pgm": 100 frames each, the samples' sizes),
// cheap to probe so that the fuzzer spends its time in the readers.
#include <opencv2/imgcodecs.hpp>

#include "fuzz_input.hpp"
#include "kagami/shot.hpp"

namespace {

void make_sequence(int width, int height) {
  namespace fs = std::filesystem;
  const fs::path dir =
      kagami_fuzz::scratch_dir() / ("seq" + std::to_string(width) + "x" + std::to_string(height));
  fs::create_directories(dir);
  const fs::path first = dir / "0001.pgm";
  cv::imwrite(first.string(), cv::Mat(height, width, CV_8U, cv::Scalar(128)));
  for (int n = 2; n <= 100; ++n) {
    char name[16];
    std::snprintf(name, sizeof name, "%04d.pgm", n);
    fs::create_symlink(first.filename(), dir / name);
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  make_sequence(320, 240);
  make_sequence(640, 480);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = kagami_fuzz::write_input(data, size, "shot.json");
  try {
    const kagami::Shot shot = kagami::load_shot(path);
    kagami::resolve_settings(shot, "");
    kagami::resolve_settings(shot, "paper");
    kagami::shot_to_json(shot).dump();
  } catch (const kagami::ShotError& e) {
    kagami_fuzz::check_message(e.what());
  }
  return 0;
}

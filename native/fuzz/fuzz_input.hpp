// What the fuzz targets share: a scratch folder holding the input as a file (the tools read
// files, so the targets do too) and the rule that only the project's own errors may escape.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace kagami_fuzz {

// A scratch folder for this process, removed at exit.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    const char* base = std::getenv("KAGAMI_FUZZ_TMP");
    std::filesystem::path d =
        std::filesystem::path(base ? base : "/tmp") / ("kagami-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(scratch_dir(), ignored);
    });
    return d;
  }();
  return dir;
}

// Writes the fuzzer's bytes to `name` in the scratch folder and returns its path.
inline std::string write_input(const uint8_t* data, size_t size, const std::string& name) {
  const std::string path = (scratch_dir() / name).string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

// The error a tool prints must say something. (Its length and line breaks are not checked: a
// message quotes the file's own field names, which may hold anything.)
inline void check_message(const char* what) {
  if (what == nullptr || *what == '\0') {
    std::fprintf(stderr, "an error without a message\n");
    std::abort();
  }
}

}  // namespace kagami_fuzz

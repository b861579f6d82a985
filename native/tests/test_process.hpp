// Helpers for tests that run the project's command-line tools as processes.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace kagami_test {

// A fresh folder under the temporary directory named after `prefix`, the process and the running
// test, so that tests run in parallel by CTest never share one.
inline std::filesystem::path per_test_dir(const std::string& prefix) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      (prefix + std::to_string(::getpid()) + "-" +
       ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::create_directories(dir);
  return dir;
}

// Runs the shell command with its stderr sent to `stderr_path`; fills *err with what it wrote and
// returns its exit status (-1 when it did not exit normally).
inline int run_command(const std::string& command, const std::string& stderr_path,
                       std::string* err) {
  const int status = std::system((command + " 2> '" + stderr_path + "'").c_str());
  std::ifstream in(stderr_path);
  std::stringstream s;
  s << in.rdbuf();
  *err = s.str();
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace kagami_test

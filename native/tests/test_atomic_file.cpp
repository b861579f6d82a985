// Writing beside and renaming: a file appears complete or not at all, a failed write leaves the
// previous file as it was, and no temporary file is left behind by a write that fails.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "kagami/atomic_file.hpp"
#include "kagami/motion.hpp"
#include "test_process.hpp"

namespace fs = std::filesystem;

namespace {

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The folder's entries other than `keep`.
std::vector<std::string> others(const fs::path& dir, const std::string& keep) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename() != keep) names.push_back(e.path().filename().string());
  return names;
}

TEST(AtomicFile, TemporaryNameKeepsFolderAndExtension) {
  const std::string t = kagami::temporary_path_beside("out/composite.mp4");
  EXPECT_EQ(t, "out/composite.part-" + std::to_string(::getpid()) + ".mp4");
  EXPECT_EQ(kagami::temporary_path_beside("motion"), "motion.part-" + std::to_string(::getpid()));
}

TEST(AtomicFile, WritesAndReplacesLeavingNothingElse) {
  const fs::path dir = kagami_test::per_test_dir("kagami-test-atomic-");
  const fs::path target = dir / "motion.json";
  kagami::write_file_atomically(target.string(), "first\n");
  EXPECT_EQ(read_text(target), "first\n");
  kagami::write_file_atomically(target.string(), std::string(1 << 20, 'x'));
  EXPECT_EQ(read_text(target), std::string(1 << 20, 'x'));
  EXPECT_TRUE(others(dir, "motion.json").empty());
  fs::remove_all(dir);
}

TEST(AtomicFile, AFailedWriteLeavesThePreviousFile) {
  const fs::path dir = kagami_test::per_test_dir("kagami-test-atomic-");
  const fs::path target = dir / "motion.json";
  kagami::write_file_atomically(target.string(), "previous\n");
  // A folder in the target's place: the rename fails, the temporary file goes.
  const fs::path folder = dir / "taken.json";
  fs::create_directories(folder / "inside");
  try {
    kagami::write_file_atomically(folder.string(), "new");
    FAIL() << "renaming over a non-empty folder succeeded";
  } catch (const kagami::WriteError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(folder.string() + ": cannot be written", 0), 0u)
        << e.what();
  }
  EXPECT_EQ(read_text(target), "previous\n");
  EXPECT_EQ(others(dir, "motion.json"), std::vector<std::string>{"taken.json"});
  // A folder that does not exist: nothing is created.
  EXPECT_THROW(kagami::write_file_atomically((dir / "no/such/motion.json").string(), "x"),
               kagami::WriteError);
  // The motion writer's own error type carries the same message.
  EXPECT_THROW(kagami::write_json_atomically((dir / "no/such/motion.json").string(), {1}),
               kagami::MotionError);
  fs::remove_all(dir);
}

TEST(AtomicFile, AnUncommittedFileIsRemoved) {
  const fs::path dir = kagami_test::per_test_dir("kagami-test-atomic-");
  const fs::path target = dir / "overlay.mp4";
  std::ofstream(target) << "previous";
  {
    kagami::AtomicFile file(target.string());
    std::ofstream(file.temporary()) << "half an encoding";
    // Leaves scope without commit(), as when encoding throws.
  }
  EXPECT_EQ(read_text(target), "previous");
  EXPECT_TRUE(others(dir, "overlay.mp4").empty());
  {
    kagami::AtomicFile file(target.string());
    std::ofstream(file.temporary()) << "complete";
    file.commit();
  }
  EXPECT_EQ(read_text(target), "complete");
  EXPECT_TRUE(others(dir, "overlay.mp4").empty());
  fs::remove_all(dir);
}

}  // namespace

// What a writer killed before its rename left is removed by the next write of the same file; a
// living writer's temporary and other files are kept.
TEST(AtomicFile, AKilledWritersTemporaryIsRemovedByTheNextWrite) {
  const fs::path dir = kagami_test::per_test_dir("kagami-test-atomic-");
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);  // its pid is now free: a dead writer's
  const fs::path stale = dir / ("motion.part-" + std::to_string(child) + ".json");
  const fs::path living = dir / ("motion.part-" + std::to_string(::getppid()) + ".json");
  const fs::path other = dir / ("shot.part-" + std::to_string(child) + ".json");
  for (const fs::path& p : {stale, living, other}) std::ofstream(p) << "half";
  kagami::write_file_atomically((dir / "motion.json").string(), "whole\n");
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(living));
  EXPECT_TRUE(fs::exists(other));
  EXPECT_EQ(read_text(dir / "motion.json"), "whole\n");
  fs::remove_all(dir);
}

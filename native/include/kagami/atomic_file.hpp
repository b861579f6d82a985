// Files written complete or not at all: each is written beside its target under a temporary
// name, flushed to disk, then renamed over the target (a rename within one folder is atomic), so
// a crash, a kill or a full disk leaves the previous file, if any, as it was.
#pragma once

#include <stdexcept>
#include <string>

namespace kagami {

struct WriteError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The temporary name beside `path` that a writer of this process uses for it: the same folder
// and extension (OpenCV and Blender choose a video's container by it), e.g. "out/motion.json" ->
// "out/motion.part-4242.json".
std::string temporary_path_beside(const std::string& path);

// Flushes `temporary` to disk and renames it over `path`, then flushes the folder's entry.
// Removes `temporary` and throws WriteError("PATH: ...") when any step fails.
void commit_file(const std::string& temporary, const std::string& path);

// Writes `contents` to `path` complete or not at all; throws WriteError("PATH: what failed").
void write_file_atomically(const std::string& path, const std::string& contents);

// A file some other writer (a video encoder) fills under temporary(): commit() moves it to the
// target; if the owner goes out of scope without commit(), the temporary file is removed.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();
  const std::string& temporary() const { return temporary_; }
  const std::string& path() const { return path_; }
  void commit();

 private:
  std::string path_, temporary_;
  bool committed_ = false;
};

}  // namespace kagami

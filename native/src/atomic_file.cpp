// Writing beside the target, flushing and renaming (atomic_file.hpp).
#include "kagami/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace kagami {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what, int error) {
  throw WriteError(path + ": " + what + " (" + std::strerror(error) + ")");
}

// fsync of a file or folder by name; returns errno, 0 on success.
int sync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return errno;
  const int rc = ::fsync(fd) == 0 ? 0 : errno;
  ::close(fd);
  // Some filesystems cannot fsync a folder; the rename is still atomic there.
  return rc == EINVAL || rc == EBADF ? 0 : rc;
}

std::string folder_of(const std::string& path) {
  const std::string parent = std::filesystem::path(path).parent_path().string();
  return parent.empty() ? "." : parent;
}

}  // namespace

std::string temporary_path_beside(const std::string& path) {
  const std::filesystem::path p(path);
  const std::string name =
      p.stem().string() + ".part-" + std::to_string(::getpid()) + p.extension().string();
  return (p.parent_path() / name).string();
}

void commit_file(const std::string& temporary, const std::string& path) {
  if (const int error = sync_path(temporary, O_RDONLY)) {
    std::remove(temporary.c_str());
    fail(path, "cannot be flushed to disk", error);
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    const int error = errno;
    std::remove(temporary.c_str());
    fail(path, "cannot be written (renaming " + temporary + " over it failed)", error);
  }
  if (const int error = sync_path(folder_of(path), O_RDONLY | O_DIRECTORY)) {
    fail(path, "written, but its folder cannot be flushed to disk", error);
  }
}

void write_file_atomically(const std::string& path, const std::string& contents) {
  const std::string temporary = temporary_path_beside(path);
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(path, "cannot be written", errno);
  size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int error = n < 0 ? errno : ENOSPC;
      ::close(fd);
      std::remove(temporary.c_str());
      fail(path, "writing failed", error);
    }
    done += static_cast<size_t>(n);
  }
  const int sync_error = ::fsync(fd) == 0 ? 0 : errno;
  const int close_error = ::close(fd) == 0 ? 0 : errno;
  if (sync_error || close_error) {
    std::remove(temporary.c_str());
    fail(path, "writing failed", sync_error ? sync_error : close_error);
  }
  commit_file(temporary, path);
}

AtomicFile::AtomicFile(std::string path)
    : path_(std::move(path)), temporary_(temporary_path_beside(path_)) {}

AtomicFile::~AtomicFile() {
  if (!committed_) std::remove(temporary_.c_str());
}

void AtomicFile::commit() {
  committed_ = true;  // commit_file removes the temporary file itself when it fails
  commit_file(temporary_, path_);
}

}  // namespace kagami

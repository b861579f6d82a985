// Writing beside the target, flushing and renaming (atomic_file.hpp).
#include "kagami/atomic_file.hpp"

#include <fcntl.h>
#include <signal.h>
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

// Removes what writers of `path` killed before their rename left beside it: files named as
// temporary_path_beside names them whose process is gone (a living writer's file is kept).
void remove_stale_temporaries(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path p(path);
  const std::string stem = p.stem().string() + ".part-", ext = p.extension().string();
  std::error_code ec;
  for (fs::directory_iterator it(folder_of(path), ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= stem.size() + ext.size() || name.compare(0, stem.size(), stem) != 0 ||
        name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
      continue;
    const std::string digits = name.substr(stem.size(), name.size() - stem.size() - ext.size());
    if (digits.empty() || digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos)
      continue;
    const pid_t pid = static_cast<pid_t>(std::stol(digits));
    if (pid == ::getpid() || ::kill(pid, 0) == 0 || errno != ESRCH) continue;
    std::error_code ignored;
    fs::remove(it->path(), ignored);
  }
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
  remove_stale_temporaries(path);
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

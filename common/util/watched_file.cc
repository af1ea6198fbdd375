#include "common/util/watched_file.h"

#include <sys/stat.h>

#include "common/util/file_contents.h"

namespace taaco {

std::optional<std::string> WatchedFile::ReadIfChanged() {
  const MonotonicClock::TimePoint now = clock_.Now();
  if (next_check_.has_value() && now < *next_check_) return std::nullopt;
  next_check_ = now + min_interval_;
  struct stat file;
  if (::stat(path_.c_str(), &file) != 0) return std::nullopt;
  const int64_t modified =
      int64_t{file.st_mtim.tv_sec} * 1000000000 + file.st_mtim.tv_nsec;
  // The inode too: a file renamed into place may keep size and time.
  if (modified == modified_ns_ && file.st_size == size_ &&
      static_cast<int64_t>(file.st_ino) == inode_) {
    return std::nullopt;
  }
  absl::StatusOr<std::string> contents = ReadFileToString(path_);
  if (!contents.ok()) return std::nullopt;
  modified_ns_ = modified;
  size_ = file.st_size;
  inode_ = static_cast<int64_t>(file.st_ino);
  return *std::move(contents);
}

}  // namespace taaco

#ifndef TAACO_COMMON_TESTING_SCRATCH_DIRECTORY_H_
#define TAACO_COMMON_TESTING_SCRATCH_DIRECTORY_H_

#include <string>

namespace taaco::testing {

// A fresh directory under /tmp (mode 0700), removed with everything in it
// when this goes away.
class ScratchDirectory {
 public:
  ScratchDirectory();
  ~ScratchDirectory();
  ScratchDirectory(const ScratchDirectory&) = delete;
  ScratchDirectory& operator=(const ScratchDirectory&) = delete;

  const std::string& path() const { return path_; }
  // `name` inside the directory.
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace taaco::testing

#endif  // TAACO_COMMON_TESTING_SCRATCH_DIRECTORY_H_

// A scratch directory for a test, removed with everything in it when the test is done: the five
// test files that write files used to name a folder by their process id and leave it behind
// (about 180 of them in /tmp after a day of ctest runs).
#pragma once

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>

#include <unistd.h>

namespace ar::test_support {

/// A fresh, empty directory `<system temp>/<prefix>_<pid>_<n>`, removed recursively by the
/// destructor. The process id keeps ctest's parallel processes apart and the counter n keeps
/// several directories of one process apart. Not copyable: one owner removes it.
class TempDir {
 public:
  /// Creates the directory (any leftover of the same name, from a killed run whose pid came
  /// back, is removed first). Throws std::filesystem::filesystem_error if it cannot be created.
  explicit TempDir(const std::string& prefix)
      : path_(std::filesystem::temp_directory_path() /
              (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(next_id()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;  // a destructor must not throw; a failed removal only leaves litter
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  /// The directory itself.
  const std::filesystem::path& path() const { return path_; }
  /// `path() / name` as a string, for APIs that take file names.
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  static int next_id() {
    static std::atomic<int> n{0};
    return n++;
  }
  std::filesystem::path path_;
};

}  // namespace ar::test_support

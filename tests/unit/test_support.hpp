// test_support.hpp: shared helpers for the tests: where the real recordings are, temporary folders.
#pragma once

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace mocarc::test {

// ../shared/data beside the checkout, or "" if absent (tests that need it call GTEST_SKIP with a message).
inline std::string shared_data_dir() {
  const std::filesystem::path p(MOCARC_SHARED_DATA_DIR);
  return std::filesystem::is_directory(p) ? p.string() : std::string();
}

#define MOCARC_REQUIRE_SHARED_DATA()                                                         \
  do {                                                                                       \
    if (mocarc::test::shared_data_dir().empty())                                             \
      GTEST_SKIP() << "../shared/data is absent: skipping the tests on real recordings";     \
  } while (0)

// All files under ../shared/data with the given extension (".trc", ".csv", ".c3d"), sorted.
inline std::vector<std::string> shared_files(const std::string& ext) {
  std::vector<std::string> out;
  const std::string dir = shared_data_dir();
  if (dir.empty()) return out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ext) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// A fresh empty folder under the build's temp area, removed by the destructor.
class TempDir {
 public:
  TempDir() {
    static int n = 0;
    path_ = std::filesystem::temp_directory_path() /
            ("mocarc-test-" + std::to_string(::getpid()) + "-" + std::to_string(n++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace mocarc::test

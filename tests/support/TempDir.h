#pragma once
// The one scratch directory of the tests: fresh, private to this test in this process, removed
// with the object (so a failed test leaves nothing behind and parallel ctest runs never share).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <random>
#include <string>

namespace nbflip::testing {

class TempDir {
 public:
  /// Named after `tag`, or after the running test when there is none.
  explicit TempDir(const std::string& tag = "") {
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name =
        "nbflip-test-" + std::to_string(::getpid()) + "-" + std::to_string(std::random_device{}());
    if (!tag.empty())
      name += "-" + tag;
    else if (test)
      name += std::string("-") + test->test_suite_name() + "." + test->name();
    // Parameterised test names hold '/'.
    for (char& c : name)
      if (c == '/') c = '_';
    path_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

}  // namespace nbflip::testing

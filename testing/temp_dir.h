// A fresh directory for one test, removed with everything in it when the object goes away.
#ifndef FMPC_TESTING_TEMP_DIR_H_
#define FMPC_TESTING_TEMP_DIR_H_

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace fmpc::testing {

class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "fmpc-test-XXXXXX").string();
    EXPECT_NE(::mkdtemp(pattern.data()), nullptr) << "mkdtemp failed";
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_TEMP_DIR_H_

// A fresh directory per test, removed (with its files) at the end.
#ifndef FMPC_TESTS_STORAGE_TEMP_DIR_H_
#define FMPC_TESTS_STORAGE_TEMP_DIR_H_

#include <stdlib.h>

#include <filesystem>
#include <string>

#include "gtest/gtest.h"

namespace fmpc::testing_internal {

class TempDir {
 public:
  TempDir() {
    std::string pattern = ::testing::TempDir() + "fmpc_storage_XXXXXX";
    char* made = ::mkdtemp(pattern.data());
    EXPECT_NE(made, nullptr) << "mkdtemp failed";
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

}  // namespace fmpc::testing_internal

#endif  // FMPC_TESTS_STORAGE_TEMP_DIR_H_

// Helpers shared by the test files.
#pragma once
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "twosq/testing/errors.hpp"

namespace twosq::test {

using ::twosq::testing::error_text;  // what() of the exception a call throws

/// A fresh, empty folder <tmp>/twosq_<suite>_<pid>_<current test name>.
inline std::filesystem::path scratch_dir(const std::string& suite) {
  const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
  const auto dir = std::filesystem::temp_directory_path() /
                   ("twosq_" + suite + "_" + std::to_string(::getpid()) + "_" + (test ? test->name() : "static"));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace twosq::test

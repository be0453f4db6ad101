// Helpers shared by the test files.
#pragma once
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "twosq/error.hpp"

namespace twosq::test {

/// The what() of the E that `f` throws ("" and a test failure if it throws none).
template <class E = Error, class F>
std::string error_text(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an exception, none was thrown";
  return "";
}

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

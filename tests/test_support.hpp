// Helpers shared by the test files.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "twosq/testing/errors.hpp"

namespace twosq::test {

/// A file's whole contents ("" if it cannot be read).
inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Single quotes for a shell word.
inline std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// What a command printed and how it ended: exit code, or 128 + the signal that ended it.
struct Result {
  int code = -1;
  std::string out, err;
};

/// Runs `command` (a shell command line) in `dir`, with `environment` ("NAME=value ..." words, or "") before it;
/// stdout and stderr go to files in `dir`.
inline Result run_in(const std::filesystem::path& dir, const std::string& command,
                     const std::string& environment = "") {
  const std::filesystem::path out = dir / ".stdout.txt", err = dir / ".stderr.txt";
  const std::string line = "cd " + quote(dir.string()) + " && env " + environment + " " + command + " >" +
                           quote(out.string()) + " 2>" + quote(err.string());
  const int status = std::system(line.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  std::error_code ignored;
  std::filesystem::remove(out, ignored), std::filesystem::remove(err, ignored);
  return r;
}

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

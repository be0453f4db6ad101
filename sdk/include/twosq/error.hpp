// One error hierarchy for the whole framework. Every error a user can cause derives from twosq::Error
// and says where (file:line:col, YAML path, node id) and what is accepted.
#pragma once
#include <stdexcept>
#include <string>

namespace twosq {

/// A position in a config file. line/column are 1-based; 0 means "unknown" (e.g. a default value).
struct Mark {
  std::string file;
  int line = 0;
  int column = 0;
  bool known() const { return line > 0; }
  /// "file:line:col", "file" or "" depending on what is known.
  std::string str() const;
};

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  ~Error() override;
};

/// A config/usage problem found before anything runs: names the file position and YAML path.
class ConfigError : public Error {
 public:
  ConfigError(Mark mark, std::string path, std::string message);
  ~ConfigError() override;
  const Mark& mark() const { return mark_; }
  const std::string& path() const { return path_; }
  const std::string& message() const { return message_; }

 private:
  Mark mark_;
  std::string path_;
  std::string message_;
};

/// Bad data handed to a stage: unreadable or malformed files, empty meshes, NaN, size mismatches.
class InputError : public Error {
 public:
  using Error::Error;
  ~InputError() override;
};

/// A plugin library that cannot be loaded or registered (wrong ABI, no entry point, duplicate names).
class PluginError : public Error {
 public:
  using Error::Error;
  ~PluginError() override;
};

/// A stage failed while running (wraps the node id and the original message).
class RunError : public Error {
 public:
  using Error::Error;
  ~RunError() override;
};

}  // namespace twosq

#include "twosq/error.hpp"

namespace twosq {

std::string Mark::str() const {
  if (file.empty() && !known()) return {};
  if (!known()) return file;
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

namespace {
std::string format_config_error(const Mark& mark, const std::string& path, const std::string& message) {
  std::string out = mark.str();
  if (!out.empty()) out += ": ";
  if (!path.empty()) out += path + ": ";
  return out + message;
}
}  // namespace

Error::~Error() = default;
ConfigError::ConfigError(Mark mark, std::string path, std::string message)
    : Error(format_config_error(mark, path, message)),
      mark_(std::move(mark)),
      path_(std::move(path)),
      message_(std::move(message)) {}
ConfigError::~ConfigError() = default;
InputError::~InputError() = default;
PluginError::~PluginError() = default;
RunError::~RunError() = default;

}  // namespace twosq

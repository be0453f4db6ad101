#include "twosq/core/node_cache.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <tuple>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace twosq::core {

namespace {

// The stage kinds whose outputs the runner caches: the names of the folders at a cache's top level.
const char* const kKinds[] = {"descriptor", "matcher"};
const char* const kEntryFile = "entry.json";
// entry.json holds a few names and figures: anything much larger is not one.
const std::uintmax_t kMaxEntryFile = std::uintmax_t(1) << 20;

bool is_kind(const std::string& name) {
  return std::find(std::begin(kKinds), std::end(kKinds), name) != std::end(kKinds);
}

/// 32 lower-case hex digits: the name of an entry.
bool is_key(const std::string& name) {
  return name.size() == 32 &&
         std::all_of(name.begin(), name.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

std::string hex64(std::uint64_t value) {
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", static_cast<unsigned long long>(value));
  return out;
}

/// The name of an entry's temporary directory while `pid` publishes it (".tmp-<key>-<pid>").
std::string temporary_name(const std::string& key, long pid) {
  std::string name = ".tmp-";  // (appended: gcc 12's -Wrestrict false positive on "literal" + std::string)
  return name.append(key).append("-").append(std::to_string(pid));
}

/// ".tmp-<key>-<digits>".
bool is_temporary_entry(const std::string& name) {
  if (name.size() < 5 + 32 + 2 || name.compare(0, 5, ".tmp-") != 0 || !is_key(name.substr(5, 32)) || name[37] != '-')
    return false;
  return std::all_of(name.begin() + 38, name.end(), [](char c) { return c >= '0' && c <= '9'; });
}

bool is_directory_itself(const fs::path& path) {  // not through a symbolic link
  std::error_code ec;
  return fs::is_directory(fs::symlink_status(path, ec));
}

/// A file's bytes, or nullopt when it cannot be read in full.
std::optional<std::string> read_bytes(const fs::path& path, std::uintmax_t size) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::string bytes(size, '\0');
  if (!in.read(bytes.data(), std::streamsize(size))) return std::nullopt;
  if (in.peek() != std::ifstream::traits_type::eof()) return std::nullopt;  // grew since its size was read
  return bytes;
}

void write_bytes(const fs::path& path, const std::string& content) {
  std::ofstream out(path, std::ios::binary);
  out.write(content.data(), std::streamsize(content.size()));
  out.close();
  if (!out) throw Error(path.string() + ": cannot write (" + std::strerror(errno) + ")");
}

/// A file name entry.json may list: a plain name inside the entry.
bool is_entry_file_name(const std::string& name) {
  return !name.empty() && name[0] != '.' && name != kEntryFile && name.find('/') == std::string::npos;
}

/// Reads and checks the entry in `dir` against `kind` and `key`, filling `entry` as far as it gets. Returns what
/// is wrong with it, or "" when it is intact. Never throws for what it finds.
std::string check_entry(const fs::path& dir, const std::string& kind, const std::string& key, NodeCacheEntry& entry) {
  entry = NodeCacheEntry();
  entry.kind = kind, entry.key = key;
  if (!is_directory_itself(dir)) return "it is " + file_kind(dir) + ", not a directory";
  const fs::path meta_path = dir / kEntryFile;
  if (!is_regular(meta_path)) return "no entry.json";
  std::error_code ec;
  const std::uintmax_t meta_size = fs::file_size(meta_path, ec);
  if (ec || meta_size > kMaxEntryFile) return "entry.json is not readable or too large";
  const std::optional<std::string> text = read_bytes(meta_path, meta_size);
  if (!text) return "entry.json is not readable";
  const json meta = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (meta.is_discarded()) return "entry.json is not valid JSON";
  try {
    entry.plugin = meta.at("plugin").get<std::string>();
    entry.library = meta.at("library").get<std::string>();
    entry.plugin_version = meta.at("plugin_version").get<std::string>();
    if (const std::string named = meta.at("key").get<std::string>(); named != key)
      return "entry.json names the key '" + named + "'";
    if (const std::string named = meta.at("kind").get<std::string>(); named != kind)
      return "entry.json names the kind '" + named + "'";
    if (meta.contains("descriptor")) entry.descriptor = meta.at("descriptor").get<std::string>();
    for (const auto& [name, value] : meta.at("metrics").items())
      entry.metrics[name] = value.is_null() ? std::numeric_limits<double>::quiet_NaN() : value.get<double>();
    const json& files = meta.at("files");
    if (!files.is_object() || files.empty()) return "entry.json lists no files";
    for (const auto& [name, file] : files.items()) {
      if (!is_entry_file_name(name)) return "entry.json lists the file '" + name + "', which no entry holds";
      const auto size = file.at("size").get<std::uintmax_t>();
      const auto hash = file.at("hash").get<std::string>();
      const fs::path path = dir / name;
      if (!is_regular(path)) return name + " is missing";
      const std::uintmax_t actual = fs::file_size(path, ec);
      if (ec) return name + " is not readable";
      if (actual != size)
        return name + " has " + std::to_string(actual) + " bytes, entry.json says " + std::to_string(size);
      std::optional<std::string> bytes = read_bytes(path, size);
      if (!bytes) return name + " is not readable";
      if (hex64(fnv1a(bytes->data(), bytes->size())) != hash) return name + " does not match its hash";
      entry.files[name] = std::move(*bytes);
    }
  } catch (const json::exception&) {
    return "entry.json lacks a field or has one of the wrong type";
  }
  return "";
}

void require_directory(const fs::path& cache) {
  std::error_code ec;
  if (!fs::is_directory(cache, ec))
    throw ConfigError(Mark{cache.string()}, "", "the node cache is " + file_kind(cache) + ", not a directory");
}

}  // namespace

fs::path default_node_cache() {
  if (const char* env = std::getenv("TWOSQ_NODE_CACHE"); env && *env) return env;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return fs::path(xdg) / "twosquared" / "nodes";
  if (const char* home = std::getenv("HOME"); home && *home) return fs::path(home) / ".cache" / "twosquared" / "nodes";
  return {};
}

// ---- the runner's side ------------------------------------------------------------------------------------

NodeCache::Lock::~Lock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock
}

NodeCache::Lock NodeCache::lock(const std::string& kind, const std::string& key,
                                const std::function<void()>& waiting) const {
  const fs::path dir = root_ / kind;
  fs::create_directories(dir);
  const fs::path path = dir / (key + ".lock");
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (fd < 0) throw Error(path.string() + ": cannot open the node cache's lock file (" + std::strerror(errno) + ")");
  Lock lock(fd);
  auto take = [fd](int how) {
    int r;
    do r = ::flock(fd, how);
    while (r != 0 && errno == EINTR);
    return r == 0 ? 0 : errno;
  };
  int error = take(LOCK_EX | LOCK_NB);
  if (error == EWOULDBLOCK) {
    if (waiting) waiting();
    error = take(LOCK_EX);
  }
  if (error != 0)
    throw Error(path.string() + ": cannot lock (" + std::strerror(error) +
                "); the node cache needs a local filesystem with flock(2)");
  return lock;
}

std::optional<NodeCacheEntry> NodeCache::find(const std::string& kind, const std::string& key,
                                              std::string& problem) const {
  problem.clear();
  const fs::path dir = root_ / kind / key;
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(dir, ec))) return std::nullopt;
  NodeCacheEntry entry;
  problem = check_entry(dir, kind, key, entry);
  if (problem.empty()) return entry;
  remove(kind, key);
  return std::nullopt;
}

void NodeCache::remove(const std::string& kind, const std::string& key) const {
  std::error_code ec;
  fs::remove_all(root_ / kind / key, ec);  // a symbolic link in its place: the link itself
}

bool NodeCache::publish(const NodeCacheEntry& entry) const {
  const fs::path dir = root_ / entry.kind;
  fs::create_directories(dir);
  std::error_code ec;
  // Temporaries of this key that a killed process left: nobody else publishes it while this one holds its lock.
  std::string stale = ".tmp-";
  stale.append(entry.key).append("-");
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (const std::string name = e.path().filename().string(); name.rfind(stale, 0) == 0 && is_temporary_entry(name))
      fs::remove_all(e.path(), ec);
  const fs::path temporary = dir / temporary_name(entry.key, ::getpid());
  fs::remove_all(temporary, ec);
  try {
    fs::create_directory(temporary);
    json files = json::object();
    for (const auto& [name, content] : entry.files) {
      if (!is_entry_file_name(name)) throw Error("node cache: '" + name + "' cannot name a file of an entry");
      write_bytes(temporary / name, content);
      files[name] = {{"size", content.size()}, {"hash", hex64(fnv1a(content.data(), content.size()))}};
    }
    json meta = {{"key", entry.key},
                 {"kind", entry.kind},
                 {"plugin", entry.plugin},
                 {"library", entry.library},
                 {"plugin_version", entry.plugin_version},
                 {"files", files},
                 {"metrics", entry.metrics}};
    if (entry.kind == "descriptor") meta["descriptor"] = entry.descriptor;
    write_bytes(temporary / kEntryFile, meta.dump(2) + "\n");
    if (::rename(temporary.c_str(), (dir / entry.key).c_str()) != 0) {
      const int error = errno;
      if (error != EEXIST && error != ENOTEMPTY)
        throw Error((dir / entry.key).string() + ": cannot publish the node cache entry (" + std::strerror(error) +
                    ")");
      fs::remove_all(temporary, ec);
      return false;
    }
  } catch (...) {
    fs::remove_all(temporary, ec);
    throw;
  }
  return true;
}

// ---- twosq cache list | clear -----------------------------------------------------------------------------

std::vector<CacheEntryInfo> list_node_cache(const fs::path& cache) {
  std::error_code ec;
  if (!fs::exists(cache, ec)) return {};
  require_directory(cache);
  std::vector<CacheEntryInfo> entries;
  for (const char* kind : kKinds) {
    if (!is_directory_itself(cache / kind)) continue;
    for (const auto& e : fs::directory_iterator(cache / kind, ec)) {
      const std::string key = e.path().filename().string();
      if (!is_key(key) || !is_directory_itself(e.path())) continue;
      NodeCacheEntry entry;
      CacheEntryInfo info;
      info.problem = check_entry(e.path(), kind, key, entry);
      info.valid = info.problem.empty();
      info.kind = kind, info.key = key, info.plugin = entry.plugin, info.library = entry.library;
      info.plugin_version = entry.plugin_version;
      for (const auto& f : fs::recursive_directory_iterator(e.path(), ec))
        if (f.is_regular_file(ec)) info.bytes += f.file_size(ec);
      entries.push_back(std::move(info));
    }
  }
  std::sort(entries.begin(), entries.end(), [](const CacheEntryInfo& a, const CacheEntryInfo& b) {
    return std::tie(a.kind, a.key) < std::tie(b.kind, b.key);
  });
  return entries;
}

std::size_t clear_node_cache(const fs::path& cache) {
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(cache, ec))) return 0;
  require_directory(cache);
  // First the check, then the removal: a directory that is not a node cache loses nothing.
  std::vector<std::string> unknown;
  for (const auto& e : fs::directory_iterator(cache)) {
    const std::string name = e.path().filename().string();
    if (!is_kind(name) || !is_directory_itself(e.path())) unknown.push_back(name);
  }
  if (!unknown.empty()) {
    std::sort(unknown.begin(), unknown.end());
    std::string what = "'" + unknown.front() + "'";
    if (unknown.size() > 1) what += " and " + std::to_string(unknown.size() - 1) + " more";
    throw ConfigError(
        Mark{cache.string()}, "",
        "not a node cache: it holds " + what + " besides the kind folders (descriptor, matcher); nothing removed");
  }
  std::size_t removed = 0;
  for (const char* kind : kKinds) {
    const fs::path dir = cache / kind;
    if (!is_directory_itself(dir)) continue;
    std::vector<fs::path> entries, others;
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string name = e.path().filename().string();
      const bool directory = is_directory_itself(e.path());
      if (directory && is_key(name) && fs::exists(fs::symlink_status(e.path() / kEntryFile, ec)))
        entries.push_back(e.path());
      else if ((directory && is_temporary_entry(name)) ||
               (name.size() == 32 + 5 && is_key(name.substr(0, 32)) && name.compare(32, 5, ".lock") == 0 &&
                fs::is_regular_file(fs::symlink_status(e.path(), ec))))
        others.push_back(e.path());
    }
    for (const fs::path& p : entries) removed += fs::remove_all(p) > 0 ? 1 : 0;
    for (const fs::path& p : others) fs::remove_all(p);
    if (fs::is_empty(dir, ec)) fs::remove(dir, ec);
  }
  return removed;
}

}  // namespace twosq::core

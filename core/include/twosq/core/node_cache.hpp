// The node cache: descriptor and matcher outputs stored by content, shared between runs (`twosq run --cache DIR`).
// An entry is named by a key over everything its output was computed from (the runner's cache key: plugin type
// and library version, resolved parameters, the keys of the node's inputs, the generators' meshes, the run
// seed), so a hit is the output the stage would compute again:
//   <cache>/<kind>/<key>/        features.npy or correspondences.csv, and entry.json:
//                                {"key", "kind", "plugin" (the type), "library" (its plugin library's name),
//                                 "plugin_version" (the library's), "descriptor" (features),
//                                 "files": {name: {"size", "hash" (FNV-1a-64 hex of the bytes)}},
//                                 "metrics": {the computing run's stage metrics}}
//   <cache>/<kind>/<key>.lock    flock(2)ed while one process looks the entry up, computes and publishes it
//   <cache>/<kind>/.tmp-<key>-<pid>/   an entry being published (renamed onto <key> when complete)
// Several processes (a grid's cells) may share a cache: the one that takes an entry's lock first computes it, the
// others wait and then read it. The lock needs flock(2) to work across those processes, so the cache must be on a
// local filesystem (not NFS). Every hit is checked against entry.json (sizes and hashes); a corrupt entry is
// removed and recomputed. The cache trusts plugin versions: a plugin changed without a new version keeps hitting
// the outputs of its previous build (`twosq cache clear`). A path parameter's file is hashed by content, but not
// the files it refers to in turn (a model card's weights).
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace twosq::core {

/// The node cache location: $TWOSQ_NODE_CACHE when set and not empty, else $XDG_CACHE_HOME/twosquared/nodes,
/// else $HOME/.cache/twosquared/nodes; empty when none of these is set.
std::filesystem::path default_node_cache();

/// One stored output, as entry.json records it, with its files' bytes.
struct NodeCacheEntry {
  std::string kind;                          ///< "descriptor" or "matcher"
  std::string key;                           ///< 32 hex digits
  std::string plugin;                        ///< the plugin type (fpfh)
  std::string library;                       ///< the name of the plugin library that provides it (pcl_descriptors)
  std::string plugin_version;                ///< that library's version
  std::string descriptor;                    ///< Features::descriptor (descriptors only)
  std::map<std::string, std::string> files;  ///< file name -> content
  std::map<std::string, double> metrics;     ///< the stage metrics of the run that computed it
};

/// The entries of one cache directory, for the runner.
class NodeCache {
 public:
  explicit NodeCache(std::filesystem::path root) : root_(std::move(root)) {}
  const std::filesystem::path& root() const { return root_; }

  /// An exclusive flock(2) on <root>/<kind>/<key>.lock, held while it lives.
  class Lock {
   public:
    explicit Lock(int fd) : fd_(fd) {}
    Lock(Lock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
    Lock& operator=(Lock&&) = delete;
    ~Lock();

   private:
    int fd_;
  };
  /// Takes the entry's lock, calling `waiting` first when another process holds it (then blocking until it is
  /// released). Throws Error when the lock file cannot be made or locked (a filesystem without flock).
  Lock lock(const std::string& kind, const std::string& key, const std::function<void()>& waiting = {}) const;

  /// The entry when it is stored and intact (under its lock). A corrupt one (entry.json missing or not parsing,
  /// naming another key or kind, a file missing or of another size or hash) is removed, and `problem` says what
  /// was wrong ("" otherwise). Never throws for what it finds on disk.
  std::optional<NodeCacheEntry> find(const std::string& kind, const std::string& key, std::string& problem) const;
  /// Removes an entry (one whose files passed the checks but do not read back as an output).
  void remove(const std::string& kind, const std::string& key) const;
  /// Publishes an entry atomically (a temporary directory renamed onto <kind>/<key>). Returns false when an entry
  /// was there already (another process published first): theirs is kept, the temporary removed.
  bool publish(const NodeCacheEntry& entry) const;

 private:
  std::filesystem::path root_;
};

/// What `twosq cache list` shows of one entry.
struct CacheEntryInfo {
  std::string kind, key, plugin, library, plugin_version;  ///< as in NodeCacheEntry ("" where entry.json lacks them)
  std::uintmax_t bytes = 0;                                ///< the entry's files on disk, entry.json included
  bool valid = false;                                      ///< entry.json parses and every file matches it
  std::string problem;                                     ///< why not, when not valid
};

/// The entries under `cache`, sorted by kind then key (none when it does not exist). Throws ConfigError when
/// `cache` exists and is not a directory.
std::vector<CacheEntryInfo> list_node_cache(const std::filesystem::path& cache);

/// Removes every entry (<kind>/<key>/ with an entry.json, valid or not), lock file and temporary under `cache`, and
/// kind folders left empty; returns how many entries it removed. Anything else in a kind folder is kept. Throws
/// ConfigError, removing nothing, when `cache` exists and is not a directory, or holds at its top level anything
/// but kind folders (so it never deletes files that are not a node cache's).
std::size_t clear_node_cache(const std::filesystem::path& cache);

}  // namespace twosq::core

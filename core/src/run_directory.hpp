// The run directory of twosq::core::run_graph (internal to core): what marks a node complete, the keys of what
// outputs were computed from, the manifest of every file a run wrote, and refusing / resuming / starting over a run
// directory.
#pragma once
#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "twosq/config_node.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

namespace twosq::core::run_parts {

namespace fs = std::filesystem;

// A node's outputs are complete once this marker exists (written atomically after them). It holds the node's
// key (what its outputs were computed from) and, for a descriptor, the descriptor's name (features.npy does not
// keep it).
inline constexpr const char* kCompleteMarker = ".complete";
// Every file a run wrote, relative to the run directory: --overwrite deletes these and nothing else.
inline constexpr const char* kManifest = ".twosq-manifest";

/// FNV-1a over bytes in N independent streams (from different offset bases): what a node's outputs were computed
/// from. One stream (Key) tells on --resume whether a node's outputs still hold; two (WideKey, 128 bits) name its
/// entry in the node cache, which many runs share.
template <std::size_t N>
struct FnvKey {
  std::array<std::uint64_t, N> value = offsets();
  FnvKey& bytes(const void* data, std::size_t size) {
    for (std::uint64_t& v : value) v = fnv1a(data, size, v);
    return *this;
  }
  FnvKey& text(const std::string& s) { return bytes(s.data(), s.size()).bytes("\0", 1); }
  template <class M>
  FnvKey& matrix(const M& m) {
    const Index rows = m.rows(), cols = m.cols();
    bytes(&rows, sizeof rows).bytes(&cols, sizeof cols);
    return bytes(m.data(), std::size_t(m.size()) * sizeof(typename M::Scalar));
  }
  std::string hex() const {
    std::string out;
    for (const std::uint64_t v : value) {
      char digits[17];
      std::snprintf(digits, sizeof digits, "%016llx", static_cast<unsigned long long>(v));
      out += digits;
    }
    return out;
  }

 private:
  static std::array<std::uint64_t, N> offsets() {
    std::array<std::uint64_t, N> o;
    for (std::size_t i = 0; i < N; ++i) o[i] = kFnv1aOffset ^ (0x9e3779b97f4a7c15ull * i);  // stream 0: FNV's own
    return o;
  }
};
using Key = FnvKey<1>;
using WideKey = FnvKey<2>;

/// The files a run wrote, one relative path a line in <out>/.twosq-manifest, appended (and flushed) as each is
/// written: a run killed at any moment has listed everything it completed (a torn last line names no file).
class Manifest {
 public:
  explicit Manifest(fs::path out) : out_(std::move(out)) {}
  static std::optional<std::vector<std::string>> read(const fs::path& out) {
    if (!is_regular(out / kManifest)) return std::nullopt;
    std::vector<std::string> files;
    std::ifstream in(out / kManifest);
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) files.push_back(line);
    return files;
  }
  /// The files already listed (a resumed run's); they are not listed again.
  void keep(std::vector<std::string> files) {
    for (auto& f : files) files_.insert(std::move(f));
  }
  /// Records `path` (a file inside the run directory) when it is new. Thread-safe.
  void add(const fs::path& path) {
    const fs::path relative = path.lexically_relative(out_);
    if (relative.empty() || *relative.begin() == ".." || relative == kManifest) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!files_.insert(relative.string()).second) return;
    if (!file_.is_open()) file_.open(out_ / kManifest, std::ios::app);
    file_ << relative.string() << '\n' << std::flush;
  }

 private:
  fs::path out_;
  std::set<std::string> files_;
  std::ofstream file_;
  std::mutex mutex_;
};

/// Records every file the run writes into the manifest while it lives.
class ManifestRecorder {
 public:
  explicit ManifestRecorder(Manifest& manifest) {
    observe_writes([&manifest](const fs::path& path) { manifest.add(path); });
  }
  ~ManifestRecorder() { observe_writes(nullptr); }
  ManifestRecorder(const ManifestRecorder&) = delete;
  ManifestRecorder& operator=(const ManifestRecorder&) = delete;
};

/// `path` lies inside `directory` (both made absolute and normal, symbolic links resolved where they exist).
bool inside(const fs::path& path, const fs::path& directory);
/// A run must not write where its inputs are: --overwrite would delete them, and its outputs would shadow them.
void refuse_inputs_inside(const Graph& graph, const fs::path& out);
/// Removes the temporaries that a killed run left behind (they never become outputs). Returns their count.
int remove_temporaries(const fs::path& out);
/// Where two resolved configs first differ: "<key path> (<then> then, <now> now)", "" when they do not.
std::string first_difference(const ConfigNode& then, const ConfigNode& now, const std::string& path);
/// Refuses, resumes or starts over a run directory, then writes config.yaml and overrides.yaml. A directory
/// that is not empty must hold a twosq run; --overwrite deletes only the files that run listed in its manifest.
/// Returns whether the run resumes, and fills `manifest` with what stays. Notes for the log go into `notes`.
bool prepare_run_directory(const Graph& graph, const RunOptions& options, const std::string& config_text,
                           Manifest& manifest, std::vector<std::string>& notes);

}  // namespace twosq::core::run_parts

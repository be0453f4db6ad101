// Runs a validated graph in topological order and fills the run directory:
//   <out>/config.yaml     fully resolved config        <out>/overrides.yaml   the --set overrides
//   <out>/log.txt         progress and stage logs       <out>/metrics.json     per-node timings + stage metrics
//   <out>/<node_id>/      each node's outputs: mesh.ply, features.npy, correspondences.csv, frame_0000.ply …,
//                         evaluation.json (a metric's summary and per-frame figures, also in metrics.json)
// With a node cache (RunOptions::cache, twosq/core/node_cache.hpp), descriptor and matcher outputs computed by any
// earlier run from the same plugin version, parameters, inputs and seed are read from the cache instead of
// recomputed, and what is computed is published there for later runs (and concurrent ones: one process computes an
// entry while the others wait for it).
#pragma once
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "twosq/core/graph.hpp"

namespace twosq::core {

/// What to do when the run directory already holds a run (a config.yaml).
enum class ExistingRun {
  refuse,     ///< ConfigError: nothing already written is lost by accident
  resume,     ///< same resolved config required; completed nodes with stored outputs are not rerun
  overwrite,  ///< start over (outputs are replaced file by file, each atomically)
};

struct RunOptions {
  std::filesystem::path out;           ///< run directory (created)
  std::vector<std::string> overrides;  ///< recorded in overrides.yaml
  std::ostream* progress = nullptr;    ///< progress lines (also written to log.txt)
  ExistingRun existing = ExistingRun::refuse;
  std::filesystem::path cache;  ///< node cache directory (created; empty: no cache); default_node_cache() names one
  /// `progress` is a terminal: a long step's progress is a bar redrawn in place there (and lines in log.txt)
  /// instead of a line at each tenth of the way.
  bool progress_bars = false;
  /// While a node runs, a line (the node, its time so far, its last progress) is logged whenever none was for this
  /// long; in [100 ms, 1 h].
  std::chrono::milliseconds heartbeat{5000};
  /// Called, from the thread that called run_graph, as each node starts (task "nodes", done = the nodes before it,
  /// total = all nodes) and at each progress report of its stage (the node's id, the stage's task and figures). It
  /// may stop the run by throwing Interrupted, which leaves run_graph as it is (what is stored stays, for a resume);
  /// optional.
  std::function<void(std::string_view node, std::string_view task, std::int64_t done, std::int64_t total,
                     std::string_view status)>
      on_progress = nullptr;
};

/// Thrown by RunOptions::on_progress (or a stage's Context) to stop a run or a stage at its next progress report: an
/// interrupt asked for by the caller (Ctrl-C in the Python module), passed on unwrapped.
class Interrupted : public Error {
 public:
  using Error::Error;
  ~Interrupted() override;
};

struct NodeReport {
  std::string id;
  bool resumed = false;   ///< outputs loaded from a previous run instead of recomputed
  bool cached = false;    ///< outputs read from the node cache instead of recomputed
  std::string cache_key;  ///< the node's entry in the node cache (descriptors and matchers, with a cache), else ""
  double wall_seconds = 0;
  double peak_rss_mb = 0;  ///< peak resident memory while the node ran
  std::vector<std::filesystem::path> files;
};

struct RunReport {
  std::vector<NodeReport> nodes;
  double wall_seconds = 0;
};

/// Runs every node in order: prepares the run directory (refuse / resume / overwrite), then per node either
/// reuses what a previous run stored (resuming: descriptor and matcher outputs are read back, completed
/// exporters skipped; generators, cheap and carrying more than mesh.ply keeps, and deformers, which have no
/// file form yet, are recomputed — deterministically, under the same seed), or, with a node cache, reads a
/// descriptor's or matcher's output from its cache entry ("cache": "hit" in metrics.json, with the figures of the
/// run that computed it), or runs its stage and stores the output (and publishes it in the node cache: "cache":
/// "stored"), then records its figures in metrics.json. A corrupt cache entry is logged, removed and recomputed. A
/// stage failure is rethrown as RunError ("node 'x' (descriptor fpfh): ...") unless it is an InputError or ConfigError,
/// which keep their type (bad input, exit code 2) with the node prefixed.
RunReport run_graph(Graph& graph, const RunOptions& options);

}  // namespace twosq::core

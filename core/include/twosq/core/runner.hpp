// Runs a validated graph in topological order and fills the run directory:
//   <out>/config.yaml     fully resolved config        <out>/overrides.yaml   the --set overrides
//   <out>/log.txt         progress and stage logs       <out>/metrics.json     per-node timings + stage metrics
//   <out>/<node_id>/      each node's outputs: mesh.ply, features.npy, correspondences.csv, frame_0000.ply …,
//                         evaluation.json (a metric's summary and per-frame figures, also in metrics.json)
#pragma once
#include <filesystem>
#include <iosfwd>
#include <string>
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
};

struct NodeReport {
  std::string id;
  bool resumed = false;  ///< outputs loaded from a previous run instead of recomputed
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
/// file form yet, are recomputed — deterministically, under the same seed) or runs its stage and stores the
/// output, then records its figures in metrics.json. A stage failure is rethrown as RunError ("node 'x'
/// (descriptor fpfh): ...") unless it is an InputError or ConfigError, which keep their type (bad input, exit
/// code 2) with the node prefixed.
RunReport run_graph(Graph& graph, const RunOptions& options);

}  // namespace twosq::core

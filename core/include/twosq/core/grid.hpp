// Ablation grids: a base graph, optional dataset cases, and swept config values (cartesian product of the
// `grid:` keys, `zip:` groups advancing together). Every cell × case is an ordinary run directory.
//
//   base: ../graphs/twosquared.yaml      # the graph every cell starts from (relative to this file)
//   dataset: ../datasets/shared.yaml     # optional: cases (source, target, ground truth …)
//   bind:                                # dataset field → key in the graph (required with a dataset)
//     source: nodes.source.params.path
//   grid:                                # key → values; the cells are the cartesian product
//     nodes.deform.plugin: [linear_interpolation, ceres_arap]
//   zip:                                 # groups whose lists advance together (equal lengths)
//     - label: [shot, fpfh]              #   optional: the values' names in the tables
//       name: descriptor                 #   optional: the labels' column (default "label")
//       nodes.features0.plugin: [shot, fpfh]
//       nodes.features1.plugin: [shot, fpfh]
//   report: [truth.vertex_error]         # optional: the metric columns of results.md and the plot
//
// A dataset file:
//   root: /data/meshes                   # optional: what relative paths are relative to (default: this file)
//   cases:
//     - id: cat-1                        # unique; letters, digits, '-', '_', '.'
//       source: cat-poses/cat-00.obj     # a text value is a path (checked: a regular file must exist)
//       times: [0.5, 1.0]                # numbers stay numbers; lists of either
// A case without a field that `bind` maps into a metric node drops that metric for the case; a case without a
// field bound anywhere else is an error.
#pragma once
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "twosq/config_node.hpp"

namespace twosq::core {

struct DatasetCase {
  std::string id;
  ConfigNode fields;  ///< a map: field → value (paths made absolute)
  Mark mark;
  std::string path;  ///< its YAML path in the dataset file ("cases[2]")
};

struct Dataset {
  std::filesystem::path file;
  std::vector<DatasetCase> cases;
};

/// Reads and checks a dataset file: ids unique and well formed, every path a regular file. ConfigError naming
/// the file, line and case otherwise.
Dataset load_dataset(const std::filesystem::path& path);

/// One swept key and its values.
struct GridAxis {
  std::string key;
  std::vector<ConfigNode> values;
  Mark mark;
};

/// Axes that advance together (one `grid:` key alone, or a `zip:` group).
struct GridGroup {
  std::vector<GridAxis> axes;
  std::vector<std::string> labels;  ///< a zip group's `label:` values (empty: none)
  std::string name;                 ///< the labels' column (`name:`; default "label")
  std::size_t size() const { return axes.front().values.size(); }
};

struct Grid {
  std::filesystem::path file;
  std::filesystem::path base_file;
  ConfigNode base;                 ///< the base graph, loaded (with its own `base:` inheritance)
  std::vector<GridGroup> groups;   ///< the cells are their cartesian product, the first group slowest
  std::optional<Dataset> dataset;  ///< no dataset: one run per cell
  std::vector<std::pair<std::string, std::string>> bind;  ///< case field → key path
  std::vector<std::string> report;                        ///< metric columns for results.md (empty: all)
  /// The swept columns of the tables: each key, or a labelled group's name (default "label", "label_2", …).
  std::vector<std::string> columns() const;
};

/// Reads a grid file and its base graph and dataset. Checks the file's structure (known sections, value lists
/// non-empty, zip lengths equal, keys inside the base graph's nodes with did-you-mean); the cells' graphs are
/// validated by validate_grid. ConfigError otherwise.
Grid load_grid(const std::filesystem::path& path);

/// One cell × case: its id ("c003" or "c003/cat-1"), its run directory (relative to the grid's output), the
/// swept values (column → display text, in columns() order) and the graph config to run.
struct GridRun {
  std::string id;
  std::string cell;
  std::string case_id;  ///< "" without a dataset
  std::filesystem::path dir;
  std::vector<std::string> values;     ///< one per Grid::columns()
  std::vector<std::string> overrides;  ///< what the cell changes, "key=value" (recorded in overrides.yaml)
  std::vector<std::string> dropped;    ///< metric nodes removed because the case lacks their ground truth
  ConfigNode config;
};

/// Every run of the grid in order (cells in product order, cases in dataset order within a cell).
std::vector<GridRun> grid_runs(const Grid& grid);

/// A compact one-line YAML rendering of a value ("0.5", "[a, b]", "{w: 0}") for tables and overrides.
std::string flow_text(const ConfigNode& value);

}  // namespace twosq::core

namespace twosq::core {

/// What became of one run of a grid.
struct RunOutcome {
  std::string status = "pending";         ///< ok, failed, killed, pending
  std::string error;                      ///< why it failed or was killed
  std::map<std::string, double> figures;  ///< "<metric node>.<figure>" → value (metric nodes only)
};

/// The hash that tells whether a stored run still belongs to the grid: FNV-1a of the resolved config text
/// without run.threads (a grid sets the threads per job).
std::string run_config_hash(const std::string& resolved_config_yaml);

/// Reads `<out>/<run.dir>/status.json` (written by the run) and its metrics.json: pending when there is none
/// or it was computed from another config (`config_hash`).
RunOutcome read_outcome(const std::filesystem::path& out, const GridRun& run, const std::string& config_hash);
/// Records a finished run's status ("ok" or "failed" with the error) atomically in its run directory.
void write_outcome(const std::filesystem::path& run_dir, const std::string& config_hash, const std::string& status,
                   const std::string& error);

/// Writes <out>/results.csv (one row per run, the swept values as columns, then status, error and every
/// figure) and <out>/results.md (per cell: mean ± std over its cases, best per column in bold), atomically.
void write_results(const Grid& grid, const std::vector<GridRun>& runs, const std::vector<RunOutcome>& outcomes,
                   const std::filesystem::path& out);
/// The full path of an executable on PATH ("" when there is none): gnuplot, sbatch.
std::string find_program(const std::string& name);

/// Writes <out>/plot.png with gnuplot (one panel per report column: the cells' means with their std, grouped
/// and coloured by the first swept column). Returns "" or why there is no plot (no gnuplot, no figures).
std::string write_plot(const Grid& grid, const std::vector<GridRun>& runs, const std::vector<RunOutcome>& outcomes,
                       const std::filesystem::path& out);

}  // namespace twosq::core

// The six stage interfaces. Each stage is default-constructed, configured once from validated Params,
// then called through a public non-virtual entry that validates inputs (and outputs) around the private
// virtual that a plugin implements (PCL's compute() pattern: no subclass can skip the checks).
// Plugins usually derive from WithOptions<Interface, Options> (twosq/options.hpp), which implements
// parameters() and configure from one declaration per parameter.
//
// Every polymorphic type here has an out-of-line virtual destructor defined in libtwosq_sdk (its key
// function), so its vtable and type_info live in the SDK alone and dynamic_cast and exceptions work across
// plugin libraries built with hidden visibility.
#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "twosq/enum.hpp"
#include "twosq/params.hpp"
#include "twosq/types.hpp"

namespace twosq {

TWOSQ_ENUM(StageKind, generator, descriptor, matcher, deformer, exporter, metric);
/// Every stage kind, in pipeline order.
const std::vector<StageKind>& all_stage_kinds();

/// One named input of a stage kind: which kind of node feeds it and whether the graph must connect it.
struct Port {
  std::string_view name;
  StageKind from;
  bool required;
  std::string_view doc;
};
/// The port names (YAML `inputs:` keys) of the stage kinds.
namespace port {
inline constexpr std::string_view mesh = "mesh";
inline constexpr std::string_view source = "source";
inline constexpr std::string_view target = "target";
inline constexpr std::string_view source_features = "source_features";
inline constexpr std::string_view target_features = "target_features";
inline constexpr std::string_view correspondences = "correspondences";
inline constexpr std::string_view deformation = "deformation";
}  // namespace port
/// The inputs a stage kind accepts, in the order its entry takes them. Matcher features are required when
/// the configured matcher's needs_features() says so; a metric's inputs when its needs() names them (source,
/// target and correspondences also come through a connected deformation: its deformer's).
const std::vector<Port>& input_ports(StageKind kind);

/// What a running stage may use: a log, metrics for metrics.json, the run's seed and thread count, and
/// its own output directory (for files it writes and caches it keeps).
class Context {
 public:
  virtual ~Context();
  virtual void log(const std::string& line) = 0;
  virtual void metric(const std::string& name, double value) = 0;
  /// Reports a diagnostics struct: each (name, value) its `visit(f)` passes to f becomes a metric.
  template <class Summary>
  void report(const Summary& summary) {
    summary.visit([this](std::string_view name, double value) { metric(std::string(name), value); });
  }
  virtual std::uint64_t seed() const = 0;
  virtual int threads() const = 0;
  virtual const std::filesystem::path& output_dir() const = 0;
  /// Progress of a long step: `done` of `total` units of `task` ("training steps", "views"), with a short `status`
  /// (the loss, a cost) or "". Call it from the thread that called the stage, as often as each unit: the run
  /// draws a bar on a terminal and logs a line at each tenth of the way. The default ignores it.
  virtual void progress(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status);
};

/// A Context that keeps everything in memory (unit tests, the testing harness, library use).
class BasicContext final : public Context {
 public:
  explicit BasicContext(std::filesystem::path output_dir = {}, std::uint64_t seed = 0, int threads = 1);
  void log(const std::string& line) override;
  void metric(const std::string& name, double value) override;
  std::uint64_t seed() const override { return seed_; }
  int threads() const override { return threads_; }
  const std::filesystem::path& output_dir() const override { return output_dir_; }

  void progress(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status) override;

  /// One progress() call.
  struct ProgressReport {
    std::string task;
    std::int64_t done = 0, total = 0;
    std::string status;
  };
  const std::vector<std::string>& lines() const { return lines_; }
  const std::map<std::string, double>& metrics() const { return metrics_; }
  /// Every progress() call, in order.
  const std::vector<ProgressReport>& progress_reports() const { return progress_; }

 private:
  std::filesystem::path output_dir_;
  std::uint64_t seed_;
  int threads_;
  std::vector<std::string> lines_;
  std::map<std::string, double> metrics_;
  std::vector<ProgressReport> progress_;
};

class Stage {
 public:
  virtual ~Stage();
  virtual StageKind kind() const = 0;
  /// The parameters this stage accepts (callable before configure()).
  virtual ParamSpecs parameters() const = 0;
  /// Configure once from Params validated against parameters(); plugin-specific checks throw ConfigError.
  void configure(const Params& params);
  bool configured() const { return configured_; }

 protected:
  /// Throws Error unless configure() has run (called by the typed entries).
  void require_configured() const;

 private:
  virtual void do_configure(const Params& params) = 0;
  bool configured_ = false;
};

class Generator : public Stage {
 public:
  ~Generator() override;
  StageKind kind() const final { return StageKind::generator; }
  /// Makes a keyframe mesh; the result is validated (finite, non-empty, ids in range).
  Mesh generate(Context& context);

 private:
  virtual Mesh do_generate(Context& context) = 0;
};

class Descriptor : public Stage {
 public:
  ~Descriptor() override;
  StageKind kind() const final { return StageKind::descriptor; }
  /// Per-vertex features of `mesh` (N rows, finite).
  Features describe(const Mesh& mesh, Context& context);

 private:
  virtual Features do_describe(const Mesh& mesh, Context& context) = 0;
};

class Matcher : public Stage {
 public:
  ~Matcher() override;
  StageKind kind() const final { return StageKind::matcher; }
  /// Whether match() needs features; asked after configure(), so it may depend on the options (graph
  /// validation then requires the feature inputs).
  virtual bool needs_features() const { return true; }
  /// Correspondences source → target. Features, when given, must have one row per vertex, the same
  /// dimension and the same descriptor name on both sides.
  Correspondences match(const Mesh& source, const Mesh& target, const Features* source_features,
                        const Features* target_features, Context& context);

 private:
  virtual Correspondences do_match(const Mesh& source, const Mesh& target, const Features* source_features,
                                   const Features* target_features, Context& context) = 0;
};

class Deformer : public Stage {
 public:
  ~Deformer() override;
  StageKind kind() const final { return StageKind::deformer; }
  /// A continuous deformation taking `source` onto `target`, driven by the correspondences.
  std::shared_ptr<const Deformation> deform(const Mesh& source, const Mesh& target,
                                            const Correspondences& correspondences, Context& context);

 private:
  virtual std::shared_ptr<const Deformation> do_deform(const Mesh& source, const Mesh& target,
                                                       const Correspondences& correspondences, Context& context) = 0;
};

/// What a metric node evaluates: each null unless the graph provides it (directly, or through the deformation's
/// deformer for source, target and correspondences).
struct MetricInputs {
  const Deformation* deformation = nullptr;
  const Mesh* source = nullptr;  ///< the mesh the deformation moves (its frame at t = 0)
  const Mesh* target = nullptr;
  const Correspondences* correspondences = nullptr;
};

/// A metric's figures: named summary values, and per-frame series at `times` (each series as long as times).
/// They go into the run's metrics.json (summary under the node's metrics, the series beside them).
struct Evaluation {
  std::map<std::string, double> summary;
  std::vector<double> times;
  std::map<std::string, std::vector<double>> per_frame;
};

class Metric : public Stage {
 public:
  ~Metric() override;
  StageKind kind() const final { return StageKind::metric; }
  /// The inputs evaluate() needs, from input_ports(StageKind::metric); asked after configure() (graph validation
  /// requires them to be connected).
  virtual std::vector<std::string_view> needs() const = 0;
  /// Evaluates; checks that the needed inputs are there and valid (meshes; correspondences against both meshes),
  /// and that every figure is finite and every series as long as `times`.
  Evaluation evaluate(const MetricInputs& inputs, Context& context);

 private:
  virtual Evaluation do_evaluate(const MetricInputs& inputs, Context& context) = 0;
};

/// What an exporter writes: the deformation and the mesh it moves, and the deformer's own inputs (for pictures of
/// the matches), each null where not given.
struct ExportInputs {
  const Deformation* deformation = nullptr;
  const Mesh* mesh = nullptr;    ///< the mesh to move (the exporter's `mesh` input, else the deformer's source)
  const Mesh* source = nullptr;  ///< the deformer's source (what the correspondences index)
  const Mesh* target = nullptr;  ///< the deformer's target
  const Correspondences* correspondences = nullptr;  ///< the deformer's correspondences, source → target
};

class Exporter : public Stage {
 public:
  ~Exporter() override;
  StageKind kind() const final { return StageKind::exporter; }
  /// Writes inputs.mesh moved by inputs.deformation (both required) into context.output_dir(); returns the files
  /// written. The meshes given are validated, and the correspondences against source and target when all three are.
  std::vector<std::filesystem::path> write(const ExportInputs& inputs, Context& context);
  /// write() with only the deformation and the mesh.
  std::vector<std::filesystem::path> write(const Deformation& deformation, const Mesh& mesh, Context& context);

 private:
  virtual std::vector<std::filesystem::path> do_write(const ExportInputs& inputs, Context& context) = 0;
};

}  // namespace twosq

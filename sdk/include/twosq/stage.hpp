// The five stage interfaces. Each stage is default-constructed, configured once from validated Params,
// then called through a public non-virtual entry that validates inputs (and outputs) around the private
// virtual that a plugin implements (PCL's compute() pattern: no subclass can skip the checks).
#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "twosq/params.hpp"
#include "twosq/types.hpp"

namespace twosq {

enum class StageKind { generator, descriptor, matcher, deformer, exporter };
std::string_view to_string(StageKind kind);
std::optional<StageKind> stage_kind_from_string(std::string_view text);
const std::vector<StageKind>& all_stage_kinds();

/// What a running stage may use: a log, metrics for metrics.json, the run's seed and thread count, and
/// its own output directory (for files it writes and caches it keeps).
class Context {
 public:
  virtual ~Context();
  virtual void log(const std::string& line) = 0;
  virtual void metric(const std::string& name, double value) = 0;
  virtual std::uint64_t seed() const = 0;
  virtual int threads() const = 0;
  virtual const std::filesystem::path& output_dir() const = 0;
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

  const std::vector<std::string>& lines() const { return lines_; }
  const std::map<std::string, double>& metrics() const { return metrics_; }

 private:
  std::filesystem::path output_dir_;
  std::uint64_t seed_;
  int threads_;
  std::vector<std::string> lines_;
  std::map<std::string, double> metrics_;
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
  StageKind kind() const final { return StageKind::generator; }
  /// Makes a keyframe mesh; the result is validated (finite, non-empty, ids in range).
  Mesh generate(Context& context);

 private:
  virtual Mesh do_generate(Context& context) = 0;
};

class Descriptor : public Stage {
 public:
  StageKind kind() const final { return StageKind::descriptor; }
  /// Per-vertex features of `mesh` (N rows, finite).
  Features describe(const Mesh& mesh, Context& context);

 private:
  virtual Features do_describe(const Mesh& mesh, Context& context) = 0;
};

class Matcher : public Stage {
 public:
  StageKind kind() const final { return StageKind::matcher; }
  /// Whether match() needs features (graph validation requires the feature inputs when true).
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
  StageKind kind() const final { return StageKind::deformer; }
  /// A continuous deformation taking `source` onto `target`, driven by the correspondences.
  std::shared_ptr<const Deformation> deform(const Mesh& source, const Mesh& target,
                                            const Correspondences& correspondences, Context& context);

 private:
  virtual std::shared_ptr<const Deformation> do_deform(const Mesh& source, const Mesh& target,
                                                       const Correspondences& correspondences, Context& context) = 0;
};

class Exporter : public Stage {
 public:
  StageKind kind() const final { return StageKind::exporter; }
  /// Writes `mesh` moved by `deformation` into context.output_dir(); returns the files written.
  std::vector<std::filesystem::path> write(const Deformation& deformation, const Mesh& mesh, Context& context);

 private:
  virtual std::vector<std::filesystem::path> do_write(const Deformation& deformation, const Mesh& mesh,
                                                      Context& context) = 0;
};

}  // namespace twosq

// `correspondence_file` matcher: ground-truth or precomputed matches, so a deformer can be evaluated on
// its own. Reads `source,target,confidence` CSV (zero-based ids), or the identity for meshes that share
// connectivity.
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/plugin.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

TWOSQ_ENUM(CorrespondenceSource, file, identity);

struct CorrespondenceFileOptions {
  CorrespondenceSource mode = CorrespondenceSource::file;
  std::filesystem::path path;
  double confidence = 1.0;
};

class CorrespondenceFile final : public WithOptions<Matcher, CorrespondenceFileOptions> {
 public:
  bool needs_features() const override { return false; }

 private:
  using O = CorrespondenceFileOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.choice("mode", &O::mode, "file: read `path`; identity: vertex i ↔ vertex i (same vertex count required)");
    s.path("path", &O::path, "CSV with header source,target,confidence (mode: file); relative to the config file");
    s.real("confidence", &O::confidence, "confidence given to every identity match").at_least(0).at_most(1);
  }

  void check_options(O& o, const Params& params) const override {
    if (o.mode == CorrespondenceSource::file) {
      if (o.path.empty()) throw params.error("path", "mode 'file' needs a correspondence file in 'path'");
      if (const std::string problem = regular_file_problem(o.path, "correspondence file"); !problem.empty())
        throw params.error("path", problem);
    } else if (!o.path.empty()) {
      throw params.error("path", "mode 'identity' takes no 'path'");
    }
  }

  Correspondences do_match(const Mesh& source, const Mesh& target, const Features*, const Features*,
                           Context& context) override {
    const O& o = options();
    Correspondences c;
    if (o.mode == CorrespondenceSource::identity) {
      if (source.num_vertices() != target.num_vertices())
        throw InputError("identity correspondences need meshes with the same vertex count, got " +
                         std::to_string(source.num_vertices()) + " and " + std::to_string(target.num_vertices()));
      c.source = Eigen::VectorXi::LinSpaced(source.num_vertices(), 0, int(source.num_vertices()) - 1);
      c.target = c.source;
      c.confidence = Eigen::VectorXf::Constant(source.num_vertices(), float(o.confidence));
    } else {
      c = read_correspondences_csv(o.path);
      // Row k of the file is line k + 2 (after the header; blank lines are not expected in our files).
      for (Index k = 0; k < c.size(); ++k) {
        auto check = [&](int id, Index n, const char* side) {
          if (id < 0 || id >= n)
            throw InputError(o.path.string() + ": row " + std::to_string(k + 1) + ": " + side + " id " +
                             std::to_string(id) + " is out of range (the " + side + " mesh has " + std::to_string(n) +
                             " vertices, ids 0.." + std::to_string(n - 1) + ")");
        };
        check(c.source[k], source.num_vertices(), "source");
        check(c.target[k], target.num_vertices(), "target");
        if (!(c.confidence[k] >= 0.0f && c.confidence[k] <= 1.0f))
          throw InputError(o.path.string() + ": row " + std::to_string(k + 1) + ": confidence " +
                           std::to_string(c.confidence[k]) + " is outside [0,1]");
      }
    }
    context.metric("matches", double(c.size()));
    return c;
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("correspondence_file", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::CorrespondenceFile>("correspondence_file",
                                            "reads source,target,confidence matches from CSV, or the identity");
})

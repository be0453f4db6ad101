// `correspondence_file` matcher: ground-truth or precomputed matches, so a deformer can be evaluated on
// its own. Reads `source,target,confidence` CSV (zero-based ids), or the identity for meshes that share
// connectivity.
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/plugin.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

class CorrespondenceFile final : public Matcher {
 public:
  ParamSpecs parameters() const override {
    ParamSpecs s;
    s.choice("mode", "file", {"file", "identity"},
             "file: read `path`; identity: vertex i ↔ vertex i (same vertex count required)");
    s.path("path", "", "CSV with header source,target,confidence (mode: file); relative to the config file");
    s.real("confidence", 1.0, "confidence given to every identity match").at_least(0).at_most(1);
    return s;
  }
  bool needs_features() const override { return false; }

 private:
  void do_configure(const Params& params) override {
    identity_ = params.get_string("mode") == "identity";
    path_ = params.get_path("path");
    confidence_ = float(params.get_real("confidence"));
    if (!identity_) {
      if (path_.empty()) throw params.error("path", "mode 'file' needs a correspondence file in 'path'");
      if (!fs::is_regular_file(path_))
        throw params.error("path", "correspondence file '" + path_.string() + "' not found");
    } else if (!path_.empty()) {
      throw params.error("path", "mode 'identity' takes no 'path'");
    }
  }

  Correspondences do_match(const Mesh& source, const Mesh& target, const Features*, const Features*,
                           Context& context) override {
    Correspondences c;
    if (identity_) {
      if (source.num_vertices() != target.num_vertices())
        throw InputError("identity correspondences need meshes with the same vertex count, got " +
                         std::to_string(source.num_vertices()) + " and " + std::to_string(target.num_vertices()));
      c.source = Eigen::VectorXi::LinSpaced(source.num_vertices(), 0, int(source.num_vertices()) - 1);
      c.target = c.source;
      c.confidence = Eigen::VectorXf::Constant(source.num_vertices(), confidence_);
    } else {
      c = read_correspondences_csv(path_);
      // Row k of the file is line k + 2 (after the header; blank lines are not expected in our files).
      for (Index k = 0; k < c.size(); ++k) {
        auto check = [&](int id, Index n, const char* side) {
          if (id < 0 || id >= n)
            throw InputError(path_.string() + ": row " + std::to_string(k + 1) + ": " + side + " id " +
                             std::to_string(id) + " is out of range (the " + side + " mesh has " + std::to_string(n) +
                             " vertices, ids 0.." + std::to_string(n - 1) + ")");
        };
        check(c.source[k], source.num_vertices(), "source");
        check(c.target[k], target.num_vertices(), "target");
        if (!(c.confidence[k] >= 0.0f && c.confidence[k] <= 1.0f))
          throw InputError(path_.string() + ": row " + std::to_string(k + 1) + ": confidence " +
                           std::to_string(c.confidence[k]) + " is outside [0,1]");
      }
    }
    context.metric("matches", double(c.size()));
    return c;
  }

  bool identity_ = false;
  fs::path path_;
  float confidence_ = 1.0f;
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("correspondence_file", "0.1.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::CorrespondenceFile>("correspondence_file",
                                            "reads source,target,confidence matches from CSV, or the identity");
})

// A descriptor `scaled_positions` whose features are the vertex positions × TWOSQ_TEST_SCALE, built twice with two
// scales under one plugin name and version: the same plugin before and after a change to its code that nobody
// versioned. The node cache must not serve one build's features for the other.
#include "twosq/plugin.hpp"

namespace {

class ScaledPositions final : public twosq::Descriptor {
 public:
  twosq::ParamSpecs parameters() const override { return {}; }

 private:
  void do_configure(const twosq::Params&) override {}
  twosq::Features do_describe(const twosq::Mesh& mesh, twosq::Context&) override {
    return twosq::Features{"scaled_positions", (mesh.vertices * TWOSQ_TEST_SCALE).cast<float>()};
  }
};

}  // namespace

TWOSQ_PLUGIN("rebuilt", "0.0.1", [](twosq::Registrar& r) {
  r.add<ScaledPositions>("scaled_positions", "vertex positions times a built-in scale (a test plugin)");
})

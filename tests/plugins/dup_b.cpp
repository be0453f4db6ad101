// Registers a generator named `duplicate_type`, as dup_a.cpp does: loading both must fail.
#include "twosq/plugin.hpp"

namespace {

class Triangle final : public twosq::Generator {
 public:
  twosq::ParamSpecs parameters() const override { return {}; }

 private:
  void do_configure(const twosq::Params&) override {}
  twosq::Mesh do_generate(twosq::Context&) override {
    twosq::Mesh mesh;
    mesh.vertices.resize(3, 3);
    mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0;
    mesh.triangles.resize(1, 3);
    mesh.triangles << 0, 1, 2;
    mesh.name = "dup_b triangle";
    return mesh;
  }
};

}  // namespace

TWOSQ_PLUGIN("dup_b", "0.0.1",
             [](twosq::Registrar& r) { r.add<Triangle>("duplicate_type", "a triangle (from dup_b)"); })

#include "twosq/testing/harness.hpp"

#include <cmath>
#include <cstdio>
#include <map>

#include "twosq/core/config.hpp"
#include "twosq/core/loader.hpp"
#include "twosq/error.hpp"

namespace twosq::testing {

namespace {
const core::Registry& registry() {
  static const core::Registry* r = [] {
    auto* reg = new core::Registry();
    core::load_plugins(core::plugin_search_path(), *reg, core::registry_cache_path(), [](const std::string& warning) {
      std::fprintf(stderr, "twosq: warning: %s\n", warning.c_str());
    });
    return reg;
  }();
  return *r;
}
}  // namespace

Params make_params(const ParamSpecs& specs, const std::string& yaml, const std::string& owner,
                   const std::string& file) {
  const ConfigNode node = core::parse_yaml(yaml, file);
  return Params(specs, &node, "params", owner);
}

std::vector<std::string> registered_types(StageKind kind) { return registry().names(kind); }

std::unique_ptr<Stage> create_stage(const std::string& name, const std::string& params_yaml) {
  const core::RegisteredType* type = registry().find(name);
  if (!type) throw PluginError("no registered plugin type '" + name + "'");
  std::unique_ptr<Stage> stage = type->create();
  stage->configure(make_params(stage->parameters(), params_yaml, name));
  return stage;
}

Mesh icosphere(int subdivisions, double radius) {
  const double p = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, p, 0},  {1, p, 0},  {-1, -p, 0}, {1, -p, 0}, {0, -1, p},  {0, 1, p},
                                    {0, -1, -p}, {0, 1, -p}, {p, 0, -1},  {p, 0, 1},  {-p, 0, -1}, {-p, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& x : v) x.normalize();
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      v.push_back((v[std::size_t(a)] + v[std::size_t(b)]).normalized());
      return midpoint[key] = int(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& t : f) {
      const int a = mid(t[0], t[1]), b = mid(t[1], t[2]), c = mid(t[2], t[0]);
      next.insert(next.end(), {{t[0], a, c}, {t[1], b, a}, {t[2], c, b}, {a, b, c}});
    }
    f = std::move(next);
  }
  Mesh m;
  m.vertices.resize(Index(v.size()), 3);
  m.normals.resize(Index(v.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) {
    m.normals.row(Index(i)) = v[i].transpose();
    m.vertices.row(Index(i)) = radius * v[i].transpose();
  }
  m.triangles.resize(Index(f.size()), 3);
  for (std::size_t i = 0; i < f.size(); ++i) m.triangles.row(Index(i)) = f[i].transpose();
  m.name = "icosphere(" + std::to_string(subdivisions) + ")";
  return m;
}

Mesh transformed(const Mesh& mesh, const Eigen::Matrix3d& A, const Eigen::Vector3d& b) {
  Mesh out = mesh;
  out.vertices = (mesh.vertices * A.transpose()).rowwise() + b.transpose();
  out.normals.resize(0, 3);
  return out;
}

Correspondences identity_correspondences(Index n) {
  Correspondences c;
  c.source = Eigen::VectorXi::LinSpaced(n, 0, int(n) - 1);
  c.target = c.source;
  c.confidence = Eigen::VectorXf::Ones(n);
  return c;
}

namespace {
class AffineDeformation final : public Deformation {
 public:
  AffineDeformation(const Eigen::Matrix3d& A, const Eigen::Vector3d& b) : A_(A), b_(b) {}

 private:
  Points do_positions(const Points& x, double t) const override {
    const Points end = (x * A_.transpose()).rowwise() + b_.transpose();
    return x + t * (end - x);
  }
  Eigen::Matrix3d A_;
  Eigen::Vector3d b_;
};
}  // namespace

std::shared_ptr<const Deformation> affine_deformation(const Eigen::Matrix3d& A, const Eigen::Vector3d& b) {
  return std::make_shared<AffineDeformation>(A, b);
}

}  // namespace twosq::testing

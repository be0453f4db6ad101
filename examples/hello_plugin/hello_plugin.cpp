// hello_plugin: what a third-party twosquared plugin looks like. It includes only SDK headers, declares each
// parameter once (an options struct holds the defaults, declare() the names, ranges and docs), and registers
// two stage types from one library.
#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <twosq/error.hpp>
#include <twosq/plugin.hpp>

namespace hello {

struct IcosphereOptions {
  int subdivisions = 2;
  double radius = 1.0;
};

/// `hello_icosphere`: a subdivided icosahedron projected onto a sphere (10·4^s + 2 vertices).
class Icosphere final : public twosq::WithOptions<twosq::Generator, IcosphereOptions> {
 private:
  void declare(twosq::OptionSpecs<IcosphereOptions>& s) const override {
    s.integer("subdivisions", &IcosphereOptions::subdivisions, "loop subdivisions of the icosahedron")
        .at_least(0)
        .at_most(7);
    s.real("radius", &IcosphereOptions::radius, "sphere radius").greater_than(0);
  }

  twosq::Mesh do_generate(twosq::Context& context) override {
    const double g = (1.0 + std::sqrt(5.0)) / 2.0;
    std::vector<Eigen::Vector3d> v = {{-1, g, 0},  {1, g, 0},  {-1, -g, 0}, {1, -g, 0}, {0, -1, g},  {0, 1, g},
                                      {0, -1, -g}, {0, 1, -g}, {g, 0, -1},  {g, 0, 1},  {-g, 0, -1}, {-g, 0, 1}};
    std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                      {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                      {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                      {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (auto& x : v) x.normalize();
    for (int s = 0; s < options().subdivisions; ++s) {
      std::map<std::pair<int, int>, int> midpoint;
      auto mid = [&](int a, int b) {
        const auto key = std::minmax(a, b);
        if (auto it = midpoint.find(key); it != midpoint.end()) return it->second;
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
    twosq::Mesh m;
    m.vertices.resize(twosq::Index(v.size()), 3);
    m.normals.resize(twosq::Index(v.size()), 3);
    for (std::size_t i = 0; i < v.size(); ++i) {
      m.normals.row(twosq::Index(i)) = v[i].transpose();
      m.vertices.row(twosq::Index(i)) = options().radius * v[i].transpose();
    }
    m.triangles.resize(twosq::Index(f.size()), 3);
    for (std::size_t i = 0; i < f.size(); ++i) m.triangles.row(twosq::Index(i)) = f[i].transpose();
    m.name = "hello_icosphere";
    context.log("icosphere with " + std::to_string(v.size()) + " vertices");
    return m;
  }
};

TWOSQ_ENUM(Axis, x, y, z);  // the YAML choices are the enumerators' names

struct HeightOptions {
  Axis axis = Axis::z;
  bool normalise = false;
};

/// `hello_height`: one feature per vertex, its coordinate along an axis (optionally rescaled to [0,1]).
class Height final : public twosq::WithOptions<twosq::Descriptor, HeightOptions> {
 private:
  void declare(twosq::OptionSpecs<HeightOptions>& s) const override {
    s.choice("axis", &HeightOptions::axis, "the axis to measure along");
    s.boolean("normalise", &HeightOptions::normalise, "rescale to [0,1] over the mesh");
  }

  twosq::Features do_describe(const twosq::Mesh& mesh, twosq::Context&) override {
    twosq::Features f;
    f.descriptor = "hello_height";
    f.values = mesh.vertices.col(int(options().axis)).cast<float>();
    if (options().normalise) {
      const float lo = f.values.minCoeff(), hi = f.values.maxCoeff();
      if (!(hi > lo)) throw twosq::InputError("hello_height: the mesh is flat along the axis, cannot normalise");
      f.values = (f.values.array() - lo) / (hi - lo);
    }
    return f;
  }
};

}  // namespace hello

TWOSQ_PLUGIN("hello_plugin", "1.0.0", [](twosq::Registrar& r) {
  r.add<hello::Icosphere>("hello_icosphere", "a subdivided icosahedron on a sphere");
  r.add<hello::Height>("hello_height", "per-vertex height along an axis");
})

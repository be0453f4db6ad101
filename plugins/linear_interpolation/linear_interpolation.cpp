// `linear_interpolation` deformer: the straight-line baseline. Each matched source vertex moves on a
// straight line to (the confidence-weighted mean of) its targets; unmatched vertices get the harmonic
// extension of the matched displacements over the mesh graph. Other points (e.g. a full-resolution mesh
// in S0's frame) take the inverse-distance-weighted displacement of their k nearest source vertices.
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "twosq/error.hpp"
#include "twosq/plugin.hpp"
#include "twosq/spatial/vertex_blend.hpp"

namespace twosq::plugins {

namespace {

class LinearDeformation final : public Deformation {
 public:
  LinearDeformation(Points source, Points displacement, int neighbours)
      : source_(std::move(source)), displacement_(std::move(displacement)), neighbours_(neighbours) {}

 private:
  Points do_positions(const Points& points, double t) const override {
    if (points.rows() == source_.rows() && points == source_) return points + t * displacement_;
    return points + t * VertexBlend(source_, points, neighbours_).apply(displacement_);
  }

  Points source_, displacement_;
  int neighbours_;
};

}  // namespace

struct LinearInterpolationOptions {
  int neighbours = 4;
};

class LinearInterpolation final : public WithOptions<Deformer, LinearInterpolationOptions> {
 private:
  void declare(OptionSpecs<LinearInterpolationOptions>& s) const override {
    s.integer("neighbours", &LinearInterpolationOptions::neighbours,
              "source vertices whose displacements move a point that is not a source vertex")
        .at_least(1)
        .at_most(64);
  }

  std::shared_ptr<const Deformation> do_deform(const Mesh& source, const Mesh& target, const Correspondences& c,
                                               Context& context) override {
    const Index n = source.num_vertices();
    Points sum = Points::Zero(n, 3);
    Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);
    for (Index k = 0; k < c.size(); ++k) {
      sum.row(c.source[k]) += double(c.confidence[k]) * target.vertices.row(c.target[k]);
      weight[c.source[k]] += c.confidence[k];
    }
    std::vector<Index> fixed, free;
    for (Index i = 0; i < n; ++i) (weight[i] > 0 ? fixed : free).push_back(i);
    if (fixed.empty()) throw InputError("every correspondence has confidence 0: nothing to interpolate");
    Points displacement = Points::Zero(n, 3);
    for (Index i : fixed) displacement.row(i) = sum.row(i) / weight[i] - source.vertices.row(i);
    if (!free.empty()) extend_harmonically(source, free, displacement);
    context.metric("matched_vertices", double(fixed.size()));
    context.metric("extended_vertices", double(free.size()));
    return std::make_shared<LinearDeformation>(source.vertices, std::move(displacement), options().neighbours);
  }

  // Minimises the graph Dirichlet energy of the displacement with matched vertices fixed:
  // (L_ff + εI) d_f = −L_fm d_m, uniform edge weights. ε keeps components without a match solvable (d ≈ 0).
  static void extend_harmonically(const Mesh& mesh, const std::vector<Index>& free, Points& displacement) {
    const Index n = mesh.num_vertices();
    std::vector<Index> slot(std::size_t(n), -1);
    for (std::size_t k = 0; k < free.size(); ++k) slot[std::size_t(free[k])] = Index(k);
    std::vector<Eigen::Triplet<double>> entries;
    Points rhs = Points::Zero(Index(free.size()), 3);
    auto edge = [&](Index a, Index b) {
      if (slot[std::size_t(a)] < 0) return;
      const Index r = slot[std::size_t(a)];
      entries.emplace_back(r, r, 1.0);
      if (slot[std::size_t(b)] >= 0)
        entries.emplace_back(r, slot[std::size_t(b)], -1.0);
      else
        rhs.row(r) += displacement.row(b);
    };
    for (Index t = 0; t < mesh.num_triangles(); ++t)
      for (int j = 0; j < 3; ++j) {
        const Index a = mesh.triangles(t, j), b = mesh.triangles(t, (j + 1) % 3);
        edge(a, b), edge(b, a);
      }
    for (std::size_t k = 0; k < free.size(); ++k) entries.emplace_back(Index(k), Index(k), 1e-8);
    Eigen::SparseMatrix<double> system(Index(free.size()), Index(free.size()));
    system.setFromTriplets(entries.begin(), entries.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(system);
    if (solver.info() != Eigen::Success) throw Error("harmonic extension: factorisation failed");
    const Eigen::MatrixXd solution = solver.solve(Eigen::MatrixXd(rhs));
    for (std::size_t k = 0; k < free.size(); ++k) displacement.row(free[k]) = solution.row(Index(k));
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("linear_interpolation", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::LinearInterpolation>(
      "linear_interpolation", "straight-line motion of matched vertices (baseline), harmonic fill-in elsewhere");
})

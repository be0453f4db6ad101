#include "fmap_dense.hpp"

#include <algorithm>
#include <cmath>

#include "twosq/geometry.hpp"

namespace twosq::fmap {

using Vec3 = Eigen::Vector3d;

Map lift_map(const Mesh& copy1, const simplify::Embedding& embedding1, const Mesh& dense2, const Mesh& copy2,
             const std::vector<int>& original2, const std::vector<std::vector<int>>& neighbours2, const Map& p12,
             int threads) {
  const std::size_t n1 = embedding1.owner.size();
  // Copy 2's longest edge at each vertex, and the scale from shape 1 to shape 2.
  std::vector<double> longest2(std::size_t(copy2.num_vertices()), 0.0);
  for (Index f = 0; f < copy2.num_triangles(); ++f)
    for (int a = 0; a < 3; ++a) {
      const int u = copy2.triangles(f, a), v = copy2.triangles(f, (a + 1) % 3);
      const double l = (copy2.vertices.row(u) - copy2.vertices.row(v)).norm();
      longest2[std::size_t(u)] = std::max(longest2[std::size_t(u)], l);
      longest2[std::size_t(v)] = std::max(longest2[std::size_t(v)], l);
    }
  const double a1 = surface_area(copy1), a2 = surface_area(copy2);
  const double scale = a1 > 0 && a2 > 0 ? std::sqrt(a2 / a1) : 1.0;
  MatrixXf data = dense2.vertices.cast<float>();
  MatrixXf queries = MatrixXf::Zero(Index(n1), 3);
  Map start(n1, 0);
#pragma omp parallel for schedule(static) num_threads(std::max(1, threads))
  for (std::size_t i = 0; i < n1; ++i) {
    if (embedding1.owner[i] < 0) continue;
    const auto& c = embedding1.corners[i];
    const auto& w = embedding1.weights[i];
    const int heaviest = int(std::max_element(w.begin(), w.end()) - w.begin());
    const int main_image = p12[std::size_t(c[std::size_t(heaviest)])];
    start[i] = original2[std::size_t(main_image)];
    Vec3 q = copy2.vertices.row(main_image);
    double reach = longest2[std::size_t(main_image)];
    for (int a = 0; a < 3; ++a)
      reach = std::max(
          reach,
          scale * (copy1.vertices.row(c[std::size_t(a)]) - copy1.vertices.row(c[std::size_t((a + 1) % 3)])).norm());
    bool together = true;
    for (int a = 0; a < 3 && together; ++a)
      for (int b = a + 1; b < 3; ++b)
        if (w[std::size_t(a)] > 0 && w[std::size_t(b)] > 0 &&
            (copy2.vertices.row(p12[std::size_t(c[std::size_t(a)])]) -
             copy2.vertices.row(p12[std::size_t(c[std::size_t(b)])]))
                    .norm() > 2 * reach)
          together = false;
    if (together) {
      q.setZero();
      for (int a = 0; a < 3; ++a)
        q += w[std::size_t(a)] * copy2.vertices.row(p12[std::size_t(c[std::size_t(a)])]).transpose();
    }
    queries.row(Index(i)) = q.cast<float>().transpose();
  }
  Map out = local_descent(data, queries, start, neighbours2, threads);
  for (std::size_t i = 0; i < n1; ++i)
    if (embedding1.owner[i] < 0) out[i] = -1;
  return out;
}

}  // namespace twosq::fmap

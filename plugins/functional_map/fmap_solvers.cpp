#include "fmap_solvers.hpp"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <boost/graph/compressed_sparse_row_graph.hpp>
#include <boost/graph/dijkstra_shortest_paths_no_color_map.hpp>
#include <chrono>
#include <cmath>
#include <limits>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/simplify/simplify.hpp"
#include "twosq/spatial/dense.hpp"
#include "twosq/spectral/spectral.hpp"

namespace twosq::fmap {

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Rows of Φ[map] (the pull-back of the basis through a point map).
MatrixXd gather_rows(const Eigen::Ref<const MatrixXd>& m, const Map& map) {
  MatrixXd out(Index(map.size()), m.cols());
  for (std::size_t i = 0; i < map.size(); ++i) out.row(Index(i)) = m.row(map[i]);
  return out;
}

MatrixXf to_float(const MatrixXd& m) { return m.cast<float>(); }

// lap(acc) adds the time since the previous lap (or construction) to acc.
struct Lap {
  std::chrono::steady_clock::time_point t = std::chrono::steady_clock::now();
  void operator()(double& acc) {
    const auto now = std::chrono::steady_clock::now();
    acc += std::chrono::duration<double>(now - t).count();
    t = now;
  }
};

// Columns side by side, each block scaled.
MatrixXf concat(std::initializer_list<std::pair<const MatrixXf*, double>> blocks) {
  Index rows = 0, cols = 0;
  for (const auto& [m, w] : blocks) rows = m->rows(), cols += m->cols();
  MatrixXf out(rows, cols);
  Index c = 0;
  for (const auto& [m, w] : blocks) {
    out.middleCols(c, m->cols()) = *m * float(w);
    c += m->cols();
  }
  return out;
}

}  // namespace

Map local_descent(const MatrixXf& data, const MatrixXf& queries, const Map& start,
                  const std::vector<std::vector<int>>& data_neighbours, int threads) {
  Map out(start.size());
  const Index nq = queries.rows();
#pragma omp parallel for schedule(static) num_threads(std::max(1, threads))
  for (Index q = 0; q < nq; ++q) {
    int j = start[std::size_t(q)];
    float best = (data.row(j) - queries.row(q)).squaredNorm();
    for (bool moved = true; moved;) {
      moved = false;
      for (int u : data_neighbours[std::size_t(j)]) {
        const float d = (data.row(u) - queries.row(q)).squaredNorm();
        if (d < best) best = d, j = u, moved = true;
      }
    }
    out[std::size_t(q)] = j;
  }
  return out;
}

Shape make_shape(const Mesh& mesh, int k, int max_iterations) {
  spectral::BasisOptions options;
  options.num_eigenpairs = k;
  options.unit_area = true;
  options.max_iterations = max_iterations;
  Shape s;
  s.basis = spectral::laplace_beltrami_basis(mesh.vertices, mesh.triangles, options);
  s.mass = s.basis->mass.diagonal();
  s.stiffness = s.basis->stiffness;
  s.points = (mesh.vertices.rowwise() - area_centroid(mesh)) * s.basis->scale;
  s.triangles = mesh.triangles;
  double volume = 0;  // 6 × the signed volume enclosed, about the area centroid
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    const Eigen::Vector3d a = s.points.row(mesh.triangles(f, 0)), b = s.points.row(mesh.triangles(f, 1)),
                          c = s.points.row(mesh.triangles(f, 2));
    volume += a.dot(b.cross(c));
  }
  s.outward = volume < 0 ? -1.0 : 1.0;
  s.neighbours = simplify::one_rings(mesh);
  return s;
}

namespace {

// Per triangle: the gradients of the three hat functions (n × e_a / 2A, e_a the edge opposite corner a, n the
// winding normal: the gradient is intrinsic), the outward unit normal, and the area.
struct TriangleGeometry {
  std::vector<std::array<Eigen::Vector3d, 3>> hat_gradients;
  std::vector<Eigen::Vector3d> normals;  ///< outward (winding normal × Shape::outward)
  VectorXd areas;
  explicit TriangleGeometry(const Shape& s)
      : hat_gradients(std::size_t(s.triangles.rows())),
        normals(std::size_t(s.triangles.rows())),
        areas(s.triangles.rows()) {
    for (Index t = 0; t < s.triangles.rows(); ++t) {
      const Eigen::Vector3d p0 = s.points.row(s.triangles(t, 0)), p1 = s.points.row(s.triangles(t, 1)),
                            p2 = s.points.row(s.triangles(t, 2));
      const Eigen::Vector3d cross = (p1 - p0).cross(p2 - p0);
      const double twice_area = cross.norm();
      areas[t] = twice_area / 2;
      auto& g = hat_gradients[std::size_t(t)];
      if (twice_area <= 0) {  // degenerate: no gradient, no area
        g.fill(Eigen::Vector3d::Zero());
        normals[std::size_t(t)].setZero();
        continue;
      }
      const Eigen::Vector3d n = cross / twice_area;
      g[0] = n.cross(p2 - p1) / twice_area;
      g[1] = n.cross(p0 - p2) / twice_area;
      g[2] = n.cross(p1 - p0) / twice_area;
      normals[std::size_t(t)] = s.outward * n;
    }
  }
  // n_t × ∇f_t: the gradient of f turned by a quarter in the tangent plane, counterclockwise seen from outside.
  Eigen::Vector3d turned_gradient(const Shape& s, const VectorXd& f, Index t) const {
    const auto& g = hat_gradients[std::size_t(t)];
    const Eigen::Vector3d grad =
        f[s.triangles(t, 0)] * g[0] + f[s.triangles(t, 1)] * g[1] + f[s.triangles(t, 2)] * g[2];
    return normals[std::size_t(t)].cross(grad);
  }
};

// The orientation operators of the columns of f in Φ_k (see orientation_operator).
std::vector<MatrixXd> orientation_operators(const Shape& s, const MatrixXd& f, int k) {
  const TriangleGeometry geo(s);
  const auto phi = s.phi(k);
  const Index m = s.triangles.rows();
  MatrixXd weighted_mean(m, k);  // row t: A_t · mean of Φ over t's corners
  for (Index t = 0; t < m; ++t)
    weighted_mean.row(t) =
        geo.areas[t] / 3 * (phi.row(s.triangles(t, 0)) + phi.row(s.triangles(t, 1)) + phi.row(s.triangles(t, 2)));
  std::vector<MatrixXd> out;
  MatrixXd turned(m, k);  // row t: ⟨n_t × ∇f_t, ∇φ_j,t⟩ over j
  for (Index c = 0; c < f.cols(); ++c) {
    const VectorXd fc = f.col(c);
    for (Index t = 0; t < m; ++t) {
      const Eigen::Vector3d r = geo.turned_gradient(s, fc, t);
      const auto& g = geo.hat_gradients[std::size_t(t)];
      turned.row(t) = r.dot(g[0]) * phi.row(s.triangles(t, 0)) + r.dot(g[1]) * phi.row(s.triangles(t, 1)) +
                      r.dot(g[2]) * phi.row(s.triangles(t, 2));
    }
    out.push_back(weighted_mean.transpose() * turned);
  }
  return out;
}

}  // namespace

MatrixXd orientation_operator(const Shape& s, const VectorXd& f, int k) {
  return orientation_operators(s, f, k).front();
}

VectorXd apply_orientation(const Shape& s, const VectorXd& f, const VectorXd& g) {
  const TriangleGeometry geo(s);
  VectorXd out = VectorXd::Zero(s.size());
  for (Index t = 0; t < s.triangles.rows(); ++t) {
    const Eigen::Vector3d r = geo.turned_gradient(s, f, t);
    const auto& h = geo.hat_gradients[std::size_t(t)];
    const double value = r.dot(g[s.triangles(t, 0)] * h[0] + g[s.triangles(t, 1)] * h[1] + g[s.triangles(t, 2)] * h[2]);
    for (int a = 0; a < 3; ++a) out[s.triangles(t, a)] += geo.areas[t] / 3 * value;
  }
  for (Index v = 0; v < s.size(); ++v)
    if (s.mass[v] > 0) out[v] /= s.mass[v];
  return out;
}

std::vector<signed char> triangle_sides(const Shape& s1, const Shape& s2, const Map& p12) {
  // Area-weighted vertex normals of 2 (outward), unnormalised: only their direction's sign against the image's
  // normal matters.
  MatrixXd normals2 = MatrixXd::Zero(s2.size(), 3);
  for (Index t = 0; t < s2.triangles.rows(); ++t) {
    const Eigen::Vector3d p0 = s2.points.row(s2.triangles(t, 0)), p1 = s2.points.row(s2.triangles(t, 1)),
                          p2 = s2.points.row(s2.triangles(t, 2));
    const Eigen::RowVector3d n = s2.outward * (p1 - p0).cross(p2 - p0).transpose();
    for (int a = 0; a < 3; ++a) normals2.row(s2.triangles(t, a)) += n;
  }
  std::vector<signed char> sides(std::size_t(s1.triangles.rows()), 0);
  for (Index t = 0; t < s1.triangles.rows(); ++t) {
    const int a = p12[std::size_t(s1.triangles(t, 0))], b = p12[std::size_t(s1.triangles(t, 1))],
              c = p12[std::size_t(s1.triangles(t, 2))];
    if (a == b || b == c || a == c) continue;  // degenerate image: no orientation
    const Eigen::Vector3d q0 = s2.points.row(a), q1 = s2.points.row(b), q2 = s2.points.row(c);
    const Eigen::Vector3d image = s1.outward * (q1 - q0).cross(q2 - q0);
    const Eigen::Vector3d normal = (normals2.row(a) + normals2.row(b) + normals2.row(c)).transpose();
    const double side = image.dot(normal);
    sides[std::size_t(t)] = side > 0 ? 1 : side < 0 ? -1 : 0;
  }
  return sides;
}

namespace {
double triangle_area(const Shape& s, Index t) {
  const Eigen::Vector3d p0 = s.points.row(s.triangles(t, 0)), p1 = s.points.row(s.triangles(t, 1)),
                        p2 = s.points.row(s.triangles(t, 2));
  return (p1 - p0).cross(p2 - p0).norm() / 2;
}
}  // namespace

double reversed_area_share(const Shape& s1, const Shape& s2, const Map& p12) {
  const std::vector<signed char> sides = triangle_sides(s1, s2, p12);
  double reversed = 0, oriented = 0;
  for (Index t = 0; t < s1.triangles.rows(); ++t) {
    if (sides[std::size_t(t)] == 0) continue;
    const double area = triangle_area(s1, t);
    oriented += area;
    if (sides[std::size_t(t)] < 0) reversed += area;
  }
  return oriented > 0 ? reversed / oriented : 0.0;
}

std::vector<char> turned_over_region(const Shape& s1, const Shape& s2, const Map& p12, int smoothing) {
  const std::vector<signed char> sides = triangle_sides(s1, s2, p12);
  VectorXd reversed = VectorXd::Zero(s1.size()), oriented = VectorXd::Zero(s1.size());
  for (Index t = 0; t < s1.triangles.rows(); ++t) {
    if (sides[std::size_t(t)] == 0) continue;
    const double area = triangle_area(s1, t);
    for (int a = 0; a < 3; ++a) {
      oriented[s1.triangles(t, a)] += area;
      if (sides[std::size_t(t)] < 0) reversed[s1.triangles(t, a)] += area;
    }
  }
  // A vertex with no oriented triangle around it counts as half turned: it does not pull the filter either way.
  VectorXd share(s1.size());
  for (Index v = 0; v < s1.size(); ++v) share[v] = oriented[v] > 0 ? reversed[v] / oriented[v] : 0.5;
  const int k = int(std::min<Index>(smoothing, s1.basis->eigenvectors.cols()));
  const auto phi = s1.phi(k);
  const VectorXd smooth = phi * (phi.transpose() * s1.mass.cwiseProduct(share));
  std::vector<char> region(std::size_t(s1.size()));
  for (Index v = 0; v < s1.size(); ++v) region[std::size_t(v)] = smooth[v] > 0.5;
  return region;
}

double area_share(const Shape& s, const std::vector<char>& region) {
  double inside = 0;
  for (Index v = 0; v < s.size(); ++v)
    if (region[std::size_t(v)]) inside += s.mass[v];
  const double total = s.mass.sum();
  return total > 0 ? inside / total : 0.0;
}

MatrixXd wave_kernel_signatures(const Shape& s, int k, int energies) {
  const Index zeros = spectral::zero_eigenvalue_count(s.basis->eigenvalues.head(k));
  const Index used = k - zeros;
  if (used < 2 || energies < 1)
    throw InputError("functional_map: the wave kernel signature needs two non-zero eigenvalues (" +
                     std::to_string(used) + " among " + std::to_string(k) + ")");
  const Eigen::VectorXd lambda = s.basis->eigenvalues.segment(zeros, used);
  const double sigma = 0.07 * (std::log(lambda[used - 1]) - std::log(lambda[0]));  // pyFM's width at 100 energies
  return spectral::wave_kernel_signature(lambda, s.basis->eigenvectors.middleCols(zeros, used).cwiseAbs2(), energies,
                                         sigma, true);
}

MatrixXd oriented_functional_map(const Shape& s1, const Shape& s2, const Map& p21, int low, int k,
                                 const DescriptorEnergy& energy) {
  const MatrixXd c_low = functional_map_12(s1, s2, p21, low);
  const MatrixXd f1 = s1.phi(low).rightCols(low - 1), f2 = s2.phi(low) * c_low.rightCols(low - 1);
  return descriptor_functional_map(s1, s2, f1, f2, k, energy);
}

MatrixXd signature_rows(const Shape& s, int k, int energies) {
  MatrixXd w = wave_kernel_signatures(s, std::min<int>(k, int(s.basis->eigenvectors.cols())), energies);
  for (Index i = 0; i < w.rows(); ++i)
    if (const double sum = w.row(i).sum(); sum > 0) w.row(i) /= sum;
  return w;
}

double intrinsic_distortion(const Shape& s1, const Shape& s2, const MatrixXd& w1, const MatrixXd& w2, const Map& p12,
                            const Map& p21) {
  auto one_way = [](const Shape& a, const MatrixXd& wa, const MatrixXd& wb, const Map& p) {
    double sum = 0;
    for (Index i = 0; i < a.size(); ++i) sum += a.mass[i] * (wa.row(i) - wb.row(p[std::size_t(i)])).lpNorm<1>();
    return sum / a.mass.sum();
  };
  return 0.5 * (one_way(s1, w1, w2, p12) + one_way(s2, w2, w1, p21));
}

namespace {
// The eigenfunctions whose signs under the symmetry are chosen by symmetry_signs (the constant included).
constexpr int kSymmetrySignBlock = 6;
}  // namespace

std::vector<int> symmetry_signs(const Shape& s, const MatrixXd& wks, int block) {
  const int k0 = std::min<int>(block, int(s.basis->eigenvectors.cols()));
  const auto phi = s.phi(k0);
  MatrixXd w = wks;  // columns of unit M-norm
  for (Index c = 0; c < w.cols(); ++c)
    if (const double n = std::sqrt(w.col(c).cwiseAbs2().dot(s.mass)); n > 0) w.col(c) /= n;
  const MatrixXd a = phi.transpose() * s.mass.asDiagonal() * w;  // k0 × p
  const std::vector<MatrixXd> o = orientation_operators(s, phi * a, k0);
  VectorXd row_energy = a.rowwise().squaredNorm();
  MatrixXd pair_energy = MatrixXd::Zero(k0, k0);
  for (const auto& m : o) pair_energy += m.cwiseAbs2();
  const double total_d = row_energy.tail(k0 - 1).sum(), total_o = pair_energy.sum();
  std::vector<int> best(std::size_t(k0), 1);
  double best_energy = INFINITY;
  for (unsigned pattern = 1; pattern < (1u << (k0 - 1)); ++pattern) {  // s_0 = +1 (the constant); not all +1
    std::vector<int> sign(std::size_t(k0), 1);
    for (int j = 1; j < k0; ++j)
      if (pattern & (1u << (j - 1))) sign[std::size_t(j)] = -1;
    double ed = 0, eo = 0;
    for (int j = 1; j < k0; ++j)
      if (sign[std::size_t(j)] < 0) ed += row_energy[j];
    for (int i = 0; i < k0; ++i)
      for (int j = 0; j < k0; ++j)
        if (sign[std::size_t(i)] == sign[std::size_t(j)]) eo += pair_energy(i, j);
    const double e = (total_d > 0 ? ed / total_d : 0) + (total_o > 0 ? eo / total_o : 0);
    if (e < best_energy) best_energy = e, best = sign;
  }
  return best;
}

Map self_symmetry(const Shape& s, int fmap_size, int refined_size, const Search& search, SymmetryReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  const int available = int(s.basis->eigenvectors.cols());
  const int k = std::min(refined_size, available), kf = std::min(fmap_size, k);
  const MatrixXd wks = wave_kernel_signatures(s, k, 20);
  const int k0 = std::min(kf, kSymmetrySignBlock);
  const std::vector<int> sign = symmetry_signs(s, wks, k0);
  // Descriptors: the signatures (the symmetry keeps them) and the low eigenfunctions with their signs under it.
  MatrixXd d1(s.size(), wks.cols() + k0 - 1), d2(s.size(), wks.cols() + k0 - 1);
  d1.leftCols(wks.cols()) = wks, d2.leftCols(wks.cols()) = wks;
  for (int j = 1; j < k0; ++j) {
    d1.col(wks.cols() + j - 1) = s.basis->eigenvectors.col(j);
    d2.col(wks.cols() + j - 1) = sign[std::size_t(j)] * s.basis->eigenvectors.col(j);
  }
  DescriptorEnergy energy;
  energy.orientation_reversing = true;
  energy.orientation_weight = 1;
  const MatrixXd c = descriptor_functional_map(s, s, d1, d2, kf, energy);
  Map p = point_map_21(s, s, c, search), q = p;
  zoomout(s, s, p, q, spectral_sizes(kf, k, std::max(1, (k - kf) / 5)), 1, search);
  if (report) {
    report->reversed_share = reversed_area_share(s, s, p);
    double sum = 0;
    for (Index v = 0; v < s.size(); ++v)
      sum += s.mass[v] * (s.points.row(p[std::size_t(p[std::size_t(v)])]) - s.points.row(v)).norm();
    report->involution_error = sum / s.mass.sum();
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return p;
}

namespace {
// The feature rows a similarity search compares: L2-normalised for cosine (a zero row stays zero), as they are for L2.
FeatureMatrix compared_rows(FeatureMatrix f, bool cosine) {
  if (cosine)
    for (Index i = 0; i < f.rows(); ++i) {
      const float n = f.row(i).norm();
      if (n > 0) f.row(i) /= n;
    }
  return f;
}
}  // namespace

MapPair most_similar(const FeatureMatrix& a, const FeatureMatrix& b, bool cosine, int threads) {
  BothWays both = nearest_rows_both_ways(compared_rows(a, cosine), compared_rows(b, cosine), threads);
  return {std::move(both.a_to_b), std::move(both.b_to_a)};
}

MatrixXd descriptor_functional_map(const Shape& s1, const Shape& s2, const MatrixXd& f1, const MatrixXd& f2, int k,
                                   const DescriptorEnergy& e, SolveReport* report) {
  const auto phi1 = s1.phi(k), phi2 = s2.phi(k);
  // Descriptor columns of unit M-norm on their own shape (a zero column stays zero).
  auto normalised = [](const MatrixXd& f, const VectorXd& mass) {
    MatrixXd g = f;
    for (Index c = 0; c < g.cols(); ++c) {
      const double n = std::sqrt(g.col(c).cwiseAbs2().dot(mass));
      if (n > 0) g.col(c) /= n;
    }
    return g;
  };
  const MatrixXd g1 = normalised(f1, s1.mass), g2 = normalised(f2, s2.mass);
  const MatrixXd a = phi1.transpose() * s1.mass.asDiagonal() * g1;  // k×p
  const MatrixXd b = phi2.transpose() * s2.mass.asDiagonal() * g2;
  const Index p = g1.cols();
  std::vector<MatrixXd> d1(static_cast<std::size_t>(p)), d2(static_cast<std::size_t>(p));
  for (Index c = 0; c < p; ++c) {
    d1[std::size_t(c)] = phi1.transpose() * (s1.mass.cwiseProduct(g1.col(c))).asDiagonal() * phi1;
    d2[std::size_t(c)] = phi2.transpose() * (s2.mass.cwiseProduct(g2.col(c))).asDiagonal() * phi2;
  }
  const VectorXd l1 = s1.basis->eigenvalues.head(k), l2 = s2.basis->eigenvalues.head(k);
  MatrixXd sq(k, k);  // (λ1_j − λ2_i)², Frobenius-normalised like pyFM
  for (Index i = 0; i < k; ++i)
    for (Index j = 0; j < k; ++j) sq(i, j) = (l1[j] - l2[i]) * (l1[j] - l2[i]);
  if (sq.norm() > 0) sq /= sq.norm();

  // Orientation operators of the descriptors projected on Φ_k, and the term's relative scale: the ratio of
  // the multiplication operators' squared norms to the orientation operators', so that w_o = w_c gives the
  // two commutativity terms equal strength for any units of length and of the descriptors. (pyFM scales by
  // the other terms' energy over this term's at C = I instead; that depends on the eigenvectors' arbitrary
  // signs, and vanishes for a shape and its mirror image with one basis, where C = I is the mirror map.)
  std::vector<MatrixXd> o1, o2;
  double wo = 0;
  if (e.orientation_weight > 0 && p > 0) {
    o1 = orientation_operators(s1, phi1 * a, k);
    o2 = orientation_operators(s2, phi2 * b, k);
    if (e.orientation_reversing)  // ‖C O1 + O2 C‖²: the same solve with −O2
      for (auto& o : o2) o = -o;
    double d_norm = 0, o_norm = 0;
    for (Index f = 0; f < p; ++f) {
      d_norm += d1[std::size_t(f)].squaredNorm() + d2[std::size_t(f)].squaredNorm();
      o_norm += o1[std::size_t(f)].squaredNorm() + o2[std::size_t(f)].squaredNorm();
    }
    if (o_norm > 0) wo = e.orientation_weight * d_norm / o_norm;
  }

  const MatrixXd gram = a * a.transpose();
  const double wd = e.descriptor_weight, wl = e.laplacian_weight, wc = e.commutativity_weight;
  auto apply = [&](const MatrixXd& c) {  // the Hessian of the energy applied to C
    MatrixXd h = wd * c * gram + wl * sq.cwiseProduct(c);
    if (wc > 0)
      for (Index f = 0; f < p; ++f) {
        const MatrixXd r = c * d1[std::size_t(f)] - d2[std::size_t(f)] * c;
        h += wc * (r * d1[std::size_t(f)] - d2[std::size_t(f)] * r);
      }
    if (wo > 0)  // the orientation operators are not symmetric
      for (Index f = 0; f < p; ++f) {
        const MatrixXd r = c * o1[std::size_t(f)] - o2[std::size_t(f)] * c;
        h += wo * (r * o1[std::size_t(f)].transpose() - o2[std::size_t(f)].transpose() * r);
      }
    return h;
  };
  MatrixXd precond = wl * sq;
  precond.rowwise() += wd * gram.diagonal().transpose();
  if (wc > 0)
    for (Index f = 0; f < p; ++f) {
      const MatrixXd& x = d1[std::size_t(f)];
      const MatrixXd& y = d2[std::size_t(f)];
      const VectorXd xx = (x * x).diagonal(), yy = (y * y).diagonal();
      for (Index i = 0; i < k; ++i)
        for (Index j = 0; j < k; ++j) precond(i, j) += wc * (xx[j] + yy[i] - 2 * x(j, j) * y(i, i));
    }
  if (wo > 0)  // the diagonal of C ↦ (C X − Y C) Xᵀ − Yᵀ (C X − Y C): (X Xᵀ)_jj + (Yᵀ Y)_ii − 2 X_jj Y_ii
    for (Index f = 0; f < p; ++f) {
      const MatrixXd& x = o1[std::size_t(f)];
      const MatrixXd& y = o2[std::size_t(f)];
      const VectorXd xx = x.rowwise().squaredNorm(), yy = y.colwise().squaredNorm().transpose();
      for (Index i = 0; i < k; ++i)
        for (Index j = 0; j < k; ++j) precond(i, j) += wo * (xx[j] + yy[i] - 2 * x(j, j) * y(i, i));
    }
  const double floor = std::max(1e-12, 1e-12 * precond.maxCoeff());
  precond = precond.cwiseMax(floor).cwiseInverse();

  // Preconditioned conjugate gradients on H(C) = w_d B Aᵀ, from C = 0.
  const MatrixXd rhs = wd * b * a.transpose();
  MatrixXd c = MatrixXd::Zero(k, k), r = rhs, z = precond.cwiseProduct(r), dir = z;
  double rz = r.cwiseProduct(z).sum();
  const double rhs_norm = rhs.norm();
  SolveReport rep;
  if (rhs_norm == 0) {
    rep.converged = true;
  } else {
    for (rep.iterations = 0; rep.iterations < e.max_iterations; ++rep.iterations) {
      rep.relative_residual = r.norm() / rhs_norm;
      if (rep.relative_residual <= e.tolerance) {
        rep.converged = true;
        break;
      }
      const MatrixXd hd = apply(dir);
      const double curvature = dir.cwiseProduct(hd).sum();
      if (!(curvature > 0)) break;  // flat direction: C is a minimiser along everything left
      const double alpha = rz / curvature;
      c += alpha * dir;
      r -= alpha * hd;
      z = precond.cwiseProduct(r);
      const double rz_next = r.cwiseProduct(z).sum();
      dir = z + (rz_next / rz) * dir;
      rz = rz_next;
    }
    rep.relative_residual = r.norm() / rhs_norm;
    rep.converged = rep.converged || rep.relative_residual <= e.tolerance;
  }
  if (report) *report = rep;
  return c;
}

Map point_map_21(const Shape& s1, const Shape& s2, const MatrixXd& c12, const Search& search) {
  const Index k1 = c12.cols(), k2 = c12.rows();
  const MatrixXd data = s1.phi(int(k1)) * c12.transpose();
  return nearest_rows(to_float(data), to_float(s2.phi(int(k2))), search.nearest);
}

MatrixXd functional_map_12(const Shape& s1, const Shape& s2, const Map& p21, int k) {
  const MatrixXd m2_phi2 = s2.mass.asDiagonal() * s2.phi(k);
  return m2_phi2.transpose() * gather_rows(s1.phi(k), p21);
}

std::vector<int> spectral_sizes(int start, int end, int step) {
  std::vector<int> sizes;
  for (int k = start; k <= end; k += std::max(1, step)) sizes.push_back(k);
  return sizes;
}

void zoomout(const Shape& s1, const Shape& s2, Map& p12, Map& p21, const std::vector<int>& sizes, int inner,
             const Search& search, RefinementReport* report) {
  RefinementReport rep;
  Lap lap;
  const double n1 = double(s1.size()), n2 = double(s2.size());
  for (int k : sizes)
    for (int it = 0; it < inner; ++it) {
      const MatrixXd c12 = functional_map_12(s1, s2, p21, k);
      const MatrixXd c21 = functional_map_12(s2, s1, p12, k);
      lap(rep.functional_map_seconds);
      p21 = point_map_21(s1, s2, c12, search);
      p12 = point_map_21(s2, s1, c21, search);
      lap(rep.search_seconds);
      const double kk = double(k) * k;
      rep.functional_map_flop += 2 * kk * (n1 + n2);                                       // Φᵀ M Φ[p] both ways
      rep.search_flop += 2 * kk * (n1 + n2);                                               // Φ Cᵀ both ways
      if (search.nearest.index == SearchIndex::exact) rep.search_flop += 4 * n1 * n2 * k;  // the two searches
      ++rep.iterations;
    }
  if (report) {
    report->functional_map_seconds += rep.functional_map_seconds;
    report->search_seconds += rep.search_seconds;
    report->functional_map_flop += rep.functional_map_flop;
    report->search_flop += rep.search_flop;
    report->iterations += rep.iterations;
  }
}

namespace {

// C12 from both point maps with the bijective energy (SmoothFunctionalMaps' weighted bijective FM):
// (I + w E2ᵀ M1 E2) C12 = Φ2ᵀ M2 Φ1[p21] + w E2ᵀ M1 Φ1, with E2 = Φ2[p12]. The n×k products run in float
// (they dominate the cost; the k×k system is solved in double).
struct SpectralBlock {  // Φ_k and M Φ_k of one shape, in float
  MatrixXf phi, mass_phi;
  SpectralBlock(const Shape& s, int k)
      : phi(s.phi(k).cast<float>()), mass_phi(s.mass.cast<float>().asDiagonal() * phi) {}
};

MatrixXf gather_rows_f(const MatrixXf& m, const Map& map) {
  MatrixXf out(Index(map.size()), m.cols());
  for (std::size_t i = 0; i < map.size(); ++i) out.row(Index(i)) = m.row(map[i]);
  return out;
}

MatrixXd bijective_functional_map_12(const Shape& s1, const SpectralBlock& b1, const SpectralBlock& b2, const Map& p12,
                                     const Map& p21, double w) {
  const Index k = b1.phi.cols();
  MatrixXf e2_phi1(s1.size(), 2 * k);  // [E2 | Φ1]
  for (Index i = 0; i < s1.size(); ++i) e2_phi1.row(i) << b2.phi.row(p12[std::size_t(i)]), b1.phi.row(i);
  const MatrixXf m1_e2 = s1.mass.cast<float>().asDiagonal() * e2_phi1.leftCols(k);           // M1 E2
  const MatrixXf gram_push = multiply(m1_e2, true, e2_phi1, false);                          // E2ᵀ M1 [E2 | Φ1]
  const MatrixXf pull = multiply(b2.mass_phi, true, gather_rows_f(b1.phi, p21), false);      // Φ2ᵀ M2 Φ1[p21]
  const MatrixXd lhs = MatrixXd::Identity(k, k) + w * gram_push.leftCols(k).cast<double>();  // I + w E2ᵀ M1 E2
  const MatrixXd rhs = pull.cast<double>() + w * gram_push.rightCols(k).cast<double>();      // … + w E2ᵀ M1 Φ1
  return lhs.ldlt().solve(rhs);
}

// The RHM smooth embedding Y12 of shape 1 into shape 2's space (Magnet et al. 2022, eq. for the reversible
// harmonic map): min ‖Y‖²_W1 + w_c ‖Y − Π12 X2‖²_M1 + w_b ‖Π21 Y − X2‖²_M2, i.e. the sparse SPD system
// (W1 + w_c M1 + w_b Π21ᵀ M2 Π21) Y = w_c M1 Π12 X2 + w_b Π21ᵀ M2 X2. With a lumped M2, Π21ᵀ M2 Π21 is
// diagonal, so the pattern is W1's and only the numeric factorisation is redone per call.
class HarmonicEmbedding {
 public:
  HarmonicEmbedding(const Shape& s1, double coupling, double bijectivity) : s1_(s1), wc_(coupling), wb_(bijectivity) {
    std::vector<Eigen::Triplet<double>> t;
    for (Index c = 0; c < s1.stiffness.outerSize(); ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(s1.stiffness, c); it; ++it)
        t.emplace_back(it.row(), it.col(), it.value());
    for (Index i = 0; i < s1.size(); ++i) t.emplace_back(i, i, 0.0);  // every diagonal entry exists
    system_.resize(s1.size(), s1.size());
    system_.setFromTriplets(t.begin(), t.end());
    base_diagonal_ = system_.diagonal();
    solver_.analyzePattern(system_);
  }

  MatrixXd solve(const Shape& s2, const Map& p12, const Map& p21) {
    VectorXd pulled = VectorXd::Zero(s1_.size());  // diag of Π21ᵀ M2 Π21
    MatrixXd rhs = wc_ * s1_.mass.asDiagonal() * gather_rows(s2.points, p12);
    for (std::size_t j = 0; j < p21.size(); ++j) {
      pulled[p21[j]] += s2.mass[Index(j)];
      rhs.row(p21[j]) += wb_ * s2.mass[Index(j)] * s2.points.row(Index(j));
    }
    const VectorXd diagonal = base_diagonal_ + wc_ * s1_.mass + wb_ * pulled;
    for (Index i = 0; i < s1_.size(); ++i) system_.coeffRef(i, i) = diagonal[i];
    solver_.factorize(system_);
    if (solver_.info() != Eigen::Success)
      throw RunError("functional_map: the smooth (RHM) embedding system did not factorise");
    if (flop_ == 0) {  // the pattern of L is the same for every call
      const auto& l = solver_.matrixL().nestedExpression();
      double entries = 0;
      for (Index j = 0; j < l.outerSize(); ++j) {
        double below = 0;
        for (Eigen::SparseMatrix<double>::InnerIterator it(l, j); it; ++it) below += it.row() > j;
        flop_ += below * (below + 3);
        entries += below;
      }
      flop_ += double(rhs.cols()) * 2 * (2 * entries + double(s1_.size()));  // L, D and Lᵀ solves
    }
    return solver_.solve(rhs);
  }
  /// The floating-point work of one solve (factorisation and solves), known after the first.
  double flop() const { return flop_; }

 private:
  const Shape& s1_;
  double wc_, wb_;
  Eigen::SparseMatrix<double> system_;
  VectorXd base_diagonal_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver_;
  double flop_ = 0;
};

// One point-map step: global search at the first inner iteration (an approximate k-d tree result polished
// by descent), descent from the previous map afterwards when search.local.
Map point_step(const MatrixXf& data, const MatrixXf& queries, const Map& previous,
               const std::vector<std::vector<int>>& neighbours, int inner_iteration, const Search& search) {
  const int threads = search.nearest.threads;
  if (search.local && inner_iteration > 0) return local_descent(data, queries, previous, neighbours, threads);
  Map p = nearest_rows(data, queries, search.nearest);
  if (search.nearest.index != SearchIndex::exact) p = local_descent(data, queries, p, neighbours, threads);
  return p;
}

double mass_norm(const MatrixXd& y, const VectorXd& mass) { return std::sqrt(y.rowwise().squaredNorm().dot(mass)); }

}  // namespace

void smooth_discrete(const Shape& s1, const Shape& s2, Map& p12, Map& p21, const std::vector<int>& sizes, int inner,
                     const SmoothDiscrete& sd, const Search& search, RefinementReport* report,
                     const std::function<void(int done, int total)>& step) {
  RefinementReport rep;
  Lap lap;
  const double wc = sd.primal_coupling_weight / sd.smooth_weight, wb = sd.primal_bijectivity_weight / sd.smooth_weight;
  HarmonicEmbedding y12_solver(s1, wc, wb), y21_solver(s2, wc, wb);
  const int threads = search.nearest.threads;
  const MatrixXf points1 = s1.points.cast<float>(), points2 = s2.points.cast<float>();
  const double n1 = double(s1.size()), n2 = double(s2.size());
  const double w_fm = sd.spectral_bijectivity_weight / sd.spectral_coupling_weight;
  const std::size_t outer = sizes.size();
  for (std::size_t it = 0; it < outer; ++it) {
    const int k = sizes[it];
    // Geometric schedule of the primal embedding's weight (np.geomspace over the outer iterations).
    const double reweight = outer > 1
                                ? sd.primal_reweight_start * std::pow(sd.primal_reweight_end / sd.primal_reweight_start,
                                                                      double(it) / double(outer - 1))
                                : sd.primal_reweight_start;
    const double spectral = sd.spectral_reweight / std::sqrt(double(k));
    const double sc = spectral * std::sqrt(sd.spectral_coupling_weight);
    const double sb = spectral * std::sqrt(sd.spectral_bijectivity_weight);
    const double pc = reweight * std::sqrt(sd.primal_coupling_weight);
    const SpectralBlock b1(s1, k), b2(s2, k);
    const MatrixXf &phi1 = b1.phi, &phi2 = b2.phi;
    const double kk = double(k) * k;
    for (int in = 0; in < inner; ++in) {
      MatrixXd c12, c21, y12, y21;
      side_by_side(
          threads, [&] { c12 = bijective_functional_map_12(s1, b1, b2, p12, p21, w_fm); },
          [&] { c21 = bijective_functional_map_12(s2, b2, b1, p21, p12, w_fm); });
      MatrixXf phi2_c12, phi1_c21;
      side_by_side(
          threads, [&] { phi2_c12 = multiply(phi2, false, c12.cast<float>(), false); },
          [&] { phi1_c21 = multiply(phi1, false, c21.cast<float>(), false); });
      lap(rep.functional_map_seconds);
      rep.functional_map_flop += 8 * kk * (n1 + n2);  // E2ᵀ M1 [E2 | Φ1], Φ2ᵀ M2 Φ1[p21], Φ2 C12, and the same for 21
      side_by_side(
          threads, [&] { y21 = y21_solver.solve(s1, p21, p12); },  // shape 2 placed on shape 1
          [&] { y12 = y12_solver.solve(s2, p12, p21); });          // shape 1 placed on shape 2
      lap(rep.embedding_seconds);
      rep.embedding_flop += y12_solver.flop() + y21_solver.flop();
      const MatrixXf y12f = y12.cast<float>(), y21f = y21.cast<float>();
      // A global exact step where both directions weigh their spectral parts alike (sc = sb, the defaults): the two
      // share ‖Φ1C21[i] − Φ2[j]‖² and ‖Φ1[i] − Φ2C12[j]‖², so one product serves both, and each adds its 3-D part.
      if (search.nearest.index == SearchIndex::exact && !(search.local && in > 0) && sc == sb) {
        const double f12 = mass_norm(y12, s1.mass), f21 = mass_norm(y21, s2.mass);
        const MatrixXf a = concat({{&phi1_c21, sc}, {&phi1, sb}}), b = concat({{&phi2, sc}, {&phi2_c12, sb}});
        const MatrixXf u = concat({{&y12f, pc / f12}}), v = concat({{&points2, pc / f12}});
        const MatrixXf x = concat({{&points1, pc / f21}}), y = concat({{&y21f, pc / f21}});
        BothWays both = nearest_rows_both_ways(a, b, search.nearest.threads, {&u, &v}, {&x, &y});
        p12 = std::move(both.a_to_b), p21 = std::move(both.b_to_a);
        lap(rep.search_seconds);
        rep.search_flop += 2 * n1 * n2 * double(a.cols());
        ++rep.iterations;
        if (step) step(int(it) * inner + in + 1, int(outer) * inner);
        continue;
      }
      {
        const double f = mass_norm(y12, s1.mass);
        const MatrixXf data = concat({{&points2, pc / f}, {&phi2, sc}, {&phi2_c12, sb}});
        const MatrixXf queries = concat({{&y12f, pc / f}, {&phi1_c21, sc}, {&phi1, sb}});
        p12 = point_step(data, queries, p12, s2.neighbours, in, search);
      }
      {
        const double f = mass_norm(y21, s2.mass);
        const MatrixXf data = concat({{&points1, pc / f}, {&phi1, sc}, {&phi1_c21, sb}});
        const MatrixXf queries = concat({{&y21f, pc / f}, {&phi2_c12, sc}, {&phi2, sb}});
        p21 = point_step(data, queries, p21, s1.neighbours, in, search);
      }
      lap(rep.search_seconds);
      if (search.nearest.index == SearchIndex::exact && !(search.local && in > 0))
        rep.search_flop += 4 * n1 * n2 * double(2 * k + 3);  // two global searches
      ++rep.iterations;
      if (step) step(int(it) * inner + in + 1, int(outer) * inner);
    }
  }
  if (report) *report = rep;
}

struct EdgeGeodesics::Impl {
  struct Edge {
    double length = 0;
  };
  using Graph = boost::compressed_sparse_row_graph<boost::directedS, boost::no_property, Edge>;
  Graph graph;
  Index n = 0;

  // Distances from `source` into `out` (n entries).
  void run(int source, double* out) const {
    auto dist = boost::make_iterator_property_map(out, get(boost::vertex_index, graph));
    boost::dijkstra_shortest_paths_no_color_map(graph, Graph::vertex_descriptor(source),
                                                boost::distance_map(dist)
                                                    .weight_map(get(&Edge::length, graph))
                                                    .distance_inf(std::numeric_limits<double>::infinity()));
  }
};

EdgeGeodesics::EdgeGeodesics(const Shape& s) : impl_(std::make_unique<Impl>()) {
  std::vector<std::pair<std::size_t, std::size_t>> edges;
  std::vector<Impl::Edge> lengths;
  edges.reserve(std::size_t(s.triangles.rows()) * 6);
  lengths.reserve(edges.capacity());
  for (std::size_t v = 0; v < s.neighbours.size(); ++v)
    for (int w : s.neighbours[v]) {
      edges.emplace_back(v, std::size_t(w));
      lengths.push_back({(s.points.row(Index(v)) - s.points.row(w)).norm()});
    }
  impl_->n = s.size();
  impl_->graph = Impl::Graph(boost::edges_are_unsorted_multi_pass, edges.begin(), edges.end(), lengths.begin(),
                             std::size_t(s.size()));
}
EdgeGeodesics::~EdgeGeodesics() = default;

Eigen::MatrixXd EdgeGeodesics::rows(const std::vector<int>& sources, int threads) const {
  // Column-major n × m filled a source per column, returned transposed (one contiguous run per source).
  MatrixXd out(impl_->n, Index(sources.size()));
  const int count = int(sources.size());
#pragma omp parallel for schedule(dynamic) num_threads(std::max(1, threads))
  for (int r = 0; r < count; ++r) impl_->run(sources[std::size_t(r)], out.col(r).data());
  return out.transpose();
}

std::vector<int> EdgeGeodesics::farthest_points(int count, int first, Eigen::MatrixXd* distances) const {
  count = int(std::min<Index>(count, impl_->n));
  std::vector<int> picked;
  MatrixXd cols(impl_->n, count);
  VectorXd nearest = VectorXd::Constant(impl_->n, std::numeric_limits<double>::infinity());
  int next = first;
  for (int c = 0; c < count; ++c) {
    picked.push_back(next);
    impl_->run(next, cols.col(c).data());
    nearest = nearest.cwiseMin(cols.col(c));
    // The farthest reachable vertex; once every vertex of this component is picked, one of another component.
    double far = -1;
    for (Index v = 0; v < impl_->n; ++v) {
      const double d = std::isfinite(nearest[v]) ? nearest[v] : std::numeric_limits<double>::max();
      if (d > far) far = d, next = int(v);
    }
  }
  if (distances) *distances = cols.transpose();
  return picked;
}

std::vector<char> consistent_pairs(const Eigen::MatrixXd& d1, const Eigen::MatrixXd& d2, const std::vector<int>& first,
                                   double sigma, double tolerance) {
  const Index m = d1.rows();
  auto disagreement = [&](Index i, Index j) {
    const double a = d1(i, j), b = d2(i, j);
    if (std::isfinite(a) && std::isfinite(b)) return std::abs(a - b);
    return std::isfinite(a) == std::isfinite(b) ? 0.0 : std::numeric_limits<double>::infinity();
  };
  MatrixXd w = MatrixXd::Zero(m, m);
  for (Index i = 0; i < m; ++i)
    for (Index j = 0; j < m; ++j)
      if (i != j && first[std::size_t(i)] != first[std::size_t(j)]) {
        const double e = disagreement(i, j);
        w(i, j) = std::exp(-e * e / (2 * sigma * sigma));
      }
  // Power iteration from the uniform vector (the weights are non-negative: the principal eigenvector is too).
  VectorXd x = VectorXd::Ones(m) / std::sqrt(double(std::max<Index>(1, m)));
  for (int it = 0; it < 200; ++it) {
    VectorXd y = w * x;
    const double norm = y.norm();
    if (!(norm > 0)) break;
    y /= norm;
    const double change = (y - x).norm();
    x = std::move(y);
    if (change < 1e-10) break;
  }
  std::vector<Index> order(static_cast<std::size_t>(m));
  for (Index i = 0; i < m; ++i) order[std::size_t(i)] = i;
  std::stable_sort(order.begin(), order.end(), [&](Index a, Index b) { return x[a] > x[b]; });
  std::vector<char> kept(std::size_t(m), 0);
  std::vector<Index> taken;
  for (Index i : order) {
    bool fits = true;
    for (Index j : taken)
      if (first[std::size_t(i)] == first[std::size_t(j)] || !(disagreement(i, j) <= tolerance)) {
        fits = false;
        break;
      }
    if (fits) kept[std::size_t(i)] = 1, taken.push_back(i);
  }
  return kept;
}

MapPair landmark_maps(const Eigen::MatrixXd& rows1, const Eigen::MatrixXd& rows2, double cap, int threads) {
  auto described = [cap](const MatrixXd& rows) {
    FeatureMatrix f = rows.transpose().cast<float>();
    for (Index i = 0; i < f.size(); ++i)
      if (!std::isfinite(f.data()[i])) f.data()[i] = float(cap);
    return f;
  };
  BothWays both = nearest_rows_both_ways(described(rows1), described(rows2), threads);
  return {std::move(both.a_to_b), std::move(both.b_to_a)};
}

MapPair consistent_feature_maps(const Shape& s1, const Shape& s2, const FeatureMatrix& f1, const FeatureMatrix& f2,
                                bool cosine, int landmarks, double sigma, double tolerance, int threads,
                                ConsistencyReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  const EdgeGeodesics g1(s1), g2(s2);
  MatrixXd rows1;
  const std::vector<int> firsts = g1.farthest_points(landmarks, 0, &rows1);
  // Each landmark's nearest feature row on shape 2.
  FeatureMatrix queries(Index(firsts.size()), f1.cols());
  for (std::size_t r = 0; r < firsts.size(); ++r) queries.row(Index(r)) = f1.row(firsts[r]);
  NearestSearch exact;
  exact.threads = std::max(1, threads);
  const std::vector<int> images =
      nearest_rows(compared_rows(f2, cosine), compared_rows(std::move(queries), cosine), exact);
  const MatrixXd rows2 = g2.rows(images, threads);
  const Index m = Index(firsts.size());
  MatrixXd d1(m, m), d2(m, m);
  for (Index a = 0; a < m; ++a)
    for (Index b = 0; b < m; ++b)
      d1(a, b) = rows1(a, firsts[std::size_t(b)]), d2(a, b) = rows2(a, images[std::size_t(b)]);
  const std::vector<char> kept = consistent_pairs(d1, d2, firsts, sigma, tolerance);
  std::vector<Index> chosen;
  for (Index a = 0; a < m; ++a)
    if (kept[std::size_t(a)]) chosen.push_back(a);
  // The distances to the farthest landmark stand in for +∞ (another component).
  const double cap = 2 * rows1.unaryExpr([](double d) { return std::isfinite(d) ? d : 0.0; }).maxCoeff();
  MapPair maps =
      chosen.empty() ? MapPair{} : landmark_maps(rows1(chosen, Eigen::all), rows2(chosen, Eigen::all), cap, threads);
  if (report) {
    report->landmarks = int(m);
    report->consistent = int(chosen.size());
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return maps;
}

}  // namespace twosq::fmap

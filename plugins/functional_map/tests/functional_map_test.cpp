// functional_map: the solvers against exact answers (self-maps), the refinement against a pair with a known
// dense ground truth (the shipped bull example: S1 is S0 with a leg bent, vertex i ↔ i), the closed-loop
// check, and bad input.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "fmap_dense.hpp"
#include "fmap_solvers.hpp"
#include "twosq/geometry.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::error_text;
using twosq::testing::icosphere;

namespace {

const Mesh& bull(const char* which) {
  static const Mesh s0 = read_mesh(std::string(TWOSQ_EXAMPLE_DATA) + "/bull_s0.off");
  static const Mesh s1 = read_mesh(std::string(TWOSQ_EXAMPLE_DATA) + "/bull_s1.off");
  return std::string(which) == "s0" ? s0 : s1;
}

fmap::Shape shape(const Mesh& m, int k) { return fmap::make_shape(m, k); }

Features coordinates(const Mesh& m) { return Features{"coordinates", m.vertices.cast<float>()}; }

// Mean Euclidean distance between the matched and the true target vertex (identity ground truth), relative
// to the target's bounding-box diagonal.
double identity_error(const Correspondences& c, const Mesh& target) {
  double sum = 0;
  for (Index i = 0; i < c.size(); ++i)
    sum += (target.vertices.row(c.target[i]) - target.vertices.row(c.source[i])).norm();
  return sum / double(c.size()) / bounding_box_diagonal(target.vertices);
}

// Features that are the source coordinates plus noise: a noisy but roughly right initial map.
Features noisy_coordinates(const Mesh& m, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, sigma * bounding_box_diagonal(m.vertices));
  Features f = coordinates(m);
  for (Index i = 0; i < f.values.rows(); ++i)
    for (Index j = 0; j < 3; ++j) f.values(i, j) += float(n(rng));
  return f;
}

// An n×n grid on the unit square of the plane z = 0, wound counterclockwise seen from +z.
Mesh planar_grid(int n) {
  Mesh m;
  m.vertices.resize(Index(n) * n, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) m.vertices.row(Index(i) * n + j) << double(j) / (n - 1), double(i) / (n - 1), 0;
  m.triangles.resize(Index(2) * (n - 1) * (n - 1), 3);
  Index t = 0;
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j) {
      const int a = i * n + j, b = a + 1, c = a + n, d = c + 1;
      m.triangles.row(t++) << a, b, d;
      m.triangles.row(t++) << a, d, c;
    }
  return m;
}

// The mesh mirrored by x ↦ −x, with every triangle's winding reversed so that its normals point outward again.
Mesh mirrored(const Mesh& m) {
  Mesh out = twosq::testing::transformed(m, Eigen::Vector3d(-1, 1, 1).asDiagonal(), Eigen::Vector3d::Zero());
  out.triangles.col(1).swap(out.triangles.col(2));
  return out;
}

// A closed surface whose only symmetry is the reflection x ↦ −x: an icosphere (itself symmetric under x ↦ −x
// vertex for vertex) bent by a map that commutes with that reflection and with no other.
Mesh egg() {
  Mesh m = icosphere(3);
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const double x = m.vertices(i, 0), y = m.vertices(i, 1), z = m.vertices(i, 2);
    m.vertices.row(i) << x * (1 + 0.3 * y), 0.8 * y + 0.25 * z * z, 0.55 * z + 0.2 * y * y;
  }
  return m;
}

// Heat-kernel signatures at `count` times: functions every isometry preserves, a mirror symmetry included.
Eigen::MatrixXd heat_signatures(const fmap::Shape& s, int count) {
  Eigen::MatrixXd f(s.size(), count);
  for (int c = 0; c < count; ++c) {
    const double t = 0.005 * std::pow(2.0, c);
    const Eigen::VectorXd w = (-t * s.basis->eigenvalues.array()).exp();
    f.col(c) = s.basis->eigenvectors.cwiseAbs2() * w;
  }
  return f;
}

}  // namespace

TEST(FmapSolvers, PointMapOfTheIdentityIsTheIdentityFunctionalMap) {
  const fmap::Shape s = shape(bull("s0"), 30);
  fmap::Map id(std::size_t(s.size()));
  for (std::size_t i = 0; i < id.size(); ++i) id[i] = int(i);
  const Eigen::MatrixXd c = fmap::functional_map_12(s, s, id, 30);
  // Φᵀ M Φ = I up to the eigensolver's orthonormality (1e-8 or better).
  EXPECT_LT((c - Eigen::MatrixXd::Identity(30, 30)).norm(), 1e-6);
  // The identity functional map gives back the identity point map, except where two vertices' 30-D spectral
  // embeddings nearly coincide (then the match is a close neighbour).
  const fmap::Map back = fmap::point_map_21(s, s, Eigen::MatrixXd::Identity(30, 30), {});
  Index same = 0;
  double far = 0;
  for (std::size_t i = 0; i < id.size(); ++i) {
    same += back[i] == int(i);
    far = std::max(far, (s.points.row(back[i]) - s.points.row(Index(i))).norm());
  }
  EXPECT_GT(double(same) / double(id.size()), 0.95);
  EXPECT_LT(far, 0.1);  // unit-area bull: the ambiguous ones are close neighbours (measured 0.055 √area)
}

TEST(FmapSolvers, DescriptorFunctionalMapOfAShapeWithItselfIsTheIdentity) {
  const fmap::Shape s = shape(bull("s0"), 40);
  // Heat-kernel-signature columns: functions every self-map preserves.
  Eigen::MatrixXd f(s.size(), 8);
  for (int c = 0; c < 8; ++c) {
    const double t = 0.01 * std::pow(2.0, c);
    const Eigen::VectorXd w = (-t * s.basis->eigenvalues.array()).exp();
    f.col(c) = s.basis->eigenvectors.cwiseAbs2() * w;
  }
  fmap::SolveReport report;
  const Eigen::MatrixXd c = fmap::descriptor_functional_map(s, s, f, f, 20, {}, &report);
  EXPECT_TRUE(report.converged) << report.iterations << " iterations, residual " << report.relative_residual;
  // C = I zeroes every term, and the energy is strictly convex here (the Laplacian term's gaps are non-zero
  // off the diagonal, the bull's first 20 eigenvalues are simple), so the minimiser is I to solver accuracy.
  EXPECT_LT((c - Eigen::MatrixXd::Identity(20, 20)).norm(), 1e-4);
}

TEST(FmapSolvers, OrientationOperatorOfLinearFunctionsOnAPlaneIsTheirCrossProduct) {
  const fmap::Shape s = shape(planar_grid(15), 8);
  // f = 2x + y, g = x − 3y on the plane with normal +z: ⟨n, ∇f × ∇g⟩ = 2·(−3) − 1·1 = −7 everywhere (exact for
  // linear functions, which the piecewise-linear gradients reproduce).
  const Eigen::VectorXd f = 2 * s.points.col(0) + s.points.col(1), g = s.points.col(0) - 3 * s.points.col(1);
  const Eigen::VectorXd og = fmap::apply_orientation(s, f, g);
  EXPECT_LT((og.array() + 7).abs().maxCoeff(), 1e-9);
  // Swapping f and g turns the sign; f with itself gives 0.
  EXPECT_LT((fmap::apply_orientation(s, g, f).array() - 7).abs().maxCoeff(), 1e-9);
  EXPECT_LT(fmap::apply_orientation(s, f, f).cwiseAbs().maxCoeff(), 1e-9);
  // The reduced operator is Φᵀ M Op_f Φ.
  const Eigen::MatrixXd o = fmap::orientation_operator(s, f, 8);
  for (int j = 0; j < 8; ++j) {
    const Eigen::VectorXd col =
        s.phi(8).transpose() * s.mass.asDiagonal() * fmap::apply_orientation(s, f, s.basis->eigenvectors.col(j));
    EXPECT_LT((o.col(j) - col).norm(), 1e-9 * (1 + col.norm())) << "column " << j;
  }
}

TEST(FmapSolvers, OrientationOperatorOnASphereMatchesTheClosedForm) {
  // On a sphere of radius R with outward normals, f = z and g = x give ⟨n, ∇f × ∇g⟩ = ⟨n, e_z × e_x⟩ = y / R.
  // The mirror image (rewound to face outward) and the same sphere wound inward give the same field: the
  // operator follows the outward normal, whatever the winding.
  Mesh inward = icosphere(4);
  inward.triangles.col(1).swap(inward.triangles.col(2));
  for (const Mesh& m : {icosphere(4), mirrored(icosphere(4)), inward}) {
    const fmap::Shape s = shape(m, 4);
    const double r = s.points.rowwise().norm().mean();
    const Eigen::VectorXd og = fmap::apply_orientation(s, s.points.col(2), s.points.col(0));
    const Eigen::VectorXd expected = s.points.col(1) / r;
    // Piecewise-linear gradients on 2562 vertices: within 1 % of the field's range (measured 0.3 %).
    EXPECT_LT((og - expected).cwiseAbs().maxCoeff(), 0.01 * expected.cwiseAbs().maxCoeff());
  }
}

TEST(FmapSolvers, OrientationTermTellsAMapFromItsMirrorImage) {
  // A shape with one mirror symmetry σ, and its mirror image. Intrinsically they are the same surface, so
  // with one basis the mirror map (vertex i to vertex i, a reflection) matches every descriptor, the
  // Laplacian and every multiplication operator exactly, and so does σ composed with it (vertex i to the
  // vertex at i's own position, which preserves orientation). Only the orientation term separates them.
  const Mesh m1 = egg(), m2 = mirrored(egg());
  const fmap::Shape s1 = shape(m1, 30), s2 = shape(m2, 30);
  const Eigen::MatrixXd f1 = heat_signatures(s1, 8), f2 = heat_signatures(s2, 8);
  // Share of the vertices of 2 (off the symmetry plane) matched to a vertex of 1 on their own side.
  auto own_side = [&](const fmap::Map& p21) {
    Index same = 0, counted = 0;
    const double margin = 0.1 * m2.vertices.col(0).cwiseAbs().maxCoeff();
    for (Index j = 0; j < m2.num_vertices(); ++j) {
      if (std::abs(m2.vertices(j, 0)) < margin) continue;
      ++counted;
      same += (m1.vertices(p21[std::size_t(j)], 0) > 0) == (m2.vertices(j, 0) > 0);
    }
    return double(same) / double(counted);
  };
  fmap::DescriptorEnergy plain, oriented;  // oriented: the default weight
  plain.orientation_weight = 0;
  const fmap::Map without = fmap::point_map_21(s1, s2, fmap::descriptor_functional_map(s1, s2, f1, f2, 20, plain), {});
  const fmap::Map with = fmap::point_map_21(s1, s2, fmap::descriptor_functional_map(s1, s2, f1, f2, 20, oriented), {});
  // Without the term, both maps (and every blend of them on the functions odd under σ) have energy 0: the
  // solve leaves the odd block of C at zero, and each vertex is as near to its twin as to itself.
  const double blind = own_side(without);
  EXPECT_GT(blind, 0.3);
  EXPECT_LT(blind, 0.7);
  EXPECT_GT(own_side(with), 0.9);
  // The orientation check's measure: the mirror map turns nearly all of the surface over, the other one none.
  // p12 of the mirror map is the identity on the ids; of the orientation-preserving map, the vertex at the same
  // position.
  fmap::Map mirror(std::size_t(s1.size())), same_place(std::size_t(s1.size()));
  for (Index i = 0; i < m1.num_vertices(); ++i) {
    mirror[std::size_t(i)] = int(i);
    Index best = 0;
    (m2.vertices.rowwise() - m1.vertices.row(i)).rowwise().squaredNorm().minCoeff(&best);
    same_place[std::size_t(i)] = int(best);
  }
  EXPECT_GT(fmap::reversed_area_share(s1, s2, mirror), 0.99);
  EXPECT_LT(fmap::reversed_area_share(s1, s2, same_place), 0.01);
}

TEST(FmapSolvers, SpectralSizesFollowTheReferenceRecipe) {
  EXPECT_EQ(fmap::spectral_sizes(10, 60, 5), (std::vector<int>{10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60}));
  EXPECT_EQ(fmap::spectral_sizes(35, 50, 1).size(), 16u);
}

TEST(FunctionalMap, SmoothDiscreteRefinementRepairsANoisyInitialMap) {
  const Mesh &s0 = bull("s0"), &s1 = bull("s1");
  const Features fs = noisy_coordinates(s0, 0.03, 1), ft = coordinates(s1);
  BasicContext c0, c1;
  auto initial = create<Matcher>("functional_map", "{refinement: none, closed_loop_check: false}");
  const Correspondences before = initial->match(s0, s1, &fs, &ft, c0);
  auto refined = create<Matcher>("functional_map", "{closed_loop_check: false}");
  const Correspondences after = refined->match(s0, s1, &fs, &ft, c1);
  ASSERT_EQ(before.size(), s0.num_vertices());
  ASSERT_EQ(after.size(), s0.num_vertices());
  const double e0 = identity_error(before, s1), e1 = identity_error(after, s1);
  // Noise of 3 % of the diagonal puts the initial matches about that far off; the refinement's smooth,
  // bijective maps bring the mean error down by a large factor (measured: see the assertion's message).
  EXPECT_GT(e0, 0.02);
  EXPECT_LT(e1, 0.5 * e0) << "before " << e0 << ", after " << e1;
  EXPECT_LT(e1, 0.01) << "before " << e0 << ", after " << e1;
}

TEST(FunctionalMap, ZoomOutFromADescriptorMapImprovesIt) {
  const Mesh &s0 = bull("s0"), &s1 = bull("s1");
  const Features fs = noisy_coordinates(s0, 0.03, 2), ft = coordinates(s1);
  BasicContext c0, c1;
  const std::string common = "{initialization: functional_map, fmap_size: 20, closed_loop_check: false, ";
  auto plain = create<Matcher>("functional_map", common + "refinement: none}");
  auto zoom = create<Matcher>(
      "functional_map", common + "refinement: zoomout, spectral_start: 20, spectral_end: 60, inner_iterations: 1}");
  const double e0 = identity_error(plain->match(s0, s1, &fs, &ft, c0), s1);
  const double e1 = identity_error(zoom->match(s0, s1, &fs, &ft, c1), s1);
  EXPECT_LT(e1, e0) << "functional map " << e0 << ", zoomout " << e1;
  EXPECT_GT(c0.metrics().at("fmap_iterations"), 0);
}

namespace {

// The egg bent by a map that commutes with x ↦ −x: the same vertices, the same (only) symmetry, another shape.
Mesh bent_egg() {
  Mesh m = egg();
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const double y = m.vertices(i, 1);
    m.vertices(i, 2) += 0.35 * y * y - 0.1 * y;
  }
  return m;
}

// Features blind to the egg's mirror symmetry (|x|, y, z: a vertex and its twin have the same row) plus a weak column
// that leads the similarity initialization to the mirror image of the true map (vertex i ↔ i) on the vertices
// `mirrored` selects: sign(x) on the source, −sign(x) there on the target, 0 elsewhere.
std::pair<Features, Features> mirroring_features(const Mesh& s0, const Mesh& s1,
                                                 const std::function<bool(Index)>& mirrored, double weight) {
  Features a{"blind", FeatureMatrix(s0.num_vertices(), 4)}, b{"blind", FeatureMatrix(s1.num_vertices(), 4)};
  for (Index i = 0; i < s0.num_vertices(); ++i)
    a.values.row(i) << float(std::abs(s0.vertices(i, 0))), float(s0.vertices(i, 1)), float(s0.vertices(i, 2)),
        float(weight * (s0.vertices(i, 0) > 0 ? 1 : -1));
  for (Index i = 0; i < s1.num_vertices(); ++i)
    b.values.row(i) << float(std::abs(s1.vertices(i, 0))), float(s1.vertices(i, 1)), float(s1.vertices(i, 2)),
        float(mirrored(i) ? -weight * (s1.vertices(i, 0) > 0 ? 1 : -1) : 0.0);
  return {a, b};
}

}  // namespace

TEST(FmapSolvers, SelfSymmetryOfAMirrorSymmetricShapeIsItsReflection) {
  const Mesh m = egg();
  const fmap::Shape s = shape(m, 60);
  fmap::SymmetryReport report;
  const fmap::Map sym = fmap::self_symmetry(s, 30, 60, {}, &report);
  // σ(v) is the vertex at v's reflection x ↦ −x (the egg's vertices come in such pairs).
  double off = 0;
  for (Index v = 0; v < m.num_vertices(); ++v) {
    Eigen::RowVector3d reflected = m.vertices.row(v);
    reflected[0] = -reflected[0];
    off += (m.vertices.row(sym[std::size_t(v)]) - reflected).norm();
  }
  off /= double(m.num_vertices()) * bounding_box_diagonal(m.vertices);
  EXPECT_LT(off, 0.01);
  EXPECT_GT(report.reversed_share, 0.95);
  EXPECT_LT(report.involution_error, 0.02);
}

TEST(FmapSolvers, TurnedOverRegionIsThePartAMapSendsOntoItsMirrorImage) {
  const Mesh m = egg();
  const fmap::Shape s = shape(m, 30);
  fmap::Map identity(std::size_t(m.num_vertices())), half = identity;
  for (Index v = 0; v < m.num_vertices(); ++v) {
    identity[std::size_t(v)] = int(v);
    Eigen::RowVector3d reflected = m.vertices.row(v);
    reflected[0] = -reflected[0];
    Index twin = 0;
    (m.vertices.rowwise() - reflected).rowwise().squaredNorm().minCoeff(&twin);
    half[std::size_t(v)] = m.vertices(v, 1) > 0 ? int(twin) : int(v);  // the half y > 0 onto its mirror image
  }
  const std::vector<char> none = fmap::turned_over_region(s, s, identity, 20);
  EXPECT_EQ(fmap::area_share(s, none), 0.0);
  const std::vector<char> region = fmap::turned_over_region(s, s, half, 20);
  std::vector<char> upper(std::size_t(m.num_vertices()));
  Index agree = 0;
  for (Index v = 0; v < m.num_vertices(); ++v) {
    upper[std::size_t(v)] = m.vertices(v, 1) > 0;
    agree += region[std::size_t(v)] == upper[std::size_t(v)];
  }
  EXPECT_GT(double(agree) / double(m.num_vertices()), 0.9);
  EXPECT_NEAR(fmap::area_share(s, region), fmap::area_share(s, upper), 0.1);
}

TEST(FmapSolvers, OrientedFunctionalMapTurnsAFrontSentOntoABackTheRightWayRound) {
  // A flat, bent bean with two mirror symmetries, x ↦ −x and z ↦ −z (front and back). The map z ↦ −z reverses
  // orientation, and at low frequencies (functions along the bean's length and width) it is the identity: the
  // orientation-preserving functional map of its low frequencies is the identity, not the other orientation-
  // preserving map (the rotation x, z ↦ −x, −z), which is odd on the functions across the width.
  Mesh m = icosphere(3);
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const double x = m.vertices(i, 0), y = m.vertices(i, 1), z = m.vertices(i, 2);
    m.vertices.row(i) << 0.9 * x * (1 + 0.25 * y), 1.7 * y, 0.3 * z * (1 + 0.25 * y);
  }
  const fmap::Shape s = shape(m, 40);
  fmap::Map front_back(std::size_t(m.num_vertices()));
  for (Index v = 0; v < m.num_vertices(); ++v) {
    Eigen::RowVector3d reflected = m.vertices.row(v);
    reflected[2] = -reflected[2];
    Index twin = 0;
    (m.vertices.rowwise() - reflected).rowwise().squaredNorm().minCoeff(&twin);
    front_back[std::size_t(v)] = int(twin);
  }
  EXPECT_GT(fmap::reversed_area_share(s, s, front_back), 0.95);
  fmap::DescriptorEnergy energy;
  energy.orientation_weight = 1;
  const fmap::Map p = fmap::point_map_21(s, s, fmap::oriented_functional_map(s, s, front_back, 10, 30, energy), {});
  // The functional map's point map, unrefined: near the identity, far from the rotation.
  double off = 0, off_rotation = 0;
  for (Index v = 0; v < m.num_vertices(); ++v) {
    const Eigen::RowVector3d q = m.vertices.row(p[std::size_t(v)]);
    off += (q - m.vertices.row(v)).norm();
    off_rotation += (q - Eigen::RowVector3d(-m.vertices(v, 0), m.vertices(v, 1), -m.vertices(v, 2))).norm();
  }
  const double scale = double(m.num_vertices()) * bounding_box_diagonal(m.vertices);
  off /= scale, off_rotation /= scale;
  EXPECT_LT(off, 0.08);
  EXPECT_GT(off_rotation, 3 * off);
  EXPECT_LT(fmap::reversed_area_share(s, s, p), 0.2);
}

TEST(FmapSolvers, EdgeGeodesicsAreShortestPathsAlongTheEdges) {
  // The unit square (area 1, so the shape's unit-area scaling leaves it as it is) as a 5×5 grid whose cells are split
  // along the diagonal from (x, y) to (x + ¼, y + ¼): from the corner (0, 0), (1, 0) is 1 away along the bottom
  // row, (1, 1) √2 along the diagonal, (1, ½) two diagonal steps and two straight ones.
  const Mesh m = planar_grid(5);
  const fmap::Shape s = shape(m, 6);
  const fmap::EdgeGeodesics g(s);
  const Eigen::MatrixXd d = g.rows({0, 24}, 2);
  ASSERT_EQ(d.rows(), 2);
  ASSERT_EQ(d.cols(), 25);
  EXPECT_NEAR(d(0, 0), 0.0, 1e-12);
  EXPECT_NEAR(d(0, 4), 1.0, 1e-9);
  EXPECT_NEAR(d(0, 24), std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(d(0, 14), 0.5 * std::sqrt(2.0) + 0.5, 1e-9);
  EXPECT_NEAR(d(1, 0), d(0, 24), 1e-12);  // symmetric
  // Farthest points from the corner: the opposite corner, then one of the other two (1 from both), rows as above.
  Eigen::MatrixXd rows;
  const std::vector<int> fps = g.farthest_points(3, 0, &rows);
  ASSERT_EQ(fps.size(), 3u);
  EXPECT_EQ(fps[0], 0);
  EXPECT_EQ(fps[1], 24);
  EXPECT_TRUE(fps[2] == 4 || fps[2] == 20) << fps[2];
  EXPECT_NEAR((rows.row(1) - d.row(1)).cwiseAbs().maxCoeff(), 0.0, 1e-12);
  // More samples than vertices: every vertex once.
  std::vector<int> all = g.farthest_points(100, 0, nullptr);
  std::sort(all.begin(), all.end());
  EXPECT_EQ(all.size(), 25u);
  EXPECT_EQ(std::unique(all.begin(), all.end()), all.end());
}

TEST(FmapSolvers, EdgeGeodesicsOfAnotherComponentAreInfiniteAndSampledFirst) {
  Mesh m = planar_grid(4), other = planar_grid(4);
  other.vertices.col(2).array() += 5;  // a second square above the first
  Mesh both;
  both.vertices.resize(32, 3);
  both.vertices << m.vertices, other.vertices;
  both.triangles.resize(m.triangles.rows() * 2, 3);
  both.triangles << m.triangles, other.triangles.array() + 16;
  const fmap::Shape s = shape(both, 6);
  const fmap::EdgeGeodesics g(s);
  const Eigen::MatrixXd d = g.rows({0}, 1);
  EXPECT_TRUE(std::isfinite(d(0, 15)));
  EXPECT_TRUE(std::isinf(d(0, 16)));
  const std::vector<int> fps = g.farthest_points(2, 0, nullptr);
  EXPECT_GE(fps[1], 16);  // the unreached component first
}

TEST(FmapSolvers, ConsistentPairsKeepTheLargestAgreeingSetAndNoMirroredMinority) {
  // 24 points of the plane with |x| ≥ 0.3; pairs 0–13 map a point to itself, 14–21 to its mirror image x ↦ −x
  // (consistent among themselves, not with the others), 22–23 to random points.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.3, 1.0), v(-1.0, 1.0), sign(-1.0, 1.0);
  const int m = 24;
  Eigen::MatrixXd p(m, 2), q(m, 2);
  std::vector<int> first(m);
  for (int i = 0; i < m; ++i) {
    p.row(i) << (sign(rng) < 0 ? -1 : 1) * u(rng), v(rng);
    q.row(i) = p.row(i);
    if (i >= 14 && i < 22) q(i, 0) = -q(i, 0);
    if (i >= 22) q.row(i) << v(rng), v(rng);
    first[std::size_t(i)] = i;
  }
  Eigen::MatrixXd d1(m, m), d2(m, m);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) d1(i, j) = (p.row(i) - p.row(j)).norm(), d2(i, j) = (q.row(i) - q.row(j)).norm();
  const std::vector<char> kept = fmap::consistent_pairs(d1, d2, first, 0.05, 0.15);
  for (int i = 0; i < m; ++i) EXPECT_EQ(kept[std::size_t(i)], i < 14 ? 1 : 0) << "pair " << i;
  // Two pairs of one shape-1 vertex: at most one of them is kept.
  first[1] = 0;
  const std::vector<char> one = fmap::consistent_pairs(d1, d2, first, 0.05, 0.15);
  EXPECT_EQ(one[0] + one[1], 1);
}

TEST(FmapSolvers, LandmarkMapsOfAShapeWithItselfAreTheIdentity) {
  const Mesh m = egg();
  const fmap::Shape s = shape(m, 10);
  const fmap::EdgeGeodesics g(s);
  Eigen::MatrixXd rows;
  g.farthest_points(30, 0, &rows);
  const fmap::MapPair maps = fmap::landmark_maps(rows, rows, 10.0, 2);
  Index same = 0;
  for (Index v = 0; v < m.num_vertices(); ++v)
    same += (maps.p12[std::size_t(v)] == v) + (maps.p21[std::size_t(v)] == v);
  EXPECT_EQ(same, 2 * m.num_vertices());
}

TEST(FmapSolvers, ConsistentFeatureMapsFollowTheFeatureMatchesThatAgree) {
  // The egg onto its bent twin (vertex i ↔ i); the features are the egg's coordinates on both, but on the twin 40 %
  // of the rows are swapped among themselves, so that many nearest feature matches are wrong.
  const Mesh s0 = egg(), s1 = bent_egg();
  const fmap::Shape a = shape(s0, 10), b = shape(s1, 10);
  FeatureMatrix f1 = s0.vertices.cast<float>(), f2 = f1;
  std::mt19937 rng(3);
  std::vector<int> moved;
  for (Index i = 0; i < s0.num_vertices(); ++i)
    if (std::uniform_real_distribution<double>(0, 1)(rng) < 0.4) moved.push_back(int(i));
  std::vector<int> to = moved;
  std::shuffle(to.begin(), to.end(), rng);
  for (std::size_t i = 0; i < moved.size(); ++i) f2.row(to[i]) = f1.row(moved[i]);
  const fmap::MapPair raw = fmap::most_similar(f1, f2, false, 2);
  fmap::ConsistencyReport report;
  const fmap::MapPair maps = fmap::consistent_feature_maps(a, b, f1, f2, false, 100, 0.05, 0.15, 2, &report);
  auto error = [&](const fmap::Map& p) {
    double sum = 0;
    for (Index v = 0; v < s0.num_vertices(); ++v)
      sum += (s1.vertices.row(p[std::size_t(v)]) - s1.vertices.row(v)).norm();
    return sum / double(s0.num_vertices()) / bounding_box_diagonal(s1.vertices);
  };
  EXPECT_GT(error(raw.p12), 0.1);
  EXPECT_LT(error(maps.p12), 0.02);
  EXPECT_LT(error(maps.p21), 0.02);
  EXPECT_EQ(report.landmarks, 100);
  EXPECT_GT(report.consistent, 30);
  EXPECT_LT(report.consistent, 80);  // the moved rows' landmarks left out
}

TEST(FunctionalMap, OrientationCheckRepairsAWhollyAndAPartlyMirroredMap) {
  const Mesh s0 = egg(), s1 = bent_egg();
  const std::string common = "{closed_loop_check: false, spectral_end: 40";
  auto unchecked = create<Matcher>("functional_map", common + ", orientation_check: false}");
  auto checked = create<Matcher>("functional_map", common + "}");
  for (const bool whole : {true, false}) {
    SCOPED_TRACE(whole ? "wholly mirrored" : "mirrored where y > 0");
    const auto [fs, ft] = mirroring_features(
        s0, s1, [&](Index i) { return whole || s1.vertices(i, 1) > 0; }, 0.05);
    BasicContext c0, c1;
    const double e0 = identity_error(unchecked->match(s0, s1, &fs, &ft, c0), s1);
    const double e1 = identity_error(checked->match(s0, s1, &fs, &ft, c1), s1);
    // Without the check the refinement keeps (some of) the mirror image; with it, the map is the right way round.
    EXPECT_GT(e0, 0.05) << "unchecked " << e0;
    EXPECT_GT(c0.metrics().at("reversed_area_share"), 0.2);
    EXPECT_LT(e1, 0.02) << "unchecked " << e0 << ", checked " << e1;
    EXPECT_GE(c1.metrics().at("orientation_check_rounds"), 1.0);
    EXPECT_EQ(c1.metrics().at("orientation_repaired"), 1.0);
    EXPECT_EQ(c1.metrics().at("orientation_repaired_by_symmetry"), 1.0);
    EXPECT_LT(c1.metrics().at("reversed_area_share"), 0.1);
    EXPECT_EQ(c1.metrics().count("rejected_reversed_area_share"), 1u);
    // The consistent candidate was made (from features blind to the mirror, a weaker one).
    EXPECT_EQ(c1.metrics().count("consistent_landmarks"), 1u);
    EXPECT_EQ(c1.metrics().at("orientation_repaired_by_consistency"), 0.0);
  }
  // The right way round already: nothing to repair, and the check costs nothing more.
  const Features fs = coordinates(s0), ft = coordinates(s1);
  BasicContext c2;
  EXPECT_LT(identity_error(checked->match(s0, s1, &fs, &ft, c2), s1), 0.02);
  EXPECT_EQ(c2.metrics().at("orientation_check_rounds"), 0.0);
  EXPECT_EQ(c2.metrics().at("orientation_repaired"), 0.0);
  EXPECT_EQ(c2.metrics().count("symmetry_seconds"), 0u);
  EXPECT_EQ(c2.metrics().count("consistent_seconds"), 0u);
}

TEST(FunctionalMap, FeaturePcaFitsBothMeshesInOneBasis) {
  // Coordinates padded with 5 columns of small noise: 3 joint components keep the
  // coordinates' information (the map is as good as from the coordinates alone), and the variance they explain
  // is nearly all of it.
  const Mesh &s0 = bull("s0"), &s1 = bull("s1");
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.f, 1e-4f);
  auto padded = [&](const Mesh& m) {
    Features f{"padded", FeatureMatrix(m.num_vertices(), 8)};
    f.values.leftCols(3) = m.vertices.cast<float>();
    for (Index i = 0; i < m.num_vertices(); ++i)
      for (int c = 3; c < 8; ++c) f.values(i, c) = noise(rng);
    return f;
  };
  const Features fs = padded(s0), ft = padded(s1);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{refinement: none, closed_loop_check: false, feature_pca: 3}");
  const Correspondences c = m->match(s0, s1, &fs, &ft, context);
  EXPECT_GT(context.metrics().at("feature_pca_explained"), 0.999);
  EXPECT_LT(identity_error(c, s1), 0.005);
  auto too_many = create<Matcher>("functional_map", "{feature_pca: 9}");
  EXPECT_EQ(twosq::testing::error_text<InputError>([&] { too_many->match(s0, s1, &fs, &ft, context); }),
            "functional_map: feature_pca = 9 exceeds the features' 8 dimensions");
}

TEST(FunctionalMap, ClosedLoopCheckKeepsConsistentMatchesWithThePapersConfidence) {
  const Mesh &s0 = bull("s0"), &s1 = bull("s1");
  const Features fs = noisy_coordinates(s0, 0.03, 1), ft = coordinates(s1);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{closed_loop_threshold: 0.02}");
  const Correspondences c = m->match(s0, s1, &fs, &ft, context);
  EXPECT_GT(c.size(), s0.num_vertices() / 2);
  EXPECT_LE(c.size(), s0.num_vertices());
  EXPECT_LE(c.confidence.maxCoeff(), 1.0f);
  EXPECT_GE(c.confidence.minCoeff(), 0.0f);
  EXPECT_LT(identity_error(c, s1), 0.01);
  EXPECT_DOUBLE_EQ(context.metrics().at("closed_loop_delta"), 0.02 * std::sqrt(surface_area(s0)));
}

TEST(FunctionalMap, LeavesIsolatedVerticesOutAndToleratesDegenerateAndNonManifoldFaces) {
  Mesh a = icosphere(3);
  // A squashed sphere has distinct axes, so its low eigenfunctions are well separated.
  a = twosq::testing::transformed(a, Eigen::Vector3d(1.0, 0.7, 0.45).asDiagonal(), Eigen::Vector3d::Zero());
  const Index n = a.num_vertices();
  a.vertices.conservativeResize(n + 2, 3);
  a.vertices.row(n) << 5, 5, 5;  // isolated
  a.vertices.row(n + 1) << 0, 0, 2;
  a.triangles.conservativeResize(a.num_triangles() + 2, 3);
  a.triangles.row(a.num_triangles() - 2) << 0, 0, 1;                                           // degenerate
  a.triangles.row(a.num_triangles() - 1) << a.triangles(0, 0), a.triangles(0, 1), int(n + 1);  // a fin: non-manifold
  // The fin vertex is a real surface vertex; the isolated one must not be matched.
  const Features f = coordinates(a);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{closed_loop_check: false, spectral_end: 30}");
  const Correspondences c = m->match(a, a, &f, &f, context);
  EXPECT_EQ(c.size(), n + 1);
  for (Index i = 0; i < c.size(); ++i) EXPECT_NE(c.source[i], int(n));
  for (Index i = 0; i < c.size(); ++i) EXPECT_NE(c.target[i], int(n));
  EXPECT_EQ(context.metrics().at("unmatched_isolated_vertices"), 2.0);  // once per side
}

TEST(FunctionalMap, MatchesAcrossConnectedComponents) {
  Mesh two = icosphere(2);
  two = twosq::testing::transformed(two, Eigen::Vector3d(1.0, 0.7, 0.45).asDiagonal(), Eigen::Vector3d::Zero());
  const Mesh b = twosq::testing::transformed(two, Eigen::Matrix3d::Identity() * 0.5, Eigen::Vector3d(3, 0, 0));
  const Index n = two.num_vertices();
  two.vertices.conservativeResize(2 * n, 3);
  two.vertices.bottomRows(n) = b.vertices;
  const Index m0 = two.num_triangles();
  two.triangles.conservativeResize(2 * m0, 3);
  two.triangles.bottomRows(m0) = b.triangles.array() + int(n);
  const Features f = coordinates(two);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{closed_loop_check: false, spectral_end: 30}");
  const Correspondences c = m->match(two, two, &f, &f, context);
  ASSERT_EQ(c.size(), 2 * n);
  // Exact coordinate features start at the identity; the refinement must not move matches across components.
  Index crossing = 0;
  for (Index i = 0; i < c.size(); ++i) crossing += (c.source[i] < n) != (c.target[i] < n);
  EXPECT_EQ(crossing, 0);
}

TEST(FunctionalMap, TooManyEigenvectorsForTheMeshIsAClearError) {
  const Mesh a = icosphere(1);  // 42 vertices
  const Features f = coordinates(a);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{}");
  const std::string e = error_text<InputError>([&] { m->match(a, a, &f, &f, context); });
  EXPECT_NE(e.find("functional_map: the source mesh's basis: "), std::string::npos) << e;
  EXPECT_NE(e.find("(num_eigenvectors = 60, from fmap_size / spectral_end)"), std::string::npos) << e;
}

// A squashed icosphere (2562 vertices), its 400-vertex copy and the embedding in it.
struct DenseSphere {
  Mesh dense =
      twosq::testing::transformed(icosphere(4), Eigen::Vector3d(1.0, 0.7, 0.45).asDiagonal(), Eigen::Vector3d::Zero());
  simplify::Simplified copy = simplify::simplify_to_vertices(dense, 400);
  std::vector<std::vector<int>> rings = simplify::one_rings(dense);
  simplify::Embedding e = simplify::embed(dense, rings, copy, 2);
};

TEST(FmapDense, TheLiftOfTheCopysIdentityIsTheIdentity) {
  const DenseSphere sphere;
  const auto& [dense, copy, rings, e] = sphere;
  fmap::Map identity(copy.original.size());
  for (std::size_t i = 0; i < identity.size(); ++i) identity[i] = int(i);
  const fmap::Map lifted = fmap::lift_map(copy.mesh, e, dense, copy.mesh, copy.original, rings, identity, 2);
  ASSERT_EQ(lifted.size(), std::size_t(dense.num_vertices()));
  for (std::size_t v = 0; v < lifted.size(); ++v) EXPECT_EQ(lifted[v], int(v));
}

TEST(FmapDense, AVertexWhoseCornersImagesLieApartGoesToItsHeaviestCornersImage) {
  const DenseSphere sphere;
  const auto& [dense, copy, rings, e] = sphere;
  // The upper half sent to the antipodes (continuous there), the lower half kept: torn apart along z = 0.
  auto nearest_copy_vertex = [&](const Eigen::RowVector3d& p) {
    Index best = 0;
    (copy.mesh.vertices.rowwise() - p).rowwise().squaredNorm().minCoeff(&best);
    return int(best);
  };
  fmap::Map p12(copy.original.size());
  for (std::size_t i = 0; i < p12.size(); ++i) {
    const Eigen::RowVector3d x = copy.mesh.vertices.row(Index(i));
    p12[i] = x.z() > 0 ? nearest_copy_vertex(-x) : int(i);
  }
  const fmap::Map lifted = fmap::lift_map(copy.mesh, e, dense, copy.mesh, copy.original, rings, p12, 2);
  double longest = 0;  // the copy's longest edge
  for (Index f = 0; f < copy.mesh.num_triangles(); ++f)
    for (int a = 0; a < 3; ++a)
      longest = std::max(longest, (copy.mesh.vertices.row(copy.mesh.triangles(f, a)) -
                                   copy.mesh.vertices.row(copy.mesh.triangles(f, (a + 1) % 3)))
                                      .norm());
  int torn = 0, upper = 0;
  for (std::size_t v = 0; v < lifted.size(); ++v) {
    const auto& c = e.corners[v];
    const auto& w = e.weights[v];
    bool up = true, down = true;
    for (int a = 0; a < 3; ++a)
      if (w[std::size_t(a)] > 0) {
        const bool z = copy.mesh.vertices(c[std::size_t(a)], 2) > 0;
        up = up && z, down = down && !z;
      }
    if (!up && !down) {  // straddles the tear: its images are a sphere apart
      const int heaviest = int(std::max_element(w.begin(), w.end()) - w.begin());
      EXPECT_EQ(lifted[v], copy.original[std::size_t(p12[std::size_t(c[std::size_t(heaviest)])])]) << v;
      ++torn;
    } else if (up) {  // blended: near the antipode
      EXPECT_LT((dense.vertices.row(lifted[v]) + dense.vertices.row(Index(v))).norm(), longest) << v;
      ++upper;
    }
  }
  EXPECT_GT(torn, 20);
  EXPECT_GT(upper, 1000);
}

TEST(FunctionalMap, DenseMeshesAreMatchedThroughSimplifiedCopiesAsWellAsWhole) {
  // The bull pair (6200 vertices) above simplify_above: matched on copies of 2000 vertices and carried back; the
  // landmarks are kept in the copies and pinned in the dense maps.
  const Mesh &s0 = bull("s0"), &s1 = bull("s1");
  const Features fs = noisy_coordinates(s0, 0.03, 1), ft = coordinates(s1);
  const std::filesystem::path landmarks =
      std::filesystem::temp_directory_path() / ("fmap_dense_landmarks_" + std::to_string(::getpid()) + ".csv");
  { std::ofstream(landmarks) << "source,target\n10,3000\n4000,20\n"; }
  BasicContext whole_context, dense_context;
  auto whole = create<Matcher>("functional_map", "{closed_loop_check: false}");
  auto dense = create<Matcher>("functional_map",
                               "{closed_loop_check: false, simplify_above: 3000, "
                               "simplified_vertices: 2000, landmarks: " +
                                   landmarks.string() + "}");
  const Correspondences a = whole->match(s0, s1, &fs, &ft, whole_context);
  const Correspondences b = dense->match(s0, s1, &fs, &ft, dense_context);
  std::filesystem::remove(landmarks);
  ASSERT_EQ(b.size(), s0.num_vertices());
  const double ea = identity_error(a, s1), eb = identity_error(b, s1);
  EXPECT_LT(eb, 0.01) << "whole " << ea << ", through copies " << eb;
  EXPECT_LT(eb, 2 * ea + 0.002) << "whole " << ea << ", through copies " << eb;
  EXPECT_EQ(whole_context.metrics().count("source_simplified_vertices"), 0u);
  EXPECT_LE(dense_context.metrics().at("source_simplified_vertices"), 2000);
  EXPECT_GE(dense_context.metrics().at("source_simplified_vertices"), 1900);
  EXPECT_GT(dense_context.metrics().at("simplify_seconds"), 0);
  for (Index i = 0; i < b.size(); ++i) {
    if (b.source[i] == 10) {
      EXPECT_EQ(b.target[i], 3000);
    } else if (b.source[i] == 4000) {
      EXPECT_EQ(b.target[i], 20);
    }
  }
}

TEST(FunctionalMap, ParamsThatContradictEachOtherAreRejected) {
  EXPECT_EQ(error_text<ConfigError>(
                [] { create<Matcher>("functional_map", "{simplify_above: 5000, simplified_vertices: 5000}"); }),
            "<test>:1:45: params.simplified_vertices: simplified_vertices = 5000 is not below simplify_above = 5000; "
            "the copies of a dense mesh have fewer vertices than it");
  EXPECT_EQ(
      error_text<ConfigError>([] { create<Matcher>("functional_map", "{spectral_start: 30, spectral_end: 20}"); }),
      "<test>:1:36: params.spectral_end: spectral_end = 20 is below spectral_start = 30; the refinement grows the "
      "spectral size from start to end");
  EXPECT_EQ(error_text<ConfigError>([] { create<Matcher>("functional_map", "{primal_reweight_range: [1]}"); }),
            "<test>:1:25: params.primal_reweight_range: expected a list of 2 numbers, got 1");
  EXPECT_EQ(error_text<ConfigError>([] { create<Matcher>("functional_map", "{primal_reweight_range: [1, 0]}"); }),
            "<test>:1:29: params.primal_reweight_range[1]: primal_reweight_range element 0 violates the constraint "
            "2 values, primal_reweight_range > 0");
  EXPECT_EQ(error_text<ConfigError>([] { create<Matcher>("functional_map", "{orientation_weight: -1}"); }),
            "<test>:1:22: params.orientation_weight: orientation_weight = -1 violates the constraint 0 <= "
            "orientation_weight <= 1000000");
  EXPECT_EQ(error_text<ConfigError>([] { create<Matcher>("functional_map", "{orientation_check_threshold: 1}"); }),
            "<test>:1:31: params.orientation_check_threshold: orientation_check_threshold = 1 violates the constraint "
            "0 < orientation_check_threshold < 1");
}

TEST(FunctionalMap, BadLandmarksNameTheFileAndTheVertex) {
  const Mesh a = icosphere(3);
  const auto dir = std::filesystem::temp_directory_path() / "twosq_fm_landmarks";
  std::filesystem::create_directories(dir);
  const auto file = dir / "landmarks.csv";
  std::ofstream(file) << "source,target,confidence\n0,0,1\n1,99999,1\n";
  const Features f = coordinates(a);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{landmarks: " + file.string() + ", spectral_end: 30}");
  EXPECT_EQ(error_text<InputError>([&] { m->match(a, a, &f, &f, context); }),
            "functional_map: landmark 2 in " + file.string() +
                ": target vertex 99999 is not a vertex of a surface triangle (the mesh has 642 vertices)");
}

TEST(FunctionalMap, ALandmarkTheSimplifiedCopyLostIsAClearError) {
  // A fin (a triangle on an edge that two others already share) is non-manifold: OpenMesh refuses it, so its tip is on
  // no triangle of the copy.
  Mesh a = icosphere(3);
  a.normals.resize(0, 3);
  const Index n = a.num_vertices();
  a.vertices.conservativeResize(n + 1, 3);
  a.vertices.row(n) << 0, 0, 2;
  a.triangles.conservativeResize(a.num_triangles() + 1, 3);
  a.triangles.row(a.num_triangles() - 1) << a.triangles(0, 0), a.triangles(0, 1), int(n);
  const auto file = std::filesystem::temp_directory_path() / ("twosq_fm_fin_" + std::to_string(::getpid()) + ".csv");
  std::ofstream(file) << "source,target\n" << n << ",0\n";
  const Features f = coordinates(a);
  BasicContext context;
  auto m = create<Matcher>("functional_map", "{landmarks: " + file.string() +
                                                 ", spectral_end: 30, simplify_above: 400, simplified_vertices: 300}");
  EXPECT_EQ(error_text<InputError>([&] { m->match(a, a, &f, &f, context); }),
            "functional_map: landmark vertex 642 is on no triangle of its mesh's simplified copy (only on "
            "non-manifold ones); set simplify_above: 0 or move the landmark");
  std::filesystem::remove(file);
}

TWOSQ_CONFORMANCE(FunctionalMap,
                  twosq::testing::ConformanceCase{
                      .type = "functional_map",
                      .params = "{spectral_end: 20, closed_loop_threshold: 0.5}",
                      .bad_params = {{"{closed_loop_threshold: 0}",
                                      "closed_loop_threshold = 0 violates the constraint closed_loop_threshold > 0"},
                                     {"{refinement: rhm}", "'rhm' is not one of: none, zoomout, smooth_discrete"}}});

// twosquared::spectral: the cotangent Laplacian against hand-computed entries and its invariants (symmetry,
// W·1 = 0, PSD, mass = area), the mesh report, the Laplace–Beltrami eigenbasis against the unit sphere's
// spectrum l(l+1) with multiplicity 2l+1, M-orthonormality, dense vs Lanczos, components, isolated vertices,
// degenerate triangles, the exact error texts, bounded iterations, and the process-wide cache.
#include "twosq/spectral/spectral.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include "twosq/geometry.hpp"
#include "twosq/testing/errors.hpp"
#include "twosq/testing/harness.hpp"

using namespace twosq;
using namespace twosq::spectral;
using twosq::testing::error_text;
using twosq::testing::icosphere;

namespace {

Mesh make_mesh(std::vector<Eigen::RowVector3d> vertices, std::vector<Eigen::RowVector3i> triangles) {
  Mesh m;
  m.vertices.resize(Index(vertices.size()), 3);
  for (std::size_t i = 0; i < vertices.size(); ++i) m.vertices.row(Index(i)) = vertices[i];
  m.triangles.resize(Index(triangles.size()), 3);
  for (std::size_t i = 0; i < triangles.size(); ++i) m.triangles.row(Index(i)) = triangles[i];
  return m;
}

/// The unit square in the z = 0 plane, split along its diagonal 0–2.
Mesh unit_square() { return make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}}); }

/// Both meshes in one (b's ids shifted).
Mesh disjoint_union(const Mesh& a, const Mesh& b) {
  Mesh m;
  m.vertices.resize(a.num_vertices() + b.num_vertices(), 3);
  m.vertices << a.vertices, b.vertices;
  m.triangles.resize(a.num_triangles() + b.num_triangles(), 3);
  m.triangles << a.triangles, (b.triangles.array() + int(a.num_vertices())).matrix();
  return m;
}

Mesh with_extra_vertex(const Mesh& a, const Eigen::RowVector3d& p) {
  Mesh m = a;
  m.vertices.conservativeResize(a.num_vertices() + 1, 3);
  m.vertices.row(a.num_vertices()) = p;
  return m;
}

Mesh with_extra_triangle(const Mesh& a, const Eigen::RowVector3i& t) {
  Mesh m = a;
  m.triangles.conservativeResize(a.num_triangles() + 1, 3);
  m.triangles.row(a.num_triangles()) = t;
  return m;
}

/// A generic ellipsoid (three different axes, off the origin): its eigenvalues are simple.
Mesh ellipsoid() {
  return twosq::testing::transformed(icosphere(3), Eigen::Vector3d(1.3, 1.0, 0.8).asDiagonal(), {0.1, 0.2, 0.3});
}

BasisOptions options(int k, bool unit_area = false) {
  BasisOptions o;
  o.num_eigenpairs = k;
  o.unit_area = unit_area;
  return o;
}

std::shared_ptr<const Basis> basis(const Mesh& m, const BasisOptions& o) {
  return laplace_beltrami_basis(m.vertices, m.triangles, o);
}

/// max |ΦᵀMΦ − I|.
double orthonormality_error(const Basis& b) {
  const Eigen::MatrixXd gram = b.eigenvectors.transpose() * b.mass * b.eigenvectors;
  return (gram - Eigen::MatrixXd::Identity(b.size(), b.size())).cwiseAbs().maxCoeff();
}

/// Largest relative error of band l = 0..max_l against l(l+1) (absolute for l = 0), eigenvalues divided by
/// `factor` first; the bands are consecutive groups of 2l+1.
double worst_band_error(const Eigen::VectorXd& eigenvalues, int max_l, double factor = 1) {
  double worst = 0;
  int j = 0;
  for (int l = 0; l <= max_l; ++l)
    for (int m = 0; m < 2 * l + 1; ++m, ++j) {
      const double exact = l * (l + 1.0);
      worst = std::max(worst, std::abs(eigenvalues[j] / factor - exact) / std::max(1.0, exact));
    }
  return worst;
}

class Spectral : public ::testing::Test {
 protected:
  void SetUp() override { clear_basis_cache(); }
};

}  // namespace

// ---- cotangent Laplacian ----------------------------------------------------------------------------------

// Angles of the split unit square: 45° at both ends of every side, 90° opposite the diagonal. So a side has
// −½ cot 45° = −½ (one triangle), the diagonal −½(cot 90° + cot 90°) = 0, and each diagonal entry is 1.
// Every cotangent here is exactly 0 or 1 in floating point (dot and |cross| are integers).
TEST_F(Spectral, SquareHasTheHandComputedStiffnessAndMass) {
  const Mesh sq = unit_square();
  const Laplacian lumped = cotangent_laplacian(sq.vertices, sq.triangles);
  Eigen::Matrix4d W;
  W << 1, -0.5, 0, -0.5,  //
      -0.5, 1, -0.5, 0,   //
      0, -0.5, 1, -0.5,   //
      -0.5, 0, -0.5, 1;
  EXPECT_EQ(Eigen::MatrixXd(lumped.stiffness), Eigen::MatrixXd(W));
  // Lumped: a third of each incident triangle (area ½); vertices 0 and 2 touch both triangles.
  EXPECT_TRUE(
      Eigen::MatrixXd(lumped.mass).isApprox(Eigen::Vector4d(1, 0.5, 1, 0.5).asDiagonal().toDenseMatrix() / 3, 1e-15));

  const Laplacian consistent = cotangent_laplacian(sq.vertices, sq.triangles, {.mass = MassType::consistent});
  Eigen::Matrix4d M;  // area/6 = 2/24 per incident triangle on the diagonal, area/12 = 1/24 per shared one off it
  M << 4, 1, 2, 1,    //
      1, 2, 1, 0,     //
      2, 1, 4, 1,     //
      1, 0, 1, 2;
  EXPECT_TRUE(Eigen::MatrixXd(consistent.mass).isApprox(M / 24, 1e-15));
  EXPECT_EQ(Eigen::MatrixXd(consistent.stiffness), Eigen::MatrixXd(W));

  const LaplacianReport& r = lumped.report;
  EXPECT_EQ(r.boundary_edges, 4);
  EXPECT_EQ(r.non_manifold_edges, 0);
  EXPECT_EQ(r.components, 1);
  EXPECT_EQ(r.isolated_vertices, 0);
  EXPECT_EQ(r.degenerate_triangles, 0);
  EXPECT_EQ(r.clamped_cotangents, 0);
}

// On a generic closed mesh: W is exactly symmetric (each off-diagonal pair is added in the same order),
// W·1 = 0 up to the rounding of ~7-term sums (1e-12 of the largest entry is far above 1e-16 and far below
// any real error), PSD (the smallest dense eigenvalue is rounding-sized), both masses sum to the area, and
// the consistent mass's row sums are the lumped diagonal (area/6 + 2·area/12 = area/3 per triangle).
TEST_F(Spectral, LaplacianIsSymmetricPsdWithZeroRowSumsAndMassEqualToArea) {
  const Mesh e = twosq::testing::transformed(icosphere(2), Eigen::Vector3d(1.3, 1.0, 0.8).asDiagonal(), {1, 2, 3});
  const Laplacian lumped = cotangent_laplacian(e.vertices, e.triangles);
  const Laplacian consistent = cotangent_laplacian(e.vertices, e.triangles, {.mass = MassType::consistent});
  const Eigen::MatrixXd W(lumped.stiffness);
  const double largest = W.cwiseAbs().maxCoeff();
  EXPECT_EQ(W, W.transpose());
  EXPECT_LT((W * Eigen::VectorXd::Ones(W.rows())).cwiseAbs().maxCoeff(), 1e-12 * largest);
  const Eigen::VectorXd spectrum = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(W).eigenvalues();
  EXPECT_GT(spectrum[0], -1e-12 * largest);
  EXPECT_GT(spectrum[1], 1e-3);  // one component: a single zero eigenvalue

  const double area = surface_area(e);
  EXPECT_NEAR(lumped.mass.sum(), area, 1e-12 * area);
  EXPECT_NEAR(consistent.mass.sum(), area, 1e-12 * area);
  const Eigen::VectorXd row_sums = consistent.mass * Eigen::VectorXd::Ones(e.num_vertices());
  EXPECT_LT((row_sums - lumped.mass.diagonal()).cwiseAbs().maxCoeff(), 1e-15 * area);
  EXPECT_EQ(Eigen::MatrixXd(consistent.stiffness), W);
  EXPECT_EQ(lumped.report.boundary_edges, 0);
  EXPECT_EQ(lumped.report.components, 1);
}

// A sliver of height 1e-6 on a unit base: the apex angle has cot ≈ −2.5e5, the base angles cot ≈ 5e5, all
// beyond 1e4, so all three are clamped (the entries become ∓½·1e4); with max_cotangent 1e6 none is.
TEST_F(Spectral, ClampsAndCountsSliverCotangents) {
  const Mesh sliver = make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, 1e-6, 0}}, {{0, 1, 2}});
  const Laplacian clamped = cotangent_laplacian(sliver.vertices, sliver.triangles);
  EXPECT_EQ(clamped.report.clamped_cotangents, 3);
  EXPECT_EQ(clamped.stiffness.coeff(0, 1), 5e3);   // −½ · (−1e4), opposite the obtuse apex
  EXPECT_EQ(clamped.stiffness.coeff(0, 2), -5e3);  // −½ · 1e4
  EXPECT_EQ(clamped.report.boundary_edges, 3);
  const Laplacian free = cotangent_laplacian(sliver.vertices, sliver.triangles, {.max_cotangent = 1e6});
  EXPECT_EQ(free.report.clamped_cotangents, 0);
  EXPECT_NEAR(free.stiffness.coeff(0, 2), -2.5e5, 1e-3);  // −½ · 0.5/1e-6 (cancellation-free formula)
}

TEST_F(Spectral, SkipsAndCountsZeroAreaTriangles) {
  const Mesh sphere = icosphere(2);
  const Mesh extra = with_extra_triangle(sphere, {0, 0, 5});  // a repeated id: zero area
  const Laplacian plain = cotangent_laplacian(sphere.vertices, sphere.triangles);
  const Laplacian with = cotangent_laplacian(extra.vertices, extra.triangles);
  EXPECT_EQ(with.report.degenerate_triangles, 1);
  EXPECT_EQ(Eigen::MatrixXd(with.stiffness), Eigen::MatrixXd(plain.stiffness));  // skipped, so identical
  EXPECT_EQ(Eigen::MatrixXd(with.mass), Eigen::MatrixXd(plain.mass));
  EXPECT_EQ(with.report.non_manifold_edges, 0);
}

// Three pages of a book on one spine (edge 0–1), and a separate triangle.
TEST_F(Spectral, CountsNonManifoldEdgesBoundaryEdgesAndComponents) {
  const Mesh book =
      make_mesh({{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, -1, 0}, {5, 5, 5}, {6, 5, 5}, {5, 6, 5}},
                {{0, 1, 2}, {0, 1, 3}, {1, 0, 4}, {5, 6, 7}});
  const LaplacianReport r = cotangent_laplacian(book.vertices, book.triangles).report;
  EXPECT_EQ(r.non_manifold_edges, 1);
  EXPECT_EQ(r.boundary_edges, 6 + 3);
  EXPECT_EQ(r.components, 2);
  EXPECT_EQ(r.isolated_vertices, 0);
}

TEST_F(Spectral, IsolatedVertexHasEmptyRowsAndIsCounted) {
  const Mesh m = with_extra_vertex(icosphere(1), {5, 5, 5});
  const Laplacian l = cotangent_laplacian(m.vertices, m.triangles);
  EXPECT_EQ(l.report.isolated_vertices, 1);
  EXPECT_EQ(l.report.components, 1);  // the isolated vertex is not a component
  EXPECT_EQ(l.stiffness.rows(), 43);
  EXPECT_EQ(Eigen::MatrixXd(l.stiffness).row(42).norm() + Eigen::MatrixXd(l.stiffness).col(42).norm(), 0.0);
  EXPECT_EQ(Eigen::MatrixXd(l.mass).row(42).norm(), 0.0);
}

TEST_F(Spectral, LaplacianRejectsBadMeshesWithExactMessages) {
  Mesh nan = unit_square();
  nan.vertices(2, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(error_text<InputError>([&] { cotangent_laplacian(nan.vertices, nan.triangles); }),
            "cotangent Laplacian: vertex 2 is not finite (1, nan, 0)");
  Mesh far = unit_square();
  far.triangles(1, 2) = 7;
  EXPECT_EQ(error_text<InputError>([&] { cotangent_laplacian(far.vertices, far.triangles); }),
            "cotangent Laplacian: triangle 1 has vertex id 7, out of range for 4 vertices (ids 0 to 3)");
  far.triangles(1, 2) = -1;
  EXPECT_EQ(error_text<InputError>([&] { cotangent_laplacian(far.vertices, far.triangles); }),
            "cotangent Laplacian: triangle 1 has vertex id -1, out of range for 4 vertices (ids 0 to 3)");
  const Mesh flat = make_mesh({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 1, 2}, {0, 0, 1}});
  EXPECT_EQ(error_text<InputError>([&] { cotangent_laplacian(flat.vertices, flat.triangles); }),
            "cotangent Laplacian: the mesh has no non-degenerate triangle (2 triangles, all of zero area)");
  EXPECT_EQ(error_text<InputError>([&] { cotangent_laplacian(Points::Zero(3, 3), Triangles(0, 3)); }),
            "cotangent Laplacian: the mesh has 3 vertices and 0 triangles");
  EXPECT_EQ(error_text<InputError>([&] { cotangent_laplacian(flat.vertices, flat.triangles, {.max_cotangent = 0}); }),
            "cotangent Laplacian: max_cotangent = 0 violates the constraint max_cotangent > 0");
}

TEST_F(Spectral, MassTypeStrings) {
  EXPECT_EQ(twosq::enum_from_string<MassType>("lumped"), MassType::lumped);
  EXPECT_EQ(twosq::enum_from_string<MassType>("consistent"), MassType::consistent);
  EXPECT_EQ(twosq::to_string(MassType::lumped), "lumped");
  EXPECT_EQ(twosq::to_string(MassType::consistent), "consistent");
  EXPECT_EQ(twosq::enum_from_string<MassType>("diagonal"), std::nullopt);
}

// ---- the eigenbasis: known answers ------------------------------------------------------------------------

// The unit sphere's Laplace–Beltrami eigenvalues are l(l+1), multiplicity 2l+1. The cotangent Laplacian
// converges as O(h²); on icosphere(4) (2562 vertices, Lanczos) the measured worst relative errors of bands
// l = 1..4 are 3e-7, 0.14%, 0.36%, 0.67% (lumped) and 0.14%, 0.29%, 0.51%, 0.81% (consistent): 1% bounds
// them. λ0 is 0 to rounding (measured 1e-14).
TEST_F(Spectral, UnitSphereEigenvaluesAreLTimesLPlusOneWithMultiplicity) {
  const Mesh sphere = icosphere(4);
  for (MassType mass : {MassType::lumped, MassType::consistent}) {
    SCOPED_TRACE(twosq::to_string(mass));
    BasisOptions o = options(25);  // bands l = 0..4: 1 + 3 + 5 + 7 + 9
    o.laplacian.mass = mass;
    const auto b = basis(sphere, o);
    EXPECT_EQ(b->solver, "lanczos_shift_invert");
    ASSERT_EQ(b->size(), 25);
    EXPECT_LT(std::abs(b->eigenvalues[0]), 1e-10);
    EXPECT_LT(worst_band_error(b->eigenvalues, 4), 0.01);
    // The next eigenvalue (l = 5: 30) is not among them: the bands are complete and separate.
    EXPECT_LT(b->eigenvalues[24], 21.0);
    for (Index j = 1; j < 25; ++j) EXPECT_GE(b->eigenvalues[j], b->eigenvalues[j - 1]);  // ascending
    EXPECT_EQ(b->scale, 1.0);
    EXPECT_NEAR(b->area, surface_area(sphere), 1e-12);
  }
}

// Unit area: the mesh is scaled by 1/√area, W is unchanged (cotangents are scale-free) and M is divided by the
// area, so every eigenvalue is multiplied by the area exactly (both solves converge to 1e-10; measured 7e-15).
// The inscribed icosphere(4)'s area is 0.12% below 4π, so λ/(4π) ≈ l(l+1) within the 1% above plus 0.12%.
TEST_F(Spectral, UnitAreaScalesEigenvaluesByTheArea) {
  const Mesh sphere = icosphere(4);
  const auto raw = basis(sphere, options(25, false));
  const auto unit = basis(sphere, options(25, true));
  EXPECT_NEAR(unit->area, raw->area, 1e-12);
  EXPECT_NEAR(unit->area, 4 * M_PI, 0.0013 * 4 * M_PI);
  EXPECT_NEAR(unit->scale, 1 / std::sqrt(raw->area), 1e-15);
  EXPECT_NEAR(unit->mass.sum(), 1.0, 1e-12);
  EXPECT_EQ(Eigen::MatrixXd(unit->stiffness), Eigen::MatrixXd(raw->stiffness));
  const Eigen::ArrayXd ratio = unit->eigenvalues.tail(24).array() / raw->eigenvalues.tail(24).array();
  EXPECT_LT((ratio / raw->area - 1).abs().maxCoeff(), 1e-9);
  EXPECT_LT(worst_band_error(unit->eigenvalues, 4, 4 * M_PI), 0.0115);
  EXPECT_LT(orthonormality_error(*unit), 1e-10);  // M-orthonormal for the scaled M
}

// ΦᵀMΦ = I for both solvers and both masses: Eigen normalises the dense result by construction, Spectra's
// Lanczos works in the M inner product; measured ≤ 2e-14, bound 1e-10.
TEST_F(Spectral, EigenvectorsAreMOrthonormal) {
  const Mesh e = ellipsoid();
  for (int dense_below : {0, 1000})
    for (MassType mass : {MassType::lumped, MassType::consistent}) {
      BasisOptions o = options(30, true);
      o.dense_below = dense_below;
      o.laplacian.mass = mass;
      const auto b = basis(e, o);
      EXPECT_EQ(b->solver, dense_below ? "dense" : "lanczos_shift_invert");
      EXPECT_LT(orthonormality_error(*b), 1e-10) << b->solver << " " << to_string(mass);
      // W φ = λ M φ: residuals relative to |W| (1e-8: Lanczos converges ν = 1/(λ − σ) to 1e-10 relative).
      const Eigen::MatrixXd residual =
          b->stiffness * b->eigenvectors - b->mass * b->eigenvectors * b->eigenvalues.asDiagonal();
      EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-8 * Eigen::MatrixXd(b->stiffness).cwiseAbs().maxCoeff());
    }
}

// On a generic ellipsoid every eigenvalue is simple, so both solvers must give the same eigenvectors (the
// sign convention makes them comparable entry by entry). Measured: eigenvalues within 2.5e-12 relative,
// eigenvectors within 2.3e-10 (the closest pair, 298.390/298.392, is the worst: error ~ residual / gap).
TEST_F(Spectral, DenseAndLanczosAgree) {
  const Mesh e = ellipsoid();
  BasisOptions o = options(30);
  o.dense_below = 0;
  const auto lanczos = basis(e, o);
  o.dense_below = 1000;
  const auto dense = basis(e, o);
  ASSERT_EQ(lanczos->solver, "lanczos_shift_invert");
  ASSERT_EQ(dense->solver, "dense");
  EXPECT_EQ(dense->iterations, 0);
  EXPECT_GT(lanczos->iterations, 0);
  const Eigen::ArrayXd scale = dense->eigenvalues.array().abs().max(1.0);
  EXPECT_LT(((lanczos->eigenvalues - dense->eigenvalues).array() / scale).abs().maxCoeff(), 1e-9);
  EXPECT_LT((lanczos->eigenvectors - dense->eigenvectors).cwiseAbs().maxCoeff(), 1e-6);
}

// Exactly repeated eigenvalues (the icosphere's symmetry groups) are where single-vector Lanczos can skip a
// copy; k = 36 on icosphere(3) did before the inertia check. Lanczos must give the dense spectrum.
TEST_F(Spectral, LanczosFindsEveryCopyOfRepeatedEigenvalues) {
  const Mesh sphere = icosphere(3);
  for (int k : {36, 40}) {
    BasisOptions o = options(k);
    o.dense_below = 0;
    const auto lanczos = basis(sphere, o);
    o.dense_below = 1000;
    const auto dense = basis(sphere, o);
    const Eigen::ArrayXd scale = dense->eigenvalues.array().abs().max(1.0);
    EXPECT_LT(((lanczos->eigenvalues - dense->eigenvalues).array() / scale).abs().maxCoeff(), 1e-9) << k;
  }
}

// The sign convention: each eigenvector's entry of largest magnitude is positive (ties within 1e-6 broken by
// the lowest index), so repeated runs and both solvers give the same signs.
TEST_F(Spectral, EigenvectorSignsAreDeterministic) {
  const Mesh e = ellipsoid();
  const auto a = basis(e, options(20));
  for (Index j = 0; j < a->size(); ++j) {
    const auto v = a->eigenvectors.col(j);
    EXPECT_GE(v.maxCoeff(), (1 - 1e-6) * v.cwiseAbs().maxCoeff()) << j;
  }
  clear_basis_cache();
  const auto b = basis(e, options(20));
  EXPECT_FALSE(b->from_cache);
  EXPECT_EQ(a->eigenvalues, b->eigenvalues);  // the same computation, bit for bit
  EXPECT_EQ(a->eigenvectors, b->eigenvectors);
}

// Two disjoint unit spheres: W has a two-dimensional kernel (one constant per component), then each sphere's
// l = 1 band twice. Zero to rounding (measured 1e-14), and the kernel vectors are constant per sphere.
TEST_F(Spectral, TwoComponentsGiveTwoZeroEigenvalues) {
  const Mesh a = icosphere(2);
  const Mesh two = disjoint_union(a, twosq::testing::transformed(a, Eigen::Matrix3d::Identity(), {3, 0, 0}));
  for (int dense_below : {1000, 0}) {
    BasisOptions o = options(10);
    o.dense_below = dense_below;
    const auto b = basis(two, o);
    SCOPED_TRACE(b->solver);
    EXPECT_EQ(b->report.components, 2);
    EXPECT_LT(std::abs(b->eigenvalues[0]), 1e-10);
    EXPECT_LT(std::abs(b->eigenvalues[1]), 1e-10);
    EXPECT_NEAR(b->eigenvalues[2], 2.0, 1e-3);  // icosphere(2)'s l = 1 band: 1.99991
    for (int j = 0; j < 2; ++j)
      for (int half = 0; half < 2; ++half) {
        const auto part = b->eigenvectors.col(j).segment(162 * half, 162);
        EXPECT_LT(part.maxCoeff() - part.minCoeff(), 1e-8);
      }
  }
}

// An isolated vertex is removed before solving: it gets a zero row, does not count towards k's limit, and
// changes nothing else (the compact numbering of the others is the identity here, so the same dense solve).
TEST_F(Spectral, IsolatedVertexGetsAZeroRowAndIsReported) {
  const Mesh sphere = icosphere(2);
  const Mesh m = with_extra_vertex(sphere, {0, 0, 5});
  const auto with = basis(m, options(20));
  const auto without = basis(sphere, options(20));
  EXPECT_EQ(with->report.isolated_vertices, 1);
  EXPECT_EQ(with->num_vertices(), 163);
  EXPECT_EQ(with->stiffness.rows(), 163);
  EXPECT_EQ(with->mass.rows(), 163);
  EXPECT_TRUE(with->eigenvectors.row(162).isZero(0));
  EXPECT_LT((with->eigenvalues - without->eigenvalues).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((with->eigenvectors.topRows(162) - without->eigenvectors).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(orthonormality_error(*with), 1e-10);
  EXPECT_EQ(error_text<InputError>([&] { basis(m, options(163)); }),
            "Laplace-Beltrami basis: num_eigenpairs = 163 exceeds the 162 non-isolated vertices of the mesh");
}

TEST_F(Spectral, ZeroAreaTriangleIsCountedAndSkipped) {
  const Mesh sphere = icosphere(2);
  const auto with = basis(with_extra_triangle(sphere, {3, 7, 3}), options(10));
  const auto without = basis(sphere, options(10));
  EXPECT_EQ(with->report.degenerate_triangles, 1);
  EXPECT_EQ(with->eigenvalues, without->eigenvalues);  // identical matrices, identical dense solve
}

// k = n (every vertex) is valid; Spectra needs k < n, so it goes dense whatever dense_below says.
TEST_F(Spectral, AllEigenpairsOfASmallMesh) {
  const Mesh sphere = icosphere(1);
  BasisOptions o = options(42);
  o.dense_below = 0;
  const auto b = basis(sphere, o);
  EXPECT_EQ(b->solver, "dense");
  EXPECT_EQ(b->size(), 42);
  EXPECT_LT(orthonormality_error(*b), 1e-10);
}

// Spectral coefficients: the basis projects onto itself as the identity, and a combination of eigenvectors
// gives back its coefficients (1e-10: M-orthonormality error times the coefficients' size).
TEST_F(Spectral, ProjectGivesSpectralCoefficients) {
  const auto b = basis(ellipsoid(), options(20, true));
  EXPECT_LT((b->project(b->eigenvectors, 20) - Eigen::MatrixXd::Identity(20, 20)).cwiseAbs().maxCoeff(), 1e-10);
  const Eigen::MatrixXd coefficients = Eigen::MatrixXd::Random(20, 3);
  const Eigen::MatrixXd f = b->eigenvectors * coefficients;
  EXPECT_LT((b->project(f, 20) - coefficients).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((b->project(f, 5) - coefficients.topRows(5)).cwiseAbs().maxCoeff(), 1e-10);
  // A constant on a unit-area mesh: its first coefficient is ±1 (φ0 = ±1/√area), the rest 0.
  const Eigen::MatrixXd c = b->project(Eigen::VectorXd::Ones(b->num_vertices()), 20);
  EXPECT_NEAR(std::abs(c(0, 0)), 1.0, 1e-10);
  EXPECT_LT(c.bottomRows(19).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_EQ(error_text<InputError>([&] { b->project(Eigen::MatrixXd::Ones(5, 1), 3); }),
            "Basis::project: f has 5 rows for a basis of 642 vertices");
  EXPECT_EQ(error_text<InputError>([&] { b->project(f, 21); }),
            "Basis::project: k = 21 is not in [0, 20] (the basis has 20 eigenpairs)");
}

// ---- the eigenbasis: errors -------------------------------------------------------------------------------

TEST_F(Spectral, BasisRejectsBadRequestsWithExactMessages) {
  const Mesh small = icosphere(1);  // 42 vertices
  EXPECT_EQ(error_text<InputError>([&] { basis(small, options(50)); }),
            "Laplace-Beltrami basis: num_eigenpairs = 50 exceeds the 42 non-isolated vertices of the mesh");
  EXPECT_EQ(error_text<InputError>([&] { basis(small, options(0)); }),
            "Laplace-Beltrami basis: num_eigenpairs = 0 violates the constraint num_eigenpairs >= 1");
  BasisOptions o = options(5);
  o.relative_shift = 0;
  EXPECT_EQ(error_text<InputError>([&] { basis(small, o); }),
            "Laplace-Beltrami basis: relative_shift = 0 violates the constraint relative_shift < 0 (W - sigma M must "
            "be positive definite)");
  o = options(5), o.max_iterations = 0;
  EXPECT_EQ(error_text<InputError>([&] { basis(small, o); }),
            "Laplace-Beltrami basis: max_iterations = 0 violates the constraint max_iterations >= 1");
  o = options(5), o.tolerance = -1;
  EXPECT_EQ(error_text<InputError>([&] { basis(small, o); }),
            "Laplace-Beltrami basis: tolerance = -1 violates the constraint tolerance > 0");
  o = options(20), o.dense_below = 0, o.subspace = 20;
  EXPECT_EQ(error_text<InputError>([&] { basis(small, o); }),
            "Laplace-Beltrami basis: subspace = 20 must exceed num_eigenpairs = 20 (0 chooses 41 here)");

  Mesh nan = small;
  nan.vertices.row(4) << std::numeric_limits<double>::infinity(), 0, 0.5;
  EXPECT_EQ(error_text<InputError>([&] { basis(nan, options(5)); }),
            "cotangent Laplacian: vertex 4 is not finite (inf, 0, 0.5)");
  Mesh far = small;
  far.triangles(10, 1) = 42;
  EXPECT_EQ(error_text<InputError>([&] { basis(far, options(5)); }),
            "cotangent Laplacian: triangle 10 has vertex id 42, out of range for 42 vertices (ids 0 to 41)");
}

// max_iterations bounds the work: one restart at tolerance 1e-14 is not enough for 50 eigenpairs of a
// 2562-vertex sphere (the default needs a few), so it is a RunError saying how many converged and what to change.
TEST_F(Spectral, BoundedIterationsThrowRunErrorNamingWhatConverged) {
  BasisOptions o = options(50);
  o.max_iterations = 1;
  o.tolerance = 1e-14;
  const std::string text = error_text<RunError>([&] { basis(icosphere(4), o); });
  const std::string head = "Laplace-Beltrami basis: shift-invert Lanczos converged ";
  const std::string tail =
      " of 50 eigenpairs after 1 restart (max_iterations = 1, tolerance = 1e-14, subspace = 101); increase "
      "max_iterations or subspace, or loosen tolerance";
  ASSERT_EQ(text.rfind(head, 0), 0u) << text;
  ASSERT_GT(text.size(), head.size() + tail.size()) << text;
  EXPECT_EQ(text.substr(text.size() - tail.size()), tail) << text;
  const int converged = std::stoi(text.substr(head.size()));
  EXPECT_GE(converged, 0);
  EXPECT_LT(converged, 50);
}

// ---- the cache --------------------------------------------------------------------------------------------

TEST_F(Spectral, CacheHitReturnsTheSameValuesFlaggedAsCached) {
  const Mesh m = ellipsoid();
  const auto first = basis(m, options(10));
  EXPECT_FALSE(first->from_cache);
  const auto hit = basis(m, options(10));
  EXPECT_TRUE(hit->from_cache);
  EXPECT_EQ(hit->eigenvalues, first->eigenvalues);
  EXPECT_EQ(hit->eigenvectors, first->eigenvectors);
  EXPECT_EQ(hit->seconds, first->seconds);            // the original solve's time
  EXPECT_EQ(basis(m, options(10)).get(), hit.get());  // later hits share one object
  EXPECT_FALSE(first->from_cache);                    // the solver's own result is untouched
}

TEST_F(Spectral, CacheMissesOnAnyDifferenceInMeshOrOptions) {
  const Mesh m = icosphere(2);
  basis(m, options(10));
  Mesh nudged = m;
  nudged.vertices(17, 2) = std::nextafter(nudged.vertices(17, 2), 2.0);  // one ulp
  EXPECT_FALSE(basis(nudged, options(10))->from_cache);
  Mesh flipped = m;
  std::swap(flipped.triangles(3, 0), flipped.triangles(3, 1));  // same geometry, other bytes
  EXPECT_FALSE(basis(flipped, options(10))->from_cache);
  EXPECT_FALSE(basis(m, options(11))->from_cache);
  EXPECT_FALSE(basis(m, options(10, true))->from_cache);
  BasisOptions consistent = options(10);
  consistent.laplacian.mass = MassType::consistent;
  EXPECT_FALSE(basis(m, consistent)->from_cache);
  BasisOptions tolerance = options(10);
  tolerance.tolerance = 1e-9;
  EXPECT_FALSE(basis(m, tolerance)->from_cache);
  EXPECT_TRUE(basis(m, options(10))->from_cache);
  clear_basis_cache();
  EXPECT_FALSE(basis(m, options(10))->from_cache);
}

TEST_F(Spectral, ALargerCachedSolveServesASmallerRequest) {
  const Mesh m = ellipsoid();
  const auto big = basis(m, options(12));
  const auto small = basis(m, options(8));
  EXPECT_TRUE(small->from_cache);
  ASSERT_EQ(small->size(), 8);
  EXPECT_EQ(small->eigenvalues, big->eigenvalues.head(8));
  EXPECT_EQ(small->eigenvectors, big->eigenvectors.leftCols(8));
  BasisOptions other = options(8);
  other.tolerance = 1e-9;  // any other option difference still misses
  EXPECT_FALSE(basis(m, other)->from_cache);
}

// Capacity 8, least recently used dropped.
TEST_F(Spectral, CacheKeepsTheEightMostRecentlyUsed) {
  std::vector<Mesh> meshes;
  for (int i = 0; i < 10; ++i) meshes.push_back(icosphere(1, 1.0 + i));
  for (int i = 0; i < 8; ++i) basis(meshes[std::size_t(i)], options(5));
  EXPECT_TRUE(basis(meshes[0], options(5))->from_cache);   // 0 is now the most recent
  EXPECT_FALSE(basis(meshes[8], options(5))->from_cache);  // drops 1, the least recent
  EXPECT_FALSE(basis(meshes[1], options(5))->from_cache);  // (drops 2)
  EXPECT_TRUE(basis(meshes[0], options(5))->from_cache);
  for (int i = 3; i < 8; ++i) EXPECT_TRUE(basis(meshes[std::size_t(i)], options(5))->from_cache) << i;
  EXPECT_FALSE(basis(meshes[2], options(5))->from_cache);
}

TEST_F(Spectral, FailedSolvesAreNotCached) {
  const Mesh m = icosphere(1);
  EXPECT_THROW(basis(m, options(43)), InputError);
  EXPECT_THROW(basis(m, options(43)), InputError);
  EXPECT_FALSE(basis(m, options(5))->from_cache);
}

// Concurrent requests for one mesh share one solve: exactly one caller computes, the others wait for it.
TEST_F(Spectral, ConcurrentRequestsShareOneSolve) {
  const Mesh m = icosphere(4);
  std::vector<std::shared_ptr<const Basis>> results(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < results.size(); ++t) threads.emplace_back([&, t] { results[t] = basis(m, options(30)); });
  for (auto& t : threads) t.join();
  int computed = 0;
  for (const auto& r : results) {
    computed += !r->from_cache;
    EXPECT_EQ(r->eigenvalues, results[0]->eigenvalues);
  }
  EXPECT_EQ(computed, 1);
}

// The wave kernel signature's filters on two eigenpairs with log λ = 0 and 2, σ = 0.25: energies 0.5, 1, 1.5, and
// φ² = the identity, so each column holds the two filter values at its energy.
TEST_F(Spectral, WaveKernelFiltersAreGaussiansInLogEnergyScaledToAWeightedMean) {
  const Eigen::VectorXd lambda = (Eigen::VectorXd(2) << 1.0, std::exp(2.0)).finished();
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::MatrixXd raw = twosq::spectral::wave_kernel_signature(lambda, identity, 3, 0.25, false);
  ASSERT_EQ(raw.rows(), 2);
  ASSERT_EQ(raw.cols(), 3);
  const double two_sigma2 = 2 * 0.25 * 0.25;
  for (int e = 0; e < 3; ++e) {
    const double energy = 0.5 + 0.5 * e;
    EXPECT_NEAR(raw(0, e), std::exp(-energy * energy / two_sigma2), 1e-15);
    EXPECT_NEAR(raw(1, e), std::exp(-(energy - 2) * (energy - 2) / two_sigma2), 1e-15);
  }
  // Scaled: each column sums to 1 (a weighted mean of φ_j²), the middle energy halfway between the two.
  const Eigen::MatrixXd scaled = twosq::spectral::wave_kernel_signature(lambda, identity, 3, 0.25, true);
  EXPECT_NEAR(scaled(0, 1), 0.5, 1e-15);
  EXPECT_NEAR(scaled(1, 1), 0.5, 1e-15);
  EXPECT_NEAR(scaled(1, 0) / scaled(0, 0), std::exp(-16.0), 1e-20);  // exp((0.5² − 1.5²) / 2σ²)
  for (int e = 0; e < 3; ++e) EXPECT_NEAR(scaled.col(e).sum(), 1.0, 1e-15);
  // A far-off energy does not underflow to 0/0 when scaled: σ = 0.01 puts the ends 2σ from each eigenvalue.
  const Eigen::MatrixXd sharp = twosq::spectral::wave_kernel_signature(lambda, identity, 2, 0.01, true);
  EXPECT_TRUE(sharp.allFinite());
  EXPECT_NEAR(sharp(0, 0), 1.0, 1e-15);
  EXPECT_NEAR(sharp(1, 1), 1.0, 1e-15);
  EXPECT_THROW(twosq::spectral::wave_kernel_signature(lambda.head(1), identity.leftCols(1), 3, 0.25, true),
               twosq::InputError);
  // On a real basis: scaled is φ² times the filters, each normalised to sum 1.
  const auto b = basis(icosphere(2), options(30));
  const Eigen::VectorXd nonzero = b->eigenvalues.tail(29);
  const Eigen::MatrixXd squared = b->eigenvectors.rightCols(29).cwiseAbs2();
  const double sigma = 0.07 * (std::log(nonzero[28]) - std::log(nonzero[0]));
  Eigen::MatrixXd filters(29, 20);
  for (int e = 0; e < 20; ++e) {
    const double energy =
        std::log(nonzero[0]) + 2 * sigma + e * (std::log(nonzero[28]) - std::log(nonzero[0]) - 4 * sigma) / 19.0;
    const Eigen::ArrayXd w = (-(energy - nonzero.array().log()).square() / (2 * sigma * sigma)).exp();
    filters.col(e) = w.matrix() / w.sum();
  }
  EXPECT_LT((twosq::spectral::wave_kernel_signature(nonzero, squared, 20, sigma, true) - squared * filters)
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
}

// `wks` and `hks` (plugin spectral_descriptors), constructed through the harness as `twosq` constructs them:
// exact identities (mass-weighted means, the heat trace), the unit sphere's analytic heat kernel and the
// vertex-independence that its symmetry implies, invariance to rigid motion and scale, the shared basis
// cache, the exact error texts, and the conformance suite.
#include <cmath>

#include "twosq/meshio/mesh_io.hpp"
#include "twosq/spectral/spectral.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::error_text;
using twosq::testing::icosphere;

namespace {

struct Described {
  Features features;
  BasicContext context{{}, 0, 2};
};

Described describe(const std::string& type, const std::string& params, const Mesh& mesh) {
  Described run;
  run.features = create<Descriptor>(type, params)->describe(mesh, run.context);
  return run;
}

FeatureMatrix values(const std::string& type, const std::string& params, const Mesh& mesh) {
  return describe(type, params, mesh).features.values;
}

// The example bull (6200 vertices, very uneven triangulation): a real, asymmetric mesh.
const Mesh& bull() {
  static const Mesh mesh = read_mesh(TWOSQ_EXAMPLE_DATA "/bull_s0.off");
  return mesh;
}

/// The basis the descriptors use for `k` eigenvectors (the same options, so a cache hit after describe()).
std::shared_ptr<const spectral::Basis> basis(const Mesh& mesh, int k) {
  spectral::BasisOptions o;
  o.num_eigenpairs = k;
  o.unit_area = true;
  return spectral::laplace_beltrami_basis(mesh.vertices, mesh.triangles, o);
}

/// Column-wise Σ_x m_x f(x, c) with the lumped mass (which is diagonal) of `b`.
Eigen::VectorXd mass_weighted_sums(const spectral::Basis& b, const FeatureMatrix& f) {
  return (b.mass.diagonal().transpose() * f.cast<double>()).transpose();
}

/// The descriptor's diffusion times: geomspace(4 ln 10 / λ_max, 4 ln 10 / λ_1, n), λ_1 the first non-zero.
Eigen::VectorXd hks_times(const Eigen::VectorXd& eigenvalues, int n) {
  const double t_min = 4 * std::log(10.0) / eigenvalues[eigenvalues.size() - 1],
               t_max = 4 * std::log(10.0) / eigenvalues[1];
  return Eigen::VectorXd::LinSpaced(n, std::log(t_min), std::log(t_max)).array().exp();
}

Mesh with_extra_vertex(const Mesh& a, const Eigen::RowVector3d& p) {
  Mesh m = a;
  m.vertices.conservativeResize(a.num_vertices() + 1, 3);
  m.vertices.row(a.num_vertices()) = p;
  m.normals.resize(0, 3);
  return m;
}

}  // namespace

// ---- shape and exact identities ---------------------------------------------------------------------------

TEST(SpectralDescriptors, HaveTheConfiguredDimension) {
  const Mesh sphere = icosphere(2);
  const Described wks = describe("wks", "{num_energies: 30}", sphere);
  EXPECT_EQ(wks.features.descriptor, "wks");
  EXPECT_EQ(wks.features.size(), 162);
  EXPECT_EQ(wks.features.dimension(), 30);
  const Described hks = describe("hks", "{num_times: 16}", sphere);
  EXPECT_EQ(hks.features.descriptor, "hks");
  EXPECT_EQ(hks.features.dimension(), 16);
  EXPECT_EQ(values("wks", "{}", sphere).cols(), 100);
  EXPECT_EQ(values("hks", "{}", sphere).cols(), 100);
}

// Scaled, each column is Σ_j w_j φ_j² / Σ_j w_j; since Σ_x m_x φ_j(x)² = φ_jᵀMφ_j = 1 (lumped M, diagonal),
// its mass-weighted sum over the vertices is exactly 1 on any mesh. Unscaled HKS sums to the heat trace
// Σ_j exp(−t λ_j). Float output: 6200-term sums of float values, 1e-5 relative.
TEST(SpectralDescriptors, MassWeightedMeansAreExactlyOneWhenScaled) {
  for (const char* type : {"wks", "hks"}) {
    const FeatureMatrix f = values(type, "{}", bull());
    const auto b = basis(bull(), 100);
    EXPECT_TRUE(b->from_cache) << type;  // the descriptor's own basis
    EXPECT_LT((mass_weighted_sums(*b, f).array() - 1).abs().maxCoeff(), 1e-5) << type;
    EXPECT_GE(f.minCoeff(), 0.0f) << type;  // weighted means of squares
  }
  const FeatureMatrix raw = values("hks", "{scaled: false}", bull());
  const auto b = basis(bull(), 100);
  const Eigen::VectorXd times = hks_times(b->eigenvalues, 100);
  const Eigen::VectorXd trace = (-(times * b->eigenvalues.transpose())).array().exp().rowwise().sum();
  EXPECT_LT((mass_weighted_sums(*b, raw).array() / trace.array() - 1).abs().maxCoeff(), 1e-5);
}

// ---- known answers on the unit-area sphere ----------------------------------------------------------------

// On the sphere of area 1 (radius 1/√(4π)) the eigenvalues are 4π l(l+1), and by the addition theorem each
// complete band has Σ_m φ_lm(x)² = (2l+1)/area = 2l+1 at every point x. With num_eigenvectors 25 (bands
// l = 0..4, complete) the unscaled HKS is therefore Σ_l (2l+1) exp(−4π l(l+1) t) at every vertex. Measured on
// icosphere(4): worst 0.18% over all vertices and times (discrete eigenvalues up to 0.8% off, bands split by
// the triangulation); 0.5% allows for it.
TEST(Hks, UnitSphereMatchesTheAnalyticHeatKernel) {
  const Mesh sphere = icosphere(4);
  const FeatureMatrix f = values("hks", "{num_eigenvectors: 25, scaled: false}", sphere);
  const Eigen::VectorXd times = hks_times(basis(sphere, 25)->eigenvalues, 100);
  double worst = 0;
  for (Index t = 0; t < times.size(); ++t) {
    double exact = 0;
    for (int l = 0; l <= 4; ++l) exact += (2 * l + 1) * std::exp(-4 * M_PI * l * (l + 1) * times[t]);
    worst = std::max(worst, (f.col(t).cast<double>().array() / exact - 1).abs().maxCoeff());
  }
  EXPECT_LT(worst, 0.005);
}

// The same addition theorem makes the scaled signatures 1 at every vertex (Σ_l (2l+1) w_l / Σ_l (2l+1) w_l)
// when the weights are constant over a band. HKS: measured 0.11% off on icosphere(4) (its bands are split
// by ≤ 0.8%, so exp(−tλ) varies a little within one); bound 0.5%. WKS's narrow log-normal filters
// (sigma 0.14 in log λ) resolve those splits far more: measured 1.1%, bound 3%. Unrelated rows of a generic
// mesh differ by tens of percent (the bull's WKS ranges over 0 … 13).
TEST(SpectralDescriptors, AreNearlyOneAtEveryVertexOfTheUnitSphere) {
  const Mesh sphere = icosphere(4);
  EXPECT_LT((values("hks", "{num_eigenvectors: 25}", sphere).array() - 1).abs().maxCoeff(), 0.005);
  EXPECT_LT((values("wks", "{num_eigenvectors: 25}", sphere).array() - 1).abs().maxCoeff(), 0.03);
}

TEST(SpectralDescriptors, ConsistentMassGivesACloseSignature) {
  // Consistent and lumped masses converge to the same operator: on icosphere(4) both give eigenvalues within
  // 1% of l(l+1) (spectral_test), so the scaled HKS (≈ 1 here, a smooth function of them) agrees closely:
  // measured 0.0014, bound 0.01.
  const Mesh sphere = icosphere(4);
  const FeatureMatrix lumped = values("hks", "{num_eigenvectors: 25}", sphere);
  const FeatureMatrix consistent = values("hks", "{num_eigenvectors: 25, mass: consistent}", sphere);
  EXPECT_NE(lumped, consistent);
  EXPECT_LT((lumped - consistent).cwiseAbs().maxCoeff(), 0.01);
}

// ---- invariance -------------------------------------------------------------------------------------------

// Cotangents and areas are invariant to rigid motion; unit-area scaling removes the scale. The eigenpairs of
// the moved bull agree to ~1e-12, far below float output rounding (6e-8): measured identical floats. 1e-5
// relative per row still catches any real change (a flipped eigenvector sign would not show, being squared;
// a wrong scale would shift every eigenvalue).
TEST(SpectralDescriptors, AreInvariantToRigidMotionAndScale) {
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (double scale : {3.0, 0.01}) {
    const Mesh moved = twosq::testing::transformed(bull(), scale * rotation, {5, -3, 2});
    for (const char* type : {"wks", "hks"}) {
      const FeatureMatrix a = values(type, "{}", bull()), b = values(type, "{}", moved);
      const Eigen::ArrayXf relative = (a - b).rowwise().norm().array() / a.rowwise().norm().array();
      EXPECT_LT(relative.maxCoeff(), 1e-5) << type << " scale " << scale;
    }
  }
}

// ---- logging, metrics, cache ------------------------------------------------------------------------------

TEST(SpectralDescriptors, ShareOneBasisAndReportIt) {
  spectral::clear_basis_cache();
  const Mesh sphere = icosphere(3);
  const Described wks = describe("wks", "{num_eigenvectors: 40}", sphere);
  const Described hks = describe("hks", "{num_eigenvectors: 40}", sphere);
  EXPECT_EQ(wks.context.metrics().at("basis_from_cache"), 0);
  EXPECT_EQ(hks.context.metrics().at("basis_from_cache"), 1);  // the same mesh and options: one solve
  EXPECT_EQ(hks.context.metrics().at("basis_seconds"), wks.context.metrics().at("basis_seconds"));
  EXPECT_GT(wks.context.metrics().at("basis_seconds"), 0);
  EXPECT_EQ(wks.context.metrics().at("zero_eigenvalues"), 1);
  EXPECT_EQ(wks.context.metrics().at("isolated_vertices"), 0);
  EXPECT_EQ(wks.context.metrics().at("degenerate_triangles"), 0);
  ASSERT_EQ(wks.context.lines().size(), 1u);
  ASSERT_EQ(hks.context.lines().size(), 1u);
  const std::string& w = wks.context.lines()[0];
  const std::string& h = hks.context.lines()[0];
  EXPECT_EQ(w.rfind("wks: 40 Laplace-Beltrami eigenpairs of 642 vertices (lanczos_shift_invert, ", 0), 0u) << w;
  EXPECT_NE(w.find(" s); 1 zero eigenvalue (one per component); 100 energies, log λ 3.22 to 6.21, sigma 0.179"),
            std::string::npos)
      << w;
  EXPECT_NE(h.find(", from the cache, solved in "), std::string::npos) << h;
  EXPECT_NE(h.find(" s); 1 zero eigenvalue (one per component); 100 times from "), std::string::npos) << h;
}

// An isolated vertex has a zero eigenvector row, so a zero descriptor row; the rest is unchanged.
TEST(SpectralDescriptors, IsolatedVertexGetsAZeroRow) {
  const Mesh sphere = icosphere(2);
  const Mesh m = with_extra_vertex(sphere, {0, 0, 3});
  for (const char* type : {"wks", "hks"}) {
    const Described run = describe(type, "{}", m);
    const FeatureMatrix& f = run.features.values;
    EXPECT_TRUE(f.row(162).isZero(0)) << type;
    EXPECT_EQ(f.topRows(162), values(type, "{}", sphere)) << type;  // the same eigenpairs (see spectral_test)
    EXPECT_EQ(run.context.metrics().at("isolated_vertices"), 1);
    EXPECT_NE(run.context.lines()[0].find("; 1 isolated vertex (zero rows)"), std::string::npos);
  }
}

// ---- errors -----------------------------------------------------------------------------------------------

TEST(SpectralDescriptors, NameNumEigenvectorsWhenTheMeshIsTooSmall) {
  const Mesh small = icosphere(1);  // 42 vertices, below the default 100 eigenvectors
  EXPECT_EQ(error_text<InputError>([&] { describe("wks", "{}", small); }),
            "wks: num_eigenvectors = 100 exceeds the 42 non-isolated vertices of the mesh; lower num_eigenvectors");
  // An isolated vertex does not count: 43 vertices, 42 usable.
  EXPECT_EQ(error_text<InputError>([&] {
              describe("hks", "{num_eigenvectors: 43}", with_extra_vertex(small, {0, 0, 3}));
            }),
            "hks: num_eigenvectors = 43 exceeds the 42 non-isolated vertices of the mesh; lower num_eigenvectors");
  EXPECT_NO_THROW(describe("hks", "{num_eigenvectors: 42}", small));
}

TEST(SpectralDescriptors, NeedNonZeroEigenvalues) {
  const Mesh sphere = icosphere(2);
  EXPECT_EQ(error_text<InputError>([&] { describe("wks", "{num_eigenvectors: 2}", sphere); }),
            "wks: num_eigenvectors = 2 leaves 1 non-zero eigenvalue after the 1 zero eigenvalue of the mesh's 1 "
            "connected component; wks needs at least 2: raise num_eigenvectors");
  EXPECT_EQ(error_text<InputError>([&] { describe("hks", "{num_eigenvectors: 1}", sphere); }),
            "hks: num_eigenvectors = 1 leaves 0 non-zero eigenvalues after the 1 zero eigenvalue of the mesh's 1 "
            "connected component; hks needs at least 1: raise num_eigenvectors");
  // The sphere's l = 1 band is one eigenvalue three times: no energy range for WKS to sample.
  EXPECT_EQ(error_text<InputError>([&] { describe("wks", "{num_eigenvectors: 4}", sphere); }),
            "wks: the 3 non-zero eigenvalues span no energy range (log λ from 3.20512 to 3.20512); raise "
            "num_eigenvectors");
  EXPECT_NO_THROW(describe("hks", "{num_eigenvectors: 2}", sphere));  // one time, repeated
}

// One restart is not enough for 50 eigenpairs of icosphere(4): the eigensolver's bound surfaces as a RunError.
TEST(SpectralDescriptors, ReportTheEigensolverBound) {
  const std::string text =
      error_text<RunError>([] { describe("wks", "{num_eigenvectors: 50, eigen_max_iterations: 1}", icosphere(4)); });
  EXPECT_EQ(text.rfind("wks: Laplace-Beltrami basis: shift-invert Lanczos converged ", 0), 0u) << text;
  EXPECT_NE(text.find(" of 50 eigenpairs after 1 restart (max_iterations = 1, "), std::string::npos) << text;
}

TEST(SpectralDescriptors, RejectBadParametersWithExactMessages) {
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("wks", "{num_energies: 20}"); }),
            "<test>:1:16: params.num_energies: num_energies = 20 must exceed 4 · variance = 24 (the energies are "
            "inset by 2 sigma = 2 · variance / num_energies of the log-eigenvalue range at each end)");
  EXPECT_NO_THROW(create<Descriptor>("wks", "{num_energies: 20, variance: 4}"));
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("hks", "{mass: diagonal}"); }),
            "<test>:1:8: params.mass: 'diagonal' is not one of: lumped, consistent");
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("hks", "{num_energies: 5}"); }),
            "<test>:1:2: params.num_energies: unknown parameter 'num_energies' of hks (accepted: num_eigenvectors, "
            "mass, eigen_max_iterations, scaled, num_times)");
}

// ---- conformance ------------------------------------------------------------------------------------------

TWOSQ_CONFORMANCE(
    SpectralDescriptors,
    twosq::testing::ConformanceCase{
        .type = "wks",
        .bad_params = {{"{num_eigenvectors: 0}",
                        "num_eigenvectors = 0 violates the constraint 1 <= num_eigenvectors <= 1000"},
                       {"{num_energies: 0}", "num_energies = 0 violates the constraint 1 <= num_energies <= 10000"},
                       {"{num_energies: 24}", "num_energies = 24 must exceed 4 · variance = 24"},
                       {"{variance: 0}", "variance = 0 violates the constraint variance > 0"},
                       {"{mass: diagonal}", "'diagonal' is not one of: lumped, consistent"},
                       {"{eigen_max_iterations: 0}",
                        "eigen_max_iterations = 0 violates the constraint 1 <= eigen_max_iterations <= 100000"},
                       {"{scaled: 2}", "expected a boolean (true or false), got '2'"}}},
    twosq::testing::ConformanceCase{
        .type = "hks",
        .bad_params = {
            {"{num_eigenvectors: -1}", "num_eigenvectors = -1 violates the constraint 1 <= num_eigenvectors <= 1000"},
            {"{num_times: 0}", "num_times = 0 violates the constraint 1 <= num_times <= 10000"},
            {"{mass: area}", "'area' is not one of: lumped, consistent"},
            {"{eigen_max_iterations: -5}",
             "eigen_max_iterations = -5 violates the constraint 1 <= eigen_max_iterations <= 100000"},
            {"{variance: 6}", "unknown parameter 'variance' of hks"}}});

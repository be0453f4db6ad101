// `wks` and `hks` descriptors: the wave kernel signature (Aubry et al. 2011) and the heat kernel signature
// (Sun et al. 2009) from the first num_eigenvectors Laplace–Beltrami eigenpairs of the mesh scaled to unit
// area (twosquared::spectral, cached per mesh), with pyFM's formulas (pyFM/signatures/{WKS,HKS}_functions.py):
//
//   WKS(x, e) = Σ_j φ_j(x)² exp(−(e − log λ_j)² / 2σ²)      over the non-zero eigenvalues λ_1 … λ_K
//     energies e: linspace(log λ_1 + 2σ, log λ_K − 2σ, num_energies), σ = variance·(log λ_K − log λ_1)/num_energies
//   HKS(x, t) = Σ_j φ_j(x)² exp(−t λ_j)                      over all eigenpairs (the constant ones too)
//     times t: geomspace(4 ln 10 / λ_K, 4 ln 10 / λ_1, num_times)
//
// scaled: each column is divided by Σ_j of its weights (so it is a weighted mean of φ_j², and on a unit-area
// mesh its mass-weighted mean over the vertices is 1). Unit area makes both invariant to uniform scaling;
// the Laplacian makes them invariant to rigid motion and (for WKS, HKS up to the times' range) to isometry.
// Isolated vertices (in no non-degenerate triangle) have zero eigenvector rows, hence zero rows here.
#include <algorithm>
#include <cmath>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"
#include "twosq/spectral/spectral.hpp"

namespace twosq::plugins::spectral_descriptors {

namespace {

/// n points from a to b, evenly spaced (numpy.linspace; n = 1 gives a).
Eigen::VectorXd linspace(double a, double b, Index n) {
  if (n == 1) return Eigen::VectorXd::Constant(1, a);
  return Eigen::VectorXd::LinSpaced(n, a, b);
}

/// What both descriptors share: the basis and how it is solved.
struct BasisParams {
  int num_eigenvectors = 100;
  spectral::MassType mass = spectral::MassType::lumped;
  int max_iterations = 1000;
  bool scaled = true;
};

template <class O>
void declare_basis(OptionSpecs<O>& specs, BasisParams O::*member) {
  OptionSpecs<BasisParams> s = specs.group(member);
  s.integer("num_eigenvectors", &BasisParams::num_eigenvectors,
            "Laplace-Beltrami eigenpairs used, the smallest first (the zero eigenvalue of each connected "
            "component included; at most the number of non-isolated vertices)")
      .at_least(1)
      .at_most(1000);
  s.choice("mass", &BasisParams::mass,
           "mass matrix of the Laplacian: lumped (a third of the incident areas per vertex, the usual choice) or "
           "consistent (linear FEM)");
  s.integer("eigen_max_iterations", &BasisParams::max_iterations,
            "bound on the eigensolver's Lanczos restarts (not converging within it is an error saying how many "
            "eigenpairs did)")
      .at_least(1)
      .at_most(100000)
      .renamed_from("max_iterations");
  s.boolean("scaled", &BasisParams::scaled,
            "divide each column by the sum of its weights over the eigenpairs (pyFM's scaled=True): a weighted "
            "mean of the squared eigenvectors");
}

/// The descriptor over options O (holding BasisParams in `basis`): the basis, its zero eigenvalues, logging,
/// errors.
template <class O>
class SpectralDescriptor : public WithOptions<Descriptor, O> {
 protected:
  /// minimum_nonzero: non-zero eigenvalues the signature needs (WKS: 2, for an energy range; HKS: 1).
  SpectralDescriptor(std::string type, Index minimum_nonzero)
      : type_(std::move(type)), minimum_nonzero_(minimum_nonzero) {}

  const std::string type_;

 private:
  spectral::BasisOptions basis_options() const {
    const BasisParams& b = this->options().basis;
    spectral::BasisOptions o;
    o.num_eigenpairs = b.num_eigenvectors;
    o.unit_area = true;
    o.laplacian.mass = b.mass;
    o.max_iterations = b.max_iterations;
    return o;
  }

  /// The signature's dimension (num_energies or num_times).
  virtual Index dimension() const = 0;
  /// The n×d signature from the eigenvalues (ascending; the first `zeros` are zero) and the squared eigenvectors
  /// (n×k), plus a log fragment describing its sampling ("100 energies, log λ 2.1 to 7.0, sigma 0.3").
  virtual Eigen::MatrixXd signature(const Eigen::VectorXd& eigenvalues, const Eigen::MatrixXd& squared, Index zeros,
                                    std::string& summary) const = 0;

  std::shared_ptr<const spectral::Basis> solve(const Mesh& mesh) const {
    const spectral::BasisOptions options = basis_options();
    try {
      return spectral::laplace_beltrami_basis(mesh.vertices, mesh.triangles, options);
    } catch (const InputError& e) {
      // Name the parameter when the mesh is too small for it (the count of non-isolated vertices is only
      // known after assembly, so it is recounted here, on the error path only).
      Index usable = -1;
      try {
        const spectral::Laplacian l = spectral::cotangent_laplacian(mesh.vertices, mesh.triangles, options.laplacian);
        usable = Index((l.mass.diagonal().array() > 0).count());
      } catch (const InputError&) {
      }
      if (usable >= 0 && options.num_eigenpairs > usable)
        throw InputError(type_ + ": num_eigenvectors = " + std::to_string(options.num_eigenpairs) + " exceeds the " +
                         std::to_string(usable) + " non-isolated vertices of the mesh; lower num_eigenvectors");
      throw InputError(type_ + ": " + e.what());
    } catch (const RunError& e) {
      throw RunError(type_ + ": " + e.what());
    }
  }

  Features do_describe(const Mesh& mesh, Context& context) final {
    const std::shared_ptr<const spectral::Basis> basis = solve(mesh);
    const Eigen::VectorXd& eigenvalues = basis->eigenvalues;
    const Index k = eigenvalues.size();
    const Index zeros = spectral::zero_eigenvalue_count(eigenvalues);
    if (k - zeros < minimum_nonzero_)
      throw InputError(type_ + ": num_eigenvectors = " + std::to_string(k) + " leaves " +
                       plural(k - zeros, "non-zero eigenvalue") + " after the " + plural(zeros, "zero eigenvalue") +
                       " of the mesh's " + plural(basis->report.components, "connected component") + "; " + type_ +
                       " needs at least " + std::to_string(minimum_nonzero_) + ": raise num_eigenvectors");

    std::string summary;
    check_memory(
        double(mesh.num_vertices()) * (double(k) * 8 + double(dimension()) * 12), type_,
        "a " + std::to_string(dimension()) + "-D signature of " + std::to_string(mesh.num_vertices()) + " vertices");
    const Eigen::MatrixXd squared = basis->eigenvectors.array().square().matrix();
    FeatureMatrix values = signature(eigenvalues, squared, zeros, summary).template cast<float>();

    const spectral::LaplacianReport& report = basis->report;
    context.metric("basis_seconds", basis->seconds);
    context.metric("basis_from_cache", basis->from_cache ? 1.0 : 0.0);
    context.metric("zero_eigenvalues", double(zeros));
    context.metric("largest_eigenvalue", eigenvalues[k - 1]);
    context.metric("isolated_vertices", double(report.isolated_vertices));
    context.metric("degenerate_triangles", double(report.degenerate_triangles));
    std::string line = type_ + ": " + std::to_string(k) + " Laplace-Beltrami eigenpairs of " +
                       std::to_string(mesh.num_vertices()) + " vertices (" + basis->solver + ", " +
                       plural(basis->iterations, "restart") + ", " +
                       (basis->from_cache ? "from the cache, solved in " : "") + format_number(basis->seconds, 3) +
                       " s); " + plural(zeros, "zero eigenvalue") + " (one per component); " + summary;
    if (report.isolated_vertices > 0)
      line += "; " + std::to_string(report.isolated_vertices) +
              (report.isolated_vertices == 1 ? " isolated vertex" : " isolated vertices") + " (zero rows)";
    if (report.degenerate_triangles > 0)
      line += "; " + plural(report.degenerate_triangles, "zero-area triangle") + " skipped";
    context.log(line);
    return Features{type_, std::move(values)};
  }

  const Index minimum_nonzero_;
};

struct WksOptions {
  BasisParams basis;
  int num_energies = 100;
  double variance = 6.0;
};

class Wks final : public SpectralDescriptor<WksOptions> {
 public:
  Wks() : SpectralDescriptor("wks", 2) {}

 private:
  using O = WksOptions;
  Index dimension() const override { return options().num_energies; }
  void declare(OptionSpecs<O>& s) const override {
    declare_basis(s, &O::basis);
    s.integer("num_energies", &O::num_energies, "log-energies sampled (the descriptor's dimension)")
        .at_least(1)
        .at_most(10000);
    s.real("variance", &O::variance,
           "width of the energy band-pass filters: sigma = variance · (log λ_max − log λ_min) / num_energies; the "
           "energies are inset by 2 sigma at both ends, so num_energies must exceed 4 · variance")
        .greater_than(0);
  }

  void check_options(O& o, const Params& p) const override {
    if (!(double(o.num_energies) > 4 * o.variance))
      throw p.error("num_energies", "num_energies = " + std::to_string(o.num_energies) +
                                        " must exceed 4 · variance = " + format_number(4 * o.variance, 6) +
                                        " (the energies are inset by 2 sigma = 2 · variance / num_energies of the "
                                        "log-eigenvalue range at each end)");
  }

  Eigen::MatrixXd signature(const Eigen::VectorXd& eigenvalues, const Eigen::MatrixXd& squared, Index zeros,
                            std::string& summary) const override {
    const Index k = eigenvalues.size() - zeros;
    const Eigen::ArrayXd log_lambda = eigenvalues.tail(k).array().log();
    const double range = log_lambda[k - 1] - log_lambda[0];
    if (!(range > 1e-9))
      throw InputError("wks: the " + plural(k, "non-zero eigenvalue") + " span no energy range (log λ from " +
                       format_number(log_lambda[0], 6) + " to " + format_number(log_lambda[k - 1], 6) +
                       "); raise num_eigenvectors");
    const Index num_energies = options().num_energies;
    const double sigma = options().variance * range / double(num_energies);
    Eigen::MatrixXd out = spectral::wave_kernel_signature(eigenvalues.tail(k), squared.rightCols(k), num_energies,
                                                          sigma, options().basis.scaled);
    summary = std::to_string(num_energies) + (num_energies == 1 ? " energy" : " energies") + ", log λ " +
              format_number(log_lambda[0], 3) + " to " + format_number(log_lambda[k - 1], 3) + ", sigma " +
              format_number(sigma, 3);
    return out;
  }
};

struct HksOptions {
  BasisParams basis;
  int num_times = 100;
};

class Hks final : public SpectralDescriptor<HksOptions> {
 public:
  Hks() : SpectralDescriptor("hks", 1) {}

 private:
  using O = HksOptions;
  Index dimension() const override { return options().num_times; }
  void declare(OptionSpecs<O>& s) const override {
    declare_basis(s, &O::basis);
    s.integer("num_times", &O::num_times,
              "diffusion times sampled, geometrically from 4 ln 10 / λ_max to 4 ln 10 / λ_min (the descriptor's "
              "dimension)")
        .at_least(1)
        .at_most(10000);
  }

  Eigen::MatrixXd signature(const Eigen::VectorXd& eigenvalues, const Eigen::MatrixXd& squared,
                            Index /*zeros: heat_time_range finds them*/, std::string& summary) const override {
    const Index k = eigenvalues.size(), num_times = options().num_times;
    const bool scaled = options().basis.scaled;
    const spectral::HeatTimes times = spectral::heat_time_range(eigenvalues, k);
    const Eigen::VectorXd log_times = linspace(std::log(times.min), std::log(times.max), num_times);  // geomspace
    // weights(t, j) = exp(−t λ_j); scaled: exp(−t (λ_j − λ_0)), the same ratio without underflow.
    const Eigen::ArrayXd lambda = eigenvalues.array() - (scaled ? eigenvalues[0] : 0.0);
    Eigen::MatrixXd weights(num_times, k);
    for (Index t = 0; t < num_times; ++t)
      weights.row(t) = (-std::exp(log_times[t]) * lambda).exp().matrix().transpose();
    Eigen::MatrixXd out = squared * weights.transpose();
    if (scaled) out *= weights.rowwise().sum().cwiseInverse().asDiagonal();
    summary = plural(num_times, "time") + " from " + format_number(times.min, 3) + " to " + format_number(times.max, 3);
    return out;
  }
};

}  // namespace

}  // namespace twosq::plugins::spectral_descriptors

TWOSQ_PLUGIN("spectral_descriptors", "1.2.0", [](twosq::Registrar& r) {
  using namespace twosq::plugins::spectral_descriptors;
  r.add<Wks>("wks",
             "Wave Kernel Signature (Aubry et al. 2011; pyFM's formula): per-vertex energy distribution of the "
             "Laplace-Beltrami eigenfunctions of the unit-area mesh through num_energies log-normal band-pass "
             "filters. Invariant to rigid motion and scale; zero eigenvalues (one per component) are skipped.");
  r.add<Hks>("hks",
             "Heat Kernel Signature (Sun et al. 2009; pyFM's formula): heat remaining at each vertex after "
             "num_times diffusion times, from the Laplace-Beltrami eigenpairs of the unit-area mesh. Invariant to "
             "rigid motion and scale.");
})

// `silhouette_inflation` generator: a closed, front/back-symmetric surface whose outline is the image's foreground.
// The height over the silhouette is h = thickness·√f with −Δf = 4 inside and f = 0 on the contour (Poisson
// inflation with a square-root profile: a disk of radius r becomes a sphere of radius r, a long strip of half-width
// w an elliptic tube of half-depth √2·w). The solid |z| < h is iso-surfaced, cleaned, decimated and coloured from
// the image on both sides. Its depth is invented: a blob with the right outline, not a reconstruction.
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>

#include "image_input.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/image3d/meshing.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"

namespace twosq::plugins::image3d {

using namespace ::twosq::image3d;  // the iso-surface, cleanup, decimation, sampling and decoding

struct InflationOptions {
  ImageInput input;
  int image_size = 512;
  int resolution = 160;
  double thickness = 1.0;
  double smoothness = 1.0;
  std::int64_t face_budget = 5000;
  double min_component = 0.005;
  bool colours = true;
  int threads = 0;
};

namespace {

/// Separable Gaussian blur (σ in cells, kernel radius ⌈3σ⌉, clamped borders).
std::vector<float> blur(const std::vector<float>& in, int n, double sigma) {
  if (!(sigma > 0)) return in;
  const int r = int(std::ceil(3 * sigma));
  std::vector<double> k(std::size_t(2 * r + 1));
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[std::size_t(i + r)] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (double& v : k) v /= sum;
  std::vector<float> tmp(in.size()), out(in.size());
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double s = 0;
      for (int i = -r; i <= r; ++i) s += k[std::size_t(i + r)] * in[std::size_t(y) * n + std::clamp(x + i, 0, n - 1)];
      tmp[std::size_t(y) * n + x] = float(s);
    }
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double s = 0;
      for (int i = -r; i <= r; ++i) s += k[std::size_t(i + r)] * tmp[std::size_t(std::clamp(y + i, 0, n - 1)) * n + x];
      out[std::size_t(y) * n + x] = float(s);
    }
  return out;
}

}  // namespace

class SilhouetteInflation final : public WithOptions<Generator, InflationOptions> {
  void declare(OptionSpecs<InflationOptions>& s) const override {
    declare_image_input(s, &InflationOptions::input);
    s.integer("image_size", &InflationOptions::image_size, "side of the recentred image (image.png) in pixels")
        .at_least(64)
        .at_most(4096);
    s.integer("resolution", &InflationOptions::resolution,
              "grid cells across the recentred image (the silhouette's sampling; the volume has about "
              "resolution² × thickness·resolution/2 nodes)")
        .at_least(16)
        .at_most(1024);
    s.real("thickness", &InflationOptions::thickness, "height scale: 1 makes round cross-sections (a disk → a sphere)")
        .greater_than(0)
        .at_most(10);
    s.real("smoothness", &InflationOptions::smoothness,
           "Gaussian σ, in grid cells, applied to the mask before inflating (rounds a jagged outline)")
        .at_least(0)
        .at_most(32);
    s.integer("face_budget", &InflationOptions::face_budget, "decimate to at most this many triangles")
        .at_least(100)
        .at_most(10'000'000);
    s.real("min_component", &InflationOptions::min_component,
           "remove connected components with fewer than this fraction of the faces")
        .at_least(0)
        .less_than(1);
    s.boolean("colours", &InflationOptions::colours, "vertex colours from the image (front and back alike)");
    declare_threads(s, &InflationOptions::threads, "threads for a foreground network (mask: model)");
  }

  void check_options(InflationOptions& o, const Params& params) const override { check_image_input(o.input, params); }

  Mesh do_generate(Context& context) override {
    const InflationOptions& o = options();
    const std::string who = "silhouette_inflation";
    {
      // The volume: (resolution + 4)² × (thickness·resolution + 6) nodes at most (the height is at most
      // thickness × the half-width of the square), float values plus the iso-surface's working set.
      const double side = o.resolution + 4.0, depth = o.thickness * o.resolution + 6.0;
      check_memory(side * side * depth * 3 * sizeof(float), who,
                   "a volume of " + format_number(side * side * depth, 3) + " nodes (resolution " +
                       std::to_string(o.resolution) + ", thickness " + format_number(o.thickness, 3) + ")",
                   "; lower resolution or thickness");
    }
    const Foreground fg = load_foreground(o.input, o.image_size, resolve_threads(o.threads, context), context, who);
    const int n = o.resolution;
    const double cell = 2.0 / n;  // the recentred square is [−1, 1]² of the frame

    // The mask on the grid, smoothed; the silhouette is its largest region >= 0.5.
    Mask grid = fg.view.mask;
    {
      const Image small = resize(mask_image(fg.view.mask), n, n);
      grid = Mask{n, n, std::vector<float>(std::size_t(n) * n)};
      for (std::size_t i = 0; i < grid.values.size(); ++i) grid.values[i] = small.pixels[i] / 255.f;
    }
    grid.values = blur(grid.values, n, o.smoothness);
    const Mask region = largest_component(grid, 0.5);
    std::vector<int> unknown(grid.values.size(), -1);
    int count = 0;
    for (std::size_t i = 0; i < grid.values.size(); ++i)
      if (region.values[i] >= 0.5f) unknown[i] = count++;
    if (count < 4)
      throw InputError(who + ": " + o.input.image.string() + ": the silhouette covers " + std::to_string(count) +
                       " cells of the " + std::to_string(n) + " x " + std::to_string(n) +
                       " grid after smoothing; raise resolution or lower smoothness");

    // −Δf = 4 inside (five-point stencil), f = 0 outside.
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(std::size_t(count) * 5);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const int row = unknown[std::size_t(y) * n + x];
        if (row < 0) continue;
        triplets.emplace_back(row, row, 4.0);
        const int nb[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
        for (const auto& q : nb)
          if (q[0] >= 0 && q[1] >= 0 && q[0] < n && q[1] < n)
            if (const int col = unknown[std::size_t(q[1]) * n + q[0]]; col >= 0) triplets.emplace_back(row, col, -1.0);
      }
    Eigen::SparseMatrix<double> A(count, count);
    A.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
    if (solver.info() != Eigen::Success) throw RunError(who + ": the Poisson system did not factorise");
    const Eigen::VectorXd f = solver.solve(Eigen::VectorXd::Constant(count, 4.0 * cell * cell));

    // Height per cell: thickness·√f inside; outside a small negative value from the smoothed mask, so the outline
    // lies between cells where the mask crosses 1/2.
    std::vector<double> height(grid.values.size());
    double max_height = 0;
    for (std::size_t i = 0; i < height.size(); ++i) {
      height[i] = unknown[i] >= 0 ? o.thickness * std::sqrt(std::max(0.0, f[unknown[i]]))
                                  : -(0.5 - std::min(0.5, double(grid.values[i]))) * 2.0 * cell;
      max_height = std::max(max_height, height[i]);
    }

    // The solid |z| < h on nodes at the cell centres, padded by two outside nodes on every side.
    const int pad = 2, nzh = int(std::ceil(max_height / cell)) + pad;
    Volume v;
    v.nx = v.ny = n + 2 * pad, v.nz = 2 * nzh + 1;
    v.spacing = cell;
    v.origin = Eigen::Vector3d(-1 + (0.5 - pad) * cell, -1 + (0.5 - pad) * cell, -nzh * cell);
    v.values.assign(std::size_t(v.nx) * v.ny * v.nz, 0.f);
    for (int k = 0; k < v.nz; ++k) {
      const double z = std::abs(v.origin.z() + k * cell);
      for (int j = 0; j < v.ny; ++j)
        for (int i = 0; i < v.nx; ++i) {
          const int x = i - pad, row = n - 1 - (j - pad);  // node j counts up in y; image rows count down
          const double h = x >= 0 && x < n && row >= 0 && row < n ? height[std::size_t(row) * n + x] : -cell;
          // No node within 1/1000 of a cell of the surface: the iso-surface's vertices would sit on the node,
          // making triangles of (near) coincident corners.
          const double value = h - z;
          v.values[v.index(i, j, k)] = float(std::abs(value) >= 1e-3 * cell ? value
                                             : value > 0                    ? 1e-3 * cell
                                                                            : -1e-3 * cell);
        }
    }
    Mesh mesh = iso_surface(v, 0.0);
    if (mesh.num_triangles() == 0) throw RunError(who + ": the inflated volume has no surface");
    const Cleanup c = clean(mesh, o.min_component);
    const std::int64_t decimated = decimate(mesh, o.face_budget);
    mesh.name = o.input.image.string();
    mesh.normals = vertex_normals(mesh);
    if (o.colours) mesh.colours = project_colours(mesh.vertices, fg.view.image, -1.0, 1.0, 2.0);
    context.metric("silhouette_cells", count);
    context.metric("max_height", max_height);
    context.metric("floater_faces", double(c.floater_faces));
    context.metric("degenerate_faces", double(c.degenerate_faces));
    context.metric("decimated_faces", double(decimated));
    context.metric("vertices", double(mesh.num_vertices()));
    context.metric("triangles", double(mesh.num_triangles()));
    context.metric("surface_area", surface_area(mesh));
    report_keyframe(mesh, o.face_budget, context, who);
    context.log(who + ": " + std::to_string(count) + " silhouette cells, " + std::to_string(mesh.num_vertices()) +
                " vertices, " + std::to_string(mesh.num_triangles()) +
                " triangles (frame: the recentred image is "
                "[-1, 1]² in x and y, y up, z towards the viewer)");
    return mesh;
  }
};

}  // namespace twosq::plugins::image3d

namespace twosq::plugins::image3d {
void register_silhouette_inflation(Registrar& r) {
  r.add<SilhouetteInflation>("silhouette_inflation",
                             "inflates an image's foreground silhouette into a closed, front/back-symmetric blob "
                             "(Poisson inflation, round profile) coloured from the image: the outline is the image's, "
                             "the depth is invented — not a reconstruction; needs no weights");
}
}  // namespace twosq::plugins::image3d

// The image generators against answers known in closed form: flow-matching Euler sampling and guidance on
// analytic velocities; coarse-to-fine decoding equals dense decoding on the surface at a fraction of the queries;
// onnx_image_to_3d on generated networks (tests/models/make_onnx_models.py) whose decoder encodes a sphere or a
// torus with parameters from the sampled latents; silhouette_inflation turns a disk into a sphere; bad inputs are
// exact errors; the conformance suite.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/image/image.hpp"
#include "twosq/image3d/hunyuan.hpp"
#include "twosq/image3d/meshing.hpp"
#include "twosq/io.hpp"
#include "twosq/onnx/onnx.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using namespace twosq::image3d;
using twosq::testing::create;
using twosq::testing::error_text;
namespace fs = std::filesystem;

namespace {

const std::string kModels = TWOSQ_TEST_ONNX_MODELS;

fs::path scratch() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("twosq_image_to_3d_test_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

/// An RGBA image `size`² with an opaque disk of radius r pixels at the centre (colour red, green) on a
/// transparent background; written once under `name`.
fs::path disk_png(const std::string& name, int size, double r, std::uint8_t alpha_outside = 0) {
  const fs::path p = scratch() / name;
  if (fs::exists(p)) return p;
  Image im;
  im.width = im.height = size, im.channels = 4;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double dx = x + 0.5 - size / 2.0, dy = y + 0.5 - size / 2.0;
      const bool in = dx * dx + dy * dy <= r * r;
      im.pixels.insert(im.pixels.end(), {std::uint8_t(in ? 200 : 0), std::uint8_t(in ? 60 : 0), 30,
                                         std::uint8_t(in ? 255 : alpha_outside)});
    }
  write_png(p, im);
  return p;
}

struct Generated {
  Mesh mesh;
  BasicContext context;
};

Generated generate(const std::string& type, const std::string& params, const fs::path& dir = {}) {
  Generated g{{}, BasicContext(dir, 3, 2)};
  g.mesh = create<Generator>(type, params)->generate(g.context);
  return g;
}

std::string i3d_params(const std::string& card, const std::string& extra) {
  return "{image: " + disk_png("disk.png", 96, 30).string() + ", model: " + kModels + "/" + card + ".yaml, " + extra +
         "}";
}

double sphere_error(const Mesh& m, const Eigen::RowVector3d& c, double r) {
  double e = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) e = std::max(e, std::abs((m.vertices.row(i) - c).norm() - r));
  return e;
}

/// The analytic sphere the sphere decoder encodes, for the callable-level tests.
void sphere_logits(const float* p, std::int64_t n, float* out) {
  for (std::int64_t i = 0; i < n; ++i) {
    const double x = p[3 * i] - 0.1, y = p[3 * i + 1] + 0.05, z = p[3 * i + 2] - 0.02;
    out[i] = float(10 * (0.6 - std::sqrt(x * x + y * y + z * z)));
  }
}

}  // namespace

TEST(FlowSampling, EulerOnALinearFlowMatchesItsClosedForm) {
  // dx/dτ = a − x: Euler over M = N − 1 steps of h = 1/M gives a + (x0 − a)(1 − h)^M; the flow's own end point is
  // a + (x0 − a)/e, and the Euler error is below h·|x0 − a|/e (first order).
  const std::vector<float> a{1.f, -2.f, 0.5f}, x0{0.f, 0.f, 0.f};
  for (const int steps : {2, 11, 50}) {
    const std::vector<float> x =
        sample_flow(x0, FlowSampling{steps, 1.0}, [&](const std::vector<float>& v, double, bool c) {
          EXPECT_TRUE(c);  // guidance 1 evaluates the conditional velocity only
          std::vector<float> out(v.size());
          for (std::size_t k = 0; k < v.size(); ++k) out[k] = a[k] - v[k];
          return out;
        });
    const double M = steps - 1, h = 1.0 / M;
    for (std::size_t k = 0; k < a.size(); ++k) {
      EXPECT_NEAR(x[k], a[k] + (x0[k] - a[k]) * std::pow(1 - h, M), 1e-5);
      const double exact = a[k] + (x0[k] - a[k]) / std::numbers::e;
      EXPECT_LE(std::abs(x[k] - exact), h * std::abs(x0[k] - a[k]) / std::numbers::e + 1e-6);
    }
  }
  EXPECT_EQ(flow_evaluations(FlowSampling{50, 1.0}), 49);
  EXPECT_EQ(flow_evaluations(FlowSampling{50, 5.0}), 98);
}

TEST(FlowSampling, GuidanceCombinesTheTwoVelocities) {
  // v_c = c − x, v_u = u − x: the guided flow is (u + s(c − u)) − x, so its end point is that of the linear flow
  // towards u + s(c − u); s = 1 is the conditional flow alone.
  const double c = 2.0, u = -1.0;
  auto run = [&](double s) {
    return sample_flow({0.f}, FlowSampling{20, s}, [&](const std::vector<float>& x, double, bool conditional) {
      return std::vector<float>{float((conditional ? c : u) - x[0])};
    })[0];
  };
  const double decay = std::pow(1 - 1.0 / 19, 19);
  for (const double s : {0.0, 1.0, 2.5}) EXPECT_NEAR(run(s), (u + s * (c - u)) * (1 - decay), 1e-5) << s;
  const float conditional_only =
      sample_flow({0.f}, FlowSampling{20, 1.0},
                  [&](const std::vector<float>& x, double, bool) { return std::vector<float>{float(c - x[0])}; })[0];
  EXPECT_EQ(run(1.0), conditional_only);
}

TEST(GridDecoding, LevelsHalveWhileEvenAndAboveTheMinimum) {
  EXPECT_EQ(decoding_levels(GridDecoding{384, 1.01, 0, true, 63}), (std::vector<int>{96, 192, 384}));
  EXPECT_EQ(decoding_levels(GridDecoding{256, 1.01, 0, true, 63}), (std::vector<int>{64, 128, 256}));
  EXPECT_EQ(decoding_levels(GridDecoding{255, 1.01, 0, true, 63}), (std::vector<int>{255}));
  EXPECT_EQ(decoding_levels(GridDecoding{384, 1.01, 0, false, 63}), (std::vector<int>{384}));
}

TEST(GridDecoding, CoarseToFineGivesTheDenseSurfaceFromAFractionOfTheQueries) {
  GridDecoding d{128, 1.01, 0.0, true, 16};
  const DecodedGrid fine = decode_grid(d, sphere_logits);
  d.hierarchical = false;
  const DecodedGrid dense = decode_grid(d, sphere_logits);
  EXPECT_EQ(dense.queries, 129LL * 129 * 129);
  EXPECT_EQ(fine.queries_per_level.size(), 4u);  // 16, 32, 64, 128
  // Every grid edge the surface crosses has both ends decoded, so the iso-surfaces are the same.
  const Volume& a = fine.volume;
  const Volume& b = dense.volume;
  std::int64_t crossing = 0;
  for (int k = 0; k < a.nz; ++k)
    for (int j = 0; j < a.ny; ++j)
      for (int i = 0; i + 1 < a.nx; ++i)
        if ((b.values[b.index(i, j, k)] > 0) != (b.values[b.index(i + 1, j, k)] > 0)) {
          ++crossing;
          EXPECT_EQ(a.values[a.index(i, j, k)], b.values[b.index(i, j, k)]);
          EXPECT_EQ(a.values[a.index(i + 1, j, k)], b.values[b.index(i + 1, j, k)]);
        }
  EXPECT_GT(crossing, 1000);
  const Mesh ma = iso_surface(a, 0.0), mb = iso_surface(b, 0.0);
  ASSERT_EQ(ma.num_vertices(), mb.num_vertices());
  EXPECT_EQ((ma.vertices - mb.vertices).cwiseAbs().maxCoeff(), 0.0);
  const double fraction = double(fine.queries) / double(dense.queries);
  EXPECT_LT(fraction, 0.2) << fine.queries << " of " << dense.queries;
  std::cout << "coarse-to-fine at 128: " << fine.queries << " of " << dense.queries << " queries (" << 100 * fraction
            << " %)\n";
}

TEST(OnnxImageTo3d, TheSphereDecoderGivesTheSphereItsLatentsEncode) {
  const fs::path dir = scratch() / "sphere";
  fs::create_directories(dir);
  const Generated g = generate("onnx_image_to_3d",
                               i3d_params("i3d_sphere",
                                          "steps: 6, guidance_scale: 3, resolution: 96, min_resolution: 24, "
                                          "face_budget: 200000, colours: true"),
                               dir);
  // The radius the latents encode: 0.6 + s·0.05·c_r, c_r the conditioner's mean red of image.png in [−1, 1].
  const Image seen = read_image(dir / "image.png");
  ASSERT_EQ(seen.width, 32);
  double red = 0;
  for (std::size_t p = 0; p < std::size_t(32 * 32); ++p) red += seen.pixels[3 * p] / 255.0 * 2 - 1;
  red /= 32 * 32;
  const double radius = 0.6 + 3 * 0.05 * red;
  const double cell = 2.02 / 96;
  EXPECT_LT(sphere_error(g.mesh, {0.1, -0.05, 0.02}, radius), 0.05 * cell) << radius;
  EXPECT_TRUE(is_closed(g.mesh));
  EXPECT_EQ(g.mesh.colours.rows(), g.mesh.num_vertices());
  EXPECT_TRUE(fs::exists(dir / "mask.png"));
  EXPECT_EQ(g.context.metrics().at("denoiser_evaluations"), 10);
  EXPECT_LT(g.context.metrics().at("query_fraction"), 0.35);
  // Guidance 1: the conditional flow alone (radius 0.6 + 0.05·c_r).
  const Generated one = generate("onnx_image_to_3d", i3d_params("i3d_sphere",
                                                                "steps: 6, guidance_scale: 1, resolution: 96, "
                                                                "min_resolution: 24, face_budget: 200000"));
  EXPECT_LT(sphere_error(one.mesh, {0.1, -0.05, 0.02}, 0.6 + 0.05 * red), 0.05 * cell);
  EXPECT_EQ(one.context.metrics().at("denoiser_evaluations"), 5);
}

TEST(OnnxImageTo3d, TheTorusDecoderGivesATorusWithinATightChamferDistance) {
  const Generated g = generate(
      "onnx_image_to_3d", i3d_params("i3d_torus", "steps: 4, guidance_scale: 0, resolution: 128, face_budget: 300000"));
  const double R = 0.55, r = 0.2;  // guidance 0: the unconditional flow, B alone
  double worst = 0;
  for (Index i = 0; i < g.mesh.num_vertices(); ++i) {
    const Eigen::RowVector3d p = g.mesh.vertices.row(i) - Eigen::RowVector3d(0.0, 0.05, -0.03);
    const double rho = std::hypot(p.x(), p.z());
    worst = std::max(worst, std::abs(std::hypot(rho - R, p.y()) - r));
  }
  EXPECT_LT(worst, 0.1 * 2.02 / 128);
  // Genus 1: V − E + F = 0 on a closed mesh (E = 3F/2).
  EXPECT_TRUE(is_closed(g.mesh));
  EXPECT_EQ(g.mesh.num_vertices() - g.mesh.num_triangles() / 2, 0);
  // Decimated to the default budget it stays within a cell of the torus.
  const Generated small = generate(
      "onnx_image_to_3d", i3d_params("i3d_torus", "steps: 4, guidance_scale: 0, resolution: 128, face_budget: 2000"));
  EXPECT_LE(small.mesh.num_triangles(), 2000);
  double small_worst = 0;
  for (Index i = 0; i < small.mesh.num_vertices(); ++i) {
    const Eigen::RowVector3d p = small.mesh.vertices.row(i) - Eigen::RowVector3d(0.0, 0.05, -0.03);
    small_worst = std::max(small_worst, std::abs(std::hypot(std::hypot(p.x(), p.z()) - R, p.y()) - r));
  }
  EXPECT_LT(small_worst, 2.02 / 128);
}

TEST(OnnxImageTo3d, BadCardsDecodesAndBudgetsAreExactErrors) {
  const std::string wrong = error_text<InputError>(
      [&] { generate("onnx_image_to_3d", i3d_params("i3d_wrong_output", "steps: 3, resolution: 32")); });
  EXPECT_EQ(wrong, "model '" + kModels + "/i3d_denoiser_sphere.onnx' (card " + kModels +
                       "/i3d_wrong_output.yaml): output 'vel' (the velocity): the card names it, the model has no "
                       "such output (it has: velocity)");
  EXPECT_EQ(
      error_text<InputError>(
          [&] { generate("onnx_image_to_3d", i3d_params("i3d_sphere", "steps: 3, resolution: 32, level: 50")); }),
      "onnx_image_to_3d: the decoded occupancy has no surface at level 50: the logits lie in [-10.59, 7.541] over "
      "the grid; set level between them (Hunyuan3D-2's decoders: 0)");
  ::setenv("TWOSQ_MEMORY_BUDGET", "64M", 1);
  const std::string budget = error_text<InputError>(
      [&] { generate("onnx_image_to_3d", i3d_params("i3d_sphere", "steps: 3, resolution: 1024")); });
  ::unsetenv("TWOSQ_MEMORY_BUDGET");
  EXPECT_EQ(
      budget.rfind("onnx_image_to_3d: decoding a 1025³ grid (resolution 1024) and its iso-surface needs about ", 0), 0u)
      << budget;
  EXPECT_NE(budget.find("; lower resolution"), std::string::npos) << budget;
  const std::string card = error_text<ConfigError>([&] {
    create<Generator>("onnx_image_to_3d",
                      "{image: " + disk_png("disk.png", 96, 30).string() + ", model: " + kModels + "/normals.yaml}");
  });
  EXPECT_EQ(card, "<test>:1:" + std::to_string(disk_png("disk.png", 96, 30).string().size() + 18) +
                      ": params.model: " + kModels +
                      "/normals.yaml: this is the card of an image network (model, input, outputs); "
                      "onnx_image_to_3d needs an image-to-3D card (conditioner, denoiser, decoder; "
                      "configs/models/README.md)");
  // A card without its decoder or denoiser: the file and the missing key.
  const fs::path dir = scratch() / "cards";
  fs::create_directories(dir);
  const std::string common = "name: half\nlicence: CC0-1.0\nconditioner: {model: " + kModels +
                             "/i3d_conditioner.onnx, image: image, size: 32, output: condition}\n";
  const fs::path no_decoder = dir / "no_decoder.yaml", no_denoiser = dir / "no_denoiser.yaml";
  std::ofstream(no_decoder) << common << "denoiser: {model: " << kModels
                            << "/i3d_denoiser_sphere.onnx, latents: latents, timestep: timestep, condition: "
                               "condition, output: velocity}\n";
  std::ofstream(no_denoiser) << common;
  auto card_error = [&](const fs::path& card_file) {
    const std::string e = error_text<ConfigError>([&] {
      create<Generator>("onnx_image_to_3d",
                        "{image: " + disk_png("disk.png", 96, 30).string() + ", model: " + card_file.string() + "}");
    });
    return e.substr(e.find("params.model: ") + 14);
  };
  EXPECT_EQ(card_error(no_decoder),
            no_decoder.string() +
                ":1:1: decoder: missing (a map of state_model, latents, state, query_model, points, logits is "
                "required)");
  EXPECT_EQ(card_error(no_denoiser),
            no_denoiser.string() +
                ":1:1: denoiser: missing (a map of model, latents, timestep, condition, output, unconditional is "
                "required)");
  // A section's values are checked as a node's parameters are, located in the card.
  const fs::path small = dir / "small.yaml";
  std::ofstream(small) << "name: half\nlicence: CC0-1.0\nconditioner: {model: " << kModels
                       << "/i3d_conditioner.onnx, image: image, size: 8, output: condition, colour: red}\n";
  EXPECT_EQ(card_error(small),
            small.string() + ":3:" + std::to_string(kModels.size() + 87) +
                ": conditioner.colour: unknown parameter 'colour' of the card's conditioner (accepted: model, image, "
                "size, mean, std, output)");
  std::ofstream(small) << "name: half\nlicence: CC0-1.0\nconditioner: {model: " << kModels
                       << "/i3d_conditioner.onnx, image: image, size: 8, output: condition}\n";
  EXPECT_EQ(card_error(small), small.string() + ":3:" + std::to_string(kModels.size() + 65) +
                                   ": conditioner.size: size = 8 violates the constraint 16 <= size <= 4096");
}

TEST(SilhouetteInflation, ADiskBecomesASphereOfItsRadius) {
  const fs::path dir = scratch() / "inflate";
  fs::create_directories(dir);
  const Generated g =
      generate("silhouette_inflation",
               "{image: " + disk_png("disk.png", 96, 30).string() + ", resolution: 96, face_budget: 100000}", dir);
  // The disk fills 1 − 0.15 of the square [−1, 1]²: radius 0.85; a round profile makes it a sphere.
  const double cell = 2.0 / 96;
  const double error = sphere_error(g.mesh, {0, 0, 0}, 0.85);
  std::cout << "disk -> sphere of radius 0.85 at resolution 96: max | |v| - 0.85 | = " << error << " (" << error / cell
            << " cells)\n";
  EXPECT_LT(error, 2.5 * cell);
  double mean = 0;
  for (Index i = 0; i < g.mesh.num_vertices(); ++i) mean += g.mesh.vertices.row(i).norm();
  EXPECT_NEAR(mean / double(g.mesh.num_vertices()), 0.85, cell);
  EXPECT_TRUE(is_closed(g.mesh));
  const Eigen::RowVector3d lo = g.mesh.vertices.colwise().minCoeff(), hi = g.mesh.vertices.colwise().maxCoeff();
  EXPECT_NEAR(lo.z(), -hi.z(), 1e-6);  // front/back symmetric (float vertices)
  EXPECT_EQ(g.mesh.colours.rows(), g.mesh.num_vertices());
  EXPECT_NEAR(g.mesh.colours(0, 0), 200 / 255.0, 0.05);
  EXPECT_TRUE(fs::exists(dir / "image.png"));
  EXPECT_TRUE(fs::exists(dir / "mask.png"));
  // Thickness scales the depth alone.
  const Generated flat = generate("silhouette_inflation", "{image: " + disk_png("disk.png", 96, 30).string() +
                                                              ", resolution: 96, thickness: 0.5, face_budget: 100000}");
  EXPECT_NEAR(flat.mesh.vertices.col(2).maxCoeff(), 0.5 * hi.z(), 2 * cell);
  EXPECT_NEAR(flat.mesh.vertices.col(0).maxCoeff(), hi.x(), 0.1 * cell);
  // The face budget holds.
  EXPECT_LE(generate("silhouette_inflation",
                     "{image: " + disk_png("disk.png", 96, 30).string() + ", resolution: 64, face_budget: 500}")
                .mesh.num_triangles(),
            500);
}

/// The log lines of `g` that hold `what`.
std::vector<std::string> lines_with(const Generated& g, const std::string& what) {
  std::vector<std::string> out;
  for (const auto& line : g.context.lines())
    if (line.find(what) != std::string::npos) out.push_back(line);
  return out;
}

TEST(SilhouetteInflation, AFineGridStaysClosedWithinItsBudgetWithoutDegenerateFaces) {
  // At 512 cells across a 512-pixel bull, nodes fall within rounding of the surface (coincident vertices) and
  // the thin legs stop a sliver-free decimation above 500 faces.
  const fs::path bull = fs::path(TWOSQ_SOURCE_DIR) / "examples" / "data" / "bull_s0.png";
  const Generated g =
      generate("silhouette_inflation", "{image: " + bull.string() + ", resolution: 512, face_budget: 500}");
  EXPECT_LE(g.mesh.num_triangles(), 500);
  EXPECT_GE(g.mesh.num_triangles(), 450);
  EXPECT_TRUE(is_closed(g.mesh));
  for (Index f = 0; f < g.mesh.num_triangles(); ++f) {
    const Eigen::RowVector3d a = g.mesh.vertices.row(g.mesh.triangles(f, 0)),
                             b = g.mesh.vertices.row(g.mesh.triangles(f, 1)),
                             c = g.mesh.vertices.row(g.mesh.triangles(f, 2));
    ASSERT_GT((b - a).cross(c - a).norm(), 1e-9) << "face " << f;
  }
  EXPECT_EQ(g.context.metrics().at("degenerate_faces"), 0);
  EXPECT_EQ(lines_with(g, "warning"), std::vector<std::string>{});
}

TEST(Keyframes, WarningsNameAnUnmetBudgetAndAnOpenSurface) {
  Mesh tet;
  tet.vertices.resize(4, 3);
  tet.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  tet.triangles.resize(4, 3);
  tet.triangles << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  ASSERT_TRUE(is_closed(tet));
  EXPECT_EQ(keyframe_warnings(tet, 4, true), std::vector<std::string>{});
  EXPECT_EQ(keyframe_warnings(tet, 3, true),
            std::vector<std::string>{"decimation stopped at 4 triangles, above face_budget 3 (every further collapse "
                                     "would flip a face); raise face_budget"});
  tet.triangles.conservativeResize(3, 3);
  EXPECT_FALSE(is_closed(tet));
  EXPECT_EQ(keyframe_warnings(tet, 100, is_closed(tet)),
            std::vector<std::string>{"the surface is not closed (an edge is not shared by exactly two triangles)"});
}

TEST(SilhouetteInflation, ASpeckOrANearlyFullMaskInflatesWithAWarning) {
  const fs::path speck = disk_png("speck.png", 96, 0.8);  // 4 pixels
  const Generated a = generate("silhouette_inflation",
                               "{image: " + speck.string() + ", image_size: 64, resolution: 32, smoothness: 0}");
  const auto warned = lines_with(a, "warning");
  ASSERT_EQ(warned.size(), 1u) << ::testing::PrintToString(a.context.lines());
  EXPECT_EQ(warned[0], "silhouette_inflation: " + speck.string() +
                           ": warning: the foreground is only 4 pixels of 96 x 96 (mask from alpha); recentring "
                           "enlarges it 27 times, so its outline is a guess: check mask.png");
  const fs::path most = disk_png("most.png", 96, 64);  // 99.3 % of the pixels
  const Generated b =
      generate("silhouette_inflation", "{image: " + most.string() + ", image_size: 64, resolution: 32}");
  EXPECT_EQ(lines_with(b, "warning"),
            std::vector<std::string>{"silhouette_inflation: " + most.string() +
                                     ": warning: the foreground covers 99.3 % of the image (mask from alpha): the "
                                     "background is probably not separated; check mask.png, and set "
                                     "background_colour, colour_tolerance or mask: model"});
  // The disk of the other tests is neither.
  EXPECT_EQ(
      lines_with(generate("silhouette_inflation", "{image: " + disk_png("disk.png", 96, 30).string() + "}"), "warning"),
      std::vector<std::string>{});
}

TEST(SilhouetteInflation, EmptyAndFullMasksAndNonImagesAreExactErrors) {
  const fs::path empty = disk_png("empty.png", 32, 0);
  EXPECT_EQ(error_text<InputError>([&] { generate("silhouette_inflation", "{image: " + empty.string() + "}"); }),
            "silhouette_inflation: " + empty.string() +
                ": the foreground mask (from alpha) is empty: no pixel reaches mask_threshold 0.5 (alpha >= 128); "
                "lower mask_threshold or choose another mask source");
  const fs::path full = disk_png("full.png", 32, 4, 200);  // alpha 200 everywhere outside the disk
  EXPECT_EQ(error_text<InputError>([&] { generate("silhouette_inflation", "{image: " + full.string() + "}"); }),
            "silhouette_inflation: " + full.string() +
                ": every pixel is foreground (mask from alpha at mask_threshold 0.5): the image has no background to "
                "separate; give it an alpha channel, set background_colour, or use mask: model");
  const fs::path text = scratch() / "notes.png";
  write_file_atomically(text, "not an image\n");
  EXPECT_EQ(
      error_text<InputError>([&] { generate("silhouette_inflation", "{image: " + text.string() + "}"); }),
      text.string() + ": not a PNG or JPEG image (its first bytes are no PNG or JPEG signature; accepted: PNG, JPEG)");
  const std::string no_card = error_text<ConfigError>(
      [&] { create<Generator>("silhouette_inflation", "{image: " + empty.string() + ", mask: model}"); });
  EXPECT_EQ(no_card, "<test>:1:" + std::to_string(empty.string().size() + 17) +
                         ": params.mask: 'model' needs mask_model, a foreground network's model card (e.g. "
                         "configs/models/isnet_mask.yaml)");
}

TEST(Foreground, IsnetFindsTheBullTheAlphaChannelOutlines) {
  // The real network (fetched by scripts/install-deps --models): its mask of the example image composited on a
  // light grey backdrop, against the image's own alpha.
  const fs::path card = fs::path(TWOSQ_SOURCE_DIR) / "configs/models/isnet_mask.yaml";
  const fs::path weights = fs::path(TWOSQ_SOURCE_DIR) / "third_party/models/isnet/isnet_medium.onnx";
  if (!fs::exists(weights)) GTEST_SKIP() << weights << " is not fetched (bash scripts/install-deps --models)";
  const Image image = read_image(fs::path(TWOSQ_SOURCE_DIR) / "examples/data/bull_s0.png");
  Image photo = image;  // the object on a light grey backdrop, no alpha
  photo.channels = 3;
  photo.pixels.clear();
  for (std::size_t p = 0; p < std::size_t(image.width) * image.height; ++p) {
    const double a = image.pixels[4 * p + 3] / 255.0;
    for (int k = 0; k < 3; ++k)
      photo.pixels.push_back(std::uint8_t(std::lround(image.pixels[4 * p + std::size_t(k)] * a + 230 * (1 - a))));
  }
  onnx::SessionOptions so;
  so.intra_op_threads = 2;
  const onnx::Model model(onnx::read_model_card(card), so);
  const Mask isnet = onnx::foreground_probability(model, photo), alpha = alpha_mask(image);
  std::int64_t both = 0, either = 0;
  for (std::size_t p = 0; p < alpha.values.size(); ++p) {
    const bool a = alpha.values[p] >= 0.5f, b = isnet.values[p] >= 0.5f;
    both += a && b, either += a || b;
  }
  const double iou = double(both) / double(either);
  std::cout << "ISNet mask against the alpha channel: IoU " << iou << "\n";
  EXPECT_GT(iou, 0.9);
}

namespace twosq::testing {
INSTANTIATE_TEST_SUITE_P(
    ImageTo3d, StageConformance,
    ::testing::Values(ConformanceCase{"silhouette_inflation",
                                      "{image: " + disk_png("disk.png", 96, 30).string() + ", resolution: 48}"},
                      ConformanceCase{"onnx_image_to_3d", i3d_params("i3d_sphere", "steps: 3, resolution: 32")}),
    conformance_name);
}  // namespace twosq::testing

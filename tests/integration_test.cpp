// Whole graphs through the `twosq` executable on the shipped example pair (bull, front leg bent at the
// knee; identical connectivity, so vertex i of S0 corresponds to vertex i of S1).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_support.hpp"
#include "twosq/geometry.hpp"
#include "twosq/image/image.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

int run(const std::string& args) {
  const int status = std::system((std::string("'") + TWOSQ_EXE + "' " + args + " > /dev/null").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

double mean_error(const Points& a, const Points& b) { return (a - b).rowwise().norm().mean(); }

const fs::path kExample = fs::path(TWOSQ_SOURCE_DIR) / "examples" / "data";

}  // namespace

TEST(Integration, ClassicalGraphTakesTheExampleOntoItsTarget) {
  const fs::path out = twosq::test::scratch_dir("integration") / "run";
  ASSERT_EQ(
      run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/classical.yaml' --out '" + out.string() + "'"), 0);
  const Mesh s0 = read_mesh(kExample / "bull_s0.off"), s1 = read_mesh(kExample / "bull_s1.off");
  const double diagonal = bounding_box_diagonal(s1.vertices);
  const Mesh first = read_mesh(out / "export" / "frame_0000.ply"), last = read_mesh(out / "export" / "frame_0009.ply");
  EXPECT_FALSE(fs::exists(out / "export" / "frame_0010.ply"));
  // PLY keeps float32: 1e-6 of the diagonal is rounding. The last frame lands on S1 up to the ARAP
  // compromise with soft targets and the few wrong fpfh matches.
  const double pair_difference = mean_error(s0.vertices, s1.vertices);  // 2.7e-3 of the diagonal
  ASSERT_GT(pair_difference / diagonal, 1e-3) << "the pair must actually differ";
  EXPECT_LT(mean_error(first.vertices, s0.vertices) / diagonal, 1e-6);
  EXPECT_LT(mean_error(last.vertices, s1.vertices), 0.1 * pair_difference);  // measured: 2.8% of it
  // The matches as colours on both keyframes, beside the sequence's pictures.
  EXPECT_TRUE(fs::exists(out / "pictures" / "correspondences.png"));
  // Progress of the long steps in log.txt (stdout is no terminal here): at each tenth at most (a quick step: its end).
  const std::string log = read_whole_file(out / "log.txt", "log.txt", 1 << 24);
  EXPECT_NE(log.find("  export: 100% (10/10 frames)\n"), std::string::npos) << log;
  EXPECT_NE(log.find("  deform: 100% (9/9 frames, "), std::string::npos) << log;
  EXPECT_EQ(log.find("  export: 100% (10/10 frames)\n"), log.rfind("  export: 100% (")) << "one line per tenth";
  fs::remove_all(out.parent_path());
}

TEST(Integration, BaselineGraphReportsItsMetricsAgainstTheTrueMidpoint) {
  const fs::path out = twosq::test::scratch_dir("integration") / "run";
  ASSERT_EQ(
      run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/baseline.yaml' --out '" + out.string() + "'"), 0);
  // Identity matches + straight lines: the frame at ½ is (S0 + S1) / 2, the frame at 1 is S1.
  const Mesh s0 = read_mesh(kExample / "bull_s0.off"), s1 = read_mesh(kExample / "bull_s1.off"),
             mid = read_mesh(kExample / "bull_mid.off");
  const double at_half =
      mean_error(0.5 * (s0.vertices + s1.vertices), mid.vertices) / bounding_box_diagonal(mid.vertices);
  ASSERT_GT(at_half, 1e-4) << "the straight line must miss the bent knee's midpoint";
  const nlohmann::json metrics = nlohmann::json::parse(read_whole_file(out / "metrics.json", "metrics.json", 1 << 24));
  const auto& truth = metrics.at("nodes").at("truth");
  EXPECT_EQ(truth.at("stage"), "metric");
  EXPECT_EQ(truth.at("times"), (std::vector<double>{0.5, 1.0}));
  EXPECT_NEAR(truth.at("per_frame").at("vertex_error")[0].get<double>(), at_half, 1e-9);
  EXPECT_NEAR(truth.at("per_frame").at("vertex_error")[1].get<double>(), 0, 1e-12);
  EXPECT_NEAR(truth.at("metrics").at("vertex_error").get<double>(), at_half / 2, 1e-9);
  EXPECT_GT(metrics.at("nodes").at("area").at("metrics").at("area_deviation").get<double>(), 0);
  EXPECT_TRUE(fs::exists(out / "truth" / "evaluation.json"));
  fs::remove_all(out.parent_path());
}

TEST(Integration, SwappingTheDescriptorIsAConfigEdit) {
  const fs::path out = twosq::test::scratch_dir("integration") / "run";
  ASSERT_EQ(run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/classical.yaml' --out '" + out.string() +
                "' --set nodes.features0.plugin=shot --set nodes.features1.plugin=shot"
                " --set nodes.deform.plugin=linear_interpolation --set nodes.export.params.frames=3"),
            0);
  const Mesh s1 = read_mesh(kExample / "bull_s1.off");
  const Mesh last = read_mesh(out / "export" / "frame_0002.ply");
  // shot + nearest_neighbour on this pair: ~99% of vertices survive with near-exact matches, so the
  // straight-line end point is S1 up to the few unmatched (harmonically filled) vertices.
  EXPECT_LT(mean_error(last.vertices, s1.vertices) / bounding_box_diagonal(s1.vertices), 1e-3);
  EXPECT_EQ(read_npy(out / "features0" / "features.npy").cols(), 352);
  fs::remove_all(out.parent_path());
}

TEST(Integration, SpectralGraphMatchesTheExampleWithFunctionalMaps) {
  const fs::path out = twosq::test::scratch_dir("integration") / "run";
  ASSERT_EQ(
      run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/spectral.yaml' --out '" + out.string() + "'"), 0);
  const Mesh s1 = read_mesh(kExample / "bull_s1.off");
  const double diagonal = bounding_box_diagonal(s1.vertices);
  const Correspondences c = read_correspondences_csv(out / "match" / "correspondences.csv");
  // wks + functional_map (smooth discrete) on this near-isometric pair: measured 100 % of the vertices
  // survive the closed-loop check, mean error 0.1 % of the diagonal, 97 % within 1 %.
  EXPECT_GT(double(c.size()) / double(s1.num_vertices()), 0.9);
  double error = 0;
  for (Index i = 0; i < c.size(); ++i) error += (s1.vertices.row(c.target[i]) - s1.vertices.row(c.source[i])).norm();
  EXPECT_LT(error / double(c.size()) / diagonal, 0.005);
  const Mesh last = read_mesh(out / "export" / "frame_0009.ply");
  EXPECT_LT(mean_error(last.vertices, s1.vertices) / diagonal, 0.005);
  fs::remove_all(out.parent_path());
}

#ifdef TWOSQ_TEST_ONNX_MODELS
TEST(Integration, Diff3fGraphRunsWithAnotherModelCardAsAConfigEdit) {
  // configs/graphs/diff3f.yaml with the tests' identity network on the normal map instead of ISNet (which CI does
  // not fetch): the whole graph — renders, network, unprojection, functional_map — runs from config edits alone.
  const fs::path out = twosq::test::scratch_dir("integration") / "run";
  const std::string card = std::string(TWOSQ_TEST_ONNX_MODELS) + "/normals.yaml";
  std::string set;
  for (const char* node : {"features0", "features1"})
    set += std::string(" --set nodes.") + node + ".params.model='" + card + "' --set nodes." + node +
           ".params.resolution=32 --set nodes." + node + ".params.elevations=3 --set nodes." + node +
           ".params.azimuths=3";
  ASSERT_EQ(
      run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/diff3f.yaml' --out '" + out.string() + "'" + set +
          " --set nodes.deform.plugin=linear_interpolation --set nodes.deform.params={}"
          " --set nodes.export.params.frames=2"),
      0);
  const Mesh s1 = read_mesh(kExample / "bull_s1.off");
  const FeatureMatrix f = read_npy(out / "features0" / "features.npy");
  ASSERT_EQ(f.rows(), s1.num_vertices());
  ASSERT_EQ(f.cols(), 3);
  // The features are the vertex normals (unit vectors).
  EXPECT_LT((f.rowwise().norm().array() - 1.0f).abs().maxCoeff(), 1e-4f);
  const Correspondences c = read_correspondences_csv(out / "match" / "correspondences.csv");
  EXPECT_GT(c.size(), 0);
  EXPECT_TRUE(fs::exists(out / "export" / "frame_0001.ply"));
  fs::remove_all(out.parent_path());
}

TEST(Integration, ImagesGraphTurnsTheTwoPicturesIntoASequence) {
  // configs/graphs/images.yaml as shipped but with straight-line in-betweens (velocity_mlp trains for minutes):
  // two PNGs → silhouette_inflation → shot → functional_map → frames. Each keyframe's outline is its image's: the
  // mesh's width-to-height ratio is that of the mask's box.
  const fs::path out = twosq::test::scratch_dir("integration") / "images";
  ASSERT_EQ(run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/images.yaml' --out '" + out.string() +
                "' --set nodes.deform.plugin=linear_interpolation --set nodes.deform.params={}"
                " --set nodes.export.params.frames=3"),
            0);
  for (const char* node : {"source", "target"}) {
    const Image mask = read_image(out / node / "mask.png");
    int x0 = mask.width, x1 = -1, y0 = mask.height, y1 = -1;
    for (int y = 0; y < mask.height; ++y)
      for (int x = 0; x < mask.width; ++x)
        if (mask.pixels[(std::size_t(y) * mask.width + x) * std::size_t(mask.channels)] >= 128)
          x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    const Mesh m = read_mesh(out / node / "mesh.ply");
    const Eigen::RowVector3d extent = m.vertices.colwise().maxCoeff() - m.vertices.colwise().minCoeff();
    EXPECT_NEAR(extent.x() / extent.y(), double(x1 - x0 + 1) / (y1 - y0 + 1), 0.03) << node;
    EXPECT_NEAR(extent.x(), 2.0 * (x1 - x0 + 1) / mask.width, 0.03) << node;  // the square is [-1, 1]^2
    EXPECT_EQ(m.colours.rows(), m.num_vertices()) << node;
  }
  EXPECT_TRUE(fs::exists(out / "export" / "frame_0002.ply"));
  EXPECT_GT(read_correspondences_csv(out / "match" / "correspondences.csv").size(), 0);
  // The glTF animation of the same sequence, with the images' colours, passes the Khronos validator.
  ASSERT_TRUE(fs::exists(out / "animation" / "animation.glb"));
  if (fs::exists(fs::path(TWOSQ_NODE_MODULES) / "gltf-validator")) {
    const std::string validate = "node '" + std::string(TWOSQ_SOURCE_DIR) + "/tests/gltf/validate.cjs' '" +
                                 TWOSQ_NODE_MODULES + "' '" + (out / "animation" / "animation.glb").string() + "'";
    const int status = std::system((validate + " > '" + (out / "validator.txt").string() + "'").c_str());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << twosq::test::read_text(out / "validator.txt");
  }

  // The same graph with onnx_image_to_3d is a plugin edit (and its card): the tests' sphere network.
  const fs::path out2 = out.parent_path() / "images_onnx";
  std::string set;
  for (const char* node : {"source", "target"})
    set += std::string(" --set nodes.") + node + ".plugin=onnx_image_to_3d --set nodes." + node + ".params.model='" +
           TWOSQ_TEST_ONNX_MODELS + "/i3d_sphere.yaml' --set nodes." + node + ".params.steps=3 --set nodes." + node +
           ".params.resolution=48";
  ASSERT_EQ(
      run("run '" + std::string(TWOSQ_SOURCE_DIR) + "/configs/graphs/images.yaml' --out '" + out2.string() + "'" + set +
          " --set nodes.match.plugin=nearest_neighbour --set nodes.deform.plugin=linear_interpolation"
          " --set nodes.deform.params={} --set nodes.export.params.frames=2"),
      0);
  const Mesh sphere = read_mesh(out2 / "source" / "mesh.ply");
  const Eigen::RowVector3d centre(0.1, -0.05, 0.02);
  const Eigen::VectorXd r = (sphere.vertices.rowwise() - centre).rowwise().norm();
  EXPECT_LT(r.maxCoeff() - r.minCoeff(), 0.02);
  fs::remove_all(out.parent_path());
}
#endif

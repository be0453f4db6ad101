// gltf: the file read back with tinygltf (morph deltas equal the frames, the animation's times and one-hot weights,
// the texture and UVs carried), and every file checked by the Khronos glTF validator: no errors, no warnings.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <tiny_gltf.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("twosq_gltf_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

tinygltf::Model load(const fs::path& file) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string error, warning;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&model, &error, &warning, file.string())) << error;
  EXPECT_EQ(warning, "");
  return model;
}

/// The floats of an accessor (tightly packed, as the exporter writes them).
std::vector<float> floats(const tinygltf::Model& m, int accessor) {
  const auto& a = m.accessors.at(std::size_t(accessor));
  const auto& v = m.bufferViews.at(std::size_t(a.bufferView));
  const auto& b = m.buffers.at(std::size_t(v.buffer));
  const std::size_t components = a.type == TINYGLTF_TYPE_VEC3 ? 3 : a.type == TINYGLTF_TYPE_VEC2 ? 2 : 1;
  std::vector<float> out(a.count * components);
  std::memcpy(out.data(), b.data.data() + v.byteOffset + a.byteOffset, out.size() * sizeof(float));
  return out;
}

/// The validator's verdict: "" when the file has no errors and no warnings, else its report.
std::string validate(const fs::path& file) {
  if (!fs::exists(fs::path(TWOSQ_NODE_MODULES) / "gltf-validator")) return "SKIP";
  const fs::path report = file.parent_path() / "validator.txt";
  const std::string command = std::string("node '") + TWOSQ_GLTF_VALIDATE + "' '" + TWOSQ_NODE_MODULES + "' '" +
                              file.string() + "' > '" + report.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(report);
  std::stringstream text;
  text << in.rdbuf();
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? "" : text.str();
}

}  // namespace

TEST(Gltf, MorphTargetsAndTheAnimationReproduceEveryFrame) {
  const fs::path dir = scratch("frames");
  BasicContext context(dir);
  const Mesh mesh = twosq::testing::icosphere(2);
  auto exporter = create<Exporter>("gltf", "{frames: 4, fps: 2}");
  // x(t) = x + t (3x + b − x): frame k at t = k / 3.
  const Eigen::Vector3d b(0.5, 0, 0);
  const auto files =
      exporter->write(*twosq::testing::affine_deformation(3 * Eigen::Matrix3d::Identity(), b), mesh, context);
  ASSERT_EQ(files, std::vector<fs::path>{dir / "animation.glb"});
  const tinygltf::Model m = load(files[0]);
  ASSERT_EQ(m.meshes.size(), 1u);
  const auto& p = m.meshes[0].primitives.at(0);
  ASSERT_EQ(p.targets.size(), 3u);
  EXPECT_EQ(m.meshes[0].weights, std::vector<double>(3, 0.0));
  const std::vector<float> base = floats(m, p.attributes.at("POSITION"));
  ASSERT_EQ(base.size(), std::size_t(mesh.num_vertices()) * 3);
  for (int k = 1; k <= 3; ++k) {
    const double t = k / 3.0;
    const std::vector<float> delta = floats(m, p.targets[std::size_t(k - 1)].at("POSITION"));
    double worst = 0;
    for (Index i = 0; i < mesh.num_vertices(); ++i)
      for (int c = 0; c < 3; ++c) {
        const double x = mesh.vertices(i, c), expected = x + t * (2 * x + b[c]);
        worst = std::max(worst, std::abs(base[std::size_t(i * 3 + c)] + delta[std::size_t(i * 3 + c)] - expected));
      }
    EXPECT_LT(worst, 1e-6) << "frame " << k;
    const auto& a = m.accessors.at(std::size_t(p.targets[std::size_t(k - 1)].at("POSITION")));
    ASSERT_EQ(a.minValues.size(), 3u);
    EXPECT_NEAR(a.maxValues[0], t * (2 + 0.5), 1e-5);  // the sphere's x reaches 1
    EXPECT_TRUE(p.targets[std::size_t(k - 1)].count("NORMAL"));
  }
  ASSERT_EQ(m.animations.size(), 1u);
  const auto& sampler = m.animations[0].samplers.at(0);
  EXPECT_EQ(sampler.interpolation, "LINEAR");
  EXPECT_EQ(floats(m, sampler.input), (std::vector<float>{0, 0.5f, 1, 1.5f}));
  const std::vector<float> w = floats(m, sampler.output);
  EXPECT_EQ(w, (std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1}));
  EXPECT_EQ(m.animations[0].channels.at(0).target_path, "weights");
  EXPECT_EQ(m.meshes[0].primitives[0].indices >= 0, true);
  EXPECT_EQ(context.metrics().at("frames"), 4);
  const std::string verdict = validate(files[0]);
  if (verdict == "SKIP") GTEST_SKIP() << "gltf-validator is not installed (scripts/install-deps installs it)";
  EXPECT_EQ(verdict, "");
}

TEST(Gltf, AGlbAbove4GiBIsRefusedWithTheFramesThatFit) {
  // 40 962 vertices with normals at 10 000 frames: about 9 GiB, over GLB's 32-bit lengths. Nothing is allocated.
  const fs::path dir = scratch("huge");
  BasicContext context(dir);
  const Mesh mesh = twosq::testing::icosphere(6);
  const auto deformation = twosq::testing::affine_deformation(2 * Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  auto write = [&](int frames) {
    auto exporter = create<Exporter>("gltf", "{frames: " + std::to_string(frames) + "}");
    return twosq::testing::error_text<InputError>([&] { exporter->write(*deformation, mesh, context); });
  };
  const std::string e = write(10000);
  ASSERT_EQ(e.rfind("gltf: 10000 frames of 40962 vertices make a GLB of about 9.", 0), 0u) << e;
  const std::size_t at = e.find("at most ");
  ASSERT_NE(at, std::string::npos) << e;
  const int fit = std::stoi(e.substr(at + 8));
  EXPECT_NE(e.find(" GiB, above the format's 4 GiB (its lengths are 32-bit); at most " + std::to_string(fit) +
                   " frames fit (frames: " + std::to_string(fit) + "), or export the frames with ply_sequence"),
            std::string::npos)
      << e;
  EXPECT_GT(fit, 4000);
  EXPECT_LT(fit, 4400);
  // One frame more is over the limit; `fit` frames are not (the memory budget is what refuses them here).
  ::setenv("TWOSQ_MEMORY_BUDGET", "64M", 1);
  EXPECT_NE(write(fit + 1).find("above the format's 4 GiB"), std::string::npos);
  const std::string budget = write(fit);
  ::unsetenv("TWOSQ_MEMORY_BUDGET");
  EXPECT_EQ(budget.find("above the format's 4 GiB"), std::string::npos) << budget;
  EXPECT_NE(budget.find(std::to_string(fit) + " frames of 40962 vertices"), std::string::npos) << budget;
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(Gltf, CarriesUVsColoursAndTheTexture) {
  const fs::path dir = scratch("texture");
  BasicContext context(dir);
  Mesh mesh = twosq::testing::icosphere(1);
  const Index n = mesh.num_vertices();
  mesh.uvs.resize(n, 2);
  mesh.colours.resize(n, 3);
  for (Index i = 0; i < n; ++i) {
    mesh.uvs(i, 0) = 0.5 + 0.5 * mesh.vertices(i, 0);
    mesh.uvs(i, 1) = 0.25;
    mesh.colours.row(i) << 1.0, 0.5, 0.0;
  }
  mesh.texture.width = 4, mesh.texture.height = 2, mesh.texture.channels = 3;
  for (int i = 0; i < 4 * 2 * 3; ++i) mesh.texture.pixels.push_back(std::uint8_t(i * 10));
  auto exporter = create<Exporter>("gltf", "{frames: 2, normals: false}");
  const auto files = exporter->write(
      *twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 0, 0)), mesh, context);
  const tinygltf::Model m = load(files.at(0));
  const auto& p = m.meshes[0].primitives.at(0);
  EXPECT_FALSE(p.attributes.count("NORMAL"));
  const std::vector<float> uv = floats(m, p.attributes.at("TEXCOORD_0"));
  EXPECT_FLOAT_EQ(uv[1], 0.75f);  // v flipped: glTF's v runs down the image
  EXPECT_FLOAT_EQ(floats(m, p.attributes.at("COLOR_0"))[1], 0.5f);
  ASSERT_EQ(m.images.size(), 1u);
  EXPECT_EQ(m.images[0].width, 4);
  EXPECT_EQ(m.images[0].height, 2);
  EXPECT_EQ(m.images[0].image.size(), std::size_t(4 * 2 * m.images[0].component));
  EXPECT_EQ(m.images[0].image[3 * 0 + 1], 10);
  EXPECT_EQ(m.materials.at(0).pbrMetallicRoughness.baseColorTexture.index, 0);
  const std::string verdict = validate(files[0]);
  if (verdict == "SKIP") GTEST_SKIP() << "gltf-validator is not installed (scripts/install-deps installs it)";
  EXPECT_EQ(verdict, "");
}

TWOSQ_CONFORMANCE(GltfExporter,
                  twosq::testing::ConformanceCase{
                      .type = "gltf",
                      .params = "{frames: 3}",
                      .bad_params = {{"{frames: 1}", "frames = 1 violates the constraint 2 <= frames <= 10000"},
                                     {"{fps: 0}", "fps = 0 violates the constraint 0.1 <= fps <= 1000"}}});

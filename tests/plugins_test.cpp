// Built-in plugins, constructed through the harness exactly as `twosq` constructs them: known answers
// plus the SDK conformance suite.
#include <unistd.h>

#include <fstream>

#include "test_support.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/conformance.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;

namespace {

const fs::path& fixture_dir() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("twosq_plugins_test_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

// A 2×1×1 box (8 vertices, 12 triangles) shifted by (3, 4, 5), written as OFF.
fs::path box_off() {
  const fs::path p = fixture_dir() / "box.off";
  std::ofstream(p) << "OFF\n8 12 0\n"
                      "3 4 5\n5 4 5\n5 5 5\n3 5 5\n3 4 6\n5 4 6\n5 5 6\n3 5 6\n"
                      "3 0 2 1\n3 0 3 2\n3 4 5 6\n3 4 6 7\n3 0 1 5\n3 0 5 4\n"
                      "3 2 3 7\n3 2 7 6\n3 1 2 6\n3 1 6 5\n3 0 4 7\n3 0 7 3\n";
  return p;
}

std::string yaml_path(const fs::path& p) { return "'" + p.string() + "'"; }

std::string message_of(const std::function<void()>& f) { return twosq::test::error_text(f); }

}  // namespace

// ---- mesh_file -------------------------------------------------------------------------------------

TEST(MeshFile, ReadsTheFileUnchangedByDefault) {
  auto gen = create<Generator>("mesh_file", "{path: " + yaml_path(box_off()) + "}");
  BasicContext context;
  const Mesh m = gen->generate(context);
  EXPECT_EQ(m.num_vertices(), 8);
  EXPECT_EQ(m.num_triangles(), 12);
  EXPECT_EQ(m.vertices.row(6), Eigen::RowVector3d(5, 5, 6));
  EXPECT_TRUE(m.has_normals());             // normals: if_missing
  EXPECT_DOUBLE_EQ(surface_area(m), 10.0);  // 2·(2·1) + 2·(2·1) + 2·(1·1)
}

TEST(MeshFile, CentresAndNormalisesToUnitArea) {
  auto gen = create<Generator>("mesh_file", "{path: " + yaml_path(box_off()) +
                                                ", centre: bounding_box, normalise_scale: unit_area, normals: never}");
  BasicContext context;
  const Mesh m = gen->generate(context);
  EXPECT_NEAR(surface_area(m), 1.0, 1e-12);
  EXPECT_LT((m.vertices.colwise().maxCoeff() + m.vertices.colwise().minCoeff()).norm(), 1e-12);
  EXPECT_FALSE(m.has_normals());
  EXPECT_NEAR(context.metrics().at("scale"), 1.0 / std::sqrt(10.0), 1e-12);
}

TEST(MeshFile, NormalisesToUnitDiagonal) {
  auto gen = create<Generator>("mesh_file", "{path: " + yaml_path(box_off()) + ", normalise_scale: unit_diagonal}");
  BasicContext context;
  EXPECT_NEAR(bounding_box_diagonal(gen->generate(context).vertices), 1.0, 1e-12);
}

TEST(MeshFile, ReportsAMissingFileAtConfigureTime) {
  const std::string missing = (fixture_dir() / "missing.ply").string();
  EXPECT_EQ(message_of([&] { create<Generator>("mesh_file", "{path: " + missing + "}"); }),
            "<test>:1:8: params.path: mesh file '" + missing + "' not found");
}

TEST(MeshFile, ReportsAnUnsupportedExtension) {
  const fs::path p = fixture_dir() / "mesh.xyz";
  std::ofstream(p) << "1 2 3\n";
  EXPECT_EQ(message_of([&] { create<Generator>("mesh_file", "{path: " + p.string() + "}"); }),
            "<test>:1:8: params.path: '" + p.string() +
                "' has an unsupported extension (accepted: obj, ply, off, stl, gltf, glb)");
}

TWOSQ_CONFORMANCE(MeshFile, twosq::testing::ConformanceCase{
                                .type = "mesh_file",
                                .params = "{path: " + yaml_path(box_off()) + "}",
                                .bad_params = {{"{}", "missing required parameter 'path' of mesh_file"},
                                               {"{path: " + yaml_path(box_off()) + ", centre: middle}",
                                                "'middle' is not one of: none, bounding_box, area_centroid"}}});

// ---- sequence exporters --------------------------------------------------------------------------------

TEST(PlySequence, WritesFramesOfTheDeformationAtEvenTimes) {
  auto exporter = create<Exporter>("ply_sequence", "{frames: 5, binary: false}");
  const fs::path dir = fixture_dir() / "ply_sequence";
  fs::create_directories(dir);
  BasicContext context(dir);
  const Mesh m = twosq::testing::icosphere(1);
  const auto files = exporter->write(
      *twosq::testing::affine_deformation(3 * Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()), m, context);
  ASSERT_EQ(files.size(), 6u);  // 5 frames + sequence.json
  EXPECT_EQ(files[2].filename(), "frame_0002.ply");
  EXPECT_EQ(files[5].filename(), "sequence.json");
  for (int k = 0; k < 5; ++k) {
    const Mesh frame = read_mesh(files[std::size_t(k)]);
    const double scale = 1 + 2 * k / 4.0;  // x + t(3x − x)
    // PLY stores float32 positions: relative error up to ~6e-8 per coordinate.
    EXPECT_TRUE(frame.vertices.isApprox(scale * m.vertices, 1e-6)) << "frame " << k;
    EXPECT_EQ(frame.triangles, m.triangles);
    ASSERT_TRUE(frame.has_normals());
  }
}

TEST(ObjSequence, WritesObjFrames) {
  auto exporter = create<Exporter>("obj_sequence", "{frames: 2}");
  const fs::path dir = fixture_dir() / "obj_sequence";
  fs::create_directories(dir);
  BasicContext context(dir);
  const auto files =
      exporter->write(*twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 0, 0)),
                      twosq::testing::icosphere(0), context);
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[1].filename(), "frame_0001.obj");
  EXPECT_NEAR(read_mesh(files[1]).vertices.col(0).mean(), 1.0, 1e-8);
}

TEST(ObjSequence, TexturedFramesShareOneMaterialAndTexture) {
  auto exporter = create<Exporter>("obj_sequence", "{frames: 3}");
  const fs::path dir = fixture_dir() / "obj_sequence_textured";
  fs::remove_all(dir);
  fs::create_directories(dir);
  BasicContext context(dir);
  Mesh mesh = twosq::testing::icosphere(1);
  mesh.uvs = (mesh.vertices.leftCols(2).array() * 0.5 + 0.5).matrix();
  mesh.texture.width = 2, mesh.texture.height = 2, mesh.texture.channels = 3;
  mesh.texture.pixels = {255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255};
  const auto files = exporter->write(
      *twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 0, 0)), mesh, context);
  ASSERT_EQ(files.size(), 6u);  // texture, material, 3 frames, sequence.json
  EXPECT_EQ(files[0].filename(), "sequence_texture.png");
  EXPECT_EQ(files[1].filename(), "sequence.mtl");
  EXPECT_FALSE(fs::exists(dir / "frame_0001_texture.png"));
  EXPECT_FALSE(fs::exists(dir / "frame_0001.mtl"));
  EXPECT_GT(fs::file_size(files[0]), 0u);
  for (int k = 0; k < 3; ++k) {
    const Mesh frame = read_mesh(files[std::size_t(k + 2)]);
    EXPECT_TRUE(frame.uvs.isApprox(mesh.uvs, 1e-6)) << k;
    EXPECT_NEAR(frame.vertices.col(0).mean(), mesh.vertices.col(0).mean() + k / 2.0, 1e-7) << k;  // 9 digits
    const std::string text = twosq::test::read_text(files[std::size_t(k + 2)]);
    EXPECT_NE(text.find("\nmtllib sequence.mtl\nusemtl textured\n"), std::string::npos) << k;
  }
}

TEST(ObjSequence, HasNoBinaryParameter) {
  EXPECT_EQ(message_of([] { create<Exporter>("obj_sequence", "{binary: true}"); }),
            "<test>:1:2: params.binary: unknown parameter 'binary' of obj_sequence (accepted: frames, normals)");
}

TWOSQ_CONFORMANCE(Exporters,
                  twosq::testing::ConformanceCase{
                      .type = "ply_sequence",
                      .params = "{frames: 3}",
                      .bad_params = {{"{frames: 1}", "frames = 1 violates the constraint 2 <= frames <= 100000"},
                                     {"{binary: maybe}", "expected a boolean (true or false), got 'maybe'"}}},
                  twosq::testing::ConformanceCase{.type = "obj_sequence", .params = "{frames: 3}"});

// ---- correspondence_file ------------------------------------------------------------------------------

TEST(CorrespondenceFile, IdentityPairsEveryVertex) {
  auto m = create<Matcher>("correspondence_file", "{mode: identity, confidence: 0.5}");
  BasicContext context;
  const Mesh s = twosq::testing::icosphere(1);
  const Correspondences c = m->match(s, s, nullptr, nullptr, context);
  ASSERT_EQ(c.size(), s.num_vertices());
  EXPECT_EQ(c.source, c.target);
  EXPECT_EQ(c.source[41], 41);
  EXPECT_TRUE((c.confidence.array() == 0.5f).all());
}

TEST(CorrespondenceFile, IdentityNeedsEqualVertexCounts) {
  auto m = create<Matcher>("correspondence_file", "{mode: identity}");
  BasicContext context;
  EXPECT_EQ(message_of([&] {
              m->match(twosq::testing::icosphere(1), twosq::testing::icosphere(0), nullptr, nullptr, context);
            }),
            "identity correspondences need meshes with the same vertex count, got 42 and 12");
}

TEST(CorrespondenceFile, ReadsCsv) {
  const fs::path p = fixture_dir() / "matches.csv";
  std::ofstream(p) << "source,target,confidence\n0,11,1\n5,3,0.5\n";
  auto m = create<Matcher>("correspondence_file", "{path: " + yaml_path(p) + "}");
  BasicContext context;
  const Correspondences c =
      m->match(twosq::testing::icosphere(0), twosq::testing::icosphere(0), nullptr, nullptr, context);
  ASSERT_EQ(c.size(), 2);
  EXPECT_EQ(c.target[0], 11);
  EXPECT_EQ(c.source[1], 5);
  EXPECT_FLOAT_EQ(c.confidence[1], 0.5f);
}

TEST(CorrespondenceFile, RejectsOutOfRangeIds) {
  const fs::path p = fixture_dir() / "bad_matches.csv";
  std::ofstream(p) << "source,target,confidence\n0,1,1\n3,12,1\n";
  auto m = create<Matcher>("correspondence_file", "{path: " + yaml_path(p) + "}");
  BasicContext context;
  EXPECT_EQ(message_of([&] {
              m->match(twosq::testing::icosphere(0), twosq::testing::icosphere(0), nullptr, nullptr, context);
            }),
            p.string() + ": row 2: target id 12 is out of range (the target mesh has 12 vertices, ids 0..11)");
}

TEST(CorrespondenceFile, FileModeNeedsAPath) {
  EXPECT_EQ(message_of([] { create<Matcher>("correspondence_file", "{mode: file}"); }),
            "<test>:1:1: params: mode 'file' needs a correspondence file in 'path'");
}

TWOSQ_CONFORMANCE(CorrespondenceFile,
                  twosq::testing::ConformanceCase{
                      .type = "correspondence_file",
                      .params = "{mode: identity}",
                      .bad_params = {{"{mode: identity, confidence: 2}",
                                      "confidence = 2 violates the constraint 0 <= confidence <= 1"}}});

// ---- linear_interpolation ---------------------------------------------------------------------------

TEST(LinearInterpolation, MovesMatchedVerticesOnStraightLines) {
  auto d = create<Deformer>("linear_interpolation");
  BasicContext context;
  const Mesh s = twosq::testing::icosphere(2);
  const Mesh t = twosq::testing::transformed(s, Eigen::Vector3d(2, 1, 0.5).asDiagonal(), Eigen::Vector3d(1, 0, 0));
  const auto deformation = d->deform(s, t, twosq::testing::identity_correspondences(s.num_vertices()), context);
  EXPECT_TRUE(deformation->positions(s.vertices, 0.0).isApprox(s.vertices));
  EXPECT_TRUE(deformation->positions(s.vertices, 1.0).isApprox(t.vertices));
  EXPECT_TRUE(deformation->positions(s.vertices, 0.25).isApprox(0.75 * s.vertices + 0.25 * t.vertices));
}

TEST(LinearInterpolation, ExtendsATranslationToUnmatchedVertices) {
  auto d = create<Deformer>("linear_interpolation");
  BasicContext context;
  const Mesh s = twosq::testing::icosphere(2);
  const Mesh t = twosq::testing::transformed(s, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 2));
  Correspondences c;  // only every 4th vertex matched
  std::vector<int> ids;
  for (int i = 0; i < int(s.num_vertices()); i += 4) ids.push_back(i);
  c.source = Eigen::Map<Eigen::VectorXi>(ids.data(), Index(ids.size()));
  c.target = c.source;
  c.confidence = Eigen::VectorXf::Ones(c.source.size());
  const auto deformation = d->deform(s, t, c, context);
  // The harmonic extension of a constant displacement is that constant (up to the 1e-8 regulariser).
  EXPECT_LT((deformation->positions(s.vertices, 1.0) - t.vertices).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(context.metrics().at("extended_vertices"), double(s.num_vertices() - c.size()));
}

TEST(LinearInterpolation, MovesOtherPointsWithTheirNearestVertices) {
  auto d = create<Deformer>("linear_interpolation");
  BasicContext context;
  const Mesh s = twosq::testing::icosphere(3);
  const Mesh t = twosq::testing::transformed(s, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.5, 0, 0));
  const auto deformation = d->deform(s, t, twosq::testing::identity_correspondences(s.num_vertices()), context);
  const Points finer = twosq::testing::icosphere(4).vertices;  // another mesh in S0's frame
  const Points moved = deformation->positions(finer, 1.0);
  EXPECT_LT(((moved - finer).rowwise() - Eigen::RowVector3d(0.5, 0, 0)).cwiseAbs().maxCoeff(), 1e-9);
}

TWOSQ_CONFORMANCE(LinearInterpolation,
                  twosq::testing::ConformanceCase{
                      .type = "linear_interpolation",
                      .bad_params = {
                          {"{neighbours: 0}", "neighbours = 0 violates the constraint 1 <= neighbours <= 64"}}});

TEST(ObjSequence, CarriesUVsAndTextureThrough) {
  auto exporter = create<Exporter>("obj_sequence", "{frames: 2, normals: false}");
  const fs::path dir = fixture_dir() / "obj_textured";
  fs::create_directories(dir);
  BasicContext context(dir);
  Mesh m = twosq::testing::icosphere(0);
  m.uvs = UVs::Random(m.num_vertices(), 2).cwiseAbs();
  m.texture = Image{2, 2, 3, {255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255}};
  exporter->write(*twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 1, 0)), m,
                  context);
  const Mesh back = read_mesh(dir / "frame_0001.obj");
  ASSERT_TRUE(back.has_uvs());
  EXPECT_TRUE(back.uvs.isApprox(m.uvs, 1e-6));    // the texture coordinates move with the surface unchanged
  EXPECT_TRUE(fs::exists(dir / "sequence.mtl"));  // one material and texture for all frames
  EXPECT_TRUE(fs::exists(dir / "sequence_texture.png"));
}

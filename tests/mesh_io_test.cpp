// Mesh files: round trips through PLY (binary, ascii) and OBJ, hand-written OBJ/OFF/STL/PLY, generated
// glTF and GLB files, non-manifold input, and the exact message of every failure read_mesh and
// write_mesh report.
#include "twosq/meshio/mesh_io.hpp"

#include <gtest/gtest.h>
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>
#include <unistd.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "twosq/error.hpp"

namespace {

namespace fs = std::filesystem;
using twosq::Mesh;

// ---- helpers ---------------------------------------------------------------------------------------

void write_file(const fs::path& path, const std::string& content) {
  std::ofstream out(path, std::ios::binary);
  out << content;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream content;
  content << in.rdbuf();
  return content.str();
}

/// The message of the InputError `action` throws, or a marker when it throws none.
std::string input_error(const std::function<void()>& action) {
  try {
    action();
  } catch (const twosq::InputError& error) {
    return error.what();
  }
  return "(no InputError)";
}

double as_float(double value) { return static_cast<double>(static_cast<float>(value)); }

template <typename T>
void append(std::string& bytes, const std::vector<T>& values) {
  bytes.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
}

std::string base64(const std::string& bytes) {
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    std::uint32_t group = static_cast<std::uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) group |= static_cast<std::uint8_t>(bytes[i + 1]) << 8;
    if (i + 2 < bytes.size()) group |= static_cast<std::uint8_t>(bytes[i + 2]);
    out += digits[(group >> 18) & 63];
    out += digits[(group >> 12) & 63];
    out += i + 1 < bytes.size() ? digits[(group >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? digits[group & 63] : '=';
  }
  return out;
}

std::string png(int width, int height, int channels, const std::vector<std::uint8_t>& pixels) {
  std::string bytes;
  stbi_write_png_to_func(
      [](void* context, void* data, int size) {
        static_cast<std::string*>(context)->append(static_cast<const char*>(data), size);
      },
      &bytes, width, height, channels, pixels.data(), width * channels);
  return bytes;
}

/// A regular octahedron, off-centre and scaled so that its coordinates are not exact floats, with unit
/// normals, colours and UVs.
Mesh octahedron() {
  Mesh mesh;
  const std::array<std::array<double, 3>, 6> directions = {
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}}};
  mesh.vertices.resize(6, 3);
  mesh.normals.resize(6, 3);
  mesh.colours.resize(6, 3);
  mesh.uvs.resize(6, 2);
  for (int i = 0; i < 6; ++i) {
    for (int k = 0; k < 3; ++k) {
      mesh.vertices(i, k) = 0.1 * (k + 1) + 0.3 * directions[i][k];
      mesh.normals(i, k) = directions[i][k];
    }
    mesh.colours.row(i) << 0.1 * i, 0.5, 1.0 - 0.15 * i;
    mesh.uvs.row(i) << 0.1 + 0.13 * i, 0.9 - 0.11 * i;
  }
  mesh.triangles.resize(8, 3);
  mesh.triangles << 0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5;
  return mesh;
}

/// Three triangles sharing the edge 0–1: not a 2-manifold.
const char* non_manifold_obj =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\n"
    "f 1 2 3\nf 2 1 4\nf 1 2 5\n";

class MeshIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("twosq_mesh_io_test_" + std::to_string(::getpid())) /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_.parent_path()); }

  fs::path file(const std::string& name, const std::string& content) const {
    write_file(dir_ / name, content);
    return dir_ / name;
  }

  fs::path dir_;
};

// ---- round trips -----------------------------------------------------------------------------------

TEST_F(MeshIoTest, BinaryPlyRoundTripsAtFloatPrecision) {
  const Mesh mesh = octahedron();
  twosq::write_mesh(dir_ / "mesh.ply", mesh);
  const Mesh read = twosq::read_mesh(dir_ / "mesh.ply");
  EXPECT_EQ(read.name, "mesh.ply");
  ASSERT_EQ(read.num_vertices(), 6);
  EXPECT_EQ(read.triangles, mesh.triangles);
  ASSERT_TRUE(read.has_normals() && read.has_colours() && read.has_uvs());
  for (int i = 0; i < 6; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(read.vertices(i, k), as_float(mesh.vertices(i, k)));  // float32 in the file
      EXPECT_EQ(read.normals(i, k), as_float(mesh.normals(i, k)));
      EXPECT_NEAR(read.colours(i, k), mesh.colours(i, k), 0.5 / 255 + 1e-7);  // uchar in the file
    }
    for (int k = 0; k < 2; ++k) EXPECT_EQ(read.uvs(i, k), as_float(mesh.uvs(i, k)));
  }
  EXPECT_TRUE(read_file(dir_ / "mesh.ply").starts_with("ply\nformat binary_little_endian 1.0\n"));
}

TEST_F(MeshIoTest, AsciiPlyRoundTripsAtFloatPrecision) {
  const Mesh mesh = octahedron();
  twosq::write_mesh(dir_ / "mesh.ply", mesh, {.binary = false});
  EXPECT_TRUE(read_file(dir_ / "mesh.ply").starts_with("ply\nformat ascii 1.0\n"));
  const Mesh read = twosq::read_mesh(dir_ / "mesh.ply");
  EXPECT_EQ(read.triangles, mesh.triangles);
  ASSERT_TRUE(read.has_normals() && read.has_colours() && read.has_uvs());
  for (int i = 0; i < 6; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(read.vertices(i, k), as_float(mesh.vertices(i, k)));  // 9 digits identify a float
      EXPECT_EQ(read.normals(i, k), as_float(mesh.normals(i, k)));
      EXPECT_NEAR(read.colours(i, k), mesh.colours(i, k), 0.5 / 255 + 1e-7);
    }
    for (int k = 0; k < 2; ++k) EXPECT_EQ(read.uvs(i, k), as_float(mesh.uvs(i, k)));
  }
}

TEST_F(MeshIoTest, ObjRoundTripsWithNormalsColoursAndUvs) {
  const Mesh mesh = octahedron();
  twosq::write_mesh(dir_ / "mesh.obj", mesh);
  const std::string text = read_file(dir_ / "mesh.obj");
  EXPECT_NE(text.find("\nvt 0.1 0.9\n"), std::string::npos);
  EXPECT_NE(text.find("\nf 1/1/1 3/3/3 5/5/5\n"), std::string::npos);
  EXPECT_EQ(text.find("mtllib"), std::string::npos);  // no texture
  const Mesh read = twosq::read_mesh(dir_ / "mesh.obj");
  EXPECT_EQ(read.triangles, mesh.triangles);
  ASSERT_TRUE(read.has_normals() && read.has_colours() && read.has_uvs());
  // OpenMesh parses OBJ numbers into floats.
  EXPECT_TRUE(read.vertices.isApprox(mesh.vertices, 1e-7));
  EXPECT_TRUE(read.normals.isApprox(mesh.normals, 1e-7));
  EXPECT_TRUE(read.colours.isApprox(mesh.colours, 1e-7));
  EXPECT_TRUE(read.uvs.isApprox(mesh.uvs, 1e-7));
}

TEST_F(MeshIoTest, ObjWithTextureWritesMaterialAndPng) {
  Mesh mesh = octahedron();
  mesh.texture = {2, 2, 3, {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30}};
  twosq::write_mesh(dir_ / "textured.obj", mesh);
  EXPECT_NE(read_file(dir_ / "textured.obj").find("mtllib textured.mtl\n"), std::string::npos);
  EXPECT_NE(read_file(dir_ / "textured.mtl").find("map_Kd textured_texture.png\n"), std::string::npos);
  int width = 0, height = 0, channels = 0;
  unsigned char* pixels = stbi_load((dir_ / "textured_texture.png").c_str(), &width, &height, &channels, 0);
  ASSERT_NE(pixels, nullptr);
  EXPECT_EQ(std::vector<std::uint8_t>(pixels, pixels + 12), mesh.texture.pixels);
  EXPECT_EQ(width, 2);
  EXPECT_EQ(height, 2);
  EXPECT_EQ(channels, 3);
  stbi_image_free(pixels);
  EXPECT_EQ(twosq::read_mesh(dir_ / "textured.obj").num_triangles(), 8);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 3);  // no temporary files left
}

TEST_F(MeshIoTest, WriteOptionsLeaveOutAttributes) {
  const twosq::MeshWriteOptions bare{.normals = false, .colours = false, .uvs = false};
  for (const char* name : {"bare.ply", "bare.obj"}) {
    twosq::write_mesh(dir_ / name, octahedron(), bare);
    const Mesh read = twosq::read_mesh(dir_ / name);
    EXPECT_EQ(read.num_triangles(), 8) << name;
    EXPECT_FALSE(read.has_normals() || read.has_colours() || read.has_uvs()) << name;
  }
}

TEST_F(MeshIoTest, ExtensionsAreCaseInsensitive) {
  twosq::write_mesh(dir_ / "UPPER.PLY", octahedron());
  twosq::write_mesh(dir_ / "UPPER.OBJ", octahedron());
  EXPECT_EQ(twosq::read_mesh(dir_ / "UPPER.PLY").num_triangles(), 8);
  EXPECT_EQ(twosq::read_mesh(dir_ / "UPPER.OBJ").num_triangles(), 8);
  EXPECT_EQ(twosq::read_mesh(file("shape.Off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")).num_triangles(), 1);
  EXPECT_EQ(twosq::readable_mesh_extensions(), (std::vector<std::string>{"obj", "ply", "off", "stl", "gltf", "glb"}));
}

// ---- hand-written files --------------------------------------------------------------------------------

TEST_F(MeshIoTest, ObjPolygonsAreFanTriangulated) {
  const Mesh mesh = twosq::read_mesh(file("polygons.obj",
                                          "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\nv 0 0 1\n"
                                          "f 1 2 3 4\n"     // quad: 2 triangles
                                          "f 1 2 3 5 4\n"   // pentagon: 3
                                          "f 1 2 6 4\n"));  // quad: 2
  EXPECT_EQ(mesh.num_vertices(), 6);
  ASSERT_EQ(mesh.num_triangles(), 7);
  EXPECT_EQ(mesh.triangles.row(0), (Eigen::RowVector3i(0, 1, 2)));
  EXPECT_EQ(mesh.triangles.row(1), (Eigen::RowVector3i(0, 2, 3)));
  EXPECT_EQ(mesh.triangles.row(4), (Eigen::RowVector3i(0, 4, 3)));
  EXPECT_FALSE(mesh.has_normals() || mesh.has_colours() || mesh.has_uvs());
}

TEST_F(MeshIoTest, ReadsOff) {
  const Mesh mesh =
      twosq::read_mesh(file("shape.off", "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n4 0 1 2 3\n3 0 1 4\n"));
  EXPECT_EQ(mesh.num_vertices(), 5);
  ASSERT_EQ(mesh.num_triangles(), 3);
  EXPECT_EQ(mesh.triangles.row(2), (Eigen::RowVector3i(0, 1, 4)));
  EXPECT_EQ(mesh.vertices.row(2), (Eigen::RowVector3d(1, 1, 0)));
}

TEST_F(MeshIoTest, ReadsAsciiStl) {
  const Mesh mesh = twosq::read_mesh(
      file("shape.stl",
           "solid shape\n"
           "facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n"
           "facet normal 0 -1 0\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 0 1\n endloop\nendfacet\n"
           "endsolid shape\n"));
  EXPECT_EQ(mesh.num_vertices(), 4);  // OpenMesh merges corners at the same position
  EXPECT_EQ(mesh.num_triangles(), 2);
}

/// A binary STL of `triangles` (3 corners each).
std::string binary_stl(const std::vector<std::array<float, 9>>& triangles) {
  std::string bytes(80, ' ');
  append(bytes, std::vector<std::uint32_t>{static_cast<std::uint32_t>(triangles.size())});
  for (const auto& corners : triangles) {
    append(bytes, std::vector<float>{0, 0, 0});  // facet normal
    append(bytes, std::vector<float>(corners.begin(), corners.end()));
    bytes.append(2, '\0');  // attribute byte count
  }
  return bytes;
}

TEST_F(MeshIoTest, ReadsBinaryStl) {
  const Mesh mesh =
      twosq::read_mesh(file("shape.stl", binary_stl({{0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 0, 0, 1, 0, 0, 0, 0, 2.5f}})));
  EXPECT_EQ(mesh.num_vertices(), 4);
  EXPECT_EQ(mesh.num_triangles(), 2);
  EXPECT_EQ(mesh.vertices.colwise().maxCoeff(), (Eigen::RowVector3d(1, 1, 2.5)));
}

TEST_F(MeshIoTest, ReadsPlyWithUcharColours) {
  const Mesh mesh = twosq::read_mesh(file("coloured.ply",
                                          "ply\nformat ascii 1.0\ncomment hand-written\n"
                                          "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                          "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                          "0 0 0 255 0 0\n1 0 0 0 51 0\n0 2 0 0 0 102\n3 0 1 2\n"));
  EXPECT_EQ(mesh.vertices.row(2), (Eigen::RowVector3d(0, 2, 0)));
  ASSERT_TRUE(mesh.has_colours());
  EXPECT_FALSE(mesh.has_normals() || mesh.has_uvs());
  EXPECT_NEAR(mesh.colours(0, 0), 1.0, 1e-7);
  EXPECT_NEAR(mesh.colours(1, 1), 0.2, 1e-7);
  EXPECT_NEAR(mesh.colours(2, 2), 0.4, 1e-7);
}

TEST_F(MeshIoTest, NonManifoldFacesAreKept) {
  const Mesh fin = twosq::read_mesh(file("fin.obj", non_manifold_obj));
  ASSERT_EQ(fin.num_triangles(), 3);
  EXPECT_EQ(fin.num_vertices(), 5);
  EXPECT_EQ(fin.triangles.row(2), (Eigen::RowVector3i(0, 1, 4)));
  for (const bool binary : {true, false}) {
    twosq::write_mesh(dir_ / "fin.ply", fin, {.binary = binary});
    const Mesh read = twosq::read_mesh(dir_ / "fin.ply");
    EXPECT_EQ(read.triangles, fin.triangles);
    EXPECT_EQ(read.vertices, fin.vertices);
  }
}

// ---- glTF / GLB -------------------------------------------------------------------------------------

/// One triangle with normals (1, 0, 0), UVs and ushort indices: positions at byte 0, normals at 36, UVs
/// at 72, indices at 96 (104 bytes with padding).
std::string triangle_buffer(const std::vector<std::uint16_t>& indices = {0, 1, 2}) {
  std::string bytes;
  append(bytes, std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0});
  append(bytes, std::vector<float>{1, 0, 0, 1, 0, 0, 1, 0, 0});
  append(bytes, std::vector<float>{0, 0, 1, 0, 0.25f, 0.75f});
  append(bytes, indices);
  bytes.resize(104, '\0');
  return bytes;
}

const std::string triangle_views =
    R"("bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 36},
                       {"buffer": 0, "byteOffset": 72, "byteLength": 24}, {"buffer": 0, "byteOffset": 96, "byteLength": 6}],
       "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                     {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
                     {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"},
                     {"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"}],)";

/// The triangle under a node translated by (10, 0, 0) whose child rotates it by 90° about z; `material`
/// goes into the primitive, `extra` (ending with a comma) into the top level.
std::string transformed_triangle(const std::string& buffers, const std::string& material = "",
                                 const std::string& extra = "") {
  return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
             "nodes": [{"translation": [10, 0, 0], "children": [1]},
                       {"mesh": 0, "rotation": [0, 0, 0.7071067811865476, 0.7071067811865476]}],
             "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3)" +
         material + "}]}]," + triangle_views + extra + buffers + "}";
}

std::string embedded_buffer(const std::string& bytes) {
  return R"("buffers": [{"byteLength": )" + std::to_string(bytes.size()) +
         R"(, "uri": "data:application/octet-stream;base64,)" + base64(bytes) + R"("}])";
}

std::string glb(std::string json, std::string bin) {
  json.resize((json.size() + 3) / 4 * 4, ' ');
  bin.resize((bin.size() + 3) / 4 * 4, '\0');
  std::string bytes = "glTF";
  append(bytes, std::vector<std::uint32_t>{2, static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + bin.size()),
                                           static_cast<std::uint32_t>(json.size()), 0x4E4F534A});
  bytes += json;
  append(bytes, std::vector<std::uint32_t>{static_cast<std::uint32_t>(bin.size()), 0x004E4942});
  return bytes + bin;
}

void expect_transformed_triangle(const Mesh& mesh) {
  ASSERT_EQ(mesh.num_vertices(), 3);
  ASSERT_EQ(mesh.num_triangles(), 1);
  EXPECT_EQ(mesh.triangles.row(0), (Eigen::RowVector3i(0, 1, 2)));
  twosq::Points positions(3, 3);
  positions << 10, 0, 0, 10, 1, 0, 9, 0, 0;  // rotated, then translated
  EXPECT_LT((mesh.vertices - positions).cwiseAbs().maxCoeff(), 1e-12);
  ASSERT_TRUE(mesh.has_normals());
  for (int i = 0; i < 3; ++i) EXPECT_LT((mesh.normals.row(i) - Eigen::RowVector3d(0, 1, 0)).norm(), 1e-12);
  ASSERT_TRUE(mesh.has_uvs());
  twosq::UVs uvs(3, 2);
  uvs << 0, 1, 1, 1, 0.25, 0.25;  // v flipped to the bottom-left origin
  EXPECT_EQ(mesh.uvs, uvs);
}

TEST_F(MeshIoTest, GltfAppliesNodeTransformsAndReadsTheBaseColourTexture) {
  const std::vector<std::uint8_t> pixels = {255, 0, 0, 0, 0, 255};
  const std::string texture = R"("materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
      "textures": [{"source": 0}], "images": [{"uri": "data:image/png;base64,)" +
                              base64(png(2, 1, 3, pixels)) + R"("}],)";
  const Mesh mesh = twosq::read_mesh(
      file("triangle.gltf", transformed_triangle(embedded_buffer(triangle_buffer()), R"(, "material": 0)", texture)));
  expect_transformed_triangle(mesh);
  EXPECT_EQ(mesh.name, "triangle.gltf");
  EXPECT_EQ(mesh.texture.width, 2);
  EXPECT_EQ(mesh.texture.height, 1);
  EXPECT_EQ(mesh.texture.channels, 4);  // tinygltf decodes to RGBA
  EXPECT_EQ(mesh.texture.pixels, (std::vector<std::uint8_t>{255, 0, 0, 255, 0, 0, 255, 255}));
}

TEST_F(MeshIoTest, GlbAppliesNodeTransforms) {
  const std::string json = transformed_triangle(R"("buffers": [{"byteLength": 104}])");
  const Mesh mesh = twosq::read_mesh(file("triangle.GLB", glb(json, triangle_buffer())));
  expect_transformed_triangle(mesh);
  EXPECT_TRUE(mesh.texture.empty());
}

TEST_F(MeshIoTest, GltfPrimitivesAreMergedAndAttributesKeptOnlyIfAllHaveThem) {
  // No scene: every mesh, untransformed. Primitive 0 is indexed (ubyte indices at byte 36) and has normals;
  // primitive 1 is not indexed and has none, so the merged mesh has no normals. Lines are skipped.
  std::string bytes;
  append(bytes, std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0});
  append(bytes, std::vector<std::uint8_t>{2, 1, 0, 0});
  append(bytes, std::vector<float>{0, 0, 1, 0, 0, 1, 0, 0, 1});
  const std::string json = R"({"asset": {"version": "2.0"},
      "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 2}, "indices": 1},
                                 {"attributes": {"POSITION": 0}, "mode": 1}]},
                 {"primitives": [{"attributes": {"POSITION": 0}}]}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 3},
                      {"buffer": 0, "byteOffset": 40, "byteLength": 36}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5121, "count": 3, "type": "SCALAR"},
                    {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC3"}],)" +
                           embedded_buffer(bytes) + "}";
  const Mesh mesh = twosq::read_mesh(file("two.gltf", json));
  ASSERT_EQ(mesh.num_vertices(), 6);
  ASSERT_EQ(mesh.num_triangles(), 2);
  EXPECT_EQ(mesh.triangles.row(0), (Eigen::RowVector3i(2, 1, 0)));
  EXPECT_EQ(mesh.triangles.row(1), (Eigen::RowVector3i(3, 4, 5)));
  EXPECT_EQ(mesh.vertices.row(4), (Eigen::RowVector3d(1, 0, 0)));
  EXPECT_FALSE(mesh.has_normals() || mesh.has_uvs());
}

// ---- read errors -------------------------------------------------------------------------------------

TEST_F(MeshIoTest, MissingFile) {
  const fs::path path = dir_ / "missing.ply";
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }), path.string() + ": no such file");
}

TEST_F(MeshIoTest, Directory) {
  fs::create_directory(dir_ / "meshes.obj");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(dir_ / "meshes.obj"); }),
            (dir_ / "meshes.obj").string() + ": is a directory, not a mesh file");
}

TEST_F(MeshIoTest, UnknownExtension) {
  const fs::path path = file("mesh.XYZ", "v 0 0 0\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": unsupported mesh extension \".XYZ\" (accepted: obj, ply, off, stl, gltf, glb)");
}

TEST_F(MeshIoTest, NoExtension) {
  const fs::path path = file("mesh", "v 0 0 0\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": no mesh extension (accepted: obj, ply, off, stl, gltf, glb)");
}

TEST_F(MeshIoTest, UnparsablePly) {
  const fs::path path = file("garbage.ply", "this is not a mesh\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": malformed PLY header: line 1: expected 'ply'");
}

TEST_F(MeshIoTest, UnparsableOff) {
  const fs::path path = file("garbage.off", "this is not a mesh\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }), path.string() + ": not a valid OFF file");
}

TEST_F(MeshIoTest, UnparsableGltf) {
  const fs::path path = file("garbage.gltf", "this is not a mesh\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() +
                ": not a valid glTF file (tinygltf: [json.exception.parse_error.101] parse error at line 1, "
                "column 2: syntax error while parsing value - invalid literal; last read: 'th')");
}

TEST_F(MeshIoTest, TruncatedGlb) {
  const std::string bytes = glb(transformed_triangle(R"("buffers": [{"byteLength": 104}])"), triangle_buffer());
  const fs::path path = file("cut.glb", bytes.substr(0, bytes.size() / 2));
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": not a valid GLB file (tinygltf: Invalid glTF binary.)");
}

TEST_F(MeshIoTest, BinaryPlyDataCutInHalf) {
  twosq::write_mesh(dir_ / "whole.ply", octahedron());
  const std::string bytes = read_file(dir_ / "whole.ply");
  const std::size_t data = bytes.find("end_header\n") + 11;
  const fs::path path = file("half.ply", bytes.substr(0, data + (bytes.size() - data) / 2));
  EXPECT_EQ(
      input_error([&] { twosq::read_mesh(path); }),
      path.string() + ": truncated PLY file: the data ends before the 6 vertices and 8 faces its header announces");
}

TEST_F(MeshIoTest, PlyCutInItsHeader) {
  // OpenMesh's header parser alone would loop forever here.
  twosq::write_mesh(dir_ / "whole.ply", octahedron());
  const std::string bytes = read_file(dir_ / "whole.ply");
  const fs::path path = file("cut.ply", bytes.substr(0, bytes.find("end_header") - 20));
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": truncated PLY file: it ends inside its header");
}

TEST_F(MeshIoTest, PlyPropertyBeforeAnyElement) {
  const fs::path path = file("bad.ply", "ply\nformat ascii 1.0\nproperty float x\nelement vertex 1\nend_header\n0\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": malformed PLY header: line 3: a property comes before any element");
}

TEST_F(MeshIoTest, AsciiPlyCutInTheLastFace) {
  twosq::write_mesh(dir_ / "whole.ply", octahedron(), {.binary = false});
  const std::string text = read_file(dir_ / "whole.ply");
  const fs::path path = file("cut.ply", text.substr(0, text.size() - 3));  // "3 0 3 5\n" → "3 0 3"
  EXPECT_EQ(
      input_error([&] { twosq::read_mesh(path); }),
      path.string() + ": truncated PLY file: the data ends before the 6 vertices and 8 faces its header announces");
}

TEST_F(MeshIoTest, MalformedPlyValue) {
  const fs::path path =
      file("bad.ply",
           "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
           "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": malformed PLY file: a value cannot be parsed");
}

TEST_F(MeshIoTest, TruncatedOff) {
  // OpenMesh's OFF reader would go on past the end for as many faces as the header announces.
  const fs::path path = file("cut.off", "OFF\n4 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() +
                ": truncated OFF file: the data ends before the 4 vertices and 4000000000 faces its header announces");
}

TEST_F(MeshIoTest, TruncatedBinaryStl) {
  const std::string bytes = binary_stl({{0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 0, 0, 1, 0, 0, 0, 0, 1}});
  const fs::path path = file("cut.stl", bytes.substr(0, 150));
  EXPECT_EQ(
      input_error([&] { twosq::read_mesh(path); }),
      path.string() + ": truncated STL file: its header announces 2 triangles (184 bytes), but the file has 150 bytes");
}

TEST_F(MeshIoTest, NoVertices) {
  const fs::path path = file("empty.obj", "# nothing\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }), path.string() + ": contains no vertices");
}

TEST_F(MeshIoTest, NoFaces) {
  const fs::path path = file("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }), path.string() + ": contains no faces");
}

TEST_F(MeshIoTest, GltfWithOnlyPointPrimitivesHasNoVertices) {
  const std::string json =
      R"({"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 0}]}],
      "bufferViews": [{"buffer": 0, "byteLength": 36}], "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],)" +
      embedded_buffer(std::string(36, '\0')) + "}";
  const fs::path path = file("points.gltf", json);
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }), path.string() + ": contains no vertices");
}

TEST_F(MeshIoTest, PlyFaceIndexOutOfRange) {
  const fs::path path =
      file("bad.ply",
           "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
           "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 3\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": face 1 refers to vertex 3 (counting from 0), but the file has 3 vertices");
}

TEST_F(MeshIoTest, ObjFaceIndexOutOfRange) {
  const fs::path path = file("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 8\n");
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() + ": face 1 refers to vertex 7 (counting from 0), but the file has 3 vertices");
}

TEST_F(MeshIoTest, GltfFaceIndexOutOfRange) {
  const fs::path path = file("bad.gltf", transformed_triangle(embedded_buffer(triangle_buffer({0, 1, 7}))));
  EXPECT_EQ(input_error([&] { twosq::read_mesh(path); }),
            path.string() +
                ": mesh 0 primitive 0: face 0 refers to vertex 7 (counting from 0), but the primitive has 3 vertices");
}

TEST_F(MeshIoTest, GltfAccessorPastTheEndOfItsBuffer) {
  std::string json = transformed_triangle(embedded_buffer(triangle_buffer()));
  json.replace(json.find(R"("count": 3, "type": "VEC3")"), 9, R"("count": 4)");
  const fs::path path = file("bad.gltf", json);
  EXPECT_EQ(
      input_error([&] { twosq::read_mesh(path); }),
      path.string() + ": invalid glTF: mesh 0 primitive 0 POSITION (accessor 0) reads past the end of its buffer");
}

// ---- write errors ------------------------------------------------------------------------------------

TEST_F(MeshIoTest, WriteUnsupportedExtension) {
  const fs::path path = dir_ / "mesh.stl";
  EXPECT_EQ(input_error([&] { twosq::write_mesh(path, octahedron()); }),
            path.string() + ": unsupported mesh extension \".stl\" for writing (accepted: obj, ply)");
  EXPECT_FALSE(fs::exists(path));
}

TEST_F(MeshIoTest, WriteFaceIndexOutOfRange) {
  Mesh mesh = octahedron();
  mesh.triangles(3, 1) = 6;
  const fs::path path = dir_ / "mesh.ply";
  EXPECT_EQ(input_error([&] { twosq::write_mesh(path, mesh); }),
            path.string() + ": cannot write: face 3 refers to vertex 6 (counting from 0), but the mesh has 6 vertices");
}

TEST_F(MeshIoTest, WriteAttributeOfTheWrongSize) {
  Mesh mesh = octahedron();
  mesh.normals.conservativeResize(2, 3);
  const fs::path path = dir_ / "mesh.obj";
  EXPECT_EQ(input_error([&] { twosq::write_mesh(path, mesh); }),
            path.string() + ": cannot write: 2 normals for 6 vertices");
}

TEST_F(MeshIoTest, WriteInconsistentTexture) {
  Mesh mesh = octahedron();
  mesh.texture = {2, 2, 3, {1, 2, 3, 4, 5}};
  const fs::path path = dir_ / "mesh.obj";
  EXPECT_EQ(input_error([&] { twosq::write_mesh(path, mesh); }),
            path.string() + ": cannot write: the texture is 2x2x3 but holds 5 bytes");
  EXPECT_TRUE(fs::is_empty(dir_));
}

}  // namespace

// Mesh files. OBJ/PLY/OFF/STL are read through OpenMesh's reader modules into a raw triangle soup (a
// BaseImporter subclass instead of a halfedge mesh, which would drop non-manifold faces); PLY is written
// through OpenMesh's PLY writer from a BaseExporter over the Mesh; OBJ is written by hand (see write_obj);
// glTF/GLB are read with tinygltf, whose implementation (with stb_image) Debian ships in libtinygltf.
//
// Precision: OpenMesh's readers parse every coordinate into a float (Vec3f), whatever the file holds, so
// meshes read from OBJ/PLY/OFF/STL carry float32 positions, normals and UVs. PLY is accordingly written
// with float32 properties (binary) or `precision` significant digits of those floats (ascii); colours go
// through PLY as uchar, i.e. they round-trip to the nearest 1/255. MeshWriteOptions::precision is clamped
// to 1…17 significant digits.
#include "twosq/mesh_io.hpp"

#include <stb/stb_image_write.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/reader/OFFReader.hh>
#include <OpenMesh/Core/IO/reader/PLYReader.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <system_error>

#include "twosq/error.hpp"
#include "twosq/io.hpp"

namespace twosq {
namespace {

namespace fs = std::filesystem;
namespace omio = OpenMesh::IO;
using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::VertexHandle;
using StatusInfo = OpenMesh::Attributes::StatusInfo;

const std::vector<std::string> writable_extensions = {"ply", "obj"};

// ---- small helpers ----------------------------------------------------------------------------------

std::string lowercase_extension(const fs::path& path) {
  std::string extension = path.extension().string();
  if (!extension.empty()) extension.erase(0, 1);  // the dot
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

std::string join(const std::vector<std::string>& items, const std::string& separator) {
  std::string joined;
  for (const auto& item : items) joined += (joined.empty() ? "" : separator) + item;
  return joined;
}

/// A library's (possibly multi-line) diagnostics as one line: trimmed non-empty lines joined by "; ".
std::string one_line(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    lines.push_back(line.substr(first, line.find_last_not_of(" \t\r") - first + 1));
  }
  return join(lines, "; ");
}

[[noreturn]] void fail(const fs::path& path, const std::string& message) {
  throw InputError(path.string() + ": " + message);
}

/// "unsupported mesh extension ".xyz" (accepted: a, b)", or "no mesh extension (...)" for none.
[[noreturn]] void fail_extension(const fs::path& path, const std::string& purpose,
                                 const std::vector<std::string>& accepted) {
  const std::string extension = path.extension().string();
  fail(path,
       (extension.empty() ? std::string("no mesh extension") : "unsupported mesh extension \"" + extension + "\"") +
           purpose + " (accepted: " + join(accepted, ", ") + ")");
}

/// The format's usual spelling for messages: "PLY", "glTF", ...
std::string format_name(const std::string& extension) {
  if (extension == "gltf") return "glTF";
  std::string name = extension;
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return name;
}

std::string face_error(Index face, long long vertex, Index vertex_count, const std::string& owner) {
  return "face " + std::to_string(face) + " refers to vertex " + std::to_string(vertex) + " (counting from 0), but " +
         owner + " has " + std::to_string(vertex_count) + " vertices";
}

/// Throws unless the mesh has vertices and faces (the last check every reader makes).
Mesh finish(const fs::path& path, Mesh mesh) {
  if (mesh.num_vertices() == 0) fail(path, "contains no vertices");
  if (mesh.num_triangles() == 0) fail(path, "contains no faces");
  mesh.name = path.filename().string();
  return mesh;
}

// ---- OpenMesh: reading --------------------------------------------------------------------------------

/// Serialises OpenMesh I/O (IOManager's reader and writer singletons keep per-call state) and, while it
/// lives, takes OpenMesh's log streams off the console: omerr() writes into a buffer that error messages
/// quote (its stream buffer is swapped; connecting and disconnecting targets instead would leak, as
/// OpenMesh's multiplexer never deletes a disconnected target), omlog() and omout() are disabled.
class OpenMeshSession {
 public:
  OpenMeshSession() : lock_(mutex()), console_(omerr().rdbuf(messages_.rdbuf())) {
    for (std::size_t s = 0; s < quiet_.size(); ++s) {
      enabled_[s] = quiet_[s]->is_enabled();
      quiet_[s]->disable();
    }
  }
  ~OpenMeshSession() {
    omerr().rdbuf(console_);
    for (std::size_t s = 0; s < quiet_.size(); ++s)
      if (enabled_[s]) quiet_[s]->enable();
  }
  OpenMeshSession(const OpenMeshSession&) = delete;
  OpenMeshSession& operator=(const OpenMeshSession&) = delete;

  /// What OpenMesh reported on omerr() so far, as one line.
  std::string messages() const { return one_line(messages_.str()); }

 private:
  static std::mutex& mutex() {
    static std::mutex instance;
    return instance;
  }

  std::lock_guard<std::mutex> lock_;
  std::ostringstream messages_;  // before console_: the constructor hands its buffer to omerr()
  std::streambuf* const console_;
  const std::array<OpenMesh::mostream*, 2> quiet_{&omlog(), &omout()};
  std::array<bool, 2> enabled_{};
};

/// A per-vertex attribute as a reader fills it: values plus which vertices received one.
template <int D>
struct VertexAttribute {
  std::vector<std::array<double, D>> values;
  std::vector<bool> given;
  std::size_t given_count = 0;

  void add_vertex() {
    values.push_back({});
    given.push_back(false);
  }
  void set(std::size_t vertex, const std::array<double, D>& value) {
    if (!given[vertex]) ++given_count;
    given[vertex] = true;
    values[vertex] = value;
  }
  bool complete() const { return given_count == values.size(); }
};

/// Collects what an OpenMesh reader delivers as a raw soup: vertices with their normals, UVs and colours,
/// and polygons fan-triangulated into triangles, each kept as given (duplicates and non-manifold
/// configurations included). Face, edge, halfedge and status data have no place in a Mesh and are ignored.
class SoupImporter final : public omio::BaseImporter {
 public:
  std::vector<std::array<double, 3>> points;
  VertexAttribute<3> normals, colours;
  VertexAttribute<2> uvs;
  std::vector<std::array<std::int32_t, 3>> triangles;
  std::size_t polygons = 0;  ///< faces the reader delivered, valid or not, before triangulation
  /// Element counts a reader announced up front (PLY and OFF headers, through reserve()).
  std::optional<std::size_t> announced_vertices, announced_faces;
  /// The first face that refers to a vertex that does not exist.
  struct BadFace {
    std::size_t face;
    long long vertex;
  };
  std::optional<BadFace> bad_face;

  VertexHandle add_vertex(const OpenMesh::Vec3f& point) override { return add_vertex(OpenMesh::Vec3d(point)); }
  VertexHandle add_vertex(const OpenMesh::Vec3d& point) override {
    points.push_back({point[0], point[1], point[2]});
    normals.add_vertex();
    colours.add_vertex();
    uvs.add_vertex();
    return VertexHandle(static_cast<int>(points.size() - 1));
  }
  VertexHandle add_vertex() override { return add_vertex(OpenMesh::Vec3d(0, 0, 0)); }
  void set_point(VertexHandle vertex, const OpenMesh::Vec3f& point) override {
    if (valid(vertex)) points[vertex.idx()] = {point[0], point[1], point[2]};
  }

  FaceHandle add_face(const VHandles& vertices) override {
    const std::size_t face = polygons++;
    for (const auto vertex : vertices)
      if (!valid(vertex)) {
        if (!bad_face) bad_face = BadFace{face, vertex.idx()};
        return FaceHandle();
      }
    if (vertices.size() < 3) return FaceHandle();  // a point or an edge: no triangle
    for (std::size_t k = 1; k + 1 < vertices.size(); ++k)
      triangles.push_back({vertices[0].idx(), vertices[k].idx(), vertices[k + 1].idx()});
    return FaceHandle(static_cast<int>(face));
  }

  void set_normal(VertexHandle vertex, const OpenMesh::Vec3f& normal) override {
    set_normal(vertex, OpenMesh::Vec3d(normal));
  }
  void set_normal(VertexHandle vertex, const OpenMesh::Vec3d& normal) override {
    if (valid(vertex)) normals.set(vertex.idx(), {normal[0], normal[1], normal[2]});
  }
  void set_color(VertexHandle vertex, const OpenMesh::Vec3uc& colour) override {
    set_color(vertex, OpenMesh::Vec3f(colour[0], colour[1], colour[2]) / 255.0f);
  }
  void set_color(VertexHandle vertex, const OpenMesh::Vec4uc& colour) override {
    set_color(vertex, OpenMesh::Vec3f(colour[0], colour[1], colour[2]) / 255.0f);
  }
  void set_color(VertexHandle vertex, const OpenMesh::Vec4f& colour) override {
    set_color(vertex, OpenMesh::Vec3f(colour[0], colour[1], colour[2]));
  }
  void set_color(VertexHandle vertex, const OpenMesh::Vec3f& colour) override {
    if (valid(vertex)) colours.set(vertex.idx(), {colour[0], colour[1], colour[2]});
  }
  void set_texcoord(VertexHandle vertex, const OpenMesh::Vec2f& uv) override {
    if (valid(vertex)) uvs.set(vertex.idx(), {uv[0], uv[1]});
  }
  /// 3D texture coordinates come after the 2D ones (u, v) of the same vertex: nothing to add.
  void set_texcoord(VertexHandle, const OpenMesh::Vec3f&) override {}

  void reserve(unsigned int vertices, unsigned int, unsigned int faces) override {
    announced_vertices = vertices;
    announced_faces = faces;
  }
  std::size_t n_vertices() const override { return points.size(); }
  std::size_t n_faces() const override { return polygons; }
  std::size_t n_edges() const override { return 0; }

  // Halfedge-level construction (used by the OM format only), face/edge/halfedge data and status flags.
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_status(VertexHandle, const StatusInfo&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(HalfedgeHandle, const StatusInfo&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(EdgeHandle, const StatusInfo&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(FaceHandle, const StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

 private:
  bool valid(VertexHandle vertex) const {
    return vertex.idx() >= 0 && static_cast<std::size_t>(vertex.idx()) < points.size();
  }
};

template <int D, typename Matrix>
Matrix to_matrix(const std::vector<std::array<double, D>>& rows) {
  Matrix matrix(static_cast<Index>(rows.size()), D);
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < D; ++k) matrix(static_cast<Index>(i), k) = rows[i][k];
  return matrix;
}

/// OpenMesh takes an STL file for binary only if its size is exactly 84 + 50 × the triangle count in its
/// header, and parses anything else as ascii, which turns a cut-off binary file into an empty mesh. So a
/// file that does not start like an ascii one ("solid") and is shorter than its header says is reported.
void check_binary_stl_size(const fs::path& path, std::istream& in) {
  std::array<char, 84> header{};
  in.read(header.data(), header.size());
  const std::string start(header.data(), static_cast<std::size_t>(in.gcount()));
  const auto first = start.find_first_not_of(" \t\r\n");
  in.clear();
  in.seekg(0);
  if (start.size() < header.size() || (first != std::string::npos && start.compare(first, 5, "solid") == 0)) return;
  std::uint32_t triangles;
  std::memcpy(&triangles, header.data() + 80, 4);  // little-endian, as is the host
  const std::uintmax_t expected = 84 + 50 * std::uintmax_t{triangles}, size = fs::file_size(path);
  if (size < expected)
    fail(path, "truncated STL file: its header announces " + std::to_string(triangles) + " triangles (" +
                   std::to_string(expected) + " bytes), but the file has " + std::to_string(size) + " bytes");
}

/// OpenMesh's PLY header parser indexes the last element for each property line: one before any element
/// line would make it write out of bounds.
void check_ply_properties_follow_an_element(const fs::path& path, std::istream& in) {
  bool element_seen = false;
  for (std::string line, keyword; std::getline(in, line);) {
    std::istringstream words(line);
    if (!(words >> keyword)) continue;
    if (keyword == "end_header") break;
    if (keyword == "element") element_seen = true;
    if (keyword == "property" && !element_seen) fail(path, "malformed PLY file: a property comes before any element");
  }
  in.clear();
  in.seekg(0);
}

/// Reads OBJ, PLY, OFF or STL. PLY and OFF are parsed from a stream we own that throws on a failed read:
/// their readers do not check their reads and would go on with default values, for as many elements as
/// the header announces (the OFF reader even past the end of the file, the PLY header parser forever
/// when its end is missing). So a short or malformed file stops at the first value that cannot be read,
/// and is also recognised from the element counts the header announced. OFF's stream reader relies on a
/// header check by file name first. OBJ and STL are read by file name through IOManager: the OBJ reader
/// looks for material files next to the file, and the STL reader tells binary from ascii by file size.
Mesh read_openmesh(const fs::path& path, const std::string& extension) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open the file (" + std::string(std::strerror(errno)) + ")");
  const std::string format = format_name(extension);
  if (extension == "stl") check_binary_stl_size(path, in);
  if (extension == "ply") check_ply_properties_follow_an_element(path, in);

  const bool from_stream = extension == "ply" || extension == "off";
  SoupImporter soup;
  omio::Options options = omio::Options::VertexNormal | omio::Options::VertexColor | omio::Options::VertexTexCoord;
  bool ok = false, read_failed = false;
  std::string messages;
  {
    OpenMeshSession session;
    try {
      if (from_stream) in.exceptions(std::ios::failbit | std::ios::badbit);
      if (extension == "ply")
        ok = omio::PLYReader().read(in, soup, options);
      else if (extension == "off")
        ok = omio::OFFReader().can_u_read(path.string()) && omio::OFFReader().read(in, soup, options);
      else
        ok = omio::IOManager().read(path.string(), soup, options);
    } catch (const std::ios_base::failure&) {
      read_failed = true;
    }
    messages = session.messages();
  }

  // Only the PLY and OFF readers announce (through reserve()) what their header promises.
  const bool announced = from_stream && soup.announced_vertices && soup.announced_faces;
  const bool complete =
      announced && soup.points.size() >= *soup.announced_vertices && soup.polygons >= *soup.announced_faces;
  if (read_failed && complete) {
    ok = true;  // only optional data after the last face was missing (e.g. a colour-less last line)
  } else if (read_failed && !in.eof()) {
    fail(path, "malformed " + format + " file: a value cannot be parsed");
  } else if (read_failed || (announced && !complete)) {
    if (!announced) fail(path, "truncated " + format + " file: it ends inside its header");
    fail(path, "truncated " + format + " file: the data ends before the " + std::to_string(*soup.announced_vertices) +
                   " vertices and " + std::to_string(*soup.announced_faces) + " faces its header announces");
  }
  if (!ok) fail(path, "not a valid " + format + " file" + (messages.empty() ? "" : " (OpenMesh: " + messages + ")"));
  if (soup.bad_face)
    fail(path, face_error(static_cast<Index>(soup.bad_face->face), soup.bad_face->vertex,
                          static_cast<Index>(soup.points.size()), "the file"));

  Mesh mesh;
  mesh.vertices = to_matrix<3, Points>(soup.points);
  mesh.triangles.resize(static_cast<Index>(soup.triangles.size()), 3);
  for (std::size_t f = 0; f < soup.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) mesh.triangles(static_cast<Index>(f), k) = soup.triangles[f][k];
  // Attributes count only if the reader says the file has them and every vertex got one.
  if (options.vertex_has_normal() && soup.normals.complete()) mesh.normals = to_matrix<3, Points>(soup.normals.values);
  if (options.vertex_has_color() && soup.colours.complete()) mesh.colours = to_matrix<3, Points>(soup.colours.values);
  if (options.vertex_has_texcoord() && soup.uvs.complete()) mesh.uvs = to_matrix<2, UVs>(soup.uvs.values);
  return finish(path, std::move(mesh));
}

// ---- glTF / GLB ---------------------------------------------------------------------------------------

/// One glTF component at `data` as a double; normalised integers map to [0, 1] or [-1, 1].
double component_value(const unsigned char* data, int component_type, bool normalized) {
  const auto load = [data](auto value) {
    std::memcpy(&value, data, sizeof value);
    return value;
  };
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const double v = load(std::int8_t{});
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      const double v = load(std::uint8_t{});
      return normalized ? v / 255.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      const double v = load(std::int16_t{});
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      const double v = load(std::uint16_t{});
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT:
      return load(std::int32_t{});
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      return load(std::uint32_t{});
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return load(float{});
    default:
      return load(double{});  // TINYGLTF_COMPONENT_TYPE_DOUBLE; others are rejected before
  }
}

/// The local transform of a node: its matrix, or translation × rotation × scale.
Eigen::Matrix4d local_transform(const tinygltf::Node& node) {
  if (node.matrix.size() == 16) return Eigen::Map<const Eigen::Matrix4d>(node.matrix.data());  // column-major
  Eigen::Affine3d transform = Eigen::Affine3d::Identity();
  if (node.translation.size() == 3)
    transform.translate(Eigen::Vector3d(node.translation[0], node.translation[1], node.translation[2]));
  if (node.rotation.size() == 4)  // glTF stores x, y, z, w
    transform.rotate(
        Eigen::Quaterniond(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]).normalized());
  if (node.scale.size() == 3) transform.scale(Eigen::Vector3d(node.scale[0], node.scale[1], node.scale[2]));
  return transform.matrix();
}

/// Merges the triangle primitives of a glTF model (the default scene's nodes with their world transforms,
/// or every mesh untransformed when the file has no scene) into one Mesh.
class GltfReader {
 public:
  GltfReader(const fs::path& path, const tinygltf::Model& model) : path_(path), model_(model) {}

  Mesh read() {
    if (model_.scenes.empty()) {
      for (std::size_t m = 0; m < model_.meshes.size(); ++m) add_mesh(static_cast<int>(m), Eigen::Matrix4d::Identity());
    } else {
      const int scene = model_.defaultScene >= 0 ? model_.defaultScene : 0;
      if (static_cast<std::size_t>(scene) >= model_.scenes.size())
        invalid("scene " + std::to_string(scene) + " does not exist");
      for (const int node : model_.scenes[scene].nodes) visit(node, Eigen::Matrix4d::Identity(), 0);
    }
    Mesh mesh;
    mesh.vertices = to_matrix<3, Points>(positions_);
    mesh.triangles.resize(static_cast<Index>(triangles_.size()), 3);
    for (std::size_t f = 0; f < triangles_.size(); ++f)
      for (int k = 0; k < 3; ++k) mesh.triangles(static_cast<Index>(f), k) = triangles_[f][k];
    if (all_normals_) mesh.normals = to_matrix<3, Points>(normals_);
    if (all_uvs_) mesh.uvs = to_matrix<2, UVs>(uvs_);
    mesh.texture = std::move(texture_);
    return mesh;
  }

 private:
  [[noreturn]] void invalid(const std::string& what) const { fail(path_, "invalid glTF: " + what); }

  template <typename T>
  const T& element(const std::vector<T>& items, int index, const std::string& kind) const {
    if (index < 0 || static_cast<std::size_t>(index) >= items.size())
      invalid(kind + " " + std::to_string(index) + " does not exist");
    return items[static_cast<std::size_t>(index)];
  }

  void visit(int index, const Eigen::Matrix4d& parent, std::size_t depth) {
    if (depth > model_.nodes.size()) invalid("the node hierarchy contains a cycle");
    const auto& node = element(model_.nodes, index, "node");
    const Eigen::Matrix4d world = parent * local_transform(node);
    if (node.mesh >= 0) add_mesh(node.mesh, world);
    for (const int child : node.children) visit(child, world, depth + 1);
  }

  void add_mesh(int index, const Eigen::Matrix4d& world) {
    const auto& mesh = element(model_.meshes, index, "mesh");
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p)
      add_primitive("mesh " + std::to_string(index) + " primitive " + std::to_string(p), mesh.primitives[p], world);
  }

  /// The accessor's elements as count × components doubles, checked against its buffer view's bounds.
  std::vector<double> read_accessor(int index, int type, const std::string& what, bool integers = false) const {
    const auto& accessor = element(model_.accessors, index, "accessor");
    const std::string name = what + " (accessor " + std::to_string(index) + ")";
    if (accessor.type != type) invalid(name + " has the wrong element type");
    if (accessor.sparse.isSparse) invalid(name + " is sparse, which is not supported");
    const int component_size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(accessor.componentType));
    if (component_size <= 0) invalid(name + " has an unknown component type");
    if (integers && (accessor.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT ||
                     accessor.componentType == TINYGLTF_COMPONENT_TYPE_DOUBLE))
      invalid(name + " does not hold integers");
    if (accessor.count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      invalid(name + " has too many elements");
    const auto components =
        static_cast<std::size_t>(tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(type)));
    if (accessor.bufferView < 0 || accessor.count == 0)
      return std::vector<double>(accessor.count * components, 0.0);  // no buffer view: all zeros (spec)

    const auto& view = element(model_.bufferViews, accessor.bufferView, "buffer view");
    const auto& buffer = element(model_.buffers, view.buffer, "buffer");
    const int stride = accessor.ByteStride(view);
    if (stride <= 0) invalid(name + " has an invalid byte stride");
    const std::size_t element_size = components * static_cast<std::size_t>(component_size);
    // The view within the buffer, then the first and the last element within the view (no overflow).
    if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset ||
        accessor.byteOffset > view.byteLength || element_size > view.byteLength - accessor.byteOffset ||
        accessor.count - 1 > (view.byteLength - accessor.byteOffset - element_size) / static_cast<std::size_t>(stride))
      invalid(name + " reads past the end of its buffer");

    std::vector<double> values(accessor.count * components);
    const unsigned char* first = buffer.data.data() + view.byteOffset + accessor.byteOffset;
    for (std::size_t i = 0; i < accessor.count; ++i)
      for (std::size_t c = 0; c < components; ++c)
        values[i * components + c] =
            component_value(first + i * static_cast<std::size_t>(stride) + c * static_cast<std::size_t>(component_size),
                            accessor.componentType, accessor.normalized);
    return values;
  }

  void add_primitive(const std::string& name, const tinygltf::Primitive& primitive, const Eigen::Matrix4d& world) {
    if (primitive.mode != TINYGLTF_MODE_TRIANGLES) return;  // points and lines: no faces
    const auto attribute = [&](const std::string& key, int type) -> std::optional<std::vector<double>> {
      const auto found = primitive.attributes.find(key);
      if (found == primitive.attributes.end()) return std::nullopt;
      return read_accessor(found->second, type, name + " " + key);
    };
    const auto positions = attribute("POSITION", TINYGLTF_TYPE_VEC3);
    if (!positions) invalid(name + " has no POSITION attribute");
    const std::size_t count = positions->size() / 3;
    const auto normals = attribute("NORMAL", TINYGLTF_TYPE_VEC3);
    const auto uvs = attribute("TEXCOORD_0", TINYGLTF_TYPE_VEC2);
    if (normals && normals->size() != 3 * count)
      invalid(name + " has a NORMAL count different from its POSITION count");
    if (uvs && uvs->size() != 2 * count) invalid(name + " has a TEXCOORD_0 count different from its POSITION count");

    std::vector<double> indices;
    if (primitive.indices >= 0) {
      indices = read_accessor(primitive.indices, TINYGLTF_TYPE_SCALAR, name + " indices", true);
    } else {
      indices.resize(count);
      for (std::size_t i = 0; i < count; ++i) indices[i] = static_cast<double>(i);
    }
    if (indices.size() % 3 != 0)
      invalid(name + " has " + std::to_string(indices.size()) + " indices, not a multiple of 3");
    for (std::size_t i = 0; i < indices.size(); ++i)
      if (indices[i] < 0 || indices[i] >= static_cast<double>(count))
        fail(path_, name + ": " +
                        face_error(static_cast<Index>(i / 3), static_cast<long long>(indices[i]),
                                   static_cast<Index>(count), "the primitive"));

    const std::size_t offset = positions_.size();
    if (offset + count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      invalid("more vertices than a Mesh can index");
    const Eigen::Matrix3d normal_matrix = world.topLeftCorner<3, 3>().inverse().transpose();
    for (std::size_t i = 0; i < count; ++i) {
      const Eigen::Vector3d p =
          (world * Eigen::Vector4d((*positions)[3 * i], (*positions)[3 * i + 1], (*positions)[3 * i + 2], 1.0))
              .head<3>();
      positions_.push_back({p.x(), p.y(), p.z()});
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      if (normals)
        n = (normal_matrix * Eigen::Vector3d((*normals)[3 * i], (*normals)[3 * i + 1], (*normals)[3 * i + 2]))
                .normalized();
      normals_.push_back({n.x(), n.y(), n.z()});
      // glTF puts the UV origin at the image's top-left corner; Mesh UVs use OBJ's bottom-left origin.
      uvs_.push_back(uvs ? std::array<double, 2>{(*uvs)[2 * i], 1.0 - (*uvs)[2 * i + 1]} : std::array<double, 2>{});
    }
    all_normals_ = all_normals_ && normals.has_value();
    all_uvs_ = all_uvs_ && uvs.has_value();
    for (std::size_t i = 0; i < indices.size(); i += 3)
      triangles_.push_back({static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[i])),
                            static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[i + 1])),
                            static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[i + 2]))});
    if (texture_.empty()) texture_ = base_colour_texture(primitive);
  }

  /// The decoded base-colour image of the primitive's material, or an empty image.
  Image base_colour_texture(const tinygltf::Primitive& primitive) const {
    if (primitive.material < 0) return {};
    const auto& material = element(model_.materials, primitive.material, "material");
    const int texture = material.pbrMetallicRoughness.baseColorTexture.index;
    if (texture < 0) return {};
    const int source = element(model_.textures, texture, "texture").source;
    if (source < 0) return {};
    const auto& image = element(model_.images, source, "image");
    const std::size_t bytes = image.bits == 16 ? 2 : 1;
    const std::size_t samples = static_cast<std::size_t>(std::max(image.width, 0)) *
                                static_cast<std::size_t>(std::max(image.height, 0)) *
                                static_cast<std::size_t>(std::max(image.component, 0));
    if (samples == 0 || image.component > 4 || (image.bits != 8 && image.bits != 16) ||
        image.image.size() != samples * bytes)
      return {};  // not decoded (e.g. an unsupported format): no texture
    Image result;
    result.width = image.width;
    result.height = image.height;
    result.channels = image.component;
    result.pixels.resize(samples);
    for (std::size_t i = 0; i < samples; ++i) {
      if (bytes == 1) {
        result.pixels[i] = image.image[i];
      } else {  // 16-bit samples in native byte order: keep the high byte
        std::uint16_t sample;
        std::memcpy(&sample, image.image.data() + 2 * i, 2);
        result.pixels[i] = static_cast<std::uint8_t>(sample >> 8);
      }
    }
    return result;
  }

  const fs::path& path_;
  const tinygltf::Model& model_;
  std::vector<std::array<double, 3>> positions_, normals_;
  std::vector<std::array<double, 2>> uvs_;
  bool all_normals_ = true, all_uvs_ = true;  ///< every primitive so far had the attribute
  std::vector<std::array<std::int32_t, 3>> triangles_;
  Image texture_;
};

Mesh read_gltf(const fs::path& path, const std::string& extension) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string error, warning;
  const bool ok = extension == "glb" ? loader.LoadBinaryFromFile(&model, &error, &warning, path.string())
                                     : loader.LoadASCIIFromFile(&model, &error, &warning, path.string());
  if (!ok) {
    const std::string reason = one_line(error);
    fail(path,
         "not a valid " + format_name(extension) + " file" + (reason.empty() ? "" : " (tinygltf: " + reason + ")"));
  }
  return finish(path, GltfReader(path, model).read());
}

// ---- writing ------------------------------------------------------------------------------------------

std::uint8_t to_byte(double value) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(value, 0.0, 1.0) * 255.0));
}

/// Presents a Mesh to OpenMesh's writers: vertices with the requested attributes, and its triangles.
class MeshExporter final : public omio::BaseExporter {
 public:
  MeshExporter(const Mesh& mesh, bool normals, bool colours, bool uvs)
      : mesh_(mesh), normals_(normals), colours_(colours), uvs_(uvs) {}

  OpenMesh::Vec3f point(VertexHandle v) const override { return OpenMesh::Vec3f(pointd(v)); }
  OpenMesh::Vec3d pointd(VertexHandle v) const override { return row(mesh_.vertices, v); }
  bool is_point_double() const override { return false; }
  OpenMesh::Vec3f normal(VertexHandle v) const override { return OpenMesh::Vec3f(normald(v)); }
  OpenMesh::Vec3d normald(VertexHandle v) const override { return row(mesh_.normals, v); }
  bool is_normal_double() const override { return false; }
  OpenMesh::Vec3uc color(VertexHandle v) const override {
    const auto c = row(mesh_.colours, v);
    return {to_byte(c[0]), to_byte(c[1]), to_byte(c[2])};
  }
  OpenMesh::Vec4uc colorA(VertexHandle v) const override {
    const auto c = color(v);
    return {c[0], c[1], c[2], 255};
  }
  OpenMesh::Vec3ui colori(VertexHandle v) const override { return OpenMesh::Vec3ui(color(v)); }
  OpenMesh::Vec4ui colorAi(VertexHandle v) const override { return OpenMesh::Vec4ui(colorA(v)); }
  OpenMesh::Vec3f colorf(VertexHandle v) const override { return OpenMesh::Vec3f(row(mesh_.colours, v)); }
  OpenMesh::Vec4f colorAf(VertexHandle v) const override {
    const auto c = colorf(v);
    return {c[0], c[1], c[2], 1.0f};
  }
  OpenMesh::Vec2f texcoord(VertexHandle v) const override {
    const auto uv = mesh_.uvs.row(v.idx());
    return {static_cast<float>(uv(0)), static_cast<float>(uv(1))};
  }
  unsigned int get_vhandles(FaceHandle f, std::vector<VertexHandle>& vertices) const override {
    const auto t = mesh_.triangles.row(f.idx());
    vertices = {VertexHandle(t(0)), VertexHandle(t(1)), VertexHandle(t(2))};
    return 3;
  }

  std::size_t n_vertices() const override { return static_cast<std::size_t>(mesh_.num_vertices()); }
  std::size_t n_faces() const override { return static_cast<std::size_t>(mesh_.num_triangles()); }
  std::size_t n_edges() const override { return 0; }
  bool is_triangle_mesh() const override { return true; }
  bool has_vertex_normals() const override { return normals_; }
  bool has_vertex_colors() const override { return colours_; }
  bool has_vertex_texcoords() const override { return uvs_; }
  /// The PLY writer lists the kernel's persistent custom properties: an empty kernel has none.
  const OpenMesh::BaseKernel* kernel() override { return &kernel_; }

  // Face, edge and halfedge data and status flags: none (the writers are not asked for them).
  OpenMesh::Vec2f texcoord(HalfedgeHandle) const override { return {0.0f, 0.0f}; }
  StatusInfo status(VertexHandle) const override { return {}; }
  HalfedgeHandle getHeh(FaceHandle, VertexHandle) const override { return HalfedgeHandle(); }
  unsigned int get_face_texcoords(std::vector<OpenMesh::Vec2f>&) const override { return 0; }
  OpenMesh::Vec3f normal(FaceHandle) const override { return {0.0f, 0.0f, 0.0f}; }
  OpenMesh::Vec3d normald(FaceHandle) const override { return {0.0, 0.0, 0.0}; }
  OpenMesh::Vec3uc color(FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4uc colorA(FaceHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3ui colori(FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4ui colorAi(FaceHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3f colorf(FaceHandle) const override { return {0.0f, 0.0f, 0.0f}; }
  OpenMesh::Vec4f colorAf(FaceHandle) const override { return {0.0f, 0.0f, 0.0f, 0.0f}; }
  StatusInfo status(FaceHandle) const override { return {}; }
  OpenMesh::Vec3uc color(EdgeHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4uc colorA(EdgeHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3ui colori(EdgeHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4ui colorAi(EdgeHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3f colorf(EdgeHandle) const override { return {0.0f, 0.0f, 0.0f}; }
  OpenMesh::Vec4f colorAf(EdgeHandle) const override { return {0.0f, 0.0f, 0.0f, 0.0f}; }
  StatusInfo status(EdgeHandle) const override { return {}; }
  int get_halfedge_id(VertexHandle) override { return -1; }
  int get_halfedge_id(FaceHandle) override { return -1; }
  int get_next_halfedge_id(HalfedgeHandle) override { return -1; }
  int get_to_vertex_id(HalfedgeHandle) override { return -1; }
  int get_face_id(HalfedgeHandle) override { return -1; }
  StatusInfo status(HalfedgeHandle) const override { return {}; }

 private:
  static OpenMesh::Vec3d row(const Points& points, VertexHandle v) {
    const auto r = points.row(v.idx());
    return {r(0), r(1), r(2)};
  }
  const Mesh& mesh_;
  const bool normals_, colours_, uvs_;
  OpenMesh::BaseKernel kernel_;
};

/// Rejects what would make the writers read out of bounds: attribute sizes and face ids.
void check_writable(const fs::path& path, const Mesh& mesh) {
  const Index n = mesh.num_vertices();
  const auto rows = [&](Index count, const std::string& what) {
    if (count != 0 && count != n)
      fail(path, "cannot write: " + std::to_string(count) + " " + what + " for " + std::to_string(n) + " vertices");
  };
  rows(mesh.normals.rows(), "normals");
  rows(mesh.colours.rows(), "colours");
  rows(mesh.uvs.rows(), "UVs");
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.triangles(f, k) < 0 || mesh.triangles(f, k) >= n)
        fail(path, "cannot write: " + face_error(f, mesh.triangles(f, k), n, "the mesh"));
}

[[noreturn]] void write_failed(const fs::path& path) {
  throw Error(path.string() + ": cannot write (" + std::strerror(errno) + ")");
}

void write_ply(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const bool normals = options.normals && mesh.has_normals();
  const bool colours = options.colours && mesh.has_colours();
  const bool uvs = options.uvs && mesh.has_uvs();
  omio::Options flags = omio::Options::Default;
  if (options.binary) flags += omio::Options::Binary;  // little-endian unless MSB is asked for
  if (normals) flags += omio::Options::VertexNormal;
  if (colours) flags += omio::Options::VertexColor;
  if (uvs) flags += omio::Options::VertexTexCoord;
  MeshExporter exporter(mesh, normals, colours, uvs);
  write_atomically(path, [&](const fs::path& temporary) {
    std::ofstream out(temporary, std::ios::binary);
    if (!out) write_failed(path);
    OpenMeshSession session;
    const bool ok = omio::IOManager().write(out, ".ply", exporter, flags, std::clamp(options.precision, 1, 17));
    out.close();
    if (!ok) throw Error(path.string() + ": OpenMesh cannot write the file (" + session.messages() + ")");
    if (!out) write_failed(path);
  });
}

void write_png(const fs::path& path, const Image& image) {
  write_atomically(path, [&](const fs::path& temporary) {
    if (stbi_write_png(temporary.c_str(), image.width, image.height, image.channels, image.pixels.data(),
                       image.width * image.channels) == 0)
      throw Error(path.string() + ": cannot write the PNG image");
  });
}

/// Writes OBJ by hand: OpenMesh 9.0's OBJ writer prints coordinates as floats in fixed notation
/// (`precision` counts decimals, so small values lose digits), writes texture coordinates deduplicated by
/// value instead of one per vertex, and cannot reference a texture map; its material file would also be
/// named after the temporary file write_atomically hands it.
void write_obj(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const bool normals = options.normals && mesh.has_normals();
  const bool colours = options.colours && mesh.has_colours();
  const bool uvs = options.uvs && mesh.has_uvs();
  const std::string stem = path.stem().string();
  const bool textured = uvs && !mesh.texture.empty();
  if (textured) {
    const Image& texture = mesh.texture;
    if (texture.width <= 0 || texture.height <= 0 || texture.channels < 1 || texture.channels > 4 ||
        texture.pixels.size() != static_cast<std::size_t>(texture.width) * static_cast<std::size_t>(texture.height) *
                                     static_cast<std::size_t>(texture.channels))
      fail(path, "cannot write: the texture is " + std::to_string(texture.width) + "x" +
                     std::to_string(texture.height) + "x" + std::to_string(texture.channels) + " but holds " +
                     std::to_string(texture.pixels.size()) + " bytes");
    // The texture and the material first, so that the OBJ never refers to missing files.
    write_png(path.parent_path() / (stem + "_texture.png"), texture);
    write_file_atomically(path.parent_path() / (stem + ".mtl"),
                          "newmtl textured\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd " + stem + "_texture.png\n");
  }

  write_atomically(path, [&](const fs::path& temporary) {
    std::ofstream out(temporary, std::ios::binary);
    if (!out) write_failed(path);
    out << std::setprecision(std::clamp(options.precision, 1, 17));
    out << "# " << mesh.num_vertices() << " vertices, " << mesh.num_triangles() << " triangles\n";
    if (textured) out << "mtllib " << stem << ".mtl\nusemtl textured\n";
    for (Index i = 0; i < mesh.num_vertices(); ++i) {
      out << "v " << mesh.vertices(i, 0) << ' ' << mesh.vertices(i, 1) << ' ' << mesh.vertices(i, 2);
      if (colours) out << ' ' << mesh.colours(i, 0) << ' ' << mesh.colours(i, 1) << ' ' << mesh.colours(i, 2);
      out << '\n';
    }
    if (normals)
      for (Index i = 0; i < mesh.num_vertices(); ++i)
        out << "vn " << mesh.normals(i, 0) << ' ' << mesh.normals(i, 1) << ' ' << mesh.normals(i, 2) << '\n';
    if (uvs)
      for (Index i = 0; i < mesh.num_vertices(); ++i) out << "vt " << mesh.uvs(i, 0) << ' ' << mesh.uvs(i, 1) << '\n';
    // Vertex k's position, UV and normal all have (1-based) index k + 1: "f a/a/a", "f a/a", "f a//a" or "f a".
    for (Index f = 0; f < mesh.num_triangles(); ++f) {
      out << 'f';
      for (int k = 0; k < 3; ++k) {
        const auto id = mesh.triangles(f, k) + 1;
        out << ' ' << id;
        if (uvs) out << '/' << id;
        if (normals) out << (uvs ? "/" : "//") << id;
      }
      out << '\n';
    }
    out.close();
    if (!out) write_failed(path);
  });
}

}  // namespace

const std::vector<std::string>& readable_mesh_extensions() {
  static const std::vector<std::string> extensions = {"obj", "ply", "off", "stl", "gltf", "glb"};
  return extensions;
}

Mesh read_mesh(const fs::path& path) {
  std::error_code error;
  const auto status = fs::status(path, error);
  if (!fs::exists(status)) fail(path, "no such file");
  if (fs::is_directory(status)) fail(path, "is a directory, not a mesh file");
  const std::string extension = lowercase_extension(path);
  if (extension == "gltf" || extension == "glb") return read_gltf(path, extension);
  const auto& accepted = readable_mesh_extensions();
  if (std::find(accepted.begin(), accepted.end(), extension) == accepted.end()) fail_extension(path, "", accepted);
  return read_openmesh(path, extension);
}

void write_mesh(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const std::string extension = lowercase_extension(path);
  if (std::find(writable_extensions.begin(), writable_extensions.end(), extension) == writable_extensions.end())
    fail_extension(path, " for writing", writable_extensions);
  check_writable(path, mesh);
  if (extension == "ply")
    write_ply(path, mesh, options);
  else
    write_obj(path, mesh, options);
}

}  // namespace twosq

// OBJ, PLY, OFF and STL through OpenMesh's reader modules into a raw triangle soup (a BaseImporter subclass
// instead of a halfedge mesh, which would drop non-manifold faces); PLY written through OpenMesh's PLY writer
// from a BaseExporter over the Mesh.
#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/reader/OFFReader.hh>
#include <OpenMesh/Core/IO/reader/PLYReader.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include "mesh_io_formats.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"

namespace twosq::meshio {

namespace {

namespace omio = OpenMesh::IO;
using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::VertexHandle;
using StatusInfo = OpenMesh::Attributes::StatusInfo;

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

/// An STL file that begins with "solid" is ascii (a binary one's 80-byte header may too, but then its size gives
/// it away; check_binary_stl_size runs first).
bool starts_like_ascii_stl(std::istream& in) {
  std::array<char, 84> head{};
  in.read(head.data(), head.size());
  const std::string start(head.data(), static_cast<std::size_t>(in.gcount()));
  in.clear();
  in.seekg(0);
  const auto first = start.find_first_not_of(" \t\r\n");
  return first != std::string::npos && start.compare(first, 5, "solid") == 0;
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
/// The bytes a header may take before its end is given up on (a PLY without end_header, a lone line of
/// megabytes): a real header is a few hundred bytes.
constexpr std::size_t kMaxHeaderBytes = std::size_t(1) << 20;

/// OpenMesh's PLY header parser trusts its input (a property before any element, an unknown type or keyword, or a
/// format line run into the next one made it write out of bounds or crash), so the header is checked against the
/// PLY grammar first: ply, format, then comment / obj_info / element / property lines, end_header.
void check_ply_header(const fs::path& path, std::istream& in) {
  static const std::vector<std::string> types = {"char",  "uchar",  "short",   "ushort", "int",   "uint",
                                                 "float", "double", "int8",    "uint8",  "int16", "uint16",
                                                 "int32", "uint32", "float32", "float64"};
  auto is_type = [&](const std::string& t) { return std::find(types.begin(), types.end(), t) != types.end(); };
  bool element_seen = false, ended = false;
  std::size_t bytes = 0, line_no = 0;
  auto bad = [&](const std::string& what) {
    fail(path, "malformed PLY header: line " + std::to_string(line_no) + ": " + what);
  };
  for (std::string line; !ended && std::getline(in, line);) {
    bytes += line.size() + 1;
    ++line_no;
    if (bytes > kMaxHeaderBytes)
      fail(path, "malformed PLY file: no end_header in its first " + std::to_string(kMaxHeaderBytes) + " bytes");
    if (in.eof()) fail(path, "truncated PLY file: it ends inside its header");  // a last line without its newline
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::vector<std::string> w;
    for (std::string word; words >> word;) w.push_back(word);
    if (line_no == 1) {
      if (w.size() != 1 || w[0] != "ply") bad("expected 'ply'");
      continue;
    }
    if (line_no == 2) {
      if (w.size() != 3 || w[0] != "format" ||
          (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian") || w[2] != "1.0")
        bad("expected 'format ascii|binary_little_endian|binary_big_endian 1.0'");
      continue;
    }
    if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "end_header") {
      if (w.size() != 1) bad("'end_header' takes nothing after it");
      ended = true;
    } else if (w[0] == "element") {
      std::uint64_t count = 0;
      const bool counted = w.size() == 3 && std::from_chars(w[2].data(), w[2].data() + w[2].size(), count).ptr ==
                                                w[2].data() + w[2].size();
      if (!counted || count > INT_MAX) bad("expected 'element <name> <count>' with a count of at most 2147483647");
      element_seen = true;
    } else if (w[0] == "property") {
      if (!element_seen) bad("a property comes before any element");
      const bool scalar = w.size() == 3 && is_type(w[1]);
      const bool list = w.size() == 5 && w[1] == "list" && is_type(w[2]) && is_type(w[3]);
      if (!scalar && !list) bad("expected 'property <type> <name>' or 'property list <type> <type> <name>'");
    } else {
      bad("unknown keyword '" + w[0].substr(0, 40) + (w[0].size() > 40 ? "…" : "") + "'");
    }
  }
  if (!ended) fail(path, "truncated PLY file: it ends inside its header");
  in.clear();
  in.seekg(0);
}

/// OBJ and ascii STL are text, and OpenMesh's readers drop a line whose numbers do not parse (a "nan"
/// coordinate vanishes, and every later face then refers to the wrong vertices): each coordinate must be a
/// finite number and each OBJ face index fit an int. Reports the first offending value by line.
void check_text_numbers(const fs::path& path, std::istream& in, const std::string& extension) {
  const bool obj = extension == "obj";
  std::size_t line_no = 0;
  auto finite = [&](const std::string& token, const char* what) {
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0' || !std::isfinite(v))
      fail(path, "line " + std::to_string(line_no) + ": " + what + " '" + token + "' is not a finite number");
  };
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    std::istringstream words(line);
    std::string keyword, token;
    if (!(words >> keyword)) continue;
    if (obj && (keyword == "v" || keyword == "vn" || keyword == "vt")) {
      for (int i = 0; i < (keyword == "vt" ? 2 : 3) && words >> token; ++i)
        finite(token, keyword == "v"    ? "vertex coordinate"
                      : keyword == "vn" ? "normal coordinate"
                                        : "texture coordinate");
    } else if (obj && keyword == "f") {
      // Each corner is v, v/vt, v//vn or v/vt/vn: a vertex index (1-based, negative counts back from the last
      // vertex; never 0 or empty: OpenMesh asserts on an empty one), optional texture and normal indices.
      while (words >> token) {
        std::size_t start = 0;
        for (int part = 0; start <= token.size() && part < 3; ++part) {
          const std::size_t slash = token.find('/', start);
          const std::string index = token.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
          start = slash == std::string::npos ? token.size() + 1 : slash + 1;
          if (index.empty() && part > 0) continue;
          long long v = 0;
          const auto [end, ec] = std::from_chars(index.data(), index.data() + index.size(), v);
          if (ec == std::errc::result_out_of_range || (ec == std::errc() && std::llabs(v) > INT_MAX))
            fail(path,
                 "line " + std::to_string(line_no) + ": face index '" + index + "' is too large (at most 2147483647)");
          if (ec != std::errc() || end != index.data() + index.size() || v == 0)
            fail(path, "line " + std::to_string(line_no) + ": face corner '" + token +
                           "' is not index[/index[/index]] with non-zero integer indices");
        }
      }
    } else if (!obj && keyword == "vertex") {
      for (int i = 0; i < 3 && words >> token; ++i) finite(token, "vertex coordinate");
    }
  }
  in.clear();
  in.seekg(0);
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

}  // namespace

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
  if (extension == "ply") check_ply_header(path, in);
  if (extension == "obj" || (extension == "stl" && starts_like_ascii_stl(in))) check_text_numbers(path, in, extension);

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

}  // namespace twosq::meshio

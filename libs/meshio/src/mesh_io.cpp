// Mesh files: read_mesh and write_mesh choose the format by extension from one registry (formats()), check
// what every format needs (an existing regular file to read; attribute sizes and face ids to write) and call
// the format's reader or writer:
//   OBJ, PLY, OFF, STL read through OpenMesh (mesh_io_openmesh.cpp); PLY written through OpenMesh;
//   OBJ written by hand with its material and PNG texture (mesh_io_obj.cpp);
//   glTF / GLB read with tinygltf (mesh_io_gltf.cpp).
//
// Precision: OpenMesh's readers parse every coordinate into a float (Vec3f), whatever the file holds, so
// meshes read from OBJ/PLY/OFF/STL carry float32 positions, normals and UVs. PLY is accordingly written
// with float32 properties (binary) or `precision` significant digits of those floats (ascii); colours go
// through PLY as uchar, i.e. they round-trip to the nearest 1/255. MeshWriteOptions::precision is clamped
// to 1…17 significant digits.
#include "twosq/meshio/mesh_io.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <sstream>
#include <system_error>

#include "mesh_io_formats.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"

namespace twosq {

namespace meshio {

const std::vector<Format>& formats() {
  static const std::vector<Format> all = {
      {{"obj"}, read_openmesh, write_obj}, {{"ply"}, read_openmesh, write_ply},   {{"off"}, read_openmesh, nullptr},
      {{"stl"}, read_openmesh, nullptr},   {{"gltf", "glb"}, read_gltf, nullptr},
  };
  return all;
}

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

Mesh finish(const fs::path& path, Mesh mesh) {
  if (mesh.num_vertices() == 0) fail(path, "contains no vertices");
  if (mesh.num_triangles() == 0) fail(path, "contains no faces");
  mesh.name = path.filename().string();
  return mesh;
}

[[noreturn]] void write_failed(const fs::path& path) {
  throw Error(path.string() + ": cannot write (" + std::strerror(errno) + ")");
}

}  // namespace meshio

namespace {

namespace fs = std::filesystem;
using meshio::fail;

std::string lowercase_extension(const fs::path& path) {
  std::string extension = path.extension().string();
  if (!extension.empty()) extension.erase(0, 1);  // the dot
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

std::vector<std::string> extensions(bool writable) {
  std::vector<std::string> out;
  for (const auto& f : meshio::formats())
    if (writable ? f.write != nullptr : f.read != nullptr)
      out.insert(out.end(), f.extensions.begin(), f.extensions.end());
  return out;
}

const meshio::Format* format_of(const std::string& extension) {
  for (const auto& f : meshio::formats())
    if (std::find(f.extensions.begin(), f.extensions.end(), extension) != f.extensions.end()) return &f;
  return nullptr;
}

/// "unsupported mesh extension ".xyz" (accepted: a, b)", or "no mesh extension (...)" for none.
[[noreturn]] void fail_extension(const fs::path& path, const std::string& purpose,
                                 const std::vector<std::string>& accepted) {
  const std::string extension = path.extension().string();
  fail(path,
       (extension.empty() ? std::string("no mesh extension") : "unsupported mesh extension \"" + extension + "\"") +
           purpose + " (accepted: " + join(accepted, ", ") + ")");
}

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
        fail(path, "cannot write: " + meshio::face_error(f, mesh.triangles(f, k), n, "the mesh"));
}

}  // namespace

const std::vector<std::string>& readable_mesh_extensions() {
  static const std::vector<std::string> readable = extensions(false);
  return readable;
}

std::string readable_mesh_problem(const fs::path& path, const std::string& what) {
  if (std::string problem = regular_file_problem(path, what); !problem.empty()) return problem;
  const std::string extension = lowercase_extension(path);
  const meshio::Format* format = format_of(extension);
  if (format && format->read) return "";
  std::string message(1, '\'');
  message.append(path.string()).append("' has an unsupported extension (accepted: ");
  for (std::size_t i = 0; i < readable_mesh_extensions().size(); ++i)
    message.append(i ? ", " : "").append(readable_mesh_extensions()[i]);
  return message.append(")");
}

Mesh read_mesh(const fs::path& path) {
  if (!is_regular(path)) {
    const std::string kind = file_kind(path);
    if (kind == "missing") fail(path, "no such file");
    fail(path, "is " + kind + ", not a mesh file");
  }
  const std::string extension = lowercase_extension(path);
  const meshio::Format* format = format_of(extension);
  if (!format || !format->read) fail_extension(path, "", readable_mesh_extensions());
  return format->read(path, extension);
}

void write_mesh(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const std::string extension = lowercase_extension(path);
  const meshio::Format* format = format_of(extension);
  if (!format || !format->write) fail_extension(path, " for writing", extensions(true));
  check_writable(path, mesh);
  format->write(path, mesh, options);
}

void write_obj_material(const fs::path& directory, const std::string& name, const Image& texture) {
  meshio::write_obj_material(directory, name, texture);
}

void write_obj_frame(const fs::path& path, const Mesh& mesh, const std::string& material,
                     const MeshWriteOptions& options) {
  if (lowercase_extension(path) != "obj") fail_extension(path, " for an OBJ frame", {"obj"});
  check_writable(path, mesh);
  meshio::write_obj_frame(path, mesh, material, options);
}

}  // namespace twosq

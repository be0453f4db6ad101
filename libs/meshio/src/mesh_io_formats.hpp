// The file formats behind read_mesh and write_mesh (library twosquared::meshio): one reader and writer per
// format, listed in one registry (mesh_io.cpp), and the helpers they share. Not installed.
#pragma once
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "twosq/format.hpp"
#include "twosq/meshio/mesh_io.hpp"

namespace twosq::meshio {

namespace fs = std::filesystem;

/// One file format: the extensions it is chosen by, and its reader and writer (either may be null).
struct Format {
  std::vector<std::string> extensions;
  Mesh (*read)(const fs::path& path, const std::string& extension);
  void (*write)(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options);
};
/// Every format, in the order the accepted extensions are listed in messages.
const std::vector<Format>& formats();

// ---- shared by the formats (mesh_io.cpp) ---------------------------------------------------------------

/// A library's (possibly multi-line) diagnostics as one line: trimmed non-empty lines joined by "; ".
std::string one_line(const std::string& text);
[[noreturn]] void fail(const fs::path& path, const std::string& message);
[[noreturn]] void write_failed(const fs::path& path);
/// The format's usual spelling for messages: "PLY", "glTF", ...
std::string format_name(const std::string& extension);
std::string face_error(Index face, long long vertex, Index vertex_count, const std::string& owner);
/// Rows of D values as an N×D matrix.
template <int D, typename Matrix>
inline Matrix to_matrix(const std::vector<std::array<double, D>>& rows) {
  Matrix matrix(static_cast<Index>(rows.size()), D);
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < D; ++k) matrix(static_cast<Index>(i), k) = rows[i][k];
  return matrix;
}
/// Throws unless the mesh has vertices and faces (the last check every reader makes); names the mesh.
Mesh finish(const fs::path& path, Mesh mesh);

// ---- the formats ----------------------------------------------------------------------------------------

/// OBJ, PLY, OFF and STL through OpenMesh's readers (mesh_io_openmesh.cpp).
Mesh read_openmesh(const fs::path& path, const std::string& extension);
/// PLY through OpenMesh's writer (mesh_io_openmesh.cpp).
void write_ply(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options);
/// glTF and GLB through tinygltf (mesh_io_gltf.cpp).
Mesh read_gltf(const fs::path& path, const std::string& extension);
/// OBJ with its material and PNG texture (mesh_io_obj.cpp).
void write_obj(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options);
void write_obj_material(const fs::path& directory, const std::string& name, const Image& texture);
void write_obj_frame(const fs::path& path, const Mesh& mesh, const std::string& material,
                     const MeshWriteOptions& options);

}  // namespace twosq::meshio

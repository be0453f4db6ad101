// Mesh files (library twosquared::meshio): OBJ, PLY (ascii/binary), OFF, STL through OpenMesh's
// importer/exporter interfaces (a raw triangle soup, so non-manifold faces are kept, not dropped), and
// glTF/GLB through tinygltf (positions, normals, UVs, base-colour texture).
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "twosq/types.hpp"

namespace twosq {

/// Extensions read_mesh accepts: obj, ply, off, stl, gltf, glb (case-insensitive).
const std::vector<std::string>& readable_mesh_extensions();

/// Why `path` cannot be a mesh to read, checked before reading it: regular_file_problem(path, what) (missing, a
/// directory, a FIFO, a device …) or "'<path>' has an unsupported extension (accepted: …)"; "" when it can.
std::string readable_mesh_problem(const std::filesystem::path& path, const std::string& what);

/// Reads a mesh. Polygons are fan-triangulated. Throws InputError naming the file for a missing file,
/// an unknown extension (listing the accepted ones), an unreadable or truncated file, or a file with no
/// vertices or no faces. The result is not otherwise validated (see validate()).
Mesh read_mesh(const std::filesystem::path& path);

struct MeshWriteOptions {
  bool binary = true;   ///< PLY only: binary little-endian (true) or ascii
  bool normals = true;  ///< write normals when the mesh has them
  bool colours = true;  ///< write vertex colours when the mesh has them
  bool uvs = true;      ///< write texture coordinates when the mesh has them
  int precision = 9;    ///< significant digits for ascii formats
};

/// Writes PLY or OBJ (by extension) atomically (temporary file + rename). For OBJ with UVs and a
/// texture, also writes `<stem>.mtl` and `<stem>_texture.png` next to it (also atomically).
/// Throws InputError for an unsupported extension, Error if writing fails.
void write_mesh(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& options = {});

/// The frames of one OBJ sequence share one texture: write_obj_material writes `<directory>/<name>.mtl` and
/// `<name>_texture.png` once (atomically), and each write_obj_frame refers to that material library instead of
/// writing its own copy (when the mesh has UVs; `material` is the library's name without ".mtl").
void write_obj_material(const std::filesystem::path& directory, const std::string& name, const Image& texture);
void write_obj_frame(const std::filesystem::path& path, const Mesh& mesh, const std::string& material,
                     const MeshWriteOptions& options = {});

}  // namespace twosq

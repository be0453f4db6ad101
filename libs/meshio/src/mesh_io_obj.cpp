// OBJ written by hand, with its material file and PNG texture (stb_image_write) when the mesh is textured.
#include <stb/stb_image_write.h>

#include <algorithm>
#include <fstream>
#include <iomanip>

#include "mesh_io_formats.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"

namespace twosq::meshio {

namespace {

void write_png(const fs::path& path, const Image& image) {
  write_atomically(path, [&](const fs::path& temporary) {
    if (stbi_write_png(temporary.c_str(), image.width, image.height, image.channels, image.pixels.data(),
                       image.width * image.channels) == 0)
      throw Error(path.string() + ": cannot write the PNG image");
  });
}

}  // namespace

/// Writes OBJ by hand: OpenMesh 9.0's OBJ writer prints coordinates as floats in fixed notation
/// (`precision` counts decimals, so small values lose digits), writes texture coordinates deduplicated by
/// value instead of one per vertex, and cannot reference a texture map; its material file would also be
/// named after the temporary file write_atomically hands it.
namespace {

/// `<directory>/<stem>.mtl` and `<stem>_texture.png`: the texture first, so the material never names a missing file.
void write_material(const fs::path& directory, const std::string& stem, const Image& texture,
                    const fs::path& for_file) {
  if (texture.width <= 0 || texture.height <= 0 || texture.channels < 1 || texture.channels > 4 ||
      texture.pixels.size() != static_cast<std::size_t>(texture.width) * static_cast<std::size_t>(texture.height) *
                                   static_cast<std::size_t>(texture.channels))
    fail(for_file, "cannot write: the texture is " + std::to_string(texture.width) + "x" +
                       std::to_string(texture.height) + "x" + std::to_string(texture.channels) + " but holds " +
                       std::to_string(texture.pixels.size()) + " bytes");
  write_png(directory / (stem + "_texture.png"), texture);
  write_file_atomically(directory / (stem + ".mtl"),
                        "newmtl textured\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd " + stem + "_texture.png\n");
}

/// The OBJ itself; `material` names the material library's stem ("" for none).
void write_obj_text(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options,
                    const std::string& material);

}  // namespace

void write_obj(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const bool textured = options.uvs && mesh.has_uvs() && !mesh.texture.empty();
  if (textured) write_material(path.parent_path(), path.stem().string(), mesh.texture, path);
  write_obj_text(path, mesh, options, textured ? path.stem().string() : "");
}

void write_obj_material(const fs::path& directory, const std::string& name, const Image& texture) {
  write_material(directory, name, texture, directory / (name + ".mtl"));
}

void write_obj_frame(const fs::path& path, const Mesh& mesh, const std::string& material,
                     const MeshWriteOptions& options) {
  write_obj_text(path, mesh, options, options.uvs && mesh.has_uvs() ? material : "");
}

namespace {

void write_obj_text(const fs::path& path, const Mesh& mesh, const MeshWriteOptions& options,
                    const std::string& material) {
  const bool normals = options.normals && mesh.has_normals();
  const bool colours = options.colours && mesh.has_colours();
  const bool uvs = options.uvs && mesh.has_uvs();
  const bool textured = !material.empty();
  const std::string& stem = material;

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

}  // namespace twosq::meshio

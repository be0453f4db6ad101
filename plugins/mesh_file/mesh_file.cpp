#include "mesh_file.hpp"

#include <algorithm>
#include <cmath>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/mesh_io.hpp"
#include "twosq/plugin.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

ParamSpecs MeshFile::parameters() const {
  ParamSpecs s;
  s.path("path", "mesh file (obj, ply, off, stl, gltf, glb); relative to the config file");
  s.choice("centre", "none", {"none", "bounding_box", "area_centroid"}, "translate so this point is at the origin");
  s.choice("normalise_scale", "none", {"none", "unit_area", "unit_diagonal"},
           "scale to unit surface area or unit bounding-box diagonal (applied after centring). For a pair, "
           "normalising each mesh alone changes their relative scale");
  s.choice("normals", "if_missing", {"if_missing", "always", "never"},
           "compute area-weighted vertex normals when the file has none, always, or never");
  return s;
}

void MeshFile::do_configure(const Params& params) {
  path_ = params.get_path("path");
  centre_ = params.get_string("centre");
  normalise_scale_ = params.get_string("normalise_scale");
  normals_ = params.get_string("normals");
  if (!fs::exists(path_)) throw params.error("path", "mesh file '" + path_.string() + "' not found");
  if (fs::is_directory(path_)) throw params.error("path", "'" + path_.string() + "' is a directory, not a mesh file");
  std::string ext = path_.extension().string();
  if (!ext.empty()) ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  const auto& accepted = readable_mesh_extensions();
  if (std::find(accepted.begin(), accepted.end(), ext) == accepted.end()) {
    std::string list;
    for (const auto& a : accepted) list += (list.empty() ? "" : ", ") + a;
    throw params.error("path", "'" + path_.string() + "' has an unsupported extension (accepted: " + list + ")");
  }
}

Mesh MeshFile::do_generate(Context& context) {
  Mesh mesh = read_mesh(path_);
  mesh.name = path_.string();
  validate(mesh, mesh.name);
  if (centre_ != "none") {
    const Eigen::RowVector3d c =
        centre_ == "area_centroid"
            ? area_centroid(mesh)
            : Eigen::RowVector3d(0.5 * (mesh.vertices.colwise().maxCoeff() + mesh.vertices.colwise().minCoeff()));
    mesh.vertices.rowwise() -= c;
    context.metric("centre_x", c.x()), context.metric("centre_y", c.y()), context.metric("centre_z", c.z());
  }
  if (normalise_scale_ != "none") {
    const double measure =
        normalise_scale_ == "unit_area" ? std::sqrt(surface_area(mesh)) : bounding_box_diagonal(mesh.vertices);
    if (!(measure > 0))
      throw InputError(mesh.name + ": cannot normalise the scale of a mesh with zero " +
                       (normalise_scale_ == "unit_area" ? "surface area" : "extent"));
    mesh.vertices /= measure;
    context.metric("scale", 1.0 / measure);
  }
  if (normals_ == "always" || (normals_ == "if_missing" && !mesh.has_normals())) mesh.normals = vertex_normals(mesh);
  if (normals_ == "never") mesh.normals.resize(0, 3);
  context.metric("vertices", double(mesh.num_vertices()));
  context.metric("triangles", double(mesh.num_triangles()));
  context.metric("surface_area", surface_area(mesh));
  context.log(mesh.name + ": " + std::to_string(mesh.num_vertices()) + " vertices, " +
              std::to_string(mesh.num_triangles()) + " triangles");
  return mesh;
}

}  // namespace twosq::plugins

TWOSQ_PLUGIN("mesh_file", "0.1.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::MeshFile>("mesh_file", "reads a keyframe mesh from OBJ, PLY, OFF, STL, glTF or GLB");
})

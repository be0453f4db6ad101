#include "mesh_file.hpp"

#include <algorithm>
#include <cmath>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/plugin.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

void MeshFile::declare(OptionSpecs<MeshFileOptions>& s) const {
  s.path("path", &MeshFileOptions::path, "mesh file (obj, ply, off, stl, gltf, glb); relative to the config file")
      .required();
  s.choice("centre", &MeshFileOptions::centre, "translate so this point is at the origin");
  s.choice("normalise_scale", &MeshFileOptions::normalise_scale,
           "scale to unit surface area or unit bounding-box diagonal (applied after centring). For a pair, "
           "normalising each mesh alone changes their relative scale");
  s.choice("normals", &MeshFileOptions::normals,
           "compute area-weighted vertex normals when the file has none, always, or never");
}

void MeshFile::check_options(MeshFileOptions& o, const Params& params) const {
  if (const std::string problem = readable_mesh_problem(o.path, "mesh file"); !problem.empty())
    throw params.error("path", problem);
}

Mesh MeshFile::do_generate(Context& context) {
  const MeshFileOptions& o = options();
  Mesh mesh = read_mesh(o.path);
  mesh.name = o.path.string();
  validate(mesh, mesh.name);
  if (o.centre != Centre::none) {
    const Eigen::RowVector3d c =
        o.centre == Centre::area_centroid
            ? area_centroid(mesh)
            : Eigen::RowVector3d(0.5 * (mesh.vertices.colwise().maxCoeff() + mesh.vertices.colwise().minCoeff()));
    mesh.vertices.rowwise() -= c;
    context.metric("centre_x", c.x()), context.metric("centre_y", c.y()), context.metric("centre_z", c.z());
  }
  if (o.normalise_scale != ScaleNormalisation::none) {
    const bool area = o.normalise_scale == ScaleNormalisation::unit_area;
    const double measure = area ? std::sqrt(surface_area(mesh)) : bounding_box_diagonal(mesh.vertices);
    if (!(measure > 0))
      throw InputError(mesh.name + ": cannot normalise the scale of a mesh with zero " +
                       (area ? "surface area" : "extent"));
    mesh.vertices /= measure;
    context.metric("scale", 1.0 / measure);
  }
  if (o.normals == NormalsPolicy::always || (o.normals == NormalsPolicy::if_missing && !mesh.has_normals()))
    mesh.normals = vertex_normals(mesh);
  if (o.normals == NormalsPolicy::never) mesh.normals.resize(0, 3);
  context.metric("vertices", double(mesh.num_vertices()));
  context.metric("triangles", double(mesh.num_triangles()));
  context.metric("surface_area", surface_area(mesh));
  context.log(mesh.name + ": " + std::to_string(mesh.num_vertices()) + " vertices, " +
              std::to_string(mesh.num_triangles()) + " triangles");
  return mesh;
}

}  // namespace twosq::plugins

TWOSQ_PLUGIN("mesh_file", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::MeshFile>("mesh_file", "reads a keyframe mesh from OBJ, PLY, OFF, STL, glTF or GLB");
})

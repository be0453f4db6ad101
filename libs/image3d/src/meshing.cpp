#include "twosq/image3d/meshing.hpp"

#include <vtkCellArray.h>
#include <vtkCellArrayIterator.h>
#include <vtkCellData.h>
#include <vtkCleanPolyData.h>
#include <vtkFloatArray.h>
#include <vtkFlyingEdges3D.h>
#include <vtkIdTypeArray.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataConnectivityFilter.h>
#include <vtkSmartPointer.h>

#include <Eigen/Geometry>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "twosq/error.hpp"

namespace twosq::image3d {

namespace {

double signed_volume(const Mesh& mesh) {
  double v = 0;
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    const Eigen::RowVector3d a = mesh.vertices.row(mesh.triangles(f, 0)), b = mesh.vertices.row(mesh.triangles(f, 1)),
                             c = mesh.vertices.row(mesh.triangles(f, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

vtkSmartPointer<vtkPolyData> to_vtk(const Mesh& mesh) {
  auto points = vtkSmartPointer<vtkPoints>::New();
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(mesh.num_vertices());
  for (Index i = 0; i < mesh.num_vertices(); ++i)
    points->SetPoint(i, mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2));
  auto polys = vtkSmartPointer<vtkCellArray>::New();
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    const vtkIdType ids[3] = {mesh.triangles(f, 0), mesh.triangles(f, 1), mesh.triangles(f, 2)};
    polys->InsertNextCell(3, ids);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(points);
  poly->SetPolys(polys);
  return poly;
}

/// The points and triangles of a vtkPolyData (other cells — lines, vertices, polygons of other sizes — are left out).
Mesh from_vtk(vtkPolyData* poly) {
  Mesh mesh;
  const vtkIdType np = poly->GetNumberOfPoints();
  mesh.vertices.resize(np, 3);
  for (vtkIdType i = 0; i < np; ++i) {
    double p[3];
    poly->GetPoint(i, p);
    mesh.vertices.row(i) << p[0], p[1], p[2];
  }
  vtkCellArray* polys = poly->GetPolys();
  mesh.triangles.resize(polys->GetNumberOfCells(), 3);
  Index f = 0;
  const auto it = vtk::TakeSmartPointer(polys->NewIterator());
  for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
    vtkIdType n = 0;
    const vtkIdType* ids = nullptr;
    it->GetCurrentCell(n, ids);
    if (n != 3) continue;
    mesh.triangles.row(f++) << int(ids[0]), int(ids[1]), int(ids[2]);
  }
  mesh.triangles.conservativeResize(f, 3);
  return mesh;
}

/// Keeps the triangles with keep[f] and the vertices they use (attributes carried).
void keep_triangles(Mesh& mesh, const std::vector<bool>& keep) {
  std::vector<Index> map(std::size_t(mesh.num_vertices()), -1);
  Index nf = 0, nv = 0;
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    if (keep[std::size_t(f)]) {
      ++nf;
      for (int c = 0; c < 3; ++c)
        if (map[std::size_t(mesh.triangles(f, c))] < 0) map[std::size_t(mesh.triangles(f, c))] = nv++;
    }
  Mesh out;
  out.name = mesh.name;
  out.vertices.resize(nv, 3);
  out.triangles.resize(nf, 3);
  if (mesh.has_normals()) out.normals.resize(nv, 3);
  if (mesh.has_colours()) out.colours.resize(nv, 3);
  for (Index i = 0; i < mesh.num_vertices(); ++i) {
    const Index j = map[std::size_t(i)];
    if (j < 0) continue;
    out.vertices.row(j) = mesh.vertices.row(i);
    if (mesh.has_normals()) out.normals.row(j) = mesh.normals.row(i);
    if (mesh.has_colours()) out.colours.row(j) = mesh.colours.row(i);
  }
  for (Index f = 0, g = 0; f < mesh.num_triangles(); ++f)
    if (keep[std::size_t(f)]) {
      for (int c = 0; c < 3; ++c) out.triangles(g, c) = int(map[std::size_t(mesh.triangles(f, c))]);
      ++g;
    }
  mesh = std::move(out);
}

}  // namespace

Mesh iso_surface(const Volume& volume, double level) {
  if (volume.nx < 2 || volume.ny < 2 || volume.nz < 2 ||
      volume.values.size() != std::size_t(volume.nx) * volume.ny * volume.nz)
    throw Error("iso_surface: a volume of " + std::to_string(volume.nx) + " x " + std::to_string(volume.ny) + " x " +
                std::to_string(volume.nz) + " nodes with " + std::to_string(volume.values.size()) + " values");
  auto image = vtkSmartPointer<vtkImageData>::New();
  image->SetDimensions(volume.nx, volume.ny, volume.nz);
  image->SetOrigin(volume.origin.x(), volume.origin.y(), volume.origin.z());
  image->SetSpacing(volume.spacing, volume.spacing, volume.spacing);
  auto scalars = vtkSmartPointer<vtkFloatArray>::New();
  scalars->SetNumberOfComponents(1);
  // VTK reads the caller's buffer in place (save = 1: it never frees or writes it).
  scalars->SetArray(const_cast<float*>(volume.values.data()), vtkIdType(volume.values.size()), 1);
  image->GetPointData()->SetScalars(scalars);
  auto fe = vtkSmartPointer<vtkFlyingEdges3D>::New();
  fe->SetInputData(image);
  fe->SetValue(0, level);
  fe->ComputeNormalsOff();
  fe->ComputeGradientsOff();
  fe->ComputeScalarsOff();
  fe->InterpolateAttributesOff();
  fe->Update();
  Mesh mesh = from_vtk(fe->GetOutput());
  if (signed_volume(mesh) < 0) mesh.triangles.col(1).swap(mesh.triangles.col(2));
  return mesh;
}

Cleanup clean(Mesh& mesh, double min_face_fraction) {
  Cleanup c;
  if (mesh.num_triangles() == 0) return c;
  {
    // Vertices at one position become one: a triangle two of whose corners coincide then has a repeated corner and
    // goes without leaving a hole (its neighbours share the merged vertex). Iso-surfaces make such vertices where
    // the field at a node is within rounding of the level.
    auto merge = vtkSmartPointer<vtkCleanPolyData>::New();
    merge->SetInputData(to_vtk(mesh));
    merge->PointMergingOn();
    merge->ToleranceIsAbsoluteOn();
    merge->SetAbsoluteTolerance(0.0);
    merge->Update();
    Mesh merged = from_vtk(merge->GetOutput());
    merged.name = mesh.name;
    c.degenerate_faces = mesh.num_triangles() - merged.num_triangles();
    mesh = std::move(merged);
    if (mesh.num_triangles() == 0) return c;
  }
  std::vector<bool> keep(std::size_t(mesh.num_triangles()), true);
  {
    auto conn = vtkSmartPointer<vtkPolyDataConnectivityFilter>::New();
    conn->SetInputData(to_vtk(mesh));
    conn->SetExtractionModeToAllRegions();
    conn->ColorRegionsOn();
    conn->Update();
    vtkIdTypeArray* sizes = conn->GetRegionSizes();
    // With all regions extracted and no point or cell removed, the output cells are the input cells in order;
    // RegionId per cell says which component each is.
    vtkDataArray* region = conn->GetOutput()->GetCellData()->GetArray("RegionId");
    if (region && region->GetNumberOfTuples() == mesh.num_triangles()) {
      const double min_faces = min_face_fraction * double(mesh.num_triangles());
      std::vector<bool> removed(std::size_t(sizes->GetNumberOfTuples()), false);
      for (vtkIdType r = 0; r < sizes->GetNumberOfTuples(); ++r)
        if (double(sizes->GetValue(r)) < min_faces) removed[std::size_t(r)] = true, ++c.components_removed;
      for (Index f = 0; f < mesh.num_triangles(); ++f)
        if (removed[std::size_t(region->GetTuple1(f))]) keep[std::size_t(f)] = false, ++c.floater_faces;
    }
  }
  keep_triangles(mesh, keep);
  return c;
}

std::int64_t decimate(Mesh& mesh, std::int64_t face_budget) {
  if (mesh.num_triangles() <= face_budget) return 0;
  using OM = OpenMesh::TriMesh_ArrayKernelT<>;
  OM om;
  std::vector<OM::VertexHandle> handles;
  handles.reserve(std::size_t(mesh.num_vertices()));
  for (Index i = 0; i < mesh.num_vertices(); ++i)
    handles.push_back(
        om.add_vertex(OM::Point(float(mesh.vertices(i, 0)), float(mesh.vertices(i, 1)), float(mesh.vertices(i, 2)))));
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    om.add_face(handles[std::size_t(mesh.triangles(f, 0))], handles[std::size_t(mesh.triangles(f, 1))],
                handles[std::size_t(mesh.triangles(f, 2))]);
  const std::int64_t before = std::int64_t(om.n_faces());
  om.request_vertex_status();
  om.request_edge_status();
  om.request_face_status();
  om.request_face_normals();
  om.update_face_normals();
  // First with no collapse leaving a triangle more elongated than 10:1; where that stops above the budget (thin
  // parts whose every collapse would make a sliver), again with normal flips the only constraint.
  for (const bool shapely : {true, false}) {
    if (!shapely && std::int64_t(om.n_faces()) <= face_budget) break;
    OpenMesh::Decimater::DecimaterT<OM> decimater(om);
    OpenMesh::Decimater::ModQuadricT<OM>::Handle quadric;
    OpenMesh::Decimater::ModNormalFlippingT<OM>::Handle flipping;
    OpenMesh::Decimater::ModAspectRatioT<OM>::Handle aspect;
    decimater.add(quadric);
    decimater.add(flipping);
    if (shapely) {
      decimater.add(aspect);
      decimater.module(aspect).set_aspect_ratio(10.f);
    }
    decimater.module(quadric).unset_max_err();
    if (!decimater.initialize()) throw Error("decimate: OpenMesh's decimater did not initialise");
    decimater.decimate_to_faces(0, std::size_t(face_budget));
    om.garbage_collection();
  }
  Mesh out;
  out.name = mesh.name;
  out.vertices.resize(Index(om.n_vertices()), 3);
  for (const auto v : om.vertices()) {
    const OM::Point& p = om.point(v);
    out.vertices.row(v.idx()) << p[0], p[1], p[2];
  }
  out.triangles.resize(Index(om.n_faces()), 3);
  for (const auto f : om.faces()) {
    int c = 0;
    for (const auto v : om.fv_range(f)) out.triangles(f.idx(), c++) = v.idx();
  }
  mesh = std::move(out);
  return before - mesh.num_triangles();
}

Points project_colours(const Points& vertices, const Image& image, double x0, double y0, double extent) {
  Points colours(vertices.rows(), 3);
  const int W = image.width, H = image.height, C = image.channels;
  for (Index i = 0; i < vertices.rows(); ++i) {
    const double px = std::clamp((vertices(i, 0) - x0) / extent * W - 0.5, 0.0, double(W - 1));
    const double py = std::clamp((y0 - vertices(i, 1)) / extent * H - 0.5, 0.0, double(H - 1));
    const int ix = int(px), iy = int(py), jx = std::min(ix + 1, W - 1), jy = std::min(iy + 1, H - 1);
    const double fx = px - ix, fy = py - iy;
    for (int k = 0; k < 3; ++k) {
      auto at = [&](int x, int y) { return image.pixels[(std::size_t(y) * W + x) * C + std::size_t(k)] / 255.0; };
      colours(i, k) =
          (1 - fy) * ((1 - fx) * at(ix, iy) + fx * at(jx, iy)) + fy * ((1 - fx) * at(ix, jy) + fx * at(jx, jy));
    }
  }
  return colours;
}

bool is_closed(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> edges;
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = mesh.triangles(f, c), b = mesh.triangles(f, (c + 1) % 3);
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  return !edges.empty() && std::all_of(edges.begin(), edges.end(), [](const auto& e) { return e.second == 2; });
}

std::vector<std::string> keyframe_warnings(const Mesh& mesh, std::int64_t face_budget, bool closed) {
  std::vector<std::string> out;
  if (mesh.num_triangles() > face_budget)
    out.push_back("decimation stopped at " + std::to_string(mesh.num_triangles()) + " triangles, above face_budget " +
                  std::to_string(face_budget) + " (every further collapse would flip a face); raise face_budget");
  if (!closed) out.push_back("the surface is not closed (an edge is not shared by exactly two triangles)");
  return out;
}

}  // namespace twosq::image3d

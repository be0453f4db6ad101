// `preview` exporter: pictures of the sequence rendered with Embree (twosquared::render), for a person to look at.
//   preview_0000.png …   each frame from the front (RGBA, transparent background)
//   contact_sheet.png    up to `sheet_frames` frames evenly spread over the sequence (columns) from the front, the
//                        side and above (rows), on white
//   correspondences.png  the deformer's source (left) and target (right) from the front and the side (rows), each
//                        framed on its own: the source coloured by a ramp along one coordinate axis (blue at its
//                        lowest, red at its highest), each target vertex in the confidence-weighted mean colour of
//                        the source vertices matched to it, vertices without a match grey — a flipped or collapsed
//                        map shows as a reversed or smeared ramp (when the correspondences are given)
// The cameras are fixed for the whole sequence: they look at the centre of the bounding box of the first and last
// frames from a distance that fits both, so the pictures show the motion, not a re-framed object. Surfaces are
// Lambert-shaded (light at the camera) over the mesh's base colour: its texture (nearest texel at the hit's UV), else
// its vertex colours, else a neutral tint.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "twosq/geometry.hpp"
#include "twosq/image/image.hpp"
#include "twosq/plugin.hpp"
#include "twosq/render/render.hpp"
#include "twosq/resources.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

namespace {

TWOSQ_ENUM(Axis, x, y, z);

struct PreviewOptions {
  int frames = 10;
  int size = 384;
  int sheet_frames = 6;
  double fov = 30;
  bool correspondences = true;
  Axis colour_axis = Axis::x;
};

/// The colour ramp of the correspondence picture at s in [0, 1]: blue, cyan, green, yellow, red.
Eigen::Vector3f ramp(double s) {
  static const float stops[5][3] = {{0.12f, 0.22f, 0.85f},
                                    {0.10f, 0.75f, 0.90f},
                                    {0.25f, 0.78f, 0.30f},
                                    {0.95f, 0.85f, 0.15f},
                                    {0.85f, 0.12f, 0.10f}};
  const double x = std::clamp(s, 0.0, 1.0) * 4;
  const int i = std::min(int(x), 3);
  const float f = float(x - i);
  Eigen::Vector3f c;
  for (int k = 0; k < 3; ++k) c[k] = (1 - f) * stops[i][k] + f * stops[i + 1][k];
  return c;
}

/// Grey: the colour of a vertex without a match.
const Eigen::RowVector3d kUnmatched(0.6, 0.6, 0.6);

/// Source and target coloured as the correspondence picture shows them (their textures and UVs dropped).
std::pair<Mesh, Mesh> match_colours(const Mesh& source, const Mesh& target, const Correspondences& c, int axis) {
  Mesh s = source, t = target;
  for (Mesh* m : {&s, &t}) m->uvs.resize(0, 2), m->texture = Image();
  const Eigen::VectorXd coordinate = source.vertices.col(axis);
  const double lo = coordinate.minCoeff(), span = std::max(coordinate.maxCoeff() - lo, 1e-300);
  Points along(source.num_vertices(), 3);
  for (Index i = 0; i < source.num_vertices(); ++i)
    along.row(i) = ramp((coordinate[i] - lo) / span).cast<double>().transpose();
  s.colours = Points::Zero(source.num_vertices(), 3);
  t.colours = Points::Zero(target.num_vertices(), 3);
  Eigen::VectorXd s_weight = Eigen::VectorXd::Zero(source.num_vertices());
  Eigen::VectorXd t_weight = Eigen::VectorXd::Zero(target.num_vertices());
  for (Index k = 0; k < c.size(); ++k) {
    const int i = c.source[k], j = c.target[k];
    // A zero confidence still marks the pair (so a map without confidences is drawn).
    const double w = std::max(double(c.confidence.size() ? c.confidence[k] : 1.0f), 1e-6);
    s.colours.row(i) = along.row(i);
    s_weight[i] = 1;
    t.colours.row(j) += w * along.row(i);
    t_weight[j] += w;
  }
  for (Index i = 0; i < s.num_vertices(); ++i)
    if (s_weight[i] == 0) s.colours.row(i) = kUnmatched;
  for (Index j = 0; j < t.num_vertices(); ++j)
    t.colours.row(j) = t_weight[j] > 0 ? Eigen::RowVector3d(t.colours.row(j) / t_weight[j]) : kUnmatched;
  return {std::move(s), std::move(t)};
}

/// The views: the front (looking along −z), the side (along −x) and above (along −y).
const Eigen::Vector3d kViews[3] = {Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(0, -1, 0)};

/// A camera looking along `direction` (from the eye towards the box) that fits the sphere around the box [lo, hi].
render::Camera framing(const Eigen::RowVector3d& lo, const Eigen::RowVector3d& hi, const Eigen::Vector3d& direction,
                       double fov) {
  const Eigen::Vector3d centre = (0.5 * (lo + hi)).transpose();
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-12);
  const double distance = radius / std::sin(0.5 * fov * M_PI / 180.0);
  return render::Camera::look_at(centre - distance * direction, centre, fov);
}

/// framing() of a mesh's bounding box.
render::Camera framing(const Mesh& mesh, const Eigen::Vector3d& direction, double fov) {
  return framing(mesh.vertices.colwise().minCoeff(), mesh.vertices.colwise().maxCoeff(), direction, fov);
}

/// The base colour at a hit: texture, vertex colours or a tint.
Eigen::Vector3f base_colour(const Mesh& mesh, int triangle, float u, float v) {
  const int a = mesh.triangles(triangle, 0), b = mesh.triangles(triangle, 1), c = mesh.triangles(triangle, 2);
  const float w0 = 1 - u - v;
  if (mesh.has_uvs() && !mesh.texture.empty()) {
    const double s = w0 * mesh.uvs(a, 0) + u * mesh.uvs(b, 0) + v * mesh.uvs(c, 0);
    const double t = w0 * mesh.uvs(a, 1) + u * mesh.uvs(b, 1) + v * mesh.uvs(c, 1);
    const Image& tex = mesh.texture;
    const int x = std::clamp(int(std::floor((s - std::floor(s)) * tex.width)), 0, tex.width - 1);
    const int y = std::clamp(int(std::floor((1 - (t - std::floor(t))) * tex.height)), 0, tex.height - 1);
    const std::uint8_t* p = &tex.pixels[(std::size_t(y) * tex.width + x) * std::size_t(tex.channels)];
    if (tex.channels < 3) return Eigen::Vector3f::Constant(p[0] / 255.0f);
    return Eigen::Vector3f(p[0] / 255.0f, p[1] / 255.0f, p[2] / 255.0f);
  }
  if (mesh.has_colours())
    return (w0 * mesh.colours.row(a) + u * mesh.colours.row(b) + v * mesh.colours.row(c)).cast<float>().transpose();
  return Eigen::Vector3f(0.85f, 0.72f, 0.55f);
}

/// One view as RGBA: shaded base colour over a transparent background.
Image shade(const Mesh& mesh, const render::View& view) {
  Image out;
  out.width = out.height = view.size;
  out.channels = 4;
  out.pixels.assign(std::size_t(view.size) * view.size * 4, 0);
  for (std::size_t i = 0; i < view.triangle.size(); ++i) {
    if (view.triangle[i] < 0) continue;
    // grey = 0.8 (0.6 + 0.4 n·l): map it to a light factor in [0.6, 1].
    const float light = std::clamp(view.grey[i] / 0.8f, 0.0f, 1.0f);
    const Eigen::Vector3f c = base_colour(mesh, view.triangle[i], view.u[i], view.v[i]) * light;
    for (int k = 0; k < 3; ++k)
      out.pixels[i * 4 + std::size_t(k)] = std::uint8_t(std::clamp(c[k], 0.0f, 1.0f) * 255 + 0.5f);
    out.pixels[i * 4 + 3] = 255;
  }
  return out;
}

/// Pastes an RGBA tile onto an RGB sheet (white background) at (x0, y0).
void paste(Image& sheet, const Image& tile, int x0, int y0) {
  for (int y = 0; y < tile.height; ++y)
    for (int x = 0; x < tile.width; ++x) {
      const std::uint8_t* p = &tile.pixels[(std::size_t(y) * tile.width + x) * 4];
      std::uint8_t* q = &sheet.pixels[(std::size_t(y0 + y) * sheet.width + std::size_t(x0 + x)) * 3];
      const float alpha = p[3] / 255.0f;
      for (int k = 0; k < 3; ++k) q[k] = std::uint8_t(p[k] * alpha + 255 * (1 - alpha) + 0.5f);
    }
}

}  // namespace

class Preview final : public WithOptions<Exporter, PreviewOptions> {
  using O = PreviewOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.integer("frames", &O::frames, "frames rendered (preview_0000.png …), t = 0 … 1 inclusive")
        .at_least(2)
        .at_most(1000);
    s.integer("size", &O::size, "width and height of each picture in pixels").at_least(32).at_most(2048);
    s.integer("sheet_frames", &O::sheet_frames, "frames on the contact sheet (evenly spread, first and last included)")
        .at_least(2)
        .at_most(32);
    s.real("fov", &O::fov, "the cameras' field of view in degrees").at_least(5).at_most(120);
    s.boolean("correspondences", &O::correspondences,
              "also draw the deformer's correspondences as matching colours on source and target "
              "(correspondences.png)");
    s.choice("colour_axis", &O::colour_axis, "the source's coordinate axis the correspondence colours run along");
  }

  /// correspondences.png: source and target (columns) from the front and the side (rows).
  fs::path write_correspondences(const ExportInputs& in, Context& context) const {
    const O& o = options();
    const auto [source, target] = match_colours(*in.source, *in.target, *in.correspondences, int(o.colour_axis));
    Image sheet;
    sheet.width = o.size * 2;
    sheet.height = o.size * 2;
    sheet.channels = 3;
    sheet.pixels.assign(std::size_t(sheet.width) * sheet.height * 3, 255);
    int column = 0;
    for (const Mesh* m : {&source, &target}) {
      const render::Renderer renderer(*m, vertex_normals(*m), context.threads());
      for (int row = 0; row < 2; ++row)
        paste(sheet, shade(*m, renderer.render(framing(*m, kViews[row], o.fov), o.size)), column * o.size,
              row * o.size);
      ++column;
    }
    const fs::path file = context.output_dir() / "correspondences.png";
    write_png(file, sheet);
    return file;
  }

  std::vector<fs::path> do_write(const ExportInputs& inputs, Context& context) override {
    const Deformation& deformation = *inputs.deformation;
    const Mesh& mesh = *inputs.mesh;
    const O& o = options();
    const int sheet_frames = std::min(o.sheet_frames, o.frames);
    check_memory(double(o.size) * o.size * (4.0 + 3.0 * 3 * sheet_frames + 40.0), "preview",
                 "pictures of " + std::to_string(o.size) + " × " + std::to_string(o.size) + " pixels",
                 " (a smaller size)");
    // Fixed cameras that fit the first and the last frame.
    const Points last = deformation.positions(mesh.vertices, 1.0);
    const Eigen::RowVector3d lo = mesh.vertices.colwise().minCoeff().cwiseMin(last.colwise().minCoeff());
    const Eigen::RowVector3d hi = mesh.vertices.colwise().maxCoeff().cwiseMax(last.colwise().maxCoeff());
    const std::vector<render::Camera> cameras = {framing(lo, hi, kViews[0], o.fov), framing(lo, hi, kViews[1], o.fov),
                                                 framing(lo, hi, kViews[2], o.fov)};
    // Which rendered frames go on the sheet: evenly spread, first and last included.
    std::vector<int> on_sheet;
    for (int j = 0; j < sheet_frames; ++j)
      on_sheet.push_back(int(std::lround(double(j) * (o.frames - 1) / (sheet_frames - 1))));
    Image sheet;
    sheet.width = o.size * sheet_frames;
    sheet.height = o.size * 3;
    sheet.channels = 3;
    sheet.pixels.assign(std::size_t(sheet.width) * sheet.height * 3, 255);

    std::vector<fs::path> files;
    double foreground = 0;
    deformation.for_each_frame(mesh.vertices, o.frames, [&](Index k, double, const Points& positions) {
      context.progress("frames", k + 1, o.frames, "");  // frame k is computed
      const Mesh frame = moved(mesh, positions);
      const render::Renderer renderer(frame, vertex_normals(frame), context.threads());
      const render::View front = renderer.render(cameras[0], o.size);
      foreground += double(front.foreground()) / (double(o.size) * o.size);
      const Image picture = shade(frame, front);
      char name[64];
      std::snprintf(name, sizeof name, "preview_%04d.png", int(k));
      files.push_back(context.output_dir() / name);
      write_png(files.back(), picture);
      const auto column = std::find(on_sheet.begin(), on_sheet.end(), int(k));
      if (column == on_sheet.end()) return;
      const int x0 = int(column - on_sheet.begin()) * o.size;
      paste(sheet, picture, x0, 0);
      for (int view = 1; view < 3; ++view)
        paste(sheet, shade(frame, renderer.render(cameras[std::size_t(view)], o.size)), x0, view * o.size);
    });
    files.push_back(context.output_dir() / "contact_sheet.png");
    write_png(files.back(), sheet);
    if (o.correspondences && inputs.source && inputs.target && inputs.correspondences)
      files.push_back(write_correspondences(inputs, context));
    context.metric("frames", double(o.frames));
    context.metric("mean_foreground", foreground / o.frames);  // share of the front view the surface covers
    return files;
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("preview", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::Preview>("preview",
                                 "renders the sequence with Embree: preview_0000.png …, a contact sheet (front, "
                                 "side, above) and the correspondences as matching colours");
})

// `diff3f_onnx` descriptor: Diff3F-style features from a pretrained 2D network. The mesh is rendered with Embree
// from a grid of views around its bounding-box centre (by default Diff3F's 10 × 10 elevation × azimuth grid at
// 0.65 × the diagonal, 90° field of view, 512²); each view's channels (shaded grey, normal map, depth, mask —
// whatever the model card asks for) form the network's input, several views tiled into one input where it is
// larger than a view; the card's feature maps are sampled bilinearly at every foreground pixel, L2-normalised
// per map, weighted and concatenated; each pixel's feature goes to the hit triangle's vertices by barycentric
// weight (or, as Diff3F does, to every vertex within a ball of radius × the shape's diameter); a vertex's feature
// is the weighted mean of what it received. Vertices no view sees take the feature of the nearest seen vertex
// along the mesh's edges (Euclidean nearest for vertices in no triangle). Optionally each vertex's feature is
// L2-normalised. A PCA of the features to fewer dimensions must be fitted on both meshes of a pair so that the
// two share one basis: that is functional_map's `feature_pca`, the stage that sees both.
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <optional>
#include <queue>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/onnx/onnx.hpp"
#include "twosq/plugin.hpp"
#include "twosq/render/render.hpp"
#include "twosq/resources.hpp"
#include "twosq/spatial/nearest.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins::diff3f {

using render::Camera;
using render::Renderer;
using render::View;
using render::view_grid;

TWOSQ_ENUM(Unprojection, barycentric, ball_query);
TWOSQ_ENUM(Provider, cpu, cuda);

struct Diff3fOptions {
  fs::path model;
  int elevations = 10;
  int azimuths = 10;
  double distance = 0.65;
  double fov = 90.0;
  int resolution = 512;
  bool tile = true;
  int tile_gap = 0;
  Unprojection unprojection = Unprojection::barycentric;
  double ball_radius = 0.01;
  int ball_neighbours = 100;
  bool normalise = true;
  Provider provider = Provider::cpu;
  int threads = 0;
};

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The largest distance between two vertices (on at most 10 000 evenly strided vertices, as Diff3F does).
double diameter(const Points& v, int threads) {
  const Index n = v.rows(), stride = std::max<Index>(1, n / 10000);
  Points s(0, 3);
  s.resize((n + stride - 1) / stride, 3);
  for (Index i = 0, k = 0; i < n; i += stride, ++k) s.row(k) = v.row(i);
  double best = 0;
#pragma omp parallel for reduction(max : best) schedule(dynamic, 64) num_threads(threads)
  for (Index i = 0; i < s.rows(); ++i)
    for (Index j = i + 1; j < s.rows(); ++j) best = std::max(best, (s.row(i) - s.row(j)).squaredNorm());
  return std::sqrt(best);
}

/// Where a view's pixels land in the network input: views are placed on a tiles_x × tiles_y grid of cells
/// `cell` pixels wide, `gap` apart; a view of `resolution` pixels is resampled to the cell by `scale`.
struct Layout {
  int tiles_x = 1, tiles_y = 1;
  int cell = 0;
  int gap = 0;
  double scale = 1.0;  // input pixels per view pixel
  int per_call() const { return tiles_x * tiles_y; }
  /// The input pixel where the cell of the k-th view of a call starts (column, row).
  std::pair<int, int> origin(std::size_t k) const {
    return {int(k % std::size_t(tiles_x)) * (cell + gap), int(k / std::size_t(tiles_x)) * (cell + gap)};
  }
};

Layout plan_layout(const onnx::InputSpec& in, int resolution, bool tile, int gap) {
  Layout l;
  l.gap = gap;
  if (tile) {
    l.tiles_x = std::max(1, (in.width + gap) / (resolution + gap));
    l.tiles_y = std::max(1, (in.height + gap) / (resolution + gap));
  }
  if (l.per_call() > 1) {
    l.cell = resolution;
    l.scale = 1.0;
  } else {
    l.gap = 0;
    l.cell = std::min(in.width, in.height);
    l.scale = double(l.cell) / resolution;
  }
  return l;
}

/// A channel's value on the background (grey: the card's; a normal component: that of a zero normal).
float background_value(onnx::Channel c, double grey_background) {
  switch (c) {
    case onnx::Channel::grey:
      return float(grey_background);
    case onnx::Channel::normal_x:
    case onnx::Channel::normal_y:
    case onnx::Channel::normal_z:
      return 0.5f;
    default:
      return 0.f;
  }
}

float channel_value(const View& view, std::size_t p, onnx::Channel c, double background, float near, float far) {
  if (view.triangle[p] < 0) return background_value(c, background);
  switch (c) {
    case onnx::Channel::grey:
      return view.grey[p];
    case onnx::Channel::normal_x:
      return 0.5f * (view.normal[p].x() + 1.f);
    case onnx::Channel::normal_y:
      return 0.5f * (view.normal[p].y() + 1.f);
    case onnx::Channel::normal_z:
      return 0.5f * (view.normal[p].z() + 1.f);
    case onnx::Channel::depth:
      return far > near ? (far - view.depth[p]) / (far - near) : 1.f;
    case onnx::Channel::mask:
      return 1.f;
    case onnx::Channel::zero:
    case onnx::Channel::red:  // rejected at configure: not a render's
    case onnx::Channel::green:
    case onnx::Channel::blue:
      return 0.f;
  }
  return 0.f;
}

/// Bilinear sample (align_corners = false, clamped at the border) of channel c of a [1, C, h, w] map at input
/// pixel coordinates (x, y) of an input `in_w` × `in_h`.
struct MapSampler {
  const onnx::Tensor* map;
  int c = 0, h = 0, w = 0;
  double sx = 1, sy = 1;  // map pixels per input pixel
  MapSampler(const onnx::Tensor& t, int in_w, int in_h)
      : map(&t),
        c(int(t.shape[1])),
        h(int(t.shape[2])),
        w(int(t.shape[3])),
        sx(double(w) / in_w),
        sy(double(h) / in_h) {}
  /// Writes the c values at (x, y), L2-normalised and multiplied by `weight`, to out[0..c).
  void sample(double x, double y, float weight, float* out) const {
    const double mx = std::clamp(x * sx - 0.5, 0.0, double(w - 1)), my = std::clamp(y * sy - 0.5, 0.0, double(h - 1));
    const int x0 = int(mx), y0 = int(my), x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    const float fx = float(mx - x0), fy = float(my - y0);
    const float w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy), w10 = (1 - fx) * fy, w11 = fx * fy;
    const std::size_t plane = std::size_t(h) * std::size_t(w);
    const std::size_t i00 = std::size_t(y0) * w + x0, i01 = std::size_t(y0) * w + x1, i10 = std::size_t(y1) * w + x0,
                      i11 = std::size_t(y1) * w + x1;
    const float* base = map->values.data();
    double norm = 0;
    for (int k = 0; k < c; ++k) {
      const float* m = base + std::size_t(k) * plane;
      out[k] = w00 * m[i00] + w01 * m[i01] + w10 * m[i10] + w11 * m[i11];
      norm += double(out[k]) * out[k];
    }
    const float s = norm > 0 ? float(weight / std::sqrt(norm)) : 0.f;
    for (int k = 0; k < c; ++k) out[k] *= s;
  }
};

/// Fills the rows of vertices that received nothing: the feature of the nearest (along the edges) vertex that
/// did; vertices in no triangle take their Euclidean nearest seen vertex's.
Index fill_unseen(const Mesh& mesh, const std::vector<double>& weight, FeatureMatrix& f) {
  const Index n = mesh.num_vertices();
  auto adjacent = std::vector<std::vector<std::pair<int, double>>>(std::size_t(n));
  for (Index t = 0; t < mesh.num_triangles(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.triangles(t, k), b = mesh.triangles(t, (k + 1) % 3);
      const double d = (mesh.vertices.row(a) - mesh.vertices.row(b)).norm();
      adjacent[std::size_t(a)].push_back({b, d}), adjacent[std::size_t(b)].push_back({a, d});
    }
  std::vector<double> dist(std::size_t(n), HUGE_VAL);
  std::vector<int> from(std::size_t(n), -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (Index i = 0; i < n; ++i)
    if (weight[std::size_t(i)] > 0) dist[std::size_t(i)] = 0, from[std::size_t(i)] = int(i), queue.push({0.0, int(i)});
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[std::size_t(v)]) continue;
    for (const auto& [u, len] : adjacent[std::size_t(v)])
      if (d + len < dist[std::size_t(u)]) {
        dist[std::size_t(u)] = d + len, from[std::size_t(u)] = from[std::size_t(v)];
        queue.push({d + len, u});
      }
  }
  std::vector<Index> unreached, seen;
  for (Index i = 0; i < n; ++i) {
    if (weight[std::size_t(i)] > 0) seen.push_back(i);
    if (from[std::size_t(i)] < 0) unreached.push_back(i);
  }
  if (!unreached.empty()) {
    Points sites(Index(seen.size()), 3), queries(Index(unreached.size()), 3);
    for (std::size_t k = 0; k < seen.size(); ++k) sites.row(Index(k)) = mesh.vertices.row(seen[k]);
    for (std::size_t k = 0; k < unreached.size(); ++k) queries.row(Index(k)) = mesh.vertices.row(unreached[k]);
    const NearestPoints nearest = nearest_points(sites, queries, 1);
    for (std::size_t k = 0; k < unreached.size(); ++k)
      from[std::size_t(unreached[k])] = int(seen[std::size_t(nearest.ids[k])]);
  }
  Index filled = 0;
  for (Index i = 0; i < n; ++i)
    if (weight[std::size_t(i)] <= 0) f.row(i) = f.row(from[std::size_t(i)]), ++filled;
  return filled;
}

}  // namespace

class Diff3fOnnx final : public WithOptions<Descriptor, Diff3fOptions> {
  void declare(OptionSpecs<Diff3fOptions>& s) const override {
    s.path("model", &Diff3fOptions::model,
           "model card (YAML beside the .onnx: input tensor, size, channels, mean/std, feature maps with weights; "
           "relative to the config file)")
        .required();
    s.integer("elevations", &Diff3fOptions::elevations,
              "camera elevations, evenly spaced over the full circle from 0 degrees (Diff3F: 10)")
        .at_least(1)
        .at_most(64);
    s.integer("azimuths", &Diff3fOptions::azimuths,
              "camera azimuths per elevation, evenly spaced over the full circle (Diff3F: 10)")
        .at_least(1)
        .at_most(64);
    s.real("distance", &Diff3fOptions::distance,
           "camera distance from the bounding-box centre, in bounding-box diagonals")
        .greater_than(0)
        .at_most(100);
    s.real("fov", &Diff3fOptions::fov, "field of view in degrees (90: a focal length of 1 in normalised units)")
        .greater_than(1)
        .less_than(170);
    s.integer("resolution", &Diff3fOptions::resolution, "rendered view size in pixels (square)")
        .at_least(8)
        .at_most(4096);
    s.boolean("tile", &Diff3fOptions::tile,
              "place several views side by side in one network input when it is larger than a view (fewer network "
              "calls); otherwise each view is resampled to the input");
    s.integer("tile_gap", &Diff3fOptions::tile_gap, "background pixels between tiled views").at_least(0).at_most(1024);
    s.choice("unprojection", &Diff3fOptions::unprojection,
             "how a pixel's feature reaches the vertices: the hit triangle's three by barycentric weight, or every "
             "vertex within ball_radius of the hit point (Diff3F)");
    s.real("ball_radius", &Diff3fOptions::ball_radius,
           "ball_query radius in shape diameters (the largest vertex distance; Diff3F: 0.004 to 0.01)")
        .greater_than(0)
        .at_most(1);
    s.integer("ball_neighbours", &Diff3fOptions::ball_neighbours, "ball_query: at most this many vertices per pixel")
        .at_least(1)
        .at_most(1000);
    s.boolean("normalise", &Diff3fOptions::normalise, "L2-normalise each vertex's feature");
    s.choice("provider", &Diff3fOptions::provider,
             "ONNX Runtime execution provider (cuda only where the ONNX Runtime in use has it)");
    declare_threads(s, &Diff3fOptions::threads, "threads for rendering, the network and unprojection");
  }

  void check_options(Diff3fOptions& o, const Params& params) const override {
    try {
      card_ = onnx::read_model_card(o.model);
    } catch (const InputError& e) {
      throw params.error("model", e.what());
    }
    for (const onnx::Channel c : card_.input.channels)
      if (onnx::is_photo_channel(c))
        throw params.error("model", card_.card_file.string() + ": input channel '" + std::string(to_string(c)) +
                                        "' is a photograph's; diff3f_onnx feeds renders (grey, normal_x, normal_y, "
                                        "normal_z, depth, mask, zero)");
  }

  const onnx::Model& model(int threads) {
    const std::lock_guard lock(mutex_);
    if (!model_ || model_threads_ != threads) {
      onnx::SessionOptions so;
      so.intra_op_threads = threads;
      so.providers = {to_string(options().provider)};
      model_ = std::make_unique<onnx::Model>(card_, so);
      model_threads_ = threads;
    }
    return *model_;
  }

  Features do_describe(const Mesh& mesh, Context& context) override {
    const Diff3fOptions& o = options();
    const int threads = resolve_threads(o.threads, context);
    const auto t_start = std::chrono::steady_clock::now();
    const onnx::Model& net = model(threads);
    const onnx::InputSpec& in = card_.input;
    const Layout layout = plan_layout(in, o.resolution, o.tile, o.tile_gap);
    const Index n = mesh.num_vertices();

    // Memory: the input, the outputs the model declares (free dims taken as the input size), the views of one
    // call and the per-thread accumulators.
    double output_floats = 0, dims = 0;
    for (std::size_t k = 0; k < card_.outputs.size(); ++k) {
      const auto& s = net.output_shape(k);
      const double c = s[1] > 0 ? double(s[1]) : 1024.0, h = s[2] > 0 ? double(s[2]) : in.height,
                   w = s[3] > 0 ? double(s[3]) : in.width;
      output_floats += c * h * w;
      dims += c;
    }
    const double view_bytes = double(o.resolution) * o.resolution * 56.0;
    check_memory(
        4.0 * in.channels.size() * in.height * in.width + 8.0 * output_floats + layout.per_call() * view_bytes +
            8.0 * threads * double(n) * dims,
        "diff3f_onnx",
        "the network's input and outputs, " + plural(layout.per_call(), "view") + " and per-thread feature sums",
        "lower resolution or use fewer threads");

    const Points normals = mesh.has_normals() ? mesh.normals : vertex_normals(mesh);
    const Renderer renderer(mesh, normals, threads);
    const Eigen::Vector3d lo = mesh.vertices.colwise().minCoeff(), hi = mesh.vertices.colwise().maxCoeff();
    const Eigen::Vector3d centre = 0.5 * (lo + hi);
    const double diagonal = (hi - lo).norm();
    const std::vector<Camera> cameras = view_grid(o.elevations, o.azimuths, centre, o.distance * diagonal, o.fov);
    std::optional<PointIndex> balls;
    double radius = 0;
    if (o.unprojection == Unprojection::ball_query) {
      radius = o.ball_radius * diameter(mesh.vertices, threads);
      balls.emplace(mesh.vertices);
    }

    Index dim = -1;
    using Sums = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    std::vector<Sums> sums;  // per thread, n × dim
    std::vector<std::vector<double>> weights;
    double render_s = 0, network_s = 0, unproject_s = 0;
    Index calls = 0, foreground = 0;
    const int per_call = layout.per_call();
    onnx::Tensor input;
    input.shape = net.input_shape();
    input.values.resize(std::size_t(input.size()));
    const std::size_t C = in.channels.size(), H = std::size_t(in.height), W = std::size_t(in.width);
    const bool nchw = in.layout == onnx::Layout::nchw;

    for (std::size_t first = 0; first < cameras.size(); first += std::size_t(per_call)) {
      const std::size_t count = std::min(cameras.size() - first, std::size_t(per_call));
      auto t0 = std::chrono::steady_clock::now();
      std::vector<View> views;
      for (std::size_t k = 0; k < count; ++k) views.push_back(renderer.render(cameras[first + k], o.resolution));
      render_s += seconds_since(t0);

      // Compose the input: background everywhere, then each view in its cell.
      t0 = std::chrono::steady_clock::now();
      const auto put = [&](std::size_t y, std::size_t x, std::size_t c, float value) {
        const float v = float((value * in.scale - in.mean[c]) / in.std[c]);
        input.values[nchw ? (c * H + y) * W + x : (y * W + x) * C + c] = v;
      };
      for (std::size_t c = 0; c < C; ++c) {
        const float bg = background_value(in.channels[c], in.background);
        for (std::size_t y = 0; y < H; ++y)
          for (std::size_t x = 0; x < W; ++x) put(y, x, c, bg);
      }
      std::vector<std::pair<float, float>> near_far(count);
      for (std::size_t k = 0; k < count; ++k) {
        const View& v = views[k];
        float near = HUGE_VALF, far = 0;
        for (std::size_t p = 0; p < v.depth.size(); ++p)
          if (v.triangle[p] >= 0) near = std::min(near, v.depth[p]), far = std::max(far, v.depth[p]);
        near_far[k] = {near, far};
        const auto [ox, oy] = layout.origin(k);
        const int R = v.size;
#pragma omp parallel for schedule(static) num_threads(threads)
        for (int y = 0; y < layout.cell; ++y)
          for (int x = 0; x < layout.cell; ++x) {
            // Bilinear resampling of the view (the identity when the cell is the view).
            const double vx = std::clamp((x + 0.5) / layout.scale - 0.5, 0.0, double(R - 1));
            const double vy = std::clamp((y + 0.5) / layout.scale - 0.5, 0.0, double(R - 1));
            const int x0 = int(vx), y0 = int(vy), x1 = std::min(x0 + 1, R - 1), y1 = std::min(y0 + 1, R - 1);
            const float fx = float(vx - x0), fy = float(vy - y0);
            const std::size_t p00 = std::size_t(y0) * R + x0, p01 = std::size_t(y0) * R + x1,
                              p10 = std::size_t(y1) * R + x0, p11 = std::size_t(y1) * R + x1;
            for (std::size_t c = 0; c < C; ++c) {
              const auto val = [&](std::size_t p) {
                return channel_value(v, p, in.channels[c], in.background, near_far[k].first, near_far[k].second);
              };
              const float value = (1 - fx) * (1 - fy) * val(p00) + fx * (1 - fy) * val(p01) + (1 - fx) * fy * val(p10) +
                                  fx * fy * val(p11);
              put(std::size_t(oy + y), std::size_t(ox + x), c, value);
            }
          }
      }
      unproject_s += seconds_since(t0);

      t0 = std::chrono::steady_clock::now();
      const std::vector<onnx::Tensor> maps = net.run(input);
      network_s += seconds_since(t0);
      ++calls;

      t0 = std::chrono::steady_clock::now();
      std::vector<MapSampler> samplers;
      Index d = 0;
      for (const onnx::Tensor& m : maps) samplers.emplace_back(m, int(W), int(H)), d += m.shape[1];
      if (dim < 0) {
        dim = d;
        sums.assign(std::size_t(threads), Sums::Zero(n, dim));
        weights.assign(std::size_t(threads), std::vector<double>(std::size_t(n), 0.0));
      } else if (d != dim) {
        throw RunError("model '" + card_.model_file.string() + "': its feature maps changed size between calls (" +
                       std::to_string(dim) + " then " + std::to_string(d) + " channels)");
      }
      for (std::size_t k = 0; k < count; ++k) {
        const View& v = views[k];
        foreground += v.foreground();
        const auto [ox, oy] = layout.origin(k);
        const int R = v.size;
        std::vector<Index> hits;
        for (std::size_t p = 0; p < v.triangle.size(); ++p)
          if (v.triangle[p] >= 0) hits.push_back(Index(p));
        PointIndex::Balls ball;
        if (balls) {
          Points points(Index(hits.size()), 3);
          for (std::size_t h = 0; h < hits.size(); ++h)
            points.row(Index(h)) = v.point[std::size_t(hits[h])].cast<double>();
          ball = balls->within(points, radius, o.ball_neighbours, threads);
        }
#pragma omp parallel num_threads(threads)
        {
#ifdef _OPENMP
          const int t = omp_get_thread_num();
#else
          const int t = 0;
#endif
          Sums& sum = sums[std::size_t(t)];
          std::vector<double>& weight = weights[std::size_t(t)];
          auto f = std::vector<float>(std::size_t(dim));
#pragma omp for schedule(dynamic, 256)
          for (std::size_t h = 0; h < hits.size(); ++h) {
            const std::size_t p = std::size_t(hits[h]);
            const double x = ox + (double(p % std::size_t(R)) + 0.5) * layout.scale;
            const double y = oy + (double(p / std::size_t(R)) + 0.5) * layout.scale;
            float* out = f.data();
            for (std::size_t m = 0; m < samplers.size(); ++m) {
              samplers[m].sample(x, y, float(card_.outputs[m].weight), out);
              out += samplers[m].c;
            }
            const Eigen::Map<const Eigen::VectorXf> fv(f.data(), dim);
            if (balls) {
              for (Index b = ball.offsets[h]; b < ball.offsets[h + 1]; ++b) {
                const int vid = ball.ids[std::size_t(b)];
                sum.row(vid) += fv.cast<double>().transpose();
                weight[std::size_t(vid)] += 1.0;
              }
            } else {
              const int tri = v.triangle[p];
              const double bw[3] = {1.0 - v.u[p] - v.v[p], v.u[p], v.v[p]};
              for (int c = 0; c < 3; ++c) {
                if (!(bw[c] > 0)) continue;
                const int vid = mesh.triangles(tri, c);
                sum.row(vid) += bw[c] * fv.cast<double>().transpose();
                weight[std::size_t(vid)] += bw[c];
              }
            }
          }
        }
      }
      unproject_s += seconds_since(t0);
      context.progress("views", std::int64_t(first + count), std::int64_t(cameras.size()), "");
    }
    if (foreground == 0)
      throw InputError(mesh.name + ": no view sees the mesh (" + plural(Index(cameras.size()), "view") + " of " +
                       std::to_string(o.resolution) + " px at distance " + format_number(o.distance, 6) +
                       " diagonals, field of view " + format_number(o.fov, 6) +
                       " degrees, hit no triangle); check the mesh's faces, distance and fov");

    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t t = 1; t < sums.size(); ++t) {
      sums[0] += sums[t];
      for (Index i = 0; i < n; ++i) weights[0][std::size_t(i)] += weights[t][std::size_t(i)];
    }
    Features out;
    out.descriptor = "diff3f_onnx";
    out.values.resize(n, dim);
    Index seen = 0;
    for (Index i = 0; i < n; ++i) {
      const double w = weights[0][std::size_t(i)];
      if (w > 0) {
        out.values.row(i) = (sums[0].row(i) / w).cast<float>();
        ++seen;
      }
    }
    const Index filled = fill_unseen(mesh, weights[0], out.values);
    if (o.normalise)
      for (Index i = 0; i < n; ++i)
        if (const float norm = out.values.row(i).norm(); norm > 0) out.values.row(i) /= norm;
    unproject_s += seconds_since(t0);

    context.metric("views", double(cameras.size()));
    context.metric("network_calls", double(calls));
    context.metric("views_per_call", double(per_call));
    context.metric("feature_dimension", double(dim));
    context.metric("foreground_pixels", double(foreground));
    context.metric("seen_vertices", double(seen));
    context.metric("filled_vertices", double(filled));
    context.metric("render_seconds", render_s);
    context.metric("network_seconds", network_s);
    context.metric("unproject_seconds", unproject_s);
    context.metric("total_seconds", seconds_since(t_start));
    context.log(mesh.name + ": " + plural(Index(cameras.size()), "view") + " in " + plural(calls, "network call") +
                " (" + card_.name + "), " + std::to_string(dim) + "-D features; " + std::to_string(seen) + " of " +
                std::to_string(n) + " vertices seen");
    return out;
  }

  mutable onnx::ModelCard card_;
  std::mutex mutex_;
  std::unique_ptr<onnx::Model> model_;
  int model_threads_ = 0;
};

}  // namespace twosq::plugins::diff3f

TWOSQ_PLUGIN("diff3f_onnx", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::diff3f::Diff3fOnnx>(
      "diff3f_onnx",
      "Diff3F-style features: multi-view Embree renders through a pretrained 2D network (ONNX Runtime, described by "
      "a model card), unprojected to the vertices");
})

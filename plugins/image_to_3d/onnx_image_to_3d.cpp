// `onnx_image_to_3d` generator: a Hunyuan3D-2-shaped image-to-3D model on ONNX Runtime, described by a model card
// (configs/models/README.md, "Image-to-3D cards"): conditioner (image → condition tokens), denoiser (flow-matching
// velocity of the shape latents), shape decoder (latents → decoder state once; then query points → occupancy
// logits). The latents are sampled with classifier-free guidance, the occupancy grid decoded coarse to fine and
// iso-surfaced at the level, then cleaned, decimated and coloured from the image.

#include <algorithm>
#include <cmath>
#include <mutex>
#include <random>

#include "image_input.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/image3d/hunyuan.hpp"
#include "twosq/image3d/meshing.hpp"
#include "twosq/io.hpp"
#include "twosq/onnx/onnx.hpp"
#include "twosq/options.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"
#include "twosq/yaml.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins::image3d {

using namespace ::twosq::image3d;  // the iso-surface, cleanup, decimation, sampling and decoding

TWOSQ_ENUM(Unconditional, zeros, blank_image);
TWOSQ_ENUM(Decoding, hierarchical, dense);
TWOSQ_ENUM(Provider, cpu, cuda);

/// An image-to-3D model card.
struct ImageTo3dCard {
  fs::path card_file;
  std::string name, licence, source;
  // conditioner: image [1, 3, size, size] (RGB in [0, 1] fed as (v − mean)/std) → condition [1, L, D]
  fs::path conditioner;
  std::string image_input, condition_output;
  int image_size = 512;
  std::vector<double> mean{0.5, 0.5, 0.5}, std{0.5, 0.5, 0.5};
  // denoiser: latents [1, T, C], timestep [1], condition [1, L, D] → velocity [1, T, C]
  fs::path denoiser;
  std::string latents_input, timestep_input, denoiser_condition_input, velocity_output;
  Unconditional unconditional = Unconditional::zeros;
  // decoder: latents / scale_factor → state (any shape); state + points [1, N, 3] → logits [1, N] or [1, N, 1]
  fs::path decoder_state, decoder_query;
  std::string state_latents_input, state_output, query_state_input, points_input, logits_output;
  std::int64_t tokens = 3072, channels = 64;
  double scale_factor = 0.9990943042622529;
};

namespace {

constexpr std::uintmax_t kMaxCardBytes = 1 << 20;

struct CardHead {
  std::string name, licence, source;
  std::vector<double> latent_shape{3072, 64};
  double scale_factor = 0.9990943042622529;
};

struct ConditionerSection {
  fs::path model;
  std::string image, output;
  int size = 512;
  std::vector<double> mean{0.5, 0.5, 0.5}, std{0.5, 0.5, 0.5};
};

struct DenoiserSection {
  fs::path model;
  std::string latents, timestep, condition, output;
  Unconditional unconditional = Unconditional::zeros;
};

struct DecoderSection {
  fs::path state_model, query_model;
  std::string latents, state, points, logits;
};

/// A section's strings must not be empty and its models must be regular files.
void check_section(const ConfigNode& section, const std::vector<std::pair<std::string, std::string>>& texts,
                   const std::vector<std::pair<std::string, fs::path>>& models) {
  for (const auto& [key, value] : texts)
    if (value.empty()) {
      const ConfigNode& v = *section.find(key);
      throw ConfigError(v.mark, v.path, "expected a non-empty string, got ''");
    }
  for (const auto& [key, path] : models)
    if (const std::string problem = regular_file_problem(path, "model file"); !problem.empty()) {
      const ConfigNode& v = *section.find(key);
      throw ConfigError(v.mark, v.path, problem);
    }
}

void read_conditioner(const ConfigNode& root, ImageTo3dCard& c) {
  const ConfigNode& node = require_map(root, "conditioner", {"model", "image", "size", "mean", "std", "output"});
  const auto o = read_options<ConditionerSection>(&node, "the card's conditioner", [](auto& s) {
    s.path("model", &ConditionerSection::model, "its ONNX file, relative to the card").required();
    s.string("image", &ConditionerSection::image, "its input: the image [1, 3, size, size]").required();
    s.integer("size", &ConditionerSection::size, "the image's side").at_least(16).at_most(4096);
    s.real_list("mean", &ConditionerSection::mean, "R, G, B: the image is fed as (v − mean) / std").size(3);
    s.real_list("std", &ConditionerSection::std, "R, G, B").size(3).greater_than(0);
    s.string("output", &ConditionerSection::output, "its output: the condition tokens [1, L, D]").required();
  });
  check_section(node, {{"image", o.image}, {"output", o.output}}, {{"model", o.model}});
  c.conditioner = o.model;
  c.image_input = o.image;
  c.condition_output = o.output;
  c.image_size = o.size;
  c.mean = o.mean;
  c.std = o.std;
}

void read_denoiser(const ConfigNode& root, ImageTo3dCard& c) {
  const ConfigNode& node =
      require_map(root, "denoiser", {"model", "latents", "timestep", "condition", "output", "unconditional"});
  const auto o = read_options<DenoiserSection>(&node, "the card's denoiser", [](auto& s) {
    s.path("model", &DenoiserSection::model, "its ONNX file, relative to the card").required();
    s.string("latents", &DenoiserSection::latents, "its input: the latents [1, T, C]").required();
    s.string("timestep", &DenoiserSection::timestep, "its input: the timestep [1]").required();
    s.string("condition", &DenoiserSection::condition, "its input: the condition tokens [1, L, D]").required();
    s.string("output", &DenoiserSection::output, "its output: the velocity [1, T, C]").required();
    s.choice("unconditional", &DenoiserSection::unconditional, "the condition of the unconditional branch");
  });
  check_section(node,
                {{"latents", o.latents}, {"timestep", o.timestep}, {"condition", o.condition}, {"output", o.output}},
                {{"model", o.model}});
  c.denoiser = o.model;
  c.latents_input = o.latents;
  c.timestep_input = o.timestep;
  c.denoiser_condition_input = o.condition;
  c.velocity_output = o.output;
  c.unconditional = o.unconditional;
}

void read_decoder(const ConfigNode& root, ImageTo3dCard& c) {
  const ConfigNode& node =
      require_map(root, "decoder", {"state_model", "latents", "state", "query_model", "points", "logits"});
  const auto o = read_options<DecoderSection>(&node, "the card's decoder", [](auto& s) {
    s.path("state_model", &DecoderSection::state_model, "latents / scale_factor → state; relative to the card")
        .required();
    s.string("latents", &DecoderSection::latents, "the state model's input").required();
    s.string("state", &DecoderSection::state, "the state model's output and the query model's input").required();
    s.path("query_model", &DecoderSection::query_model, "state + points → logits; relative to the card").required();
    s.string("points", &DecoderSection::points, "the query model's input: points [1, N, 3]").required();
    s.string("logits", &DecoderSection::logits, "the query model's output: [1, N] or [1, N, 1]").required();
  });
  check_section(node, {{"latents", o.latents}, {"state", o.state}, {"points", o.points}, {"logits", o.logits}},
                {{"state_model", o.state_model}, {"query_model", o.query_model}});
  c.decoder_state = o.state_model;
  c.state_latents_input = o.latents;
  c.state_output = c.query_state_input = o.state;
  c.decoder_query = o.query_model;
  c.points_input = o.points;
  c.logits_output = o.logits;
}

}  // namespace

ImageTo3dCard read_image_to_3d_card(const fs::path& card_file) {
  try {
    const ConfigNode root = read_yaml_map(card_file, "model card", kMaxCardBytes);
    if (!root.find("conditioner") && root.find("input"))
      throw InputError(card_file.string() +
                       ": this is the card of an image network (model, input, outputs); onnx_image_to_3d needs an "
                       "image-to-3D card (conditioner, denoiser, decoder; configs/models/README.md)");
    const std::vector<std::string> sections{"conditioner", "denoiser", "decoder"};
    check_keys(root,
               {"name", "licence", "source", "conditioner", "denoiser", "decoder", "latent_shape", "scale_factor"},
               "key", " of the model card");
    const ConfigNode head_node = without_keys(root, sections);
    const auto head = read_options<CardHead>(&head_node, "the model card", [](OptionSpecs<CardHead>& s) {
      s.string("name", &CardHead::name, "for messages and logs").required();
      s.string("licence", &CardHead::licence, "what the weights may be used for").required();
      s.string("source", &CardHead::source, "where the weights come from");
      s.real_list("latent_shape", &CardHead::latent_shape, "[tokens, channels], integers").size(2);
      s.real("scale_factor", &CardHead::scale_factor, "the latents are divided by it before decoding").greater_than(0);
    });
    check_section(root, {{"name", head.name}, {"licence", head.licence}}, {});
    ImageTo3dCard c;
    c.card_file = card_file;
    c.name = head.name;
    c.licence = head.licence;
    c.source = head.source;
    c.scale_factor = head.scale_factor;
    if (const ConfigNode* shape = root.find("latent_shape")) {
      const double limits[2] = {double(1 << 20), double(1 << 16)};
      for (std::size_t i = 0; i < 2; ++i)
        if (head.latent_shape[i] != std::floor(head.latent_shape[i]) || head.latent_shape[i] < 1 ||
            head.latent_shape[i] > limits[i])
          throw ConfigError(
              shape->items[i].mark, shape->items[i].path,
              "expected an integer in [1, " + format_number(limits[i], 12) + "], got " + shape->items[i].describe());
      c.tokens = std::int64_t(head.latent_shape[0]);
      c.channels = std::int64_t(head.latent_shape[1]);
      if (c.tokens * c.channels > (std::int64_t(1) << 28))
        throw ConfigError(shape->mark, shape->path, "more than 2^28 latent values");
    }
    read_conditioner(root, c);
    read_denoiser(root, c);
    read_decoder(root, c);
    return c;
  } catch (const ConfigError& e) {
    throw InputError(e.what());
  }
}

struct ImageTo3dOptions {
  ImageInput input;
  fs::path model;
  int steps = 50;
  double guidance_scale = 5.0;
  int resolution = 384;
  int min_resolution = 63;
  Decoding decoding = Decoding::hierarchical;
  double box = 1.01;
  double level = 0.0;
  double band = 0.95;
  std::int64_t chunk = 8000;
  std::int64_t face_budget = 40000;
  double min_component = 0.005;
  bool colours = true;
  Provider provider = Provider::cpu;
  int threads = 0;
};

namespace {

/// The card's networks, loaded and checked against it.
struct Networks {
  std::unique_ptr<onnx::Graph> conditioner, denoiser, state, query;
};

std::string who_of(const ImageTo3dCard& c, const fs::path& model) {
  return "model '" + model.string() + "' (card " + c.card_file.string() + ")";
}

}  // namespace

class OnnxImageTo3d final : public WithOptions<Generator, ImageTo3dOptions> {
  void declare(OptionSpecs<ImageTo3dOptions>& s) const override {
    declare_image_input(s, &ImageTo3dOptions::input);
    s.path("model", &ImageTo3dOptions::model,
           "image-to-3D model card (YAML: conditioner, denoiser and decoder graphs with their tensor names; "
           "configs/models/README.md)")
        .required();
    s.integer("steps", &ImageTo3dOptions::steps,
              "flow-matching times τ = linspace(0, 1, steps) (steps − 1 Euler steps; Hunyuan3D-2: 50)")
        .at_least(2)
        .at_most(1000);
    s.real("guidance_scale", &ImageTo3dOptions::guidance_scale,
           "classifier-free guidance v_u + s·(v_c − v_u); 1: conditional only (Hunyuan3D-2: 5)")
        .at_least(0)
        .at_most(100);
    s.integer("resolution", &ImageTo3dOptions::resolution,
              "query grid cells per axis at the finest level ((resolution + 1)³ nodes; Hunyuan3D-2: 384)")
        .at_least(8)
        .at_most(1024);
    s.integer("min_resolution", &ImageTo3dOptions::min_resolution,
              "coarsest level: resolution halved while even and >= this (a resolution below it is decoded "
              "densely)")
        .at_least(4)
        .at_most(1024);
    s.choice("decoding", &ImageTo3dOptions::decoding,
             "coarse to fine (decode only near the level set at each finer level) or every node");
    s.real("box", &ImageTo3dOptions::box, "the grid spans [−box, box]³").greater_than(0).at_most(100);
    s.real("level", &ImageTo3dOptions::level, "iso-level on the decoder's logits (inside: above it)")
        .at_least(-1e6)
        .at_most(1e6);
    s.real("band", &ImageTo3dOptions::band, "refine nodes whose |logit − level| is below this, besides sign changes")
        .at_least(0)
        .at_most(1e6);
    s.integer("chunk", &ImageTo3dOptions::chunk, "query points per decoder call")
        .at_least(1)
        .at_most(std::int64_t(1) << 24);
    s.integer("face_budget", &ImageTo3dOptions::face_budget, "decimate to at most this many triangles")
        .at_least(100)
        .at_most(10'000'000);
    s.real("min_component", &ImageTo3dOptions::min_component,
           "remove connected components with fewer than this fraction of the faces (floaters)")
        .at_least(0)
        .less_than(1);
    s.boolean("colours", &ImageTo3dOptions::colours, "vertex colours projected from the image along z");
    s.choice("provider", &ImageTo3dOptions::provider, "ONNX Runtime execution provider");
    declare_threads(s, &ImageTo3dOptions::threads, "threads for the networks");
  }

  void check_options(ImageTo3dOptions& o, const Params& params) const override {
    check_image_input(o.input, params);
    try {
      card_ = read_image_to_3d_card(o.model);
    } catch (const InputError& e) {
      throw params.error("model", e.what());
    }
  }

  /// Loads the four graphs and checks every tensor the card names against them.
  Networks load(int threads) const {
    const ImageTo3dCard& c = card_;
    onnx::SessionOptions so;
    so.intra_op_threads = threads;
    so.providers = {to_string(options().provider)};
    Networks n;
    n.conditioner = std::make_unique<onnx::Graph>(c.conditioner, so, who_of(c, c.conditioner));
    n.conditioner->require_input(c.image_input, {1, 3, c.image_size, c.image_size}, "the RGB image");
    n.conditioner->require_output(c.condition_output, {1, -1, -1}, "condition tokens");
    n.denoiser = std::make_unique<onnx::Graph>(c.denoiser, so, who_of(c, c.denoiser));
    n.denoiser->require_input(c.latents_input, {1, c.tokens, c.channels}, "the latents");
    n.denoiser->require_input(c.timestep_input, {1}, "the time τ in [0, 1]");
    n.denoiser->require_input(c.denoiser_condition_input, {1, -1, -1}, "condition tokens");
    n.denoiser->require_output(c.velocity_output, {1, c.tokens, c.channels}, "the velocity");
    n.state = std::make_unique<onnx::Graph>(c.decoder_state, so, who_of(c, c.decoder_state));
    n.state->require_input(c.state_latents_input, {1, c.tokens, c.channels}, "the latents / scale_factor");
    const auto& outs = n.state->outputs();
    const auto it = std::find_if(outs.begin(), outs.end(), [&](const auto& t) { return t.name == c.state_output; });
    const std::vector<std::int64_t> state_shape = it == outs.end() ? std::vector<std::int64_t>{} : it->shape;
    n.state->require_output(c.state_output, std::vector<std::int64_t>(std::max<std::size_t>(1, state_shape.size()), -1),
                            "the decoder state");
    n.query = std::make_unique<onnx::Graph>(c.decoder_query, so, who_of(c, c.decoder_query));
    n.query->require_input(c.query_state_input, std::vector<std::int64_t>(state_shape.size(), -1), "the decoder state");
    n.query->require_input(c.points_input, {1, -1, 3}, "query points");
    const auto& q = n.query->outputs();
    const auto lit = std::find_if(q.begin(), q.end(), [&](const auto& t) { return t.name == c.logits_output; });
    n.query->require_output(c.logits_output,
                            lit != q.end() && lit->shape.size() == 3 ? std::vector<std::int64_t>{1, -1, 1}
                                                                     : std::vector<std::int64_t>{1, -1},
                            "occupancy logits");
    return n;
  }

  Mesh do_generate(Context& context) override {
    const ImageTo3dOptions& o = options();
    const ImageTo3dCard& c = card_;
    const std::string who = "onnx_image_to_3d";
    GridDecoding grid;
    grid.resolution = o.resolution, grid.min_resolution = o.min_resolution, grid.box = o.box, grid.level = o.level;
    grid.band = o.band, grid.chunk = o.chunk, grid.hierarchical = o.decoding == Decoding::hierarchical;
    check_memory(decoding_bytes(grid) * 1.5, who,
                 "decoding a " + std::to_string(o.resolution + 1) + "³ grid (resolution " +
                     std::to_string(o.resolution) + ") and its iso-surface",
                 "; lower resolution");
    const int threads = resolve_threads(o.threads, context);
    const Networks net = load(threads);
    const Foreground fg = load_foreground(o.input, c.image_size, threads, context, who);

    // Condition tokens of the image (and of a blank one for the unconditional branch, when the card says so).
    auto condition = [&](const Image& image) {
      onnx::Tensor t;
      const int S = c.image_size;
      t.shape = {1, 3, S, S};
      t.values.resize(std::size_t(3) * S * S);
      for (int k = 0; k < 3; ++k)
        for (std::size_t p = 0; p < std::size_t(S) * S; ++p)
          t.values[std::size_t(k) * S * S + p] =
              float((image.pixels[p * 3 + std::size_t(k)] / 255.0 - c.mean[std::size_t(k)]) / c.std[std::size_t(k)]);
      return std::move(net.conditioner->run({{c.image_input, &t}}, {c.condition_output}).at(0));
    };
    const onnx::Tensor cond = condition(fg.view.image);
    onnx::Tensor uncond;
    if (c.unconditional == Unconditional::zeros) {
      uncond.shape = cond.shape;
      uncond.values.assign(cond.values.size(), 0.f);
    } else {
      Image blank = fg.view.image;
      std::fill(blank.pixels.begin(), blank.pixels.end(), std::uint8_t(255));
      uncond = condition(blank);
    }

    // Latents: Gaussian noise from the run's seed, integrated to τ = 1.
    std::mt19937_64 rng(context.seed());
    std::normal_distribution<float> normal(0.f, 1.f);
    std::vector<float> x0(std::size_t(c.tokens * c.channels));
    for (float& v : x0) v = normal(rng);
    FlowSampling sampling{o.steps, o.guidance_scale};
    onnx::Tensor latents, timestep;
    latents.shape = {1, c.tokens, c.channels};
    timestep.shape = {1};
    timestep.values = {0.f};
    const std::vector<float> z =
        sample_flow(std::move(x0), sampling, [&](const std::vector<float>& x, double tau, bool conditional) {
          latents.values = x;
          timestep.values[0] = float(tau);
          const onnx::Tensor* k = conditional ? &cond : &uncond;
          onnx::Tensor v = std::move(
              net.denoiser
                  ->run({{c.latents_input, &latents}, {c.timestep_input, &timestep}, {c.denoiser_condition_input, k}},
                        {c.velocity_output})
                  .at(0));
          return std::move(v.values);
        });
    for (float v : z)
      if (!std::isfinite(v))
        throw RunError(who + ": " + who_of(c, c.denoiser) + ": the sampled latents are not finite");
    context.metric("denoiser_evaluations", flow_evaluations(sampling));

    // The decoder: state once, then the grid.
    latents.values = z;
    for (float& v : latents.values) v = float(v / c.scale_factor);
    const onnx::Tensor state = std::move(net.state->run({{c.state_latents_input, &latents}}, {c.state_output}).at(0));
    onnx::Tensor points;
    const std::string query_who = who_of(c, c.decoder_query);
    const DecodedGrid decoded = decode_grid(grid, [&](const float* p, std::int64_t n, float* out) {
      points.shape = {1, n, 3};
      points.values.assign(p, p + 3 * n);
      const onnx::Tensor logits =
          net.query->run({{c.query_state_input, &state}, {c.points_input, &points}}, {c.logits_output}).at(0);
      if (logits.size() != n)
        throw RunError(who + ": " + query_who + ": output '" + c.logits_output + "' has " +
                       std::to_string(logits.size()) + " values for " + std::to_string(n) + " query points");
      for (std::int64_t i = 0; i < n; ++i)
        out[i] = std::isfinite(logits.values[std::size_t(i)]) ? logits.values[std::size_t(i)] : -1e4f;
    });
    context.metric("queries", double(decoded.queries));
    context.metric("dense_queries", double(decoded.dense_queries));
    context.metric("query_fraction", double(decoded.queries) / double(decoded.dense_queries));
    const auto [lo, hi] = std::minmax_element(decoded.volume.values.begin(), decoded.volume.values.end());
    if (!(*hi > o.level) || !(*lo < o.level))
      throw InputError(who + ": the decoded occupancy has no surface at level " + format_number(o.level, 4) +
                       ": the logits lie in [" + format_number(*lo, 4) + ", " + format_number(*hi, 4) +
                       "] over the grid; set level between them (Hunyuan3D-2's decoders: 0)");

    Mesh mesh = iso_surface(decoded.volume, o.level);
    const Cleanup cl = clean(mesh, o.min_component);
    const std::int64_t decimated = decimate(mesh, o.face_budget);
    if (mesh.num_triangles() == 0) throw RunError(who + ": no surface is left after removing floaters");
    mesh.name = o.input.image.string();
    mesh.normals = vertex_normals(mesh);
    if (o.colours) {
      // The mesh's front (x, y) box is fitted to the mask's box in the recentred image.
      const Eigen::RowVector3d mn = mesh.vertices.colwise().minCoeff(), mx = mesh.vertices.colwise().maxCoeff();
      int u0 = c.image_size, v0 = c.image_size, u1 = -1, v1 = -1;
      for (int y = 0; y < c.image_size; ++y)
        for (int x = 0; x < c.image_size; ++x)
          if (fg.view.mask.values[std::size_t(y) * c.image_size + x] >= o.input.mask_threshold)
            u0 = std::min(u0, x), u1 = std::max(u1, x), v0 = std::min(v0, y), v1 = std::max(v1, y);
      const double pixels = std::max(u1 - u0 + 1, v1 - v0 + 1), units = std::max(mx.x() - mn.x(), mx.y() - mn.y());
      const double unit_per_pixel = units / pixels, extent = unit_per_pixel * c.image_size;
      const double cx = 0.5 * (mn.x() + mx.x()), cy = 0.5 * (mn.y() + mx.y());
      const double x0 = cx - unit_per_pixel * 0.5 * (u0 + u1 + 1), y0 = cy + unit_per_pixel * 0.5 * (v0 + v1 + 1);
      mesh.colours = project_colours(mesh.vertices, fg.view.image, x0, y0, extent);
    }
    context.metric("floater_faces", double(cl.floater_faces));
    context.metric("degenerate_faces", double(cl.degenerate_faces));
    context.metric("decimated_faces", double(decimated));
    context.metric("vertices", double(mesh.num_vertices()));
    context.metric("triangles", double(mesh.num_triangles()));
    context.metric("surface_area", surface_area(mesh));
    report_keyframe(mesh, o.face_budget, context, who);
    context.log(who + ": " + c.name + ": " + std::to_string(flow_evaluations(sampling)) + " denoiser calls, " +
                std::to_string(decoded.queries) + " decoder queries (" +
                format_number(100.0 * double(decoded.queries) / double(decoded.dense_queries), 3) +
                " % of the dense grid), " + std::to_string(mesh.num_vertices()) + " vertices, " +
                std::to_string(mesh.num_triangles()) + " triangles (frame: the decoder's, [−box, box]³)");
    return mesh;
  }

  mutable ImageTo3dCard card_;
};

void register_onnx_image_to_3d(Registrar& r) {
  r.add<OnnxImageTo3d>("onnx_image_to_3d",
                       "a Hunyuan3D-2-shaped image-to-3D model on ONNX Runtime behind a model card: conditioner, "
                       "flow-matching denoiser with classifier-free guidance, shape decoder queried coarse to fine, "
                       "iso-surface (VTK FlyingEdges3D), floaters removed, quadric decimation, colours from the image");
}

}  // namespace twosq::plugins::image3d

// `gltf` exporter: the sequence as one binary glTF (animation.glb) that plays as it is in Blender and three.js.
//   - the mesh at t = 0: POSITION, NORMAL (area-weighted, per frame), TEXCOORD_0 and the base-colour texture
//     (PNG) when the mesh has them, COLOR_0 for vertex colours; indices as unsigned int;
//   - one morph target per later frame: POSITION (and NORMAL) deltas against frame 0, each with min/max;
//   - one animation over the morph weights: at frame k's time k / fps the weights are the unit vector of target k
//     (frame 0: all zero), LINEAR in between, so the mesh passes through every frame and blends straight between
//     neighbours. The vertex order is the mesh's in every frame.
// Frames are sampled as the deformation produces them and appended to the binary buffer as deltas (float32): the
// memory is the file's size plus one frame. tinygltf serialises the JSON; the binary chunk is written from the buffer
// itself (no copy), atomically.
#include <tiny_gltf.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/image/image.hpp"
#include "twosq/io.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

namespace {

struct GltfOptions {
  int frames = 30;
  double fps = 24;
  bool normals = true;
};

/// Appends raw bytes to the buffer (4-byte aligned: every element here is 4 bytes wide).
class Buffer {
 public:
  std::size_t append(const void* data, std::size_t bytes) {
    const std::size_t offset = data_.size();
    data_.resize(offset + bytes);
    std::memcpy(data_.data() + offset, data, bytes);
    return offset;
  }
  std::size_t size() const { return data_.size(); }
  /// Pads to a multiple of 4 bytes (after data of another width, such as a PNG).
  void pad() { data_.resize((data_.size() + 3) / 4 * 4, 0); }
  std::vector<unsigned char>& data() { return data_; }

 private:
  std::vector<unsigned char> data_;
};

/// A buffer view plus accessor over `count` elements of `type` (float components unless `component` says other).
int add_accessor(tinygltf::Model& model, std::size_t offset, std::size_t bytes, std::size_t count, int type,
                 int component, int target, std::vector<double> min = {}, std::vector<double> max = {}) {
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = offset;
  view.byteLength = bytes;
  if (target) view.target = target;
  model.bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = int(model.bufferViews.size() - 1);
  a.componentType = component;
  a.count = count;
  a.type = type;
  a.minValues = std::move(min);
  a.maxValues = std::move(max);
  model.accessors.push_back(a);
  return int(model.accessors.size() - 1);
}

/// Float32 rows of a 3-column matrix, with their per-column min and max.
struct Vec3s {
  std::vector<float> values;
  std::vector<double> min = {0, 0, 0}, max = {0, 0, 0};
};
Vec3s floats(const Points& p) {
  Vec3s out;
  out.values.resize(std::size_t(p.rows()) * 3);
  for (int c = 0; c < 3; ++c) {
    out.min[std::size_t(c)] = std::numeric_limits<double>::infinity();
    out.max[std::size_t(c)] = -std::numeric_limits<double>::infinity();
  }
  for (Index i = 0; i < p.rows(); ++i)
    for (int c = 0; c < 3; ++c) {
      const float v = float(p(i, c));
      out.values[std::size_t(i) * 3 + std::size_t(c)] = v;
      out.min[std::size_t(c)] = std::min(out.min[std::size_t(c)], double(v));
      out.max[std::size_t(c)] = std::max(out.max[std::size_t(c)], double(v));
    }
  return out;
}

}  // namespace

/// Writes `model` as a GLB whose binary chunk is `bin` (the model's one buffer left empty): tinygltf serialises the
/// JSON, the buffer's length is set in it, and the binary chunk goes from `bin` straight to the file — the buffer is
/// held once, not also inside tinygltf's model and its serialised copy.
void write_glb(const tinygltf::Model& model, const std::vector<unsigned char>& bin, const fs::path& path,
               const fs::path& name) {
  std::ostringstream text;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, text, false, false))
    throw RunError(name.string() + ": tinygltf could not serialise the scene");
  nlohmann::json json = nlohmann::json::parse(text.str());
  json["buffers"][0].erase("uri");
  json["buffers"][0]["byteLength"] = bin.size();
  std::string chunk = json.dump();
  chunk.resize((chunk.size() + 3) / 4 * 4, ' ');  // the JSON chunk is padded with spaces, the binary one with zeros
  const std::size_t bin_padded = (bin.size() + 3) / 4 * 4;
  const std::uint64_t total = 12 + 8 + chunk.size() + 8 + bin_padded;
  if (total > 0xffffffffull)
    throw InputError(name.string() + ": the GLB would be " + std::to_string(total) +
                     " bytes, above the format's 4 GiB (its lengths are 32-bit)");
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  auto u32 = [&](std::uint64_t v) {
    const unsigned char b[4] = {static_cast<unsigned char>(v), static_cast<unsigned char>(v >> 8),
                                static_cast<unsigned char>(v >> 16), static_cast<unsigned char>(v >> 24)};
    out.write(reinterpret_cast<const char*>(b), 4);
  };
  out.write("glTF", 4);
  u32(2);
  u32(total);
  u32(chunk.size());
  out.write("JSON", 4);
  out.write(chunk.data(), std::streamsize(chunk.size()));
  u32(bin_padded);
  out.write("BIN\0", 4);
  out.write(reinterpret_cast<const char*>(bin.data()), std::streamsize(bin.size()));
  const char zeros[4] = {0, 0, 0, 0};
  out.write(zeros, std::streamsize(bin_padded - bin.size()));
  out.flush();
  if (!out) throw RunError(name.string() + ": writing the file failed (disk full?)");
}

class GltfExporter final : public WithOptions<Exporter, GltfOptions> {
  using O = GltfOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.integer("frames", &O::frames,
              "frames sampled at t = 0 … 1 inclusive (one morph target per frame after the first)")
        .at_least(2)
        .at_most(10000);
    s.real("fps", &O::fps, "frames per second of the animation").at_least(0.1).at_most(1000);
    s.boolean("normals", &O::normals, "per-frame vertex normals (NORMAL and its morph deltas)");
  }

  std::vector<fs::path> do_write(const ExportInputs& inputs, Context& context) override {
    const Deformation& deformation = *inputs.deformation;
    const Mesh& mesh = *inputs.mesh;
    const O& o = options();
    const Index n = mesh.num_vertices();
    const std::size_t targets = std::size_t(o.frames - 1);
    const double per_frame = double(n) * (o.normals ? 24.0 : 12.0);
    // The binary chunk: the base mesh (positions, normals, indices, colours, UVs, the texture as PNG — at most about
    // its pixels), one morph target per frame after the first, the keyframe times and weights.
    auto glb_bytes = [&](double frames) {
      const double base = per_frame + double(mesh.num_triangles()) * 12.0 + double(mesh.colours.rows()) * 16.0 +
                          double(mesh.uvs.rows()) * 8.0 + double(mesh.texture.pixels.size()) * 1.01 + 4096.0;
      return base + (frames - 1) * per_frame + frames * 4.0 + frames * (frames - 1) * 4.0 + 65536.0;  // + the JSON
    };
    // A GLB's header and chunk lengths are 32-bit: the whole file stays under 4 GiB.
    constexpr double kGlbLimit = 4294967295.0;
    if (glb_bytes(double(o.frames)) > kGlbLimit) {
      int fit = o.frames;
      while (fit >= 2 && glb_bytes(double(fit)) > kGlbLimit) --fit;
      throw InputError("gltf: " + std::to_string(o.frames) + " frames of " + std::to_string(n) +
                       " vertices make a GLB of about " + format_number(glb_bytes(double(o.frames)) / 1073741824.0, 3) +
                       " GiB, above the format's 4 GiB (its lengths are 32-bit); " +
                       (fit >= 2
                            ? "at most " + std::to_string(fit) + " frames fit (frames: " + std::to_string(fit) + ")"
                            : std::string("not even 2 frames fit")) +
                       ", or export the frames with ply_sequence");
    }
    // Held at once: the buffer and the frames' positions and normals it is filled from (one frame at a time).
    check_memory(glb_bytes(double(o.frames)) + 2 * per_frame + double(mesh.texture.pixels.size()) * 2.0, "gltf",
                 std::to_string(o.frames) + " frames of " + std::to_string(n) + " vertices", " (fewer frames)");

    tinygltf::Model model;
    model.asset.version = "2.0";
    model.asset.generator = "twosquared " TWOSQ_SDK_VERSION;
    Buffer buffer;
    buffer.data().reserve(std::size_t(glb_bytes(double(o.frames))));  // no reallocation: it is held once
    tinygltf::Primitive primitive;
    primitive.mode = TINYGLTF_MODE_TRIANGLES;

    // Indices.
    std::vector<std::uint32_t> indices(std::size_t(mesh.num_triangles()) * 3);
    for (Index f = 0; f < mesh.num_triangles(); ++f)
      for (int j = 0; j < 3; ++j) indices[std::size_t(f) * 3 + std::size_t(j)] = std::uint32_t(mesh.triangles(f, j));
    primitive.indices =
        add_accessor(model, buffer.append(indices.data(), indices.size() * 4), indices.size() * 4, indices.size(),
                     TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);

    // Frames: frame 0 is the base mesh, every later one a morph target of deltas.
    Points base, base_normals;
    std::vector<std::map<std::string, int>> morphs;
    std::vector<std::string> names;
    deformation.for_each_frame(mesh.vertices, o.frames, [&](Index k, double, const Points& positions) {
      context.progress("frames", k + 1, o.frames, "");  // frame k is computed
      Points normals;
      if (o.normals) normals = vertex_normals(moved(mesh, positions));
      if (k == 0) {
        base = positions;
        base_normals = normals;
        const Vec3s p = floats(positions);
        primitive.attributes["POSITION"] = add_accessor(
            model, buffer.append(p.values.data(), p.values.size() * 4), p.values.size() * 4, std::size_t(n),
            TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TARGET_ARRAY_BUFFER, p.min, p.max);
        if (o.normals) {
          const Vec3s q = floats(normals);
          primitive.attributes["NORMAL"] = add_accessor(model, buffer.append(q.values.data(), q.values.size() * 4),
                                                        q.values.size() * 4, std::size_t(n), TINYGLTF_TYPE_VEC3,
                                                        TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TARGET_ARRAY_BUFFER);
        }
        return;
      }
      std::map<std::string, int> target;
      const Vec3s d = floats(positions - base);
      target["POSITION"] =
          add_accessor(model, buffer.append(d.values.data(), d.values.size() * 4), d.values.size() * 4, std::size_t(n),
                       TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TARGET_ARRAY_BUFFER, d.min, d.max);
      if (o.normals) {
        const Vec3s q = floats(normals - base_normals);
        target["NORMAL"] = add_accessor(model, buffer.append(q.values.data(), q.values.size() * 4), q.values.size() * 4,
                                        std::size_t(n), TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT,
                                        TINYGLTF_TARGET_ARRAY_BUFFER);
      }
      morphs.push_back(std::move(target));
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d", int(k));
      names.emplace_back(name);
    });
    primitive.targets = std::move(morphs);

    if (mesh.has_uvs()) {  // glTF's v runs down the image, the mesh's (OBJ/PLY convention) up
      std::vector<float> uv(std::size_t(n) * 2);
      for (Index i = 0; i < n; ++i) {
        uv[std::size_t(i) * 2] = float(mesh.uvs(i, 0));
        uv[std::size_t(i) * 2 + 1] = float(1.0 - mesh.uvs(i, 1));
      }
      primitive.attributes["TEXCOORD_0"] =
          add_accessor(model, buffer.append(uv.data(), uv.size() * 4), uv.size() * 4, std::size_t(n),
                       TINYGLTF_TYPE_VEC2, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TARGET_ARRAY_BUFFER);
    }
    if (mesh.has_colours()) {
      const Vec3s c = floats(mesh.colours.cwiseMax(0.0).cwiseMin(1.0));
      primitive.attributes["COLOR_0"] =
          add_accessor(model, buffer.append(c.values.data(), c.values.size() * 4), c.values.size() * 4, std::size_t(n),
                       TINYGLTF_TYPE_VEC3, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TARGET_ARRAY_BUFFER);
    }

    tinygltf::Material material;
    material.name = "surface";
    material.doubleSided = true;
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    material.pbrMetallicRoughness.roughnessFactor = 0.8;
    if (mesh.has_uvs() && !mesh.texture.empty()) {
      // The PNG goes into the binary buffer (a GLB keeps its images in buffer views, not data URIs).
      const std::vector<std::uint8_t> png = encode_png(mesh.texture, "gltf texture");
      const std::size_t offset = buffer.append(png.data(), png.size());
      buffer.pad();
      tinygltf::BufferView view;
      view.buffer = 0;
      view.byteOffset = offset;
      view.byteLength = png.size();
      model.bufferViews.push_back(view);
      tinygltf::Image image;
      image.name = "base_colour";
      image.mimeType = "image/png";
      image.bufferView = int(model.bufferViews.size() - 1);
      model.images.push_back(std::move(image));
      tinygltf::Sampler sampler;
      sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
      sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
      model.samplers.push_back(sampler);
      tinygltf::Texture texture;
      texture.source = 0;
      texture.sampler = 0;
      model.textures.push_back(texture);
      material.pbrMetallicRoughness.baseColorTexture.index = 0;
    }
    model.materials.push_back(material);
    primitive.material = 0;

    tinygltf::Mesh gmesh;
    gmesh.name = mesh.name.empty() ? "mesh" : fs::path(mesh.name).stem().string();
    gmesh.primitives.push_back(std::move(primitive));
    gmesh.weights.assign(targets, 0.0);
    tinygltf::Value::Array target_names;
    for (const auto& name : names) target_names.emplace_back(name);
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(target_names);
    gmesh.extras = tinygltf::Value(extras);
    model.meshes.push_back(std::move(gmesh));

    // The animation: frame k at k / fps, weights one-hot on target k - 1.
    std::vector<float> times(std::size_t(o.frames)), weights(std::size_t(o.frames) * targets, 0.0f);
    for (int k = 0; k < o.frames; ++k) {
      times[std::size_t(k)] = float(double(k) / o.fps);
      if (k > 0) weights[std::size_t(k) * targets + std::size_t(k - 1)] = 1.0f;
    }
    const int input = add_accessor(model, buffer.append(times.data(), times.size() * 4), times.size() * 4, times.size(),
                                   TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_FLOAT, 0, {double(times.front())},
                                   {double(times.back())});
    const int output = add_accessor(model, buffer.append(weights.data(), weights.size() * 4), weights.size() * 4,
                                    weights.size(), TINYGLTF_TYPE_SCALAR, TINYGLTF_COMPONENT_TYPE_FLOAT, 0);
    tinygltf::Animation animation;
    animation.name = "deformation";
    tinygltf::AnimationSampler sampler;
    sampler.input = input;
    sampler.output = output;
    sampler.interpolation = "LINEAR";
    animation.samplers.push_back(sampler);
    tinygltf::AnimationChannel channel;
    channel.sampler = 0;
    channel.target_node = 0;
    channel.target_path = "weights";
    animation.channels.push_back(channel);
    model.animations.push_back(std::move(animation));

    tinygltf::Node node;
    node.mesh = 0;
    node.name = model.meshes[0].name;
    model.nodes.push_back(node);
    tinygltf::Scene scene;
    scene.nodes.push_back(0);
    model.scenes.push_back(scene);
    model.defaultScene = 0;
    model.buffers.emplace_back();  // its bytes are not copied into the model: write_glb streams them

    const fs::path file = context.output_dir() / "animation.glb";
    write_atomically(file, [&](const fs::path& temporary) { write_glb(model, buffer.data(), temporary, file); });
    context.metric("frames", double(o.frames));
    context.metric("bytes", double(fs::file_size(file)));
    return {file};
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("gltf_exporter", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::GltfExporter>(
      "gltf", "writes the sequence as one animation.glb: morph targets per frame and an animation over their weights");
})

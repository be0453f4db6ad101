// glTF and GLB through tinygltf (Debian ships its implementation as libtinygltf; textures are decoded by
// twosquared::image instead of its stb_image): positions, normals, UVs and the base-colour texture of every
// triangle primitive, with the node transforms applied.
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>

#include "mesh_io_formats.hpp"
#include "twosq/error.hpp"
#include "twosq/image/image.hpp"

namespace twosq::meshio {

namespace {

/// One glTF component at `data` as a double; normalised integers map to [0, 1] or [-1, 1].
double component_value(const unsigned char* data, int component_type, bool normalized) {
  const auto load = [data](auto value) {
    std::memcpy(&value, data, sizeof value);
    return value;
  };
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const double v = load(std::int8_t{});
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
      const double v = load(std::uint8_t{});
      return normalized ? v / 255.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      const double v = load(std::int16_t{});
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      const double v = load(std::uint16_t{});
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT:
      return load(std::int32_t{});
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      return load(std::uint32_t{});
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return load(float{});
    default:
      return load(double{});  // TINYGLTF_COMPONENT_TYPE_DOUBLE; others are rejected before
  }
}

/// The local transform of a node: its matrix, or translation × rotation × scale.
Eigen::Matrix4d local_transform(const tinygltf::Node& node) {
  if (node.matrix.size() == 16) return Eigen::Map<const Eigen::Matrix4d>(node.matrix.data());  // column-major
  Eigen::Affine3d transform = Eigen::Affine3d::Identity();
  if (node.translation.size() == 3)
    transform.translate(Eigen::Vector3d(node.translation[0], node.translation[1], node.translation[2]));
  if (node.rotation.size() == 4)  // glTF stores x, y, z, w
    transform.rotate(
        Eigen::Quaterniond(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]).normalized());
  if (node.scale.size() == 3) transform.scale(Eigen::Vector3d(node.scale[0], node.scale[1], node.scale[2]));
  return transform.matrix();
}

/// Merges the triangle primitives of a glTF model (the default scene's nodes with their world transforms,
/// or every mesh untransformed when the file has no scene) into one Mesh.
class GltfReader {
 public:
  GltfReader(const fs::path& path, const tinygltf::Model& model) : path_(path), model_(model) {}

  Mesh read() {
    if (model_.scenes.empty()) {
      for (std::size_t m = 0; m < model_.meshes.size(); ++m) add_mesh(static_cast<int>(m), Eigen::Matrix4d::Identity());
    } else {
      const int scene = model_.defaultScene >= 0 ? model_.defaultScene : 0;
      if (static_cast<std::size_t>(scene) >= model_.scenes.size())
        invalid("scene " + std::to_string(scene) + " does not exist");
      for (const int node : model_.scenes[scene].nodes) visit(node, Eigen::Matrix4d::Identity(), 0);
    }
    Mesh mesh;
    mesh.vertices = to_matrix<3, Points>(positions_);
    mesh.triangles.resize(static_cast<Index>(triangles_.size()), 3);
    for (std::size_t f = 0; f < triangles_.size(); ++f)
      for (int k = 0; k < 3; ++k) mesh.triangles(static_cast<Index>(f), k) = triangles_[f][k];
    if (all_normals_) mesh.normals = to_matrix<3, Points>(normals_);
    if (all_uvs_) mesh.uvs = to_matrix<2, UVs>(uvs_);
    mesh.texture = std::move(texture_);
    return mesh;
  }

 private:
  [[noreturn]] void invalid(const std::string& what) const { fail(path_, "invalid glTF: " + what); }

  template <typename T>
  const T& element(const std::vector<T>& items, int index, const std::string& kind) const {
    if (index < 0 || static_cast<std::size_t>(index) >= items.size())
      invalid(kind + " " + std::to_string(index) + " does not exist");
    return items[static_cast<std::size_t>(index)];
  }

  void visit(int index, const Eigen::Matrix4d& parent, std::size_t depth) {
    if (depth > model_.nodes.size()) invalid("the node hierarchy contains a cycle");
    const auto& node = element(model_.nodes, index, "node");
    const Eigen::Matrix4d world = parent * local_transform(node);
    if (node.mesh >= 0) add_mesh(node.mesh, world);
    for (const int child : node.children) visit(child, world, depth + 1);
  }

  void add_mesh(int index, const Eigen::Matrix4d& world) {
    const auto& mesh = element(model_.meshes, index, "mesh");
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p)
      add_primitive("mesh " + std::to_string(index) + " primitive " + std::to_string(p), mesh.primitives[p], world);
  }

  /// The accessor's elements as count × components doubles, checked against its buffer view's bounds.
  std::vector<double> read_accessor(int index, int type, const std::string& what, bool integers = false) const {
    const auto& accessor = element(model_.accessors, index, "accessor");
    const std::string name = what + " (accessor " + std::to_string(index) + ")";
    if (accessor.type != type) invalid(name + " has the wrong element type");
    if (accessor.sparse.isSparse) invalid(name + " is sparse, which is not supported");
    const int component_size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(accessor.componentType));
    if (component_size <= 0) invalid(name + " has an unknown component type");
    if (integers && (accessor.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT ||
                     accessor.componentType == TINYGLTF_COMPONENT_TYPE_DOUBLE))
      invalid(name + " does not hold integers");
    if (accessor.count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      invalid(name + " has too many elements");
    const auto components =
        static_cast<std::size_t>(tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(type)));
    if (accessor.bufferView < 0 || accessor.count == 0)
      return std::vector<double>(accessor.count * components, 0.0);  // no buffer view: all zeros (spec)

    const auto& view = element(model_.bufferViews, accessor.bufferView, "buffer view");
    const auto& buffer = element(model_.buffers, view.buffer, "buffer");
    const int stride = accessor.ByteStride(view);
    if (stride <= 0) invalid(name + " has an invalid byte stride");
    const std::size_t element_size = components * static_cast<std::size_t>(component_size);
    // The view within the buffer, then the first and the last element within the view (no overflow).
    if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset ||
        accessor.byteOffset > view.byteLength || element_size > view.byteLength - accessor.byteOffset ||
        accessor.count - 1 > (view.byteLength - accessor.byteOffset - element_size) / static_cast<std::size_t>(stride))
      invalid(name + " reads past the end of its buffer");

    std::vector<double> values(accessor.count * components);
    const unsigned char* first = buffer.data.data() + view.byteOffset + accessor.byteOffset;
    for (std::size_t i = 0; i < accessor.count; ++i)
      for (std::size_t c = 0; c < components; ++c)
        values[i * components + c] =
            component_value(first + i * static_cast<std::size_t>(stride) + c * static_cast<std::size_t>(component_size),
                            accessor.componentType, accessor.normalized);
    return values;
  }

  void add_primitive(const std::string& name, const tinygltf::Primitive& primitive, const Eigen::Matrix4d& world) {
    if (primitive.mode != TINYGLTF_MODE_TRIANGLES) return;  // points and lines: no faces
    const auto attribute = [&](const std::string& key, int type) -> std::optional<std::vector<double>> {
      const auto found = primitive.attributes.find(key);
      if (found == primitive.attributes.end()) return std::nullopt;
      return read_accessor(found->second, type, name + " " + key);
    };
    const auto positions = attribute("POSITION", TINYGLTF_TYPE_VEC3);
    if (!positions) invalid(name + " has no POSITION attribute");
    const std::size_t count = positions->size() / 3;
    const auto normals = attribute("NORMAL", TINYGLTF_TYPE_VEC3);
    const auto uvs = attribute("TEXCOORD_0", TINYGLTF_TYPE_VEC2);
    if (normals && normals->size() != 3 * count)
      invalid(name + " has a NORMAL count different from its POSITION count");
    if (uvs && uvs->size() != 2 * count) invalid(name + " has a TEXCOORD_0 count different from its POSITION count");

    std::vector<double> indices;
    if (primitive.indices >= 0) {
      indices = read_accessor(primitive.indices, TINYGLTF_TYPE_SCALAR, name + " indices", true);
    } else {
      indices.resize(count);
      for (std::size_t i = 0; i < count; ++i) indices[i] = static_cast<double>(i);
    }
    if (indices.size() % 3 != 0)
      invalid(name + " has " + std::to_string(indices.size()) + " indices, not a multiple of 3");
    for (std::size_t i = 0; i < indices.size(); ++i)
      if (indices[i] < 0 || indices[i] >= static_cast<double>(count))
        fail(path_, name + ": " +
                        face_error(static_cast<Index>(i / 3), static_cast<long long>(indices[i]),
                                   static_cast<Index>(count), "the primitive"));

    const std::size_t offset = positions_.size();
    if (offset + count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      invalid("more vertices than a Mesh can index");
    const Eigen::Matrix3d normal_matrix = world.topLeftCorner<3, 3>().inverse().transpose();
    for (std::size_t i = 0; i < count; ++i) {
      const Eigen::Vector3d p =
          (world * Eigen::Vector4d((*positions)[3 * i], (*positions)[3 * i + 1], (*positions)[3 * i + 2], 1.0))
              .head<3>();
      positions_.push_back({p.x(), p.y(), p.z()});
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      if (normals)
        n = (normal_matrix * Eigen::Vector3d((*normals)[3 * i], (*normals)[3 * i + 1], (*normals)[3 * i + 2]))
                .normalized();
      normals_.push_back({n.x(), n.y(), n.z()});
      // glTF puts the UV origin at the image's top-left corner; Mesh UVs use OBJ's bottom-left origin.
      uvs_.push_back(uvs ? std::array<double, 2>{(*uvs)[2 * i], 1.0 - (*uvs)[2 * i + 1]} : std::array<double, 2>{});
    }
    all_normals_ = all_normals_ && normals.has_value();
    all_uvs_ = all_uvs_ && uvs.has_value();
    for (std::size_t i = 0; i < indices.size(); i += 3)
      triangles_.push_back({static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[i])),
                            static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[i + 1])),
                            static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[i + 2]))});
    if (texture_.empty()) texture_ = base_colour_texture(primitive);
  }

  /// The decoded base-colour image of the primitive's material, or an empty image.
  Image base_colour_texture(const tinygltf::Primitive& primitive) const {
    if (primitive.material < 0) return {};
    const auto& material = element(model_.materials, primitive.material, "material");
    const int texture = material.pbrMetallicRoughness.baseColorTexture.index;
    if (texture < 0) return {};
    const int source = element(model_.textures, texture, "texture").source;
    if (source < 0) return {};
    const auto& image = element(model_.images, source, "image");
    const std::size_t bytes = image.bits == 16 ? 2 : 1;
    const std::size_t samples = static_cast<std::size_t>(std::max(image.width, 0)) *
                                static_cast<std::size_t>(std::max(image.height, 0)) *
                                static_cast<std::size_t>(std::max(image.component, 0));
    if (samples == 0 || image.component > 4 || (image.bits != 8 && image.bits != 16) ||
        image.image.size() != samples * bytes)
      return {};  // not decoded (e.g. an unsupported format): no texture
    Image result;
    result.width = image.width;
    result.height = image.height;
    result.channels = image.component;
    result.pixels.resize(samples);
    for (std::size_t i = 0; i < samples; ++i) {
      if (bytes == 1) {
        result.pixels[i] = image.image[i];
      } else {  // 16-bit samples in native byte order: keep the high byte
        std::uint16_t sample;
        std::memcpy(&sample, image.image.data() + 2 * i, 2);
        result.pixels[i] = static_cast<std::uint8_t>(sample >> 8);
      }
    }
    return result;
  }

  const fs::path& path_;
  const tinygltf::Model& model_;
  std::vector<std::array<double, 3>> positions_, normals_;
  std::vector<std::array<double, 2>> uvs_;
  bool all_normals_ = true, all_uvs_ = true;  ///< every primitive so far had the attribute
  std::vector<std::array<std::int32_t, 3>> triangles_;
  Image texture_;
};

/// tinygltf's image callback: textures are decoded by twosquared::image (libpng, libjpeg-turbo), not by the
/// stb_image inside libtinygltf, which is not meant for untrusted input.
bool decode_texture(tinygltf::Image* image, const int index, std::string* error, std::string*, int, int,
                    const unsigned char* bytes, int size, void*) {
  try {
    const Image decoded =
        decode_image(std::string(reinterpret_cast<const char*>(bytes), std::size_t(std::max(size, 0))),
                     "image " + std::to_string(index));
    // RGBA, as tinygltf's own loader gives every texture.
    image->width = decoded.width;
    image->height = decoded.height;
    image->component = 4;
    image->bits = 8;
    image->pixel_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
    const std::size_t n = std::size_t(decoded.width) * std::size_t(decoded.height);
    image->image.resize(4 * n);
    for (std::size_t p = 0; p < n; ++p)
      for (int k = 0; k < 4; ++k)
        image->image[4 * p + std::size_t(k)] =
            k < decoded.channels ? decoded.pixels[p * std::size_t(decoded.channels) + std::size_t(k)] : 255;
    return true;
  } catch (const Error& e) {
    if (error) *error += e.what();
    return false;
  }
}

}  // namespace

Mesh read_gltf(const fs::path& path, const std::string& extension) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(decode_texture, nullptr);
  tinygltf::Model model;
  std::string error, warning;
  const bool ok = extension == "glb" ? loader.LoadBinaryFromFile(&model, &error, &warning, path.string())
                                     : loader.LoadASCIIFromFile(&model, &error, &warning, path.string());
  if (!ok) {
    const std::string reason = one_line(error);
    fail(path,
         "not a valid " + format_name(extension) + " file" + (reason.empty() ? "" : " (tinygltf: " + reason + ")"));
  }
  return finish(path, GltfReader(path, model).read());
}

}  // namespace twosq::meshio

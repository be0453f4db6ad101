// twosquared::image: libpng and libjpeg-turbo (decoding), libexif (JPEG orientation), stb_image_write and
// stb_image_resize (writing and resampling the project's own images).
#include "twosq/image/image.hpp"

#include <libexif/exif-data.h>
#include <png.h>
#include <stb/stb_image_resize.h>
#include <stb/stb_image_write.h>
#include <turbojpeg.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;

namespace twosq {

namespace {

constexpr std::uintmax_t kMaxImageFileBytes = std::uintmax_t(1) << 30;

bool starts_with(const std::string& bytes, std::string_view prefix) {
  return bytes.size() >= prefix.size() && std::equal(prefix.begin(), prefix.end(), bytes.begin());
}

void check_pixels(const std::string& name, int width, int height, std::int64_t max_pixels, unsigned w, unsigned h) {
  const std::int64_t pixels = std::int64_t(w) * std::int64_t(h);
  if (width < 1 || height < 1 || pixels > max_pixels)
    throw InputError(name + ": the image is " + std::to_string(w) + " x " + std::to_string(h) + " = " +
                     std::to_string(pixels) + " pixels, more than the bound of " + std::to_string(max_pixels) +
                     " pixels");
}

}  // namespace

int exif_orientation(const std::string& jpeg_bytes) {
  if (jpeg_bytes.size() > std::size_t(UINT32_MAX)) return 1;
  const std::unique_ptr<ExifData, void (*)(ExifData*)> data(
      exif_data_new_from_data(reinterpret_cast<const unsigned char*>(jpeg_bytes.data()),
                              static_cast<unsigned int>(jpeg_bytes.size())),
      exif_data_unref);
  if (!data) return 1;
  ExifEntry* entry = exif_data_get_entry(data.get(), EXIF_TAG_ORIENTATION);
  if (!entry || entry->format != EXIF_FORMAT_SHORT || entry->components < 1 || entry->size < 2) return 1;
  const int value = exif_get_short(entry->data, exif_data_get_byte_order(data.get()));
  return value >= 1 && value <= 8 ? value : 1;
}

Image apply_orientation(const Image& in, int orientation) {
  if (orientation <= 1 || orientation > 8) return in;
  const bool swap = orientation >= 5;
  Image out;
  out.width = swap ? in.height : in.width;
  out.height = swap ? in.width : in.height;
  out.channels = in.channels;
  out.pixels.resize(in.pixels.size());
  const int W = in.width, H = in.height, C = in.channels;
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      int sx = x, sy = y;
      switch (orientation) {
        case 2:
          sx = W - 1 - x;
          break;
        case 3:
          sx = W - 1 - x, sy = H - 1 - y;
          break;
        case 4:
          sy = H - 1 - y;
          break;
        case 5:
          sx = y, sy = x;
          break;
        case 6:
          sx = y, sy = H - 1 - x;
          break;
        case 7:
          sx = W - 1 - y, sy = H - 1 - x;
          break;
        case 8:
          sx = W - 1 - y, sy = x;
          break;
        default:
          break;
      }
      std::copy_n(&in.pixels[(std::size_t(sy) * W + sx) * C], C, &out.pixels[(std::size_t(y) * out.width + x) * C]);
    }
  return out;
}

namespace {

/// The decoders of untrusted files are libpng and libjpeg-turbo (both fuzzed upstream); stb_image, which states
/// that it is not meant for untrusted input, crashed on a fuzzed JPEG here.
/// The PNG's chunks as libpng is to see them: every chunk's length checked against the bytes the file holds (a
/// chunk header can claim up to 2 GiB, which libpng allocates before it reads), and the text and ICC profile
/// chunks, which the decoded pixels do not need and which libpng would inflate without a bound, left out. The
/// chunks are copied whole, CRCs included; after IEND nothing is read.
std::string checked_png_chunks(const std::string& bytes, const std::string& name) {
  constexpr std::size_t kSignature = 8;
  std::string out = bytes.substr(0, kSignature);
  std::size_t at = kSignature;
  auto byte = [&](std::size_t i) { return std::uint32_t(static_cast<unsigned char>(bytes[i])); };
  while (at + 8 <= bytes.size()) {
    const std::uint32_t length = byte(at) << 24 | byte(at + 1) << 16 | byte(at + 2) << 8 | byte(at + 3);
    std::string type = bytes.substr(at + 4, 4);
    const bool letters =
        std::all_of(type.begin(), type.end(), [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); });
    if (!letters) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%02x%02x%02x%02x", byte(at + 4), byte(at + 5), byte(at + 6), byte(at + 7));
      throw InputError(name + ": byte " + std::to_string(at + 4) + " holds no PNG chunk type (" + hex +
                       "; a chunk type is four letters): the file is corrupt");
    }
    const std::size_t left = bytes.size() - at - 8;  // after the chunk's length and type
    if (std::uint64_t(length) + 4 > left)
      throw InputError(name + ": PNG chunk '" + type + "' at byte " + std::to_string(at) + " claims " +
                       std::to_string(length) + " bytes of data, but the file holds only " + std::to_string(left) +
                       " more bytes (its data and CRC must fit in the file): the file is truncated or corrupt");
    const std::size_t whole = 12 + std::size_t(length);
    if (type != "tEXt" && type != "zTXt" && type != "iTXt" && type != "iCCP") out.append(bytes, at, whole);
    at += whole;
    if (type == "IEND") break;
  }
  if (at < bytes.size() && at + 8 > bytes.size()) out.append(bytes, at, std::string::npos);  // libpng's to judge
  return out;
}

Image decode_png(const std::string& file_bytes, const std::string& name, std::int64_t max_pixels) {
  const std::string bytes = checked_png_chunks(file_bytes, name);
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  // Freed on every way out (png_image_free is a no-op on an image libpng has freed already).
  const std::unique_ptr<png_image, void (*)(png_image*)> guard(&png, png_image_free);
  if (!png_image_begin_read_from_memory(&png, bytes.data(), bytes.size()))
    throw InputError(name + ": cannot read the PNG header (" + std::string(png.message) + ")");
  check_pixels(name, int(png.width), int(png.height), max_pixels, png.width, png.height);
  const bool alpha = (png.format & PNG_FORMAT_FLAG_ALPHA) != 0;
  png.format = alpha ? PNG_FORMAT_RGBA : PNG_FORMAT_RGB;
  Image image;
  image.width = int(png.width), image.height = int(png.height), image.channels = alpha ? 4 : 3;
  image.pixels.resize(PNG_IMAGE_SIZE(png));
  if (!png_image_finish_read(&png, nullptr, image.pixels.data(), 0, nullptr))
    throw InputError(name + ": cannot decode the PNG (" + std::string(png.message) + "; is the file truncated?)");
  return image;
}

Image decode_jpeg(const std::string& bytes, const std::string& name, std::int64_t max_pixels) {
  const std::unique_ptr<void, int (*)(tjhandle)> handle(tjInitDecompress(), tjDestroy);
  if (!handle) throw Error(name + ": libjpeg-turbo did not initialise");
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const auto size = static_cast<unsigned long>(bytes.size());
  int width = 0, height = 0, subsampling = 0, colourspace = 0;
  if (tjDecompressHeader3(handle.get(), data, size, &width, &height, &subsampling, &colourspace) != 0)
    throw InputError(name + ": cannot read the JPEG header (" + tjGetErrorStr2(handle.get()) + ")");
  if (colourspace == TJCS_CMYK || colourspace == TJCS_YCCK)
    throw InputError(name + ": a " + (colourspace == TJCS_CMYK ? "CMYK" : "YCCK") +
                     " JPEG (print colours), which the decoder does not turn into RGB; accepted: greyscale, YCbCr "
                     "and RGB JPEGs, and PNG (save the image as RGB)");
  check_pixels(name, width, height, max_pixels, unsigned(width), unsigned(height));
  Image image;
  image.width = width, image.height = height, image.channels = 3;
  image.pixels.resize(std::size_t(width) * std::size_t(height) * 3);
  // Warnings (a truncated or corrupt stream that libjpeg would patch over) fail too: no half-grey keyframes.
  if (tjDecompress2(handle.get(), data, size, image.pixels.data(), width, 0, height, TJPF_RGB, TJFLAG_STOPONWARNING) !=
      0)
    throw InputError(name + ": cannot decode the JPEG (" + tjGetErrorStr2(handle.get()) + "; is the file truncated?)");
  return image;
}

}  // namespace

Image read_image(const fs::path& path, std::int64_t max_pixels) {
  return decode_image(read_whole_file(path, "image file", kMaxImageFileBytes), path.string(), max_pixels);
}

Image decode_image(const std::string& bytes, const std::string& name, std::int64_t max_pixels) {
  const bool png = starts_with(bytes, "\x89PNG\r\n\x1a\n");
  const bool jpeg = starts_with(bytes, "\xff\xd8\xff");
  if (!png && !jpeg)
    throw InputError(
        name + ": not a PNG or JPEG image (" +
        (bytes.empty() ? std::string("the file is empty") : "its first bytes are no PNG or JPEG signature") +
        "; accepted: PNG, JPEG)");
  if (png) return decode_png(bytes, name, max_pixels);
  return apply_orientation(decode_jpeg(bytes, name, max_pixels), exif_orientation(bytes));
}

namespace {
void check_encodable(const Image& image, const std::string& name) {
  if (image.width < 1 || image.height < 1 || (image.channels != 1 && image.channels != 3 && image.channels != 4) ||
      image.pixels.size() != std::size_t(image.width) * image.height * image.channels)
    throw Error(name + ": cannot write an image of " + std::to_string(image.width) + " x " +
                std::to_string(image.height) + " x " + std::to_string(image.channels) + " as PNG");
}
void append_bytes(void* context, void* data, int size) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(context);
  out->insert(out->end(), static_cast<std::uint8_t*>(data), static_cast<std::uint8_t*>(data) + size);
}
}  // namespace

std::vector<std::uint8_t> encode_png(const Image& image, const std::string& name) {
  check_encodable(image, name);
  std::vector<std::uint8_t> out;
  if (!stbi_write_png_to_func(append_bytes, &out, image.width, image.height, image.channels, image.pixels.data(),
                              image.width * image.channels))
    throw RunError(name + ": encoding the PNG failed");
  return out;
}

void write_png(const fs::path& path, const Image& image) {
  check_encodable(image, path.string());
  write_atomically(path, [&](const fs::path& temporary) {
    if (!stbi_write_png(temporary.c_str(), image.width, image.height, image.channels, image.pixels.data(),
                        image.width * image.channels))
      throw RunError(path.string() + ": writing the PNG failed");
  });
}

Image resize(const Image& image, int width, int height) {
  Image out;
  out.width = width, out.height = height, out.channels = image.channels;
  out.pixels.resize(std::size_t(width) * height * image.channels);
  const int alpha = image.channels == 4 ? 3 : STBIR_ALPHA_CHANNEL_NONE;
  if (!stbir_resize_uint8_generic(image.pixels.data(), image.width, image.height, 0, out.pixels.data(), width, height,
                                  0, image.channels, alpha, 0, STBIR_EDGE_CLAMP, STBIR_FILTER_DEFAULT,
                                  STBIR_COLORSPACE_LINEAR, nullptr))
    throw Error("resize: stb_image_resize failed");
  return out;
}

std::int64_t Mask::count(double threshold) const {
  return std::count_if(values.begin(), values.end(), [&](float v) { return v >= threshold; });
}

bool has_transparency(const Image& image) {
  if (image.channels != 4) return false;
  for (std::size_t i = 3; i < image.pixels.size(); i += 4)
    if (image.pixels[i] < 255) return true;
  return false;
}

Mask alpha_mask(const Image& image) {
  if (image.channels != 4) throw Error("alpha_mask: the image has no alpha channel");
  Mask m{image.width, image.height, std::vector<float>(std::size_t(image.width) * image.height)};
  for (std::size_t i = 0; i < m.values.size(); ++i) m.values[i] = image.pixels[4 * i + 3] / 255.f;
  return m;
}

Mask colour_mask(const Image& image, const Eigen::Vector3d& colour, double tolerance) {
  Mask m{image.width, image.height, std::vector<float>(std::size_t(image.width) * image.height)};
  const int c = image.channels;
  for (std::size_t i = 0; i < m.values.size(); ++i) {
    double d = 0;
    for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(double(image.pixels[c * i + std::size_t(k)]) - colour[k]));
    m.values[i] = d > tolerance ? 1.f : 0.f;
  }
  return m;
}

Eigen::Vector3d border_colour(const Image& image) {
  std::vector<std::vector<int>> values(3);
  const int W = image.width, H = image.height, C = image.channels;
  auto add = [&](int x, int y) {
    for (int k = 0; k < 3; ++k) values[std::size_t(k)].push_back(image.pixels[(std::size_t(y) * W + x) * C + k]);
  };
  for (int x = 0; x < W; ++x) add(x, 0), add(x, H - 1);
  for (int y = 1; y + 1 < H; ++y) add(0, y), add(W - 1, y);
  Eigen::Vector3d out;
  for (int k = 0; k < 3; ++k) {
    auto& v = values[std::size_t(k)];
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    out[k] = v[v.size() / 2];
  }
  return out;
}

Mask largest_component(const Mask& mask, double threshold) {
  const int W = mask.width, H = mask.height;
  std::vector<int> label(mask.values.size(), -1);
  std::vector<std::int64_t> sizes;
  std::vector<std::size_t> stack;
  for (std::size_t start = 0; start < mask.values.size(); ++start) {
    if (label[start] >= 0 || mask.values[start] < threshold) continue;
    const int id = int(sizes.size());
    std::int64_t size = 0;
    label[start] = id;
    stack.assign(1, start);
    while (!stack.empty()) {
      const std::size_t p = stack.back();
      stack.pop_back();
      ++size;
      const int x = int(p % std::size_t(W)), y = int(p / std::size_t(W));
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
          const std::size_t q = std::size_t(ny) * W + nx;
          if (label[q] < 0 && mask.values[q] >= threshold) label[q] = id, stack.push_back(q);
        }
    }
    sizes.push_back(size);
  }
  Mask out = mask;
  if (sizes.empty()) return out;
  const int best = int(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  for (std::size_t i = 0; i < out.values.size(); ++i)
    if (label[i] != best && out.values[i] >= threshold) out.values[i] = 0.f;
  return out;
}

Image mask_image(const Mask& mask) {
  Image out;
  out.width = mask.width, out.height = mask.height, out.channels = 1;
  out.pixels.resize(mask.values.size());
  for (std::size_t i = 0; i < mask.values.size(); ++i)
    out.pixels[i] = std::uint8_t(std::lround(std::clamp(mask.values[i], 0.f, 1.f) * 255.f));
  return out;
}

Recentred recentre(const Image& image, const Mask& mask, int size, double border_ratio, double threshold,
                   const std::string& who) {
  if (mask.width != image.width || mask.height != image.height)
    throw Error(who + ": the mask is " + std::to_string(mask.width) + " x " + std::to_string(mask.height) +
                ", the image " + std::to_string(image.width) + " x " + std::to_string(image.height));
  int x0 = image.width, y0 = image.height, x1 = -1, y1 = -1;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (mask.values[std::size_t(y) * image.width + x] >= threshold)
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  if (x1 < 0)
    throw InputError(who + ": the mask is empty: no pixel reaches the threshold " + format_number(threshold, 3));
  const int w = x1 - x0 + 1, h = y1 - y0 + 1;
  const int desired = std::max(1, int(std::floor(size * (1 - border_ratio))));
  const double scale = double(desired) / std::max(w, h);
  const int w2 = std::max(1, int(std::lround(w * scale))), h2 = std::max(1, int(std::lround(h * scale)));
  const int ox = (size - w2) / 2, oy = (size - h2) / 2;

  // The crop as RGBA with the mask as alpha, resized once (alpha-weighted), then composited on white.
  Image crop;
  crop.width = w, crop.height = h, crop.channels = 4;
  crop.pixels.resize(std::size_t(w) * h * 4);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t s = std::size_t(y + y0) * image.width + std::size_t(x + x0);
      const float a = std::clamp(mask.values[s], 0.f, 1.f);
      std::uint8_t* d = &crop.pixels[(std::size_t(y) * w + x) * 4];
      for (int k = 0; k < 3; ++k) d[k] = image.pixels[s * image.channels + std::size_t(k)];
      d[3] = std::uint8_t(std::lround(a * 255.f));
    }
  const Image small = resize(crop, w2, h2);
  Recentred r;
  r.image.width = r.image.height = size, r.image.channels = 3;
  r.image.pixels.assign(std::size_t(size) * size * 3, 255);
  r.mask = Mask{size, size, std::vector<float>(std::size_t(size) * size, 0.f)};
  for (int y = 0; y < h2; ++y)
    for (int x = 0; x < w2; ++x) {
      const std::uint8_t* s = &small.pixels[(std::size_t(y) * w2 + x) * 4];
      const std::size_t d = std::size_t(y + oy) * size + std::size_t(x + ox);
      const float a = s[3] / 255.f;
      for (int k = 0; k < 3; ++k)
        r.image.pixels[d * 3 + std::size_t(k)] =
            std::uint8_t(std::clamp(std::lround(s[k] * a + 255.f * (1 - a)), 0L, 255L));
      r.mask.values[d] = a;
    }
  r.scale = double(w2) / w;
  r.offset_x = ox - x0 * r.scale + 0.5 * r.scale - 0.5;
  r.offset_y = oy - y0 * r.scale + 0.5 * r.scale - 0.5;
  return r;
}

}  // namespace twosq

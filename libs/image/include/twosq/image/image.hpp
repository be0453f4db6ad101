// Library twosquared::image — photographs in: PNG/JPEG reading (upright, channel-checked, size-bounded), PNG
// writing (atomic), foreground masks (alpha, a flat background colour, the largest component) and the recentring
// image-to-3D models expect (the object's mask box scaled to fill 1 − 2·border of a square, composited on white).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "twosq/types.hpp"

namespace twosq {

/// The default bound on the pixels of an image read (decoded as RGBA: 4 bytes each, 256 MiB).
inline constexpr std::int64_t kDefaultMaxImagePixels = std::int64_t(1) << 26;

/// Reads a PNG or JPEG into 8-bit RGB (3 channels) or RGBA (4, when the file has alpha); grey images become
/// RGB. A JPEG's EXIF orientation is applied, so the image is upright as a viewer shows it. InputError naming
/// the file for anything else: not a regular file, not PNG/JPEG (by its signature), a truncated or corrupt
/// file (the decoder's reason), more than max_pixels pixels (the dimensions and the bound; checked before
/// decoding).
Image read_image(const std::filesystem::path& path, std::int64_t max_pixels = kDefaultMaxImagePixels);
/// The same for PNG or JPEG data in memory (`name` starts the messages): glTF textures, for one.
Image decode_image(const std::string& bytes, const std::string& name, std::int64_t max_pixels = kDefaultMaxImagePixels);
/// The EXIF orientation (1–8) of JPEG data, 1 when there is none. Exposed for tests.
int exif_orientation(const std::string& jpeg_bytes);
/// Applies an EXIF orientation (1–8) to an image: 6 rotates 90° clockwise, 8 counter-clockwise, 3 by 180°,
/// 2/4 mirror, 5/7 transpose/transverse.
Image apply_orientation(const Image& image, int orientation);
/// Writes an 8-bit image (1, 3 or 4 channels) as PNG, atomically (write_atomically).
void write_png(const std::filesystem::path& path, const Image& image);
/// The same image as PNG bytes in memory (`name` starts the messages): textures inside a GLB, for one.
std::vector<std::uint8_t> encode_png(const Image& image, const std::string& name);
/// Resamples to width × height (stb_image_resize: Mitchell filter up, box down; alpha-weighted for RGBA).
Image resize(const Image& image, int width, int height);

/// Per-pixel foreground probability in [0, 1], row-major, top row first.
struct Mask {
  int width = 0;
  int height = 0;
  std::vector<float> values;
  /// Pixels with value >= threshold.
  std::int64_t count(double threshold) const;
};

/// True when some pixel of an RGBA image is not opaque (its alpha then says what is foreground).
bool has_transparency(const Image& image);
/// Alpha / 255 of an RGBA image.
Mask alpha_mask(const Image& image);
/// 1 where a pixel's colour differs from `colour` (RGB, 0–255) by more than `tolerance` in some channel, else
/// 0 (a flat studio background).
Mask colour_mask(const Image& image, const Eigen::Vector3d& colour, double tolerance);
/// The per-channel median colour of the image's outermost pixels (the background of a centred object).
Eigen::Vector3d border_colour(const Image& image);
/// The mask restricted to its largest 8-connected component of pixels >= threshold (others set to 0).
Mask largest_component(const Mask& mask, double threshold);
/// A grey image of the mask (value × 255), for writing.
Image mask_image(const Mask& mask);

/// An object recentred on its mask: `image` (RGB, size × size, composited on white by the mask) and `mask` of the
/// same size. A pixel (x, y) of the input lands at (x·scale + offset_x, y·scale + offset_y) (pixel centres).
struct Recentred {
  Image image;
  Mask mask;
  double scale = 1;
  double offset_x = 0;
  double offset_y = 0;
};
/// The recentring of image-to-3D front ends: the box of the mask's pixels >= threshold is scaled so that its
/// longer side is floor(size·(1 − border_ratio)) pixels (border_ratio/2 of the square free on each side of it)
/// and centred in a size × size square. InputError (starting with `who`) when no pixel reaches the threshold.
Recentred recentre(const Image& image, const Mask& mask, int size, double border_ratio, double threshold,
                   const std::string& who);

}  // namespace twosq

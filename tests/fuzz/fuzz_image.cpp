// libFuzzer target: read_image on any bytes (PNG and JPEG decoding, EXIF orientation), then the foreground path
// the image generators take (alpha or border-colour mask, largest component, recentring). Every outcome but an
// image or a twosq::Error is a finding.
#include <cstdint>

#include "fuzz_file.hpp"
#include "twosq/error.hpp"
#include "twosq/image/image.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = twosq::fuzz::as_file(data, size, "input.png");
  try {
    const twosq::Image image = twosq::read_image(path, std::int64_t(1) << 14);  // 128², keeps executions fast
    const twosq::Mask mask = twosq::has_transparency(image)
                                 ? twosq::alpha_mask(image)
                                 : twosq::colour_mask(image, twosq::border_colour(image), 24);
    const twosq::Mask region = twosq::largest_component(mask, 0.5);
    twosq::recentre(image, region, 64, 0.15, 0.5, "fuzzed image");
  } catch (const twosq::Error&) {
  }
  return 0;
}

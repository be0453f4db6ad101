// The image input both image generators share: which file, how its foreground is found (alpha, a segmentation
// network behind a model card, or a flat background colour), the recentring, and the two pictures written into the
// node's run directory (image.png, mask.png) so a user sees what the generator saw.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "twosq/image/image.hpp"
#include "twosq/options.hpp"
#include "twosq/stage.hpp"

namespace twosq::plugins::image3d {

TWOSQ_ENUM(MaskSource,
           auto_,  ///< alpha when the image has transparency, else `model` when mask_model is set, else colour
           alpha,  ///< the image's alpha channel
           model,  ///< a segmentation network (mask_model: a model card with red, green, blue input channels)
           colour  ///< pixels that differ from background_colour (default: the median border colour)
);

struct ImageInput {
  std::filesystem::path image;
  MaskSource mask = MaskSource::auto_;
  std::filesystem::path mask_model;
  std::vector<double> background_colour;  ///< RGB 0–255, or empty: the median colour of the image border
  double colour_tolerance = 24;
  double mask_threshold = 0.5;
  double border_ratio = 0.15;
  bool largest_component = true;
  std::int64_t max_pixels = kDefaultMaxImagePixels;
};

template <class O>
void declare_image_input(OptionSpecs<O>& specs, ImageInput O::*member) {
  OptionSpecs<ImageInput> s = specs.group(member);
  s.path("image", &ImageInput::image, "the keyframe's picture (PNG or JPEG); relative to the config file").required();
  s.choice("mask", &ImageInput::mask,
           "where the foreground comes from: the alpha channel, a segmentation network (mask_model), a flat "
           "background colour, or auto (alpha if the image has transparency, else mask_model if set, else colour)");
  s.path("mask_model", &ImageInput::mask_model,
         "model card of a foreground network (input channels red, green, blue; first output [1, 1, h, w] "
         "probabilities), e.g. configs/models/isnet_mask.yaml");
  s.real_list("background_colour", &ImageInput::background_colour,
              "background RGB (0–255) for mask: colour; empty: the median colour of the image border")
      .at_least(0)
      .at_most(255);
  s.real("colour_tolerance", &ImageInput::colour_tolerance,
         "mask: colour: a pixel is foreground when a channel differs from the background by more than this (0–255)")
      .at_least(0)
      .at_most(255);
  s.real("mask_threshold", &ImageInput::mask_threshold, "foreground where the mask (alpha / 255, probability) >= this")
      .greater_than(0)
      .at_most(1);
  s.real("border_ratio", &ImageInput::border_ratio,
         "recentring: the object's longer side fills 1 − border_ratio of the square image")
      .at_least(0)
      .less_than(1);
  s.boolean("largest_component", &ImageInput::largest_component, "keep only the largest connected foreground region");
  s.integer("max_pixels", &ImageInput::max_pixels, "refuse images with more pixels than this (checked before decoding)")
      .at_least(1)
      .at_most(std::int64_t(1) << 28);
}

/// Configure-time checks (files exist and are regular, a card for mask: model, three colour values); throws
/// params.error naming the key.
void check_image_input(const ImageInput& input, const Params& params);

/// The foreground as the generator sees it.
struct Foreground {
  Recentred view;      ///< size × size, recentred on the mask, composited on white
  std::string source;  ///< "alpha", "model <card>", "colour (r, g, b) ± t"
  int image_width = 0, image_height = 0;
};

/// Reads the image, finds its foreground and recentres it to size × size; writes image.png and mask.png into the
/// context's output directory when it has one. InputError (starting with `who`) for an empty mask (naming the
/// threshold) or an image that is foreground everywhere; a warning in the log for a foreground of fewer than 64
/// pixels or more than 95 % of the image.
Foreground load_foreground(const ImageInput& input, int size, int threads, Context& context, const std::string& who);

/// A finished keyframe's `closed` metric, and its warnings (image3d::keyframe_warnings) in the log.
void report_keyframe(const Mesh& mesh, std::int64_t face_budget, Context& context, const std::string& who);

}  // namespace twosq::plugins::image3d

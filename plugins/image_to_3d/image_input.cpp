#include "image_input.hpp"

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/image3d/meshing.hpp"
#include "twosq/io.hpp"
#include "twosq/onnx/onnx.hpp"

namespace twosq::plugins::image3d {

void check_image_input(const ImageInput& in, const Params& params) {
  if (const std::string problem = regular_file_problem(in.image, "image file"); !problem.empty())
    throw params.error("image", problem);
  if (!in.background_colour.empty() && in.background_colour.size() != 3)
    throw params.error("background_colour", "expected 3 values (red, green, blue in 0–255), got " +
                                                std::to_string(in.background_colour.size()));
  if (in.mask == MaskSource::model && in.mask_model.empty())
    throw params.error("mask",
                       "'model' needs mask_model, a foreground network's model card (e.g. "
                       "configs/models/isnet_mask.yaml)");
  if (!in.mask_model.empty()) {
    try {
      const onnx::ModelCard card = onnx::read_model_card(in.mask_model);
      for (const onnx::Channel c : card.input.channels)
        if (!onnx::is_photo_channel(c))
          throw params.error("mask_model", card.card_file.string() + ": input channel '" + std::string(to_string(c)) +
                                               "' is not a photograph's (a foreground network takes red, green, blue)");
    } catch (const InputError& e) {
      throw params.error("mask_model", e.what());
    }
  }
}

namespace {
constexpr std::int64_t kFewForegroundPixels = 64;  // an 8 × 8 patch
constexpr double kMostForeground = 0.95;
}  // namespace

Foreground load_foreground(const ImageInput& in, int size, int threads, Context& context, const std::string& who) {
  const Image image = read_image(in.image, in.max_pixels);
  const std::string name = who + ": " + in.image.string();
  MaskSource source = in.mask;
  if (source == MaskSource::auto_)
    source = has_transparency(image)  ? MaskSource::alpha
             : !in.mask_model.empty() ? MaskSource::model
                                      : MaskSource::colour;
  Foreground fg;
  fg.image_width = image.width, fg.image_height = image.height;
  Mask mask;
  switch (source) {
    case MaskSource::alpha:
      if (image.channels != 4)
        throw InputError(name + ": mask: alpha, but the image has no alpha channel (use mask: colour or model)");
      mask = alpha_mask(image);
      fg.source = "alpha";
      break;
    case MaskSource::model: {
      onnx::SessionOptions so;
      so.intra_op_threads = threads;
      const onnx::Model model(onnx::read_model_card(in.mask_model), so);
      mask = onnx::foreground_probability(model, image);
      fg.source = "model " + in.mask_model.string();
      break;
    }
    case MaskSource::colour:
    case MaskSource::auto_: {
      const Eigen::Vector3d colour =
          in.background_colour.size() == 3
              ? Eigen::Vector3d(in.background_colour[0], in.background_colour[1], in.background_colour[2])
              : border_colour(image);
      mask = colour_mask(image, colour, in.colour_tolerance);
      fg.source = "colour (" + format_number(colour[0], 3) + ", " + format_number(colour[1], 3) + ", " +
                  format_number(colour[2], 3) + ") ± " + format_number(in.colour_tolerance, 3);
      break;
    }
  }
  const std::int64_t pixels = std::int64_t(image.width) * image.height, inside = mask.count(in.mask_threshold);
  const std::string threshold = "mask_threshold " + format_number(in.mask_threshold, 3);
  if (inside == 0)
    throw InputError(
        name + ": the foreground mask (from " + fg.source + ") is empty: no pixel reaches " + threshold +
        (source == MaskSource::alpha ? " (alpha >= " + format_number(255 * in.mask_threshold, 3) + ")" : "") +
        "; lower mask_threshold or choose another mask source");
  if (inside == pixels)
    throw InputError(name + ": every pixel is foreground (mask from " + fg.source + " at " + threshold +
                     "): the image has no background to separate; give it an alpha channel, set background_colour, "
                     "or use mask: model");
  if (in.largest_component) mask = largest_component(mask, in.mask_threshold);
  const std::int64_t kept = in.largest_component ? mask.count(in.mask_threshold) : inside;
  fg.view = recentre(image, mask, size, in.border_ratio, in.mask_threshold, name);
  // A mask that is a speck or nearly the whole picture is most often a wrong mask, not the object.
  if (kept < kFewForegroundPixels)
    context.log(name + ": warning: the foreground is only " + std::to_string(kept) + " pixel" + (kept == 1 ? "" : "s") +
                " of " + std::to_string(image.width) + " x " + std::to_string(image.height) + " (mask from " +
                fg.source + "); recentring enlarges it " + format_number(fg.view.scale, 3) +
                " times, so its outline is a guess: check mask.png");
  if (double(inside) > kMostForeground * double(pixels))
    context.log(name + ": warning: the foreground covers " + format_number(100.0 * double(inside) / double(pixels), 3) +
                " % of the image (mask from " + fg.source +
                "): the background is probably not separated; check mask.png, and set background_colour, "
                "colour_tolerance or mask: model");
  context.log(name + ": " + std::to_string(image.width) + " x " + std::to_string(image.height) + ", foreground from " +
              fg.source + ": " + format_number(100.0 * double(inside) / double(pixels), 3) + " % of the pixels");
  context.metric("image_width", image.width);
  context.metric("image_height", image.height);
  context.metric("foreground_fraction", double(inside) / double(pixels));
  context.metric("recentre_scale", fg.view.scale);
  context.metric("recentre_offset_x", fg.view.offset_x);
  context.metric("recentre_offset_y", fg.view.offset_y);
  if (!context.output_dir().empty()) {
    write_png(context.output_dir() / "image.png", fg.view.image);
    write_png(context.output_dir() / "mask.png", mask_image(fg.view.mask));
  }
  return fg;
}

void report_keyframe(const Mesh& mesh, std::int64_t face_budget, Context& context, const std::string& who) {
  const bool closed = ::twosq::image3d::is_closed(mesh);
  context.metric("closed", closed ? 1.0 : 0.0);
  for (const std::string& w : ::twosq::image3d::keyframe_warnings(mesh, face_budget, closed))
    context.log(who + ": warning: " + w);
}

}  // namespace twosq::plugins::image3d

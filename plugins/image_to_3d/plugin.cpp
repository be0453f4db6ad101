// The image generators: two keyframes from two pictures.
#include "twosq/plugin.hpp"

namespace twosq::plugins::image3d {
void register_silhouette_inflation(Registrar& r);
void register_onnx_image_to_3d(Registrar& r);
}  // namespace twosq::plugins::image3d

TWOSQ_PLUGIN("image_to_3d", "1.3.0", [](twosq::Registrar& r) {
  twosq::plugins::image3d::register_silhouette_inflation(r);
  twosq::plugins::image3d::register_onnx_image_to_3d(r);
})

// twosq_render_images: renders meshes from one shared camera into RGBA PNGs (alpha = the object), shaded and
// tinted, 2 × 2 supersampled. scripts/make-example-images uses it to make the example image pair from the shipped
// bull meshes, whose ground truth is therefore known.
//
// usage: twosq_render_images OUT_DIR MESH... [--size N] [--azimuth DEG] [--elevation DEG] [--fov DEG]
//                            [--compare DIR]
//        writes OUT_DIR/<mesh stem>.png for each mesh (--compare: and checks each against DIR/<mesh stem>.png:
//        at most 0.5 % of the pixels may differ in alpha and the mean colour difference must stay below 1 level,
//        so renders on other CPUs, whose ray-triangle arithmetic may differ in the last bits, pass); the camera looks
//        at the centre of the meshes' joint bounding box from the direction (azimuth about y from +z, elevation above
//        the xz plane), at the distance where the joint bounding sphere fills 90 % of the field of view.
#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <numbers>
#include <string>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/image/image.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/render/render.hpp"

namespace fs = std::filesystem;
using namespace twosq;

int main(int argc, char** argv) try {
  std::vector<std::string> args(argv + 1, argv + argc), meshes;
  int size = 512;
  double azimuth = 0, elevation = 10, fov = 30;
  fs::path out, compare;
  for (std::size_t i = 0; i < args.size(); ++i) {
    auto value = [&]() -> double {
      if (i + 1 >= args.size()) throw InputError(args[i] + " needs a value");
      return std::stod(args[++i]);
    };
    if (args[i] == "--size")
      size = int(value());
    else if (args[i] == "--azimuth")
      azimuth = value();
    else if (args[i] == "--elevation")
      elevation = value();
    else if (args[i] == "--fov")
      fov = value();
    else if (args[i] == "--compare") {
      if (i + 1 >= args.size()) throw InputError("--compare needs a directory");
      compare = args[++i];
    } else if (out.empty())
      out = args[i];
    else
      meshes.push_back(args[i]);
  }
  if (out.empty() || meshes.empty() || size < 16 || size > 4096 || !(fov > 1 && fov < 170)) {
    std::cerr << "usage: twosq_render_images OUT_DIR MESH... [--size 16..4096] [--azimuth DEG] [--elevation DEG] "
                 "[--fov DEG]\n";
    return 2;
  }
  std::vector<Mesh> loaded;
  Eigen::RowVector3d lo = Eigen::RowVector3d::Constant(HUGE_VAL), hi = -lo;
  for (const auto& m : meshes) {
    loaded.push_back(read_mesh(m));
    lo = lo.cwiseMin(loaded.back().vertices.colwise().minCoeff());
    hi = hi.cwiseMax(loaded.back().vertices.colwise().maxCoeff());
  }
  const Eigen::Vector3d centre = (0.5 * (lo + hi)).transpose();
  const double radius = 0.5 * (hi - lo).norm(), deg = std::numbers::pi / 180;
  const double distance = radius / std::sin(0.45 * fov * deg);
  const Eigen::Vector3d dir(std::cos(elevation * deg) * std::sin(azimuth * deg), std::sin(elevation * deg),
                            std::cos(elevation * deg) * std::cos(azimuth * deg));
  const render::Camera camera = render::Camera::look_at(centre + distance * dir, centre, fov);
  fs::create_directories(out);
  bool failed = false;
  for (std::size_t m = 0; m < loaded.size(); ++m) {
    const render::Renderer renderer(loaded[m], vertex_normals(loaded[m]), 2);
    const int big = 2 * size;
    const render::View view = renderer.render(camera, big);
    Image im;
    im.width = im.height = big, im.channels = 4;
    im.pixels.resize(std::size_t(big) * big * 4);
    const double tint[3] = {0.95, 0.72, 0.52};  // a warm hide colour, shaded
    for (std::size_t p = 0; p < std::size_t(big) * big; ++p) {
      const bool hit = view.triangle[p] >= 0;
      for (int k = 0; k < 3; ++k)
        im.pixels[4 * p + std::size_t(k)] =
            hit ? std::uint8_t(std::lround(255 * std::min(1.0, 1.2 * view.grey[p] * tint[k]))) : 0;
      im.pixels[4 * p + 3] = hit ? 255 : 0;
    }
    const fs::path file = out / (fs::path(meshes[m]).stem().string() + ".png");
    const Image small = resize(im, size, size);
    write_png(file, small);
    std::cout << file.string() << ": " << size << " x " << size << ", " << view.foreground() / 4 << " object pixels\n";
    if (!compare.empty()) {
      const fs::path shipped = compare / file.filename();
      const Image want = read_image(shipped);
      if (want.width != small.width || want.height != small.height || want.channels != 4) {
        std::cerr << shipped.string() << ": not a " << size << " x " << size << " RGBA image\n";
        failed = true;
        continue;
      }
      std::int64_t alpha = 0;
      double colour = 0;
      for (std::size_t p = 0; p < std::size_t(size) * size; ++p) {
        alpha += (want.pixels[4 * p + 3] > 127) != (small.pixels[4 * p + 3] > 127);
        for (int k = 0; k < 3; ++k)
          colour += std::abs(int(want.pixels[4 * p + std::size_t(k)]) - small.pixels[4 * p + std::size_t(k)]);
      }
      const double alpha_share = double(alpha) / (double(size) * size), mean = colour / (3.0 * size * size);
      std::cout << "  against " << shipped.string() << ": " << 100 * alpha_share << " % of the pixels differ in alpha, "
                << "mean colour difference " << mean << "\n";
      if (alpha_share > 0.005 || mean >= 1.0) failed = true;
    }
  }
  return failed ? 1 : 0;
} catch (const std::exception& e) {
  std::cerr << "twosq_render_images: " << e.what() << "\n";
  return 2;
}

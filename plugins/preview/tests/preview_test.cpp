// preview: a sphere moved to the right along +x is drawn further right in each front picture, fixed cameras frame
// the whole motion, the contact sheet holds the chosen frames from three views, vertex colours tint the surface.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "twosq/image.hpp"
#include "twosq/testing/conformance.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("twosq_preview_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// Mean column and count of the opaque pixels of an RGBA picture.
std::pair<double, int> opaque(const Image& image) {
  double sum = 0;
  int count = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (image.pixels[(std::size_t(y) * image.width + x) * 4 + 3] == 255) sum += x, ++count;
  return {count ? sum / count : -1, count};
}

}  // namespace

TEST(Preview, FixedCamerasShowTheMotionFrameByFrame) {
  const fs::path dir = scratch("motion");
  BasicContext context(dir);
  auto exporter = create<Exporter>("preview", "{frames: 5, size: 96, sheet_frames: 3}");
  const Mesh sphere = twosq::testing::icosphere(3);
  const auto files = exporter->write(
      *twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(3, 0, 0)), sphere, context);
  ASSERT_EQ(files.size(), 6u);
  EXPECT_EQ(files[4].filename(), "preview_0004.png");
  EXPECT_EQ(files[5].filename(), "contact_sheet.png");
  double previous = -1;
  for (int k = 0; k < 5; ++k) {
    const Image picture = read_image(files[std::size_t(k)]);
    ASSERT_EQ(picture.width, 96);
    ASSERT_EQ(picture.channels, 4);
    const auto [column, count] = opaque(picture);
    EXPECT_GT(count, 200) << k;            // the sphere is in view in every frame
    EXPECT_GT(column, previous + 5) << k;  // and further right each time (camera right = +x from the front)
    previous = column;
  }
  const Image sheet = read_image(files[5]);
  EXPECT_EQ(sheet.width, 3 * 96);
  EXPECT_EQ(sheet.height, 3 * 96);
  EXPECT_EQ(sheet.channels, 3);
  // The sheet's first row, first tile is frame 0 (the sphere left of centre), the last tile frame 4 (right of it).
  auto tile_has_surface = [&](int tx, int ty) {
    int dark = 0;
    for (int y = ty * 96; y < (ty + 1) * 96; ++y)
      for (int x = tx * 96; x < (tx + 1) * 96; ++x) dark += sheet.pixels[(std::size_t(y) * sheet.width + x) * 3] < 250;
    return dark;
  };
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) EXPECT_GT(tile_has_surface(col, row), 100) << row << "," << col;
  EXPECT_GT(context.metrics().at("mean_foreground"), 0.01);
}

TEST(Preview, VertexColoursTintTheSurface) {
  const fs::path dir = scratch("colours");
  BasicContext context(dir);
  Mesh sphere = twosq::testing::icosphere(2);
  sphere.colours = Points::Zero(sphere.num_vertices(), 3);
  sphere.colours.col(2).setOnes();  // blue
  auto exporter = create<Exporter>("preview", "{frames: 2, size: 64}");
  const auto files = exporter->write(
      *twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()), sphere, context);
  const Image picture = read_image(files[0]);
  const std::size_t centre = (std::size_t(32) * 64 + 32) * 4;
  EXPECT_EQ(picture.pixels[centre + 3], 255);
  EXPECT_EQ(picture.pixels[centre + 0], 0);
  EXPECT_EQ(picture.pixels[centre + 1], 0);
  EXPECT_GT(picture.pixels[centre + 2], 200);  // lit face-on: light factor 1
}

TWOSQ_CONFORMANCE(PreviewExporter,
                  twosq::testing::ConformanceCase{
                      .type = "preview",
                      .params = "{frames: 2, size: 32}",
                      .bad_params = {{"{size: 4}", "size = 4 violates the constraint 32 <= size <= 2048"}}});

// preview: a sphere moved to the right along +x is drawn further right in each front picture, fixed cameras frame
// the whole motion, the contact sheet holds the chosen frames from three views, vertex colours tint the surface, the
// correspondence picture carries a colour ramp from the source to the target (a flip reverses it).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "twosq/image/image.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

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

namespace {

/// Mean colour of the non-white pixels of the correspondence picture's tile (column, row) whose x lies in
/// [x0, x1) of the tile's foreground extent (0 = its leftmost foreground column, 1 = its rightmost).
Eigen::Vector3d tile_colour(const Image& sheet, int size, int column, int row, double x0, double x1) {
  auto foreground = [&](int x, int y) {
    const std::uint8_t* p = &sheet.pixels[(std::size_t(y) * sheet.width + x) * 3];
    return p[0] < 250 || p[1] < 250 || p[2] < 250;
  };
  int lo = size, hi = -1;
  for (int y = row * size; y < (row + 1) * size; ++y)
    for (int x = 0; x < size; ++x)
      if (foreground(column * size + x, y)) lo = std::min(lo, x), hi = std::max(hi, x);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (int y = row * size; y < (row + 1) * size; ++y)
    for (int x = 0; x < size; ++x) {
      const double s = double(x - lo) / std::max(hi - lo, 1);
      if (s < x0 || s >= x1 || !foreground(column * size + x, y)) continue;
      const std::uint8_t* p = &sheet.pixels[(std::size_t(y) * sheet.width + std::size_t(column * size + x)) * 3];
      sum += Eigen::Vector3d(p[0], p[1], p[2]);
      ++count;
    }
  return count ? Eigen::Vector3d(sum / count) : Eigen::Vector3d::Constant(-1);
}

/// Writes the correspondence picture of `c` between the sphere and itself; returns it.
Image correspondence_picture(const std::string& name, const Correspondences& c, const std::string& params) {
  const fs::path dir = scratch(name);
  BasicContext context(dir);
  const Mesh sphere = twosq::testing::icosphere(3);
  const auto d = twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  ExportInputs in;
  in.deformation = d.get();
  in.mesh = in.source = in.target = &sphere;
  in.correspondences = &c;
  const auto files = create<Exporter>("preview", params)->write(in, context);
  EXPECT_EQ(files.back().filename(), "correspondences.png");
  return read_image(files.back());
}

/// Sphere vertex i → the vertex at its mirror image across x = 0 (the sphere is symmetric: an exact match).
Correspondences mirrored(const Mesh& sphere) {
  Correspondences c = twosq::testing::identity_correspondences(sphere.num_vertices());
  for (Index i = 0; i < sphere.num_vertices(); ++i) {
    const Eigen::RowVector3d m(-sphere.vertices(i, 0), sphere.vertices(i, 1), sphere.vertices(i, 2));
    Index best = 0;
    (sphere.vertices.rowwise() - m).rowwise().squaredNorm().minCoeff(&best);
    c.target[i] = int(best);
  }
  return c;
}

}  // namespace

// The ramp runs along x: blue at the source's left (camera right = +x from the front), red at its right. An identity
// map carries it over unchanged, a left-right flip reverses it on the target: what the picture is for.
TEST(Preview, CorrespondenceColoursShowAFlip) {
  const Mesh sphere = twosq::testing::icosphere(3);
  const int size = 96;
  const std::string params = "{frames: 2, size: 96, sheet_frames: 2}";
  const Image same =
      correspondence_picture("identity", twosq::testing::identity_correspondences(sphere.num_vertices()), params);
  ASSERT_EQ(same.width, 2 * size);
  ASSERT_EQ(same.height, 2 * size);
  const Image flipped = correspondence_picture("flip", mirrored(sphere), params);
  for (const Image* picture : {&same, &flipped}) {  // the source is the same in both
    const Eigen::Vector3d left = tile_colour(*picture, size, 0, 0, 0, 0.25),
                          right = tile_colour(*picture, size, 0, 0, 0.75, 1);
    EXPECT_GT(left[2], left[0] + 60) << left.transpose();     // blue
    EXPECT_GT(right[0], right[2] + 60) << right.transpose();  // red
  }
  const Eigen::Vector3d same_left = tile_colour(same, size, 1, 0, 0, 0.25);
  const Eigen::Vector3d flipped_left = tile_colour(flipped, size, 1, 0, 0, 0.25);
  const Eigen::Vector3d flipped_right = tile_colour(flipped, size, 1, 0, 0.75, 1);
  EXPECT_GT(same_left[2], same_left[0] + 60) << same_left.transpose();
  EXPECT_GT(flipped_left[0], flipped_left[2] + 60) << flipped_left.transpose();     // red on the left
  EXPECT_GT(flipped_right[2], flipped_right[0] + 60) << flipped_right.transpose();  // blue on the right
  // The target's own picture is the source's in identity: the same pixels.
  for (int y = 0; y < 2 * size; ++y)
    for (int x = 0; x < size; ++x)
      for (int k = 0; k < 3; ++k)
        ASSERT_EQ(same.pixels[(std::size_t(y) * same.width + x) * 3 + k],
                  same.pixels[(std::size_t(y) * same.width + x + size) * 3 + k])
            << x << "," << y;
}

// Vertices without a match are grey on both sides; along y the ramp runs bottom (blue) to top (red) in the front view.
TEST(Preview, UnmatchedVerticesAreGreyAndTheAxisIsAParameter) {
  const Mesh sphere = twosq::testing::icosphere(3);
  Correspondences c;  // only the vertices with y > 0 (the upper half) are matched, to themselves
  std::vector<int> upper;
  for (Index i = 0; i < sphere.num_vertices(); ++i)
    if (sphere.vertices(i, 1) > 0.2) upper.push_back(int(i));
  c.source = c.target = Eigen::Map<const Eigen::VectorXi>(upper.data(), Index(upper.size()));
  c.confidence = Eigen::VectorXf::Ones(Index(upper.size()));
  const int size = 96;
  const Image picture = correspondence_picture("partial", c, "{frames: 2, size: 96, colour_axis: y}");
  auto pixel = [&](int x, int y) {
    const std::uint8_t* p = &picture.pixels[(std::size_t(y) * picture.width + x) * 3];
    return Eigen::Vector3i(p[0], p[1], p[2]);
  };
  for (int column : {0, 1}) {
    const Eigen::Vector3i bottom = pixel(column * size + size / 2, size * 65 / 100);  // lower half: no matches
    EXPECT_LE((bottom - Eigen::Vector3i::Constant(bottom[0])).cwiseAbs().maxCoeff(), 2) << bottom.transpose();
    EXPECT_LT(bottom[0], 200);                                                     // grey, not the white background
    const Eigen::Vector3i top = pixel(column * size + size / 2, size * 35 / 100);  // upper half: matched, red end
    EXPECT_GT(top[0], top[2] + 60) << top.transpose();
  }
}

TEST(Preview, NoCorrespondencePictureWhenTurnedOff) {
  const Mesh sphere = twosq::testing::icosphere(2);
  const fs::path dir = scratch("off");
  BasicContext context(dir);
  const auto d = twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  const Correspondences c = twosq::testing::identity_correspondences(sphere.num_vertices());
  ExportInputs in;
  in.deformation = d.get();
  in.mesh = in.source = in.target = &sphere;
  in.correspondences = &c;
  const auto files = create<Exporter>("preview", "{frames: 2, size: 32, correspondences: false}")->write(in, context);
  EXPECT_EQ(files.size(), 3u);  // two frames and the contact sheet
  EXPECT_FALSE(fs::exists(dir / "correspondences.png"));
  // Each frame is reported as computed.
  ASSERT_EQ(context.progress_reports().size(), 2u);
  EXPECT_EQ(context.progress_reports()[1].task, "frames");
  EXPECT_EQ(context.progress_reports()[1].done, 2);
  EXPECT_EQ(context.progress_reports()[1].total, 2);
}

// Exporter::write checks what it is given before the plugin sees it.
TEST(Preview, WriteChecksItsInputs) {
  const Mesh sphere = twosq::testing::icosphere(2);
  BasicContext context(scratch("inputs"));
  const auto d = twosq::testing::affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  auto exporter = create<Exporter>("preview", "{frames: 2, size: 32}");
  ExportInputs in;
  in.deformation = d.get();
  EXPECT_EQ(twosq::testing::error_text([&] { exporter->write(in, context); }), "exporter: no mesh given");
  in.mesh = in.source = in.target = &sphere;
  Correspondences c = twosq::testing::identity_correspondences(sphere.num_vertices());
  c.target[3] = int(sphere.num_vertices());
  in.correspondences = &c;
  const std::string error = twosq::testing::error_text([&] { exporter->write(in, context); });
  EXPECT_EQ(error.rfind("exporter input correspondences", 0), 0u) << error;
  in.deformation = nullptr;
  EXPECT_EQ(twosq::testing::error_text([&] { exporter->write(in, context); }), "exporter: no deformation given");
}

TWOSQ_CONFORMANCE(PreviewExporter,
                  twosq::testing::ConformanceCase{
                      .type = "preview",
                      .params = "{frames: 2, size: 32}",
                      .bad_params = {{"{size: 4}", "size = 4 violates the constraint 32 <= size <= 2048"}}});

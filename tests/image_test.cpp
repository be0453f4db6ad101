// twosquared::image: PNG/JPEG reading with its checks (signature, truncation, size bound, EXIF orientation),
// masks (alpha, flat colour, largest component) and the recentring, against answers computed by hand.
#include "twosq/image/image.hpp"

#include <gtest/gtest.h>
#include <stb/stb_image_write.h>
#include <turbojpeg.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using twosq::testing::error_text;
namespace fs = std::filesystem;

namespace {

class ImageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("twosq_image_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

/// A w × h RGB image whose pixel (x, y) is (x, y, 7).
Image gradient(int w, int h) {
  Image im;
  im.width = w, im.height = h, im.channels = 3;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) im.pixels.insert(im.pixels.end(), {std::uint8_t(x), std::uint8_t(y), 7});
  return im;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

/// A JPEG with an EXIF APP1 segment holding one Orientation entry (little-endian TIFF).
std::string with_orientation(const std::string& jpeg, int orientation) {
  std::string tiff = std::string("II*\0", 4) + std::string("\x08\0\0\0", 4) + std::string("\x01\0", 2) +
                     std::string("\x12\x01\x03\0\x01\0\0\0", 8) + std::string(1, char(orientation)) +
                     std::string("\0\0\0", 3) + std::string("\0\0\0\0", 4);
  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  const std::size_t length = payload.size() + 2;
  const std::string app1 = std::string("\xff\xe1", 2) + char(length >> 8) + char(length & 0xff) + payload;
  return jpeg.substr(0, 2) + app1 + jpeg.substr(2);
}

}  // namespace

TEST_F(ImageTest, PngRoundTripsRgbAndRgbaAndGreyBecomesRgb) {
  Image rgba = gradient(5, 3);
  rgba.channels = 4;
  rgba.pixels.clear();
  for (int i = 0; i < 15; ++i) rgba.pixels.insert(rgba.pixels.end(), {1, 2, 3, std::uint8_t(i * 10)});
  write_png(dir_ / "a.png", rgba);
  const Image back = read_image(dir_ / "a.png");
  EXPECT_EQ(back.channels, 4);
  EXPECT_EQ(back.pixels, rgba.pixels);
  EXPECT_TRUE(has_transparency(back));
  EXPECT_FLOAT_EQ(alpha_mask(back).values[3], 30.f / 255.f);

  Image grey;
  grey.width = 2, grey.height = 1, grey.channels = 1, grey.pixels = {10, 200};
  write_png(dir_ / "g.png", grey);
  const Image g = read_image(dir_ / "g.png");
  EXPECT_EQ(g.channels, 3);
  EXPECT_EQ(g.pixels, (std::vector<std::uint8_t>{10, 10, 10, 200, 200, 200}));
}

TEST_F(ImageTest, BadFilesAreExactErrors) {
  write_bytes(dir_ / "mesh.png", "OFF\n3 1 0\n");
  EXPECT_EQ(error_text<InputError>([&] { read_image(dir_ / "mesh.png"); }),
            (dir_ / "mesh.png").string() +
                ": not a PNG or JPEG image (its first bytes are no PNG or JPEG signature; accepted: PNG, JPEG)");
  write_bytes(dir_ / "empty.png", "");
  EXPECT_EQ(error_text<InputError>([&] { read_image(dir_ / "empty.png"); }),
            (dir_ / "empty.png").string() + ": not a PNG or JPEG image (the file is empty; accepted: PNG, JPEG)");
  write_png(dir_ / "ok.png", gradient(64, 64));
  const std::string bytes = read_bytes(dir_ / "ok.png");
  write_bytes(dir_ / "cut.png", bytes.substr(0, bytes.size() / 2));
  // Cut inside its image data: the chunk that claims more than the file holds is named.
  const std::string cut = error_text<InputError>([&] { read_image(dir_ / "cut.png"); });
  EXPECT_EQ(cut.rfind((dir_ / "cut.png").string() + ": PNG chunk 'IDAT' at byte ", 0), 0u) << cut;
  EXPECT_NE(cut.find("(its data and CRC must fit in the file): the file is truncated or corrupt"), std::string::npos)
      << cut;
  EXPECT_EQ(error_text<InputError>([&] { read_image(dir_ / "ok.png", 1000); }),
            (dir_ / "ok.png").string() + ": the image is 64 x 64 = 4096 pixels, more than the bound of 1000 pixels");
  fs::create_directories(dir_ / "folder.png");
  EXPECT_NE(error_text<InputError>([&] { read_image(dir_ / "folder.png"); }).find("a directory"), std::string::npos);
}

TEST_F(ImageTest, ACmykJpegIsNamedAsSuch) {
  // A 16×8 CMYK JPEG made by libjpeg-turbo itself.
  const std::unique_ptr<void, int (*)(tjhandle)> handle(tjInitCompress(), tjDestroy);
  ASSERT_TRUE(handle);
  std::vector<unsigned char> cmyk(16 * 8 * 4, 100);
  unsigned char* jpeg = nullptr;
  unsigned long size = 0;
  ASSERT_EQ(tjCompress2(handle.get(), cmyk.data(), 16, 0, 8, TJPF_CMYK, &jpeg, &size, TJSAMP_444, 90, 0), 0)
      << tjGetErrorStr2(handle.get());
  write_bytes(dir_ / "print.jpg", std::string(reinterpret_cast<const char*>(jpeg), size));
  tjFree(jpeg);
  EXPECT_EQ(error_text<InputError>([&] { read_image(dir_ / "print.jpg"); }),
            (dir_ / "print.jpg").string() +
                ": a YCCK JPEG (print colours), which the decoder does not turn into RGB; accepted: greyscale, YCbCr "
                "and RGB JPEGs, and PNG (save the image as RGB)");
}

TEST_F(ImageTest, JpegExifOrientationIsApplied) {
  const Image im = gradient(40, 20);
  ASSERT_TRUE(stbi_write_jpg((dir_ / "plain.jpg").c_str(), im.width, im.height, 3, im.pixels.data(), 100));
  const std::string jpeg = read_bytes(dir_ / "plain.jpg");
  EXPECT_EQ(exif_orientation(jpeg), 1);
  write_bytes(dir_ / "rot.jpg", with_orientation(jpeg, 6));
  EXPECT_EQ(exif_orientation(read_bytes(dir_ / "rot.jpg")), 6);
  const Image upright = read_image(dir_ / "rot.jpg");
  // Orientation 6: the stored image is shown turned 90° clockwise: 20 wide, 40 high; the stored bottom-left
  // corner (x 0, y 19) is at the top left.
  ASSERT_EQ(upright.width, 20);
  ASSERT_EQ(upright.height, 40);
  EXPECT_NEAR(upright.pixels[0], 0, 3);   // red = stored x
  EXPECT_NEAR(upright.pixels[1], 19, 3);  // green = stored y
  const Image turned = apply_orientation(im, 8);
  EXPECT_EQ(turned.pixels[0], 39);  // 8: the stored top-right corner is at the top left
  EXPECT_EQ(turned.pixels[1], 0);
}

TEST(Masks, ColourBorderAndLargestComponent) {
  Image im;
  im.width = 10, im.height = 10, im.channels = 3;
  im.pixels.assign(300, 250);
  auto paint = [&](int x0, int y0, int x1, int y1) {
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        for (int k = 0; k < 3; ++k) im.pixels[(std::size_t(y) * 10 + x) * 3 + k] = 20;
  };
  paint(2, 2, 5, 6);  // 20 pixels
  paint(8, 8, 8, 8);  // a speck
  EXPECT_EQ(border_colour(im), Eigen::Vector3d(250, 250, 250));
  const Mask m = colour_mask(im, border_colour(im), 24);
  EXPECT_EQ(m.count(0.5), 21);
  EXPECT_EQ(largest_component(m, 0.5).count(0.5), 20);
}

TEST(Recentre, TheMaskBoxFillsOneMinusTheBorderAndIsCentred) {
  Image im;
  im.width = 100, im.height = 50, im.channels = 3;
  im.pixels.assign(100 * 50 * 3, 0);
  Mask m{100, 50, std::vector<float>(5000, 0.f)};
  for (int y = 10; y < 30; ++y)  // a 40 x 20 box at (20, 10)
    for (int x = 20; x < 60; ++x) m.values[std::size_t(y) * 100 + x] = 1.f;
  const Recentred r = recentre(im, m, 200, 0.15, 0.5, "test");
  // Longer side 40 → floor(200 · 0.85) = 170 pixels: scale 4.25, box 170 x 85 centred at (100, 100).
  EXPECT_DOUBLE_EQ(r.scale, 170.0 / 40.0);
  EXPECT_EQ(r.mask.count(0.5), 170 * 85);
  const double left = 20 * r.scale + r.offset_x, right = 59 * r.scale + r.offset_x;  // pixel centres
  EXPECT_NEAR(0.5 * (left + right), 99.5, 1e-9);
  EXPECT_NEAR(0.5 * ((10 * r.scale + r.offset_y) + (29 * r.scale + r.offset_y)), 99.5, 1.0);
  EXPECT_EQ(r.image.pixels[0], 255);  // background composited on white
  EXPECT_EQ(r.image.pixels[(100 * 200 + 100) * 3], 0);
  EXPECT_EQ(error_text<InputError>([&] {
              recentre(im, Mask{100, 50, std::vector<float>(5000, 0.2f)}, 64, 0.15, 0.5, "x");
            }),
            "x: the mask is empty: no pixel reaches the threshold 0.5");
}

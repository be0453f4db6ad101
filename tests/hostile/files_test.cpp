// Hostile input files: paths that are FIFOs, devices, symbolic link loops or too long (a reader would hang or
// read without end), headers that never end, shapes a file does not hold. Each is a clear error naming the
// path and what it is; none blocks or allocates for what is not there.
#include <sys/stat.h>

#include "hostile.hpp"
#include "twosq/error.hpp"
#include "twosq/image/image.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"

namespace twosq::hostile {
namespace {

class Files : public Hostile {
 protected:
  void SetUp() override {
    Hostile::SetUp();
    write("tet.off", kTetrahedron);
    write("tet_moved.off", kTetrahedronMoved);
  }
  /// `twosq validate` of the pipeline reading `source`: exit 2 and the message about it.
  void expect_mesh_error(const std::string& source, const std::string& what) const {
    const fs::path config = write("graph.yaml", pipeline(source));
    const Result r = twosq("validate " + quote(config.string()));
    EXPECT_EQ(r.code, 2) << source;
    EXPECT_EQ(r.err, "twosq: config error: " + config.string() + ":2:63: nodes.load0.params.path: mesh file '" +
                         source + "' " + what + "\n");
  }
};

TEST_F(Files, MeshPathsThatAreNotRegularFiles) {
  ASSERT_EQ(::mkfifo((dir_ / "fifo.off").c_str(), 0600), 0);
  expect_mesh_error((dir_ / "fifo.off").string(), "is a FIFO, not a regular file");
  expect_mesh_error("/dev/zero", "is a character device, not a regular file");
  expect_mesh_error("/dev/urandom", "is a character device, not a regular file");
  fs::create_symlink(dir_ / "b.off", dir_ / "a.off");
  fs::create_symlink(dir_ / "a.off", dir_ / "b.off");
  expect_mesh_error((dir_ / "a.off").string(), "is a symbolic link loop, not a regular file");
  fs::create_symlink(dir_ / "gone.off", dir_ / "dangling.off");
  expect_mesh_error((dir_ / "dangling.off").string(), "is a broken symbolic link, not a regular file");
  const std::string long_name = (dir_ / (std::string(300, 'z') + ".off")).string();
  expect_mesh_error(long_name, "is a path too long, not a regular file");
}

TEST_F(Files, ReadersRefuseSpecialFilesInsteadOfBlocking) {
  const fs::path fifo = dir_ / "pipe.ply";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);  // opening it for reading would block until a writer comes
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { read_mesh(fifo); }),
            fifo.string() + ": is a FIFO, not a mesh file");
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { read_correspondences_csv(fifo); }),
            fifo.string() + ": correspondence file is a FIFO, not a regular file");
  EXPECT_EQ(twosq::test::error_text<InputError>([] { read_npy("/dev/zero"); }),
            "/dev/zero: features file is a character device, not a regular file");
}

TEST_F(Files, ACorrespondenceFileThatIsAFifo) {
  ASSERT_EQ(::mkfifo((dir_ / "matches.csv").c_str(), 0600), 0);
  std::string yaml = pipeline();
  yaml.replace(yaml.find("{mode: identity}"), 16, "{mode: file, path: matches.csv}");
  const fs::path config = write("graph.yaml", yaml);
  const Result r = twosq("validate " + quote(config.string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("nodes.match.params.path: correspondence file '" + (dir_ / "matches.csv").string() +
                       "' is a FIFO, not a regular file"),
            std::string::npos)
      << r.err;
}

TEST_F(Files, APlyHeaderWithoutAnEndIsGivenUpOn) {
  const fs::path ply = write("endless.ply", "ply\nformat ascii 1.0\n" + std::string(3 << 20, '#') + "\n");
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { read_mesh(ply); }),
            ply.string() + ": malformed PLY file: no end_header in its first 1048576 bytes");
}

TEST_F(Files, AnNpyShapeTheFileDoesNotHoldIsNotAllocated) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000000, 1000), }";
  header.append(64 - (10 + header.size() + 1) % 64, ' ');
  header += '\n';
  std::string npy = "\x93NUMPY";
  npy += char(1), npy += char(0), npy += char(header.size() & 0xff), npy += char(header.size() >> 8);
  const fs::path file = write("bomb.npy", npy + header + std::string(16, '\0'));
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { read_npy(file); }),
            file.string() +
                ": the shape (1000000000000, 1000) needs rows × columns × 4 bytes of float32 data, the "
                "file has 16");
}

// A PNG chunk: length, type, data and the CRC-32 of type and data (the PNG specification's polynomial).
std::string png_chunk(const std::string& type, const std::string& data, std::uint32_t claimed_length) {
  std::uint32_t crc = 0xffffffffu;
  for (const char c : type + data) {
    crc ^= std::uint32_t(static_cast<unsigned char>(c));
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  crc ^= 0xffffffffu;
  auto be = [](std::uint32_t v) {
    return std::string{char(v >> 24), char(v >> 16 & 0xff), char(v >> 8 & 0xff), char(v & 0xff)};
  };
  return be(claimed_length) + type + data + be(crc);
}

// A 4×3 RGB PNG with `inserted` after its IHDR chunk (the signature's 8 bytes and IHDR's 25).
std::string png_with(const std::string& inserted) {
  Image image;
  image.width = 4, image.height = 3, image.channels = 3;
  image.pixels.resize(36);
  for (std::size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = std::uint8_t(7 * i);
  const std::vector<std::uint8_t> png = encode_png(image, "test");
  std::string bytes(png.begin(), png.end());
  return bytes.insert(33, inserted);
}

TEST_F(Files, APngChunkThatClaimsMoreThanTheFileHoldsIsNotAllocated) {
  // A tEXt chunk header claiming 0x7ffffff0 bytes, followed by 72 KB: libpng would allocate the claimed 2 GiB first.
  const std::string tail(72000, 'x');
  const std::string bomb = png_with(png_chunk("tEXt", "", 0x7ffffff0u) + tail);
  const fs::path file = write("bomb.png", bomb);
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { read_image(file); }),
            file.string() + ": PNG chunk 'tEXt' at byte 33 claims 2147483632 bytes of data, but the file holds only " +
                std::to_string(bomb.size() - 33 - 8) +
                " more bytes (its data and CRC must fit in the file): the file is truncated or corrupt");
  // zTXt likewise, and a chunk type that is no four letters.
  const fs::path z = write("ztxt.png", png_with(png_chunk("zTXt", "", 0x7ffffff0u) + tail));
  EXPECT_NE(twosq::test::error_text<InputError>([&] { read_image(z); }).find("PNG chunk 'zTXt' at byte 33 claims"),
            std::string::npos);
  const fs::path junk = write("junk.png", png_with(png_chunk("t3Xt", "abc", 3)));
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { read_image(junk); }),
            junk.string() +
                ": byte 37 holds no PNG chunk type (0x74335874; a chunk type is four letters): the file "
                "is corrupt");
}

TEST_F(Files, APngsTextChunksAreLeftOutAndItsPixelsRead) {
  // Text chunks (one whose compressed text is no zlib stream at all) and an ICC profile the pixels do not need.
  const std::string extra = png_chunk("tEXt", std::string("Comment\0", 8) + std::string(5000, 'c'), 5008) +
                            png_chunk("zTXt", std::string("Title\0\0", 7) + "not zlib", 15) +
                            png_chunk("iCCP", std::string("icc\0\0", 5) + "not zlib either", 20);
  const Image image = decode_image(png_with(extra), "texts.png");
  ASSERT_EQ(image.width, 4);
  ASSERT_EQ(image.height, 3);
  ASSERT_EQ(image.channels, 3);
  for (std::size_t i = 0; i < image.pixels.size(); ++i) EXPECT_EQ(image.pixels[i], std::uint8_t(7 * i)) << i;
}

}  // namespace
}  // namespace twosq::hostile

// Inputs that used to get a weak or misleading message: non-finite numbers in text meshes (silently dropped
// lines, then a wrong face error), face indices beyond an int, CSV headers with a byte-order mark or two
// columns, ids too large, landmarks files checked only at run time, coordinates beyond float32's range. Each
// now gets the exact message, or is accepted.
#include "hostile.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/harness.hpp"

namespace twosq::hostile {
namespace {

using twosq::testing::create;

std::string input_error(const std::function<void()>& f) { return twosq::test::error_text<InputError>(f); }

class Messages : public Hostile {};

TEST_F(Messages, NonFiniteCoordinatesInAnObjAreNamedByLine) {
  const fs::path obj = write("nan.obj", "# tetrahedron\nv 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n");
  EXPECT_EQ(input_error([&] { read_mesh(obj); }),
            obj.string() + ": line 3: vertex coordinate 'nan' is not a finite number");
  const fs::path inf = write("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 inf\nf 1 2 3\n");
  EXPECT_EQ(input_error([&] { read_mesh(inf); }),
            inf.string() + ": line 4: normal coordinate 'inf' is not a finite number");
}

TEST_F(Messages, NonFiniteCoordinatesInAnAsciiStl) {
  const fs::path stl = write("inf.stl",
                             "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 -inf 0\n"
                             "endloop\nendfacet\nendsolid t\n");
  EXPECT_EQ(input_error([&] { read_mesh(stl); }),
            stl.string() + ": line 6: vertex coordinate '-inf' is not a finite number");
}

TEST_F(Messages, AFaceIndexBeyondAnInt) {
  const fs::path obj = write("big.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999\n");
  EXPECT_EQ(input_error([&] { read_mesh(obj); }),
            obj.string() + ": line 4: face index '99999999999' is too large (at most 2147483647)");
}

// Found by the fuzzers (tests/fuzz; both inputs are in its corpus): OpenMesh asserted on an OBJ face corner
// without a vertex index, and its PLY header parser faulted on a format line run into a property line.
TEST_F(Messages, InputsTheFuzzersFoundToCrashOpenMesh) {
  const fs::path obj = write("corner.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /4 2 3\n");
  EXPECT_EQ(input_error([&] { read_mesh(obj); }),
            obj.string() + ": line 4: face corner '/4' is not index[/index[/index]] with non-zero integer indices");
  const fs::path ply = write("header.ply",
                             "ply\nformat binary_little_endian 1.0property uchar green\nelement face 4\n"
                             "property list uchar uin vertex_indices\nend_header\n");
  EXPECT_EQ(input_error([&] { read_mesh(ply); }),
            ply.string() +
                ": malformed PLY header: line 2: expected 'format ascii|binary_little_endian|"
                "binary_big_endian 1.0'");
  const fs::path type =
      write("type.ply", "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar uin v\nend_header\n");
  EXPECT_EQ(input_error([&] { read_mesh(type); }),
            type.string() +
                ": malformed PLY header: line 4: expected 'property <type> <name>' or 'property list "
                "<type> <type> <name>'");
}

TEST_F(Messages, CsvHeadersWithAByteOrderMarkOrTwoColumns) {
  const fs::path bom = write("bom.csv", "\xEF\xBB\xBFsource,target,confidence\n0,1,0.5\n");
  const Correspondences c = read_correspondences_csv(bom);
  ASSERT_EQ(c.size(), 1);
  EXPECT_EQ(c.target[0], 1);
  const Correspondences two = read_correspondences_csv(write("two.csv", "source,target\n3,4\n5,6\n"));
  ASSERT_EQ(two.size(), 2);
  EXPECT_EQ(two.source[1], 5);
  EXPECT_EQ(two.confidence[1], 1.0f);
  const fs::path mixed = write("mixed.csv", "source,target\n3,4,1\n");
  EXPECT_EQ(input_error([&] { read_correspondences_csv(mixed); }),
            mixed.string() + ":2: expected 2 fields 'source,target', got '3,4,1'");
}

TEST_F(Messages, AnIdTooLargeIsSaidToBe) {
  const fs::path csv = write("big.csv", "source,target,confidence\n99999999999,1,1\n");
  EXPECT_EQ(input_error([&] { read_correspondences_csv(csv); }),
            csv.string() + ":2: source id '99999999999' is out of range (at most 2147483647)");
}

TEST_F(Messages, LandmarksAreCheckedWhenTheMatcherIsConfigured) {
  const std::string missing = (dir_ / "nope.csv").string();
  EXPECT_EQ(
      twosq::test::error_text<ConfigError>([&] { create<Matcher>("functional_map", "{landmarks: " + missing + "}"); }),
      "<test>:1:13: params.landmarks: landmarks file '" + missing + "' not found");
  const fs::path bad = write("bad.csv", "a,b\n");
  EXPECT_EQ(twosq::test::error_text<ConfigError>(
                [&] { create<Matcher>("functional_map", "{landmarks: " + bad.string() + "}"); }),
            "<test>:1:13: params.landmarks: " + bad.string() +
                ":1: expected header 'source,target,confidence' or 'source,target', got 'a,b'");
  EXPECT_NO_THROW(
      create<Matcher>("functional_map", "{landmarks: " + write("ok.csv", "source,target\n0,0\n").string() + "}"));
}

TEST_F(Messages, CoordinatesBeyondFloat32AreSaidToBe) {
  for (const double scale : {1e35, 1e-38}) {
    const Mesh m = twosq::testing::transformed(twosq::testing::icosphere(2), scale * Eigen::Matrix3d::Identity(),
                                               Eigen::Vector3d::Zero());
    BasicContext context;
    const std::string e = input_error([&] { create<Descriptor>("fpfh")->describe(m, context); });
    EXPECT_EQ(e.rfind("fpfh: the mesh's scale is out of the range PCL computes in (float32): its bounding-box diagonal "
                      "is ",
                      0),
              0u)
        << e;
    EXPECT_NE(e.find(", accepted 1e-12 to 1e+12; rescale it (mesh_file: normalise_scale: unit_diagonal)"),
              std::string::npos)
        << e;
  }
}

}  // namespace
}  // namespace twosq::hostile

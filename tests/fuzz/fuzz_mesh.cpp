// libFuzzer target: read_mesh on any bytes as a TWOSQ_FUZZ_EXTENSION file (one binary per format). Every
// outcome but a mesh or a twosq::Error (a crash, a hang, another exception, a sanitizer report) is a finding.
#include <cstdint>

#include "fuzz_file.hpp"
#include "twosq/error.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/types.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = twosq::fuzz::as_file(data, size, "input." TWOSQ_FUZZ_EXTENSION);
  try {
    const twosq::Mesh mesh = twosq::read_mesh(path);
    twosq::validate(mesh, "fuzzed mesh");
  } catch (const twosq::Error&) {
  }
  return 0;
}

// libFuzzer target: the run directory's tables, correspondences.csv and features.npy, on any bytes. Every
// outcome but a result or a twosq::Error is a finding. The first byte picks the reader.
#include <cstdint>

#include "fuzz_file.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  try {
    if (data[0] & 1)
      twosq::read_correspondences_csv(twosq::fuzz::as_file(data + 1, size - 1, "input.csv"));
    else
      twosq::read_npy(twosq::fuzz::as_file(data + 1, size - 1, "input.npy"));
  } catch (const twosq::Error&) {
  }
  return 0;
}

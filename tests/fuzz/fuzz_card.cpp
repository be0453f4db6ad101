// libFuzzer target: read_model_card on any bytes (the card's YAML: keys, values, lists of outputs, the model path
// resolved beside it). Every outcome but a card or a twosq::Error is a finding.
#include <cstdint>

#include "fuzz_file.hpp"
#include "twosq/error.hpp"
#include "twosq/onnx/onnx.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = twosq::fuzz::as_file(data, size, "card.yaml");
  try {
    const twosq::onnx::ModelCard card = twosq::onnx::read_model_card(path);
    (void)card;
  } catch (const twosq::Error&) {
  }
  return 0;
}

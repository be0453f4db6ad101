// twosquared::onnx: model cards (exact error texts with file:line:col), the check of a model against its card
// (exact texts naming the model, the tensor, the card's and the model's view), and runs of small models whose
// outputs are known (tests/models/make_onnx_models.py).
#include "twosq/onnx/onnx.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>

#include "twosq/error.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using namespace twosq::onnx;

namespace {

const fs::path kModels = TWOSQ_TEST_ONNX_MODELS;

class Cards : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("twosq_onnx_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path card(const std::string& text, const std::string& name = "card.yaml") const {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  /// A valid card for models/<model>.onnx, with `input` and `outputs` sections replaceable.
  fs::path model_card(const std::string& model, const std::string& input = {}, const std::string& outputs = {}) const {
    return card(
        "model: " + (kModels / (model + ".onnx")).string() + "\nlicence: test\n" +
        (input.empty() ? "input: {name: image, size: [64, 64], channels: [normal_x, normal_y, normal_z]}\n" : input) +
        (outputs.empty() ? "outputs: [{name: features}]\n" : outputs));
  }
  std::string card_error(const std::string& text) const {
    const fs::path p = card(text);
    try {
      read_model_card(p);
    } catch (const InputError& e) {
      const std::string what = e.what(), prefix = p.string() + ":";
      return what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what;
    }
    return "no error";
  }
  std::string model_error(const fs::path& card_file, const SessionOptions& options = {}) const {
    try {
      Model model(read_model_card(card_file), options);
    } catch (const InputError& e) {
      // "model '<file>' (card <card>): <problem>": the prefix is the same for every case.
      const std::string what = e.what(), prefix = "model '" + read_model_card(card_file).model_file.string() +
                                                  "' (card " + card_file.string() + "): ";
      return what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what;
    }
    return "no error";
  }

  fs::path dir_;
};

Tensor ramp(std::vector<std::int64_t> shape) {
  Tensor t;
  t.shape = std::move(shape);
  t.values.resize(std::size_t(t.size()));
  for (std::size_t i = 0; i < t.values.size(); ++i) t.values[i] = float(std::sin(0.01 * double(i)));
  return t;
}

}  // namespace

TEST_F(Cards, ReadsEveryField) {
  const fs::path p = card("model: " + (kModels / "normals.onnx").string() +
                          "\nname: test net\nlicence: MIT\nsource: made by the tests\n"
                          "input:\n  name: image\n  layout: nchw\n  size: [64, 32]\n  channels: [grey, depth, mask]\n"
                          "  scale: 255\n  mean: [1, 2, 3]\n  std: [4, 5, 6]\n  background: 0.25\n"
                          "outputs:\n  - {name: a, weight: 0.5}\n  - {name: b}\n");
  const ModelCard c = read_model_card(p);
  EXPECT_EQ(c.model_file, kModels / "normals.onnx");
  EXPECT_EQ(c.name, "test net");
  EXPECT_EQ(c.licence, "MIT");
  EXPECT_EQ(c.source, "made by the tests");
  EXPECT_EQ(c.input.name, "image");
  EXPECT_EQ(c.input.height, 64);
  EXPECT_EQ(c.input.width, 32);
  EXPECT_EQ(c.input.channels, (std::vector<Channel>{Channel::grey, Channel::depth, Channel::mask}));
  EXPECT_EQ(c.input.scale, 255);
  EXPECT_EQ(c.input.mean, (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(c.input.std, (std::vector<double>{4, 5, 6}));
  EXPECT_EQ(c.input.background, 0.25);
  ASSERT_EQ(c.outputs.size(), 2u);
  EXPECT_EQ(c.outputs[0].name, "a");
  EXPECT_EQ(c.outputs[0].weight, 0.5);
  EXPECT_EQ(c.outputs[1].weight, 1.0);
}

TEST_F(Cards, ModelPathIsRelativeToTheCard) {
  fs::copy_file(kModels / "normals.onnx", dir_ / "net.onnx");
  const ModelCard c = read_model_card(card(
      "model: net.onnx\nlicence: x\ninput: {name: image, size: [64, 64], channels: [grey]}\noutputs: [{name: f}]\n"));
  EXPECT_EQ(c.model_file, dir_ / "net.onnx");
  EXPECT_EQ(c.name, "net.onnx");
  EXPECT_EQ(c.input.mean, std::vector<double>{0.0});
  EXPECT_EQ(c.input.std, std::vector<double>{1.0});
}

TEST_F(Cards, BadCardsAreExactErrors) {
  const std::string model = "model: " + (kModels / "normals.onnx").string() + "\nlicence: x\n";
  const std::string input = "input: {name: image, size: [64, 64], channels: [grey]}\n";
  const std::string outputs = "outputs: [{name: f}]\n";
  EXPECT_EQ(
      card_error(model + input + outputs + "colour: red\n"),
      "5:1: colour: unknown key 'colour' of the model card (accepted: model, name, licence, source, input, outputs)");
  EXPECT_EQ(card_error("model: " + (kModels / "normals.onnx").string() + "\n" + input + outputs),
            "1:1: missing required parameter 'licence' of the model card (string: what the weights may be used for)");
  EXPECT_EQ(card_error("model: missing.onnx\nlicence: x\n" + input + outputs),
            "1:8: model: model file '" + (dir_ / "missing.onnx").string() + "' not found");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64], channels: [grey]}\n" + outputs),
            "3:28: input.size: expected a list of 2 numbers, got 1");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 0], channels: [grey]}\n" + outputs),
            "3:33: input.size[1]: size element 0 violates the constraint 2 values, 1 <= size <= 16384");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 64], channels: [grey, rgb]}\n" + outputs),
            "3:55: input.channels[1]: unknown channel 'rgb' (accepted: grey, normal_x, normal_y, normal_z, depth, "
            "mask, zero, red, green, blue); did you mean 'red'?");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 64], channels: [grey], mean: [1, 2]}\n" + outputs),
            "3:62: input.mean: expected a list of 1 numbers (one per input channel), got a list of 2");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 64], channels: [grey], std: [0]}\n" + outputs),
            "3:62: input.std[0]: std element 0 violates the constraint std > 0");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 64], channels: [grey], layout: chw}\n" + outputs),
            "3:64: input.layout: 'chw' is not one of: nchw, nhwc; did you mean 'nchw'?");
  EXPECT_EQ(card_error(model + input + "outputs: []\n"),
            "4:10: outputs: expected a list of 1 to 64 maps {name, weight}, got an empty list");
  EXPECT_EQ(card_error(model + input + "outputs: [{name: f}, {name: f}]\n"),
            "4:29: outputs[1].name: output 'f' is listed twice");
  EXPECT_EQ(card_error(model + input + "outputs: [{name: f, weight: 0}]\n"),
            "4:10: outputs: every weight is 0: at least one output must have a weight > 0");
  EXPECT_EQ(card_error(model + input + "outputs: [{name: f, size: 3}]\n"),
            "4:21: outputs[0].size: unknown parameter 'size' of a card output (accepted: name, weight)");
  EXPECT_EQ(card_error(model + input + outputs + "[colour]: red\n"), "5:1: map keys must be plain scalars");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 64], channels: [grey], {a: 1}: 2}\n" + outputs),
            "3:56: input: map keys must be plain scalars");
  EXPECT_EQ(card_error("model: [a\n"), "2:1: malformed YAML: end of sequence flow not found");
  EXPECT_EQ(card_error("- a\n"), "1:1: expected a map at the top level, got a list");
  EXPECT_EQ(card_error(model + "input: {name: image, size: [64, 64.5], channels: [grey]}\n" + outputs),
            "3:33: input.size[1]: expected an integer, got '64.5'");
  EXPECT_EQ(card_error(model + "input: {name: image, channels: [grey]}\n" + outputs),
            "3:8: input: missing required parameter 'size' of the card's input (float list: height and width, "
            "integers)");
  EXPECT_EQ(card_error(model + outputs),
            "1:1: input: missing (a map of name, layout, size, channels, scale, mean, "
            "std, background is required)");
  // Aliases that expand beyond what a document may hold (a "billion laughs" card) are refused before any of it
  // is read.
  std::string bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n";
  for (char c = 'b'; c <= 'h'; ++c)
    bomb += std::string(1, c) + ": &" + c + " [*" + char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + ", *" +
            char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) + ", *" + char(c - 1) +
            ", *" + char(c - 1) + ", *" + char(c - 1) + "]\n";
  const std::string expanded = card_error(bomb);
  EXPECT_NE(expanded.find(": the document expands to more than 1000000 values (YAML aliases repeat what they refer "
                          "to); the limit is 1000000"),
            std::string::npos)
      << expanded;
}

TEST_F(Cards, ModelsThatDoNotFitTheirCardAreExactErrors) {
  EXPECT_EQ(model_error(model_card("normals", "input: {name: img, size: [64, 64], channels: [grey, grey, grey]}\n")),
            "input 'img': the card names it, the model's input is 'image'");
  EXPECT_EQ(
      model_error(model_card("normals", "input: {name: image, size: [64, 64], channels: [grey]}\n")),
      "input 'image': the card says [1, 1, 64, 64] (NCHW: 1 channel, size 64 x 64), the model has [1, 3, 64, 64]");
  EXPECT_EQ(model_error(model_card("normals", "input: {name: image, size: [128, 64], channels: [grey, grey, grey]}\n")),
            "input 'image': the card says [1, 3, 128, 64] (NCHW: 3 channels, size 128 x 64), the model has "
            "[1, 3, 64, 64]");
  EXPECT_EQ(model_error(model_card(
                "normals", "input: {name: image, layout: nhwc, size: [64, 64], channels: [grey, grey, grey]}\n")),
            "input 'image': the card says [1, 64, 64, 3] (NHWC: 3 channels, size 64 x 64), the model has "
            "[1, 3, 64, 64]");
  EXPECT_EQ(model_error(model_card("normals", "", "outputs: [{name: feat}]\n")),
            "output 'feat': the card names it, the model has no such output (it has: features)");
  EXPECT_EQ(model_error(model_card("flat")),
            "output 'features': the card needs a feature map [1, C, h, w] (NCHW), the model has [1, 12288]");
  SessionOptions cuda;
  cuda.providers = {"cuda"};
  EXPECT_EQ(model_error(model_card("normals"), cuda),
            "execution provider 'cuda' is not in this ONNX Runtime (available: CPUExecutionProvider)");
  EXPECT_EQ(model_error(model_card("normals")), "no error");
  // An empty model file: said so, not ONNX Runtime's parser internals.
  std::ofstream(dir_ / "empty.onnx").flush();
  EXPECT_EQ(model_error(card("model: empty.onnx\nlicence: test\ninput: {name: image, size: [64, 64], channels: "
                             "[grey, grey, grey]}\noutputs: [{name: features}]\n",
                             "empty.yaml")),
            "the model file is empty (0 bytes; an ONNX model holds its graph and weights — was it cut off while "
            "copying or downloading?)");
}

TEST_F(Cards, RunsTheIdentityAndFreeSizes) {
  const Model fixed(read_model_card(model_card("normals")), {});
  EXPECT_EQ(fixed.input_shape(), (std::vector<std::int64_t>{1, 3, 64, 64}));
  const Tensor in = ramp({1, 3, 64, 64});
  const std::vector<Tensor> out = fixed.run(in);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].shape, in.shape);
  for (std::size_t i = 0; i < in.values.size(); ++i) ASSERT_FLOAT_EQ(out[0].values[i], in.values[i]) << i;

  // A model with free height and width takes the card's size.
  const Model free(read_model_card(model_card("normals_dyn",
                                              "input: {name: image, size: [24, 40], channels: [grey, mask, zero]}\n")),
                   {});
  EXPECT_EQ(free.output_shape(0), (std::vector<std::int64_t>{1, 3, -1, -1}));
  const Tensor small = ramp({1, 3, 24, 40});
  EXPECT_EQ(free.run(small)[0].values, small.values);
  try {
    free.run(in);
    FAIL() << "a run on the wrong shape";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "model '" + (kModels / "normals_dyn.onnx").string() +
                                         "': run on an input of shape [1, 3, 64, 64], the card's is [1, 3, 24, 40]");
  }
}

TEST_F(Cards, ConvertsFloat16OutputsAndReturnsOutputsInCardOrder) {
  const Tensor in = ramp({1, 3, 64, 64});
  const Model half(read_model_card(model_card("half")), {});
  const Tensor h = half.run(in)[0];
  for (std::size_t i = 0; i < in.values.size(); ++i)
    ASSERT_NEAR(h.values[i], in.values[i], 1e-3 * std::abs(in.values[i]) + 1e-7) << i;

  const Model two(read_model_card(model_card("two_maps", "", "outputs: [{name: half}, {name: full}]\n")), {});
  const std::vector<Tensor> out = two.run(in);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].shape, (std::vector<std::int64_t>{1, 3, 32, 32}));
  EXPECT_EQ(out[1].shape, (std::vector<std::int64_t>{1, 3, 64, 64}));
  // half = 2 × 2 average of full, e.g. channel 1, cell (5, 7).
  const auto at = [](const Tensor& t, int c, int y, int x) {
    return t.values[std::size_t((c * t.shape[2] + y) * t.shape[3] + x)];
  };
  const float mean = 0.25f * (at(in, 1, 10, 14) + at(in, 1, 10, 15) + at(in, 1, 11, 14) + at(in, 1, 11, 15));
  EXPECT_NEAR(at(out[0], 1, 5, 7), mean, 1e-6);
}

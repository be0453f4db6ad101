// twosquared::onnx: model cards (read as YAML documents with declared options) and checked ONNX Runtime sessions.
#include "twosq/onnx/onnx.hpp"

#include <onnxruntime_cxx_api.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <set>
#include <sstream>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"
#include "twosq/options.hpp"
#include "twosq/yaml.hpp"

namespace fs = std::filesystem;

namespace twosq::onnx {

std::int64_t Tensor::size() const {
  std::int64_t n = 1;
  for (std::int64_t d : shape) n *= d;
  return n;
}

namespace {

constexpr int kMaxSide = 16384;
constexpr std::size_t kMaxChannels = 64;
constexpr std::size_t kMaxOutputs = 64;
constexpr std::uintmax_t kMaxCardBytes = 1 << 20;

/// A list's length for messages ("a list of 2"), else the value as ConfigNode describes it.
std::string count_text(const ConfigNode& node) {
  if (node.is_sequence())
    return node.items.empty() ? "an empty list" : "a list of " + std::to_string(node.items.size());
  return node.describe();
}

struct CardHead {
  fs::path model;
  std::string name, licence, source;
};

struct InputOptions {
  std::string name;
  Layout layout = Layout::nchw;
  std::vector<double> size;
  double scale = 1.0;
  std::vector<double> mean, std;
  double background = 1.0;
};

InputSpec read_input(const ConfigNode& card) {
  const std::vector<std::string> keys{"name", "layout", "size", "channels", "scale", "mean", "std", "background"};
  const ConfigNode& node = require_map(card, "input", keys);
  check_keys(node, keys, "key", " of the card's input");
  const ConfigNode options_node = without_keys(node, {"channels"});
  const auto o = read_options<InputOptions>(&options_node, "the card's input", [](OptionSpecs<InputOptions>& s) {
    s.string("name", &InputOptions::name, "the model's input tensor (float32)").required();
    s.choice("layout", &InputOptions::layout, "the input's memory layout");
    s.real_list("size", &InputOptions::size, "height and width, integers")
        .required()
        .size(2)
        .at_least(1)
        .at_most(kMaxSide);
    s.real("scale", &InputOptions::scale, "a channel value v in [0, 1] is fed as (v·scale − mean) / std")
        .greater_than(0);
    s.real_list("mean", &InputOptions::mean, "one per channel (default 0)");
    s.real_list("std", &InputOptions::std, "one per channel (default 1)").greater_than(0);
    s.real("background", &InputOptions::background, "the grey channel's background").at_least(0).at_most(1);
  });
  InputSpec in;
  in.name = o.name;
  in.layout = o.layout;
  const ConfigNode& size = *node.find("size");
  for (std::size_t i = 0; i < 2; ++i)
    if (o.size[i] != std::floor(o.size[i]))
      throw ConfigError(size.items[i].mark, size.items[i].path, "expected an integer, got " + size.items[i].describe());
  in.height = int(o.size[0]), in.width = int(o.size[1]);
  const ConfigNode* channels = node.find("channels");
  const std::string names = join(enum_names<Channel>());
  if (!channels || !channels->is_sequence() || channels->items.empty() || channels->items.size() > kMaxChannels)
    throw ConfigError(channels ? channels->mark : node.mark, join_path(node.path, "channels"),
                      "expected a list of 1 to " + std::to_string(kMaxChannels) + " channel names (" + names +
                          "), got " + (channels ? count_text(*channels) : std::string("nothing")));
  for (const ConfigNode& c : channels->items) {
    const auto value = c.is_scalar() ? enum_from_string<Channel>(c.scalar) : std::nullopt;
    if (!value)
      throw ConfigError(c.mark, c.path,
                        "unknown channel " + c.describe() + " (accepted: " + names + ")" +
                            (c.is_scalar() ? did_you_mean(c.scalar, enum_names<Channel>()) : ""));
    in.channels.push_back(*value);
  }
  const std::size_t n = in.channels.size();
  auto per_channel = [&](const char* key, const std::vector<double>& values, double fallback) {
    if (values.empty()) return std::vector<double>(n, fallback);
    if (values.size() != n) {
      const ConfigNode& v = *node.find(key);
      throw ConfigError(
          v.mark, v.path,
          "expected a list of " + std::to_string(n) + " numbers (one per input channel), got " + count_text(v));
    }
    return values;
  };
  in.scale = o.scale;
  in.mean = per_channel("mean", o.mean, 0.0);
  in.std = per_channel("std", o.std, 1.0);
  in.background = o.background;
  return in;
}

std::vector<OutputSpec> read_outputs(const ConfigNode& card) {
  const ConfigNode* outputs = card.find("outputs");
  if (!outputs || !outputs->is_sequence() || outputs->items.empty() || outputs->items.size() > kMaxOutputs)
    throw ConfigError(outputs ? outputs->mark : card.mark, "outputs",
                      "expected a list of 1 to " + std::to_string(kMaxOutputs) + " maps {name, weight}, got " +
                          (outputs ? count_text(*outputs) : std::string("nothing")));
  std::vector<OutputSpec> specs;
  std::set<std::string> seen;
  double total = 0;
  for (const ConfigNode& o : outputs->items) {
    if (!o.is_map()) throw ConfigError(o.mark, o.path, "expected a map {name, weight}, got " + o.describe());
    OutputSpec spec = read_options<OutputSpec>(&o, "a card output", [](OptionSpecs<OutputSpec>& s) {
      s.string("name", &OutputSpec::name, "a feature map [1, C, h, w] of the model").required();
      s.real("weight", &OutputSpec::weight, "its weight once L2-normalised per pixel").at_least(0);
    });
    if (!seen.insert(spec.name).second) {
      const ConfigNode& name = *o.find("name");
      throw ConfigError(name.mark, name.path, "output '" + spec.name + "' is listed twice");
    }
    total += spec.weight;
    specs.push_back(std::move(spec));
  }
  if (!(total > 0))
    throw ConfigError(outputs->mark, "outputs", "every weight is 0: at least one output must have a weight > 0");
  return specs;
}

}  // namespace

ModelCard read_model_card(const fs::path& card_file) {
  try {
    const ConfigNode root = read_yaml_map(card_file, "model card", kMaxCardBytes);
    check_keys(root, {"model", "name", "licence", "source", "input", "outputs"}, "key", " of the model card");
    const ConfigNode head_node = without_keys(root, {"input", "outputs"});
    const auto head = read_options<CardHead>(&head_node, "the model card", [](OptionSpecs<CardHead>& s) {
      s.path("model", &CardHead::model, "the ONNX file, relative to the card").required();
      s.string("name", &CardHead::name, "for messages and logs (default: the model file's name)");
      s.string("licence", &CardHead::licence, "what the weights may be used for").required();
      s.string("source", &CardHead::source, "where the weights come from");
    });
    ModelCard card;
    card.card_file = card_file;
    card.model_file = head.model;
    if (const std::string problem = regular_file_problem(card.model_file, "model file"); !problem.empty())
      throw ConfigError(root.find("model")->mark, "model", problem);
    card.name = head.name.empty() ? card.model_file.filename().string() : head.name;
    card.licence = head.licence;
    card.source = head.source;
    card.input = read_input(root);
    card.outputs = read_outputs(root);
    return card;
  } catch (const ConfigError& e) {
    throw InputError(e.what());
  }
}

// ---------------------------------------------------------------------------------------------------------------

namespace {

Ort::Env& environment() {
  static Ort::Env env(ORT_LOGGING_LEVEL_ERROR, "twosquared");
  return env;
}

std::string type_name(ONNXTensorElementDataType t) {
  switch (t) {
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT:
      return "float32";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT16:
      return "float16";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_DOUBLE:
      return "float64";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_BFLOAT16:
      return "bfloat16";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_UINT8:
      return "uint8";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT8:
      return "int8";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT32:
      return "int32";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT64:
      return "int64";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_BOOL:
      return "bool";
    default:
      return "element type " + std::to_string(int(t));
  }
}

std::string shape_text(const std::vector<std::int64_t>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i)
    s += (i ? ", " : "") + (shape[i] < 0 ? std::string("?") : std::to_string(shape[i]));
  return s + "]";
}

}  // namespace

std::vector<std::string> available_providers() { return Ort::GetAvailableProviders(); }

namespace {

Ort::SessionOptions session_options(const SessionOptions& options, const std::string& who) {
  Ort::SessionOptions so;
  so.SetIntraOpNumThreads(std::max(1, options.intra_op_threads));
  so.SetInterOpNumThreads(1);
  so.SetExecutionMode(ExecutionMode::ORT_SEQUENTIAL);
  so.SetGraphOptimizationLevel(options.optimise ? GraphOptimizationLevel::ORT_ENABLE_ALL
                                                : GraphOptimizationLevel::ORT_DISABLE_ALL);
  const std::vector<std::string> available = available_providers();
  for (const std::string& p : options.providers) {
    const std::string full = p == "cpu" ? "CPUExecutionProvider" : p == "cuda" ? "CUDAExecutionProvider" : p;
    if (std::find(available.begin(), available.end(), full) == available.end())
      throw InputError(who + ": execution provider '" + p +
                       "' is not in this ONNX Runtime (available: " + join(available, ", ") + ")");
    if (full == "CUDAExecutionProvider") so.AppendExecutionProvider_CUDA(OrtCUDAProviderOptions{});
  }
  return so;
}

}  // namespace

struct Model::Impl {
  ModelCard card;
  std::unique_ptr<Ort::Session> session;
  std::vector<std::int64_t> input_shape;
  std::vector<std::vector<std::int64_t>> output_shapes;
  std::vector<bool> output_half;
  std::vector<const char*> output_names;
  mutable std::mutex mutex;  // one run at a time per session keeps the thread count what the run asked for
};

namespace {
/// A model file ONNX Runtime can be asked to load: a regular file, not empty (its parser's message for an empty one
/// is about its own internals).
void require_model_file(const fs::path& file, const std::string& who) {
  require_regular_file(file, "model file");
  std::error_code ec;
  if (fs::file_size(file, ec) == 0 && !ec)
    throw InputError(who +
                     ": the model file is empty (0 bytes; an ONNX model holds its graph and weights — was it "
                     "cut off while copying or downloading?)");
}
}  // namespace

Model::Model(ModelCard card, const SessionOptions& options) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.card = std::move(card);
  const std::string model = "model '" + m.card.model_file.string() + "' (card " + m.card.card_file.string() + ")";
  require_model_file(m.card.model_file, model);
  const Ort::SessionOptions so = session_options(options, model);
  try {
    m.session = std::make_unique<Ort::Session>(environment(), m.card.model_file.c_str(), so);
  } catch (const Ort::Exception& e) {
    throw InputError(model + ": ONNX Runtime cannot load it: " + e.what());
  }
  Ort::Session& s = *m.session;
  Ort::AllocatorWithDefaultOptions allocator;

  // The input.
  const InputSpec& in = m.card.input;
  const std::int64_t c = std::int64_t(in.channels.size());
  m.input_shape = in.layout == Layout::nchw ? std::vector<std::int64_t>{1, c, in.height, in.width}
                                            : std::vector<std::int64_t>{1, in.height, in.width, c};
  std::vector<std::string> inputs;
  for (std::size_t i = 0; i < s.GetInputCount(); ++i) inputs.push_back(s.GetInputNameAllocated(i, allocator).get());
  if (inputs.size() != 1)
    throw InputError(model + ": the model has " + std::to_string(inputs.size()) + " inputs (" + join(inputs, ", ") +
                     "); a card describes models with one image input");
  if (inputs[0] != in.name)
    throw InputError(model + ": input '" + in.name + "': the card names it, the model's input is '" + inputs[0] + "'");
  {
    const Ort::TypeInfo type_info = s.GetInputTypeInfo(0);
    const auto info = type_info.GetTensorTypeAndShapeInfo();
    if (info.GetElementType() != ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT)
      throw InputError(model + ": input '" + in.name + "': the card needs float32, the model has " +
                       type_name(info.GetElementType()));
    const std::vector<std::int64_t> dims = info.GetShape();
    const char* axes = in.layout == Layout::nchw ? "NCHW" : "NHWC";
    bool fits = dims.size() == 4;
    for (std::size_t a = 0; fits && a < 4; ++a) fits = dims[a] < 0 || dims[a] == m.input_shape[a];
    if (!fits)
      throw InputError(model + ": input '" + in.name + "': the card says " + shape_text(m.input_shape) + " (" + axes +
                       ": " + plural(c, "channel") + ", size " + std::to_string(in.height) + " x " +
                       std::to_string(in.width) + "), the model has " + shape_text(dims));
  }

  // The outputs.
  std::vector<std::string> outputs;
  for (std::size_t i = 0; i < s.GetOutputCount(); ++i) outputs.push_back(s.GetOutputNameAllocated(i, allocator).get());
  for (const OutputSpec& o : m.card.outputs) {
    const auto it = std::find(outputs.begin(), outputs.end(), o.name);
    if (it == outputs.end())
      throw InputError(model + ": output '" + o.name +
                       "': the card names it, the model has no such output (it has: " + join(outputs, ", ") + ")");
    const Ort::TypeInfo type_info = s.GetOutputTypeInfo(std::size_t(it - outputs.begin()));
    const auto info = type_info.GetTensorTypeAndShapeInfo();
    const auto type = info.GetElementType();
    if (type != ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT && type != ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT16)
      throw InputError(model + ": output '" + o.name +
                       "': the card needs float32 or float16 feature maps, the model has " + type_name(type));
    const std::vector<std::int64_t> dims = info.GetShape();
    if (dims.size() != 4 || dims[0] > 1 || dims[1] == 0)
      throw InputError(model + ": output '" + o.name +
                       "': the card needs a feature map [1, C, h, w] (NCHW), the model has " + shape_text(dims));
    m.output_shapes.push_back(dims);
    m.output_half.push_back(type == ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT16);
    m.output_names.push_back(m.card.outputs[m.output_names.size()].name.c_str());
  }
}

Model::~Model() = default;

const ModelCard& Model::card() const { return impl_->card; }
std::vector<std::int64_t> Model::input_shape() const { return impl_->input_shape; }
const std::vector<std::int64_t>& Model::output_shape(std::size_t k) const { return impl_->output_shapes.at(k); }

std::vector<Tensor> Model::run(const Tensor& input) const {
  const Impl& m = *impl_;
  const std::string model = "model '" + m.card.model_file.string() + "'";
  if (input.shape != m.input_shape || std::int64_t(input.values.size()) != input.size())
    throw InputError(model + ": run on an input of shape " + shape_text(input.shape) + ", the card's is " +
                     shape_text(m.input_shape));
  const Ort::MemoryInfo memory = Ort::MemoryInfo::CreateCpu(OrtArenaAllocator, OrtMemTypeDefault);
  Ort::Value value = Ort::Value::CreateTensor<float>(memory, const_cast<float*>(input.values.data()),
                                                     input.values.size(), input.shape.data(), input.shape.size());
  const char* input_name = m.card.input.name.c_str();
  std::vector<Ort::Value> results;
  {
    const std::lock_guard lock(m.mutex);
    try {
      results = m.session->Run(Ort::RunOptions{nullptr}, &input_name, &value, 1, m.output_names.data(),
                               m.output_names.size());
    } catch (const Ort::Exception& e) {
      throw RunError(model + ": ONNX Runtime failed: " + e.what());
    }
  }
  std::vector<Tensor> out;
  for (std::size_t k = 0; k < results.size(); ++k) {
    const auto info = results[k].GetTensorTypeAndShapeInfo();
    Tensor t;
    t.shape = info.GetShape();
    if (t.shape.size() != 4 || t.shape[0] != 1 || t.shape[1] < 1 || t.shape[2] < 1 || t.shape[3] < 1)
      throw RunError(model + ": output '" + std::string(m.output_names[k]) + "' came out as " + shape_text(t.shape) +
                     ", not a feature map [1, C, h, w]");
    const std::size_t n = info.GetElementCount();
    t.values.resize(n);
    if (m.output_half[k]) {
      const Ort::Float16_t* half = results[k].GetTensorData<Ort::Float16_t>();
      for (std::size_t i = 0; i < n; ++i) t.values[i] = half[i].ToFloat();
    } else {
      const float* f = results[k].GetTensorData<float>();
      std::copy(f, f + n, t.values.begin());
    }
    out.push_back(std::move(t));
  }
  return out;
}

namespace {

void copy_to_float(const Ort::Value& value, Tensor& t) {
  const auto info = value.GetTensorTypeAndShapeInfo();
  t.shape = info.GetShape();
  const std::size_t n = info.GetElementCount();
  t.values.resize(n);
  if (info.GetElementType() == ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT16) {
    const Ort::Float16_t* half = value.GetTensorData<Ort::Float16_t>();
    for (std::size_t i = 0; i < n; ++i) t.values[i] = half[i].ToFloat();
  } else {
    const float* f = value.GetTensorData<float>();
    std::copy(f, f + n, t.values.begin());
  }
}

}  // namespace

struct Graph::Impl {
  std::string who;
  std::unique_ptr<Ort::Session> session;
  std::vector<TensorInfo> inputs, outputs;
  mutable std::mutex mutex;
};

Graph::Graph(const fs::path& model_file, const SessionOptions& options, std::string who)
    : impl_(std::make_unique<Impl>()) {
  Impl& g = *impl_;
  g.who = std::move(who);
  require_model_file(model_file, g.who);
  const Ort::SessionOptions so = session_options(options, g.who);
  try {
    g.session = std::make_unique<Ort::Session>(environment(), model_file.c_str(), so);
  } catch (const Ort::Exception& e) {
    throw InputError(g.who + ": ONNX Runtime cannot load it: " + e.what());
  }
  Ort::AllocatorWithDefaultOptions allocator;
  for (std::size_t i = 0; i < g.session->GetInputCount(); ++i) {
    const Ort::TypeInfo type = g.session->GetInputTypeInfo(i);  // owns what info refers to
    const auto info = type.GetTensorTypeAndShapeInfo();
    g.inputs.push_back(
        {g.session->GetInputNameAllocated(i, allocator).get(), info.GetShape(), type_name(info.GetElementType())});
  }
  for (std::size_t i = 0; i < g.session->GetOutputCount(); ++i) {
    const Ort::TypeInfo type = g.session->GetOutputTypeInfo(i);
    const auto info = type.GetTensorTypeAndShapeInfo();
    g.outputs.push_back(
        {g.session->GetOutputNameAllocated(i, allocator).get(), info.GetShape(), type_name(info.GetElementType())});
  }
}

Graph::~Graph() = default;
const std::vector<TensorInfo>& Graph::inputs() const { return impl_->inputs; }
const std::vector<TensorInfo>& Graph::outputs() const { return impl_->outputs; }

namespace {

void require_tensor(const std::string& who, const std::vector<TensorInfo>& tensors, const char* role,
                    const std::string& name, const std::vector<std::int64_t>& dims, const std::string& what,
                    bool half_ok) {
  std::vector<std::string> names;
  for (const TensorInfo& t : tensors) names.push_back(t.name);
  const auto it = std::find_if(tensors.begin(), tensors.end(), [&](const TensorInfo& t) { return t.name == name; });
  const std::string head = who + ": " + role + " '" + name + "' (" + what + "): ";
  if (it == tensors.end())
    throw InputError(head + "the card names it, the model has no such " + role + " (it has: " + join(names, ", ") +
                     ")");
  if (it->type != "float32" && !(half_ok && it->type == "float16"))
    throw InputError(head + "the card needs float32" + (half_ok ? " or float16" : "") + ", the model has " + it->type);
  bool fits = it->shape.size() == dims.size();
  for (std::size_t a = 0; fits && a < dims.size(); ++a)
    fits = dims[a] < 0 || it->shape[a] < 0 || it->shape[a] == dims[a];
  if (!fits) throw InputError(head + "the card needs " + shape_text(dims) + ", the model has " + shape_text(it->shape));
}

}  // namespace

void Graph::require_input(const std::string& name, const std::vector<std::int64_t>& dims,
                          const std::string& what) const {
  require_tensor(impl_->who, impl_->inputs, "input", name, dims, what, false);
}

void Graph::require_output(const std::string& name, const std::vector<std::int64_t>& dims,
                           const std::string& what) const {
  require_tensor(impl_->who, impl_->outputs, "output", name, dims, what, true);
}

std::vector<Tensor> Graph::run(const std::vector<std::pair<std::string, const Tensor*>>& inputs,
                               const std::vector<std::string>& outputs) const {
  const Impl& g = *impl_;
  const Ort::MemoryInfo memory = Ort::MemoryInfo::CreateCpu(OrtArenaAllocator, OrtMemTypeDefault);
  std::vector<Ort::Value> values;
  std::vector<const char*> input_names, output_names;
  for (const auto& [name, tensor] : inputs) {
    if (std::int64_t(tensor->values.size()) != tensor->size())
      throw Error(g.who + ": input '" + name + "' has " + std::to_string(tensor->values.size()) +
                  " values for the shape " + shape_text(tensor->shape));
    values.push_back(Ort::Value::CreateTensor<float>(memory, const_cast<float*>(tensor->values.data()),
                                                     tensor->values.size(), tensor->shape.data(),
                                                     tensor->shape.size()));
    input_names.push_back(name.c_str());
  }
  for (const std::string& name : outputs) output_names.push_back(name.c_str());
  std::vector<Ort::Value> results;
  {
    const std::lock_guard lock(g.mutex);
    try {
      results = g.session->Run(Ort::RunOptions{nullptr}, input_names.data(), values.data(), values.size(),
                               output_names.data(), output_names.size());
    } catch (const Ort::Exception& e) {
      throw RunError(g.who + ": ONNX Runtime failed: " + e.what());
    }
  }
  std::vector<Tensor> out(results.size());
  for (std::size_t k = 0; k < results.size(); ++k) copy_to_float(results[k], out[k]);
  return out;
}

bool is_photo_channel(Channel channel) {
  return channel == Channel::red || channel == Channel::green || channel == Channel::blue;
}

Mask foreground_probability(const Model& model, const Image& image) {
  const ModelCard& card = model.card();
  const InputSpec& in = card.input;
  const std::string who = "model '" + card.model_file.string() + "' (card " + card.card_file.string() + ")";
  for (Channel c : in.channels)
    if (!is_photo_channel(c))
      throw InputError(who + ": input channel '" + std::string(to_string(c)) +
                       "' is not a photograph's; foreground extraction needs a card whose channels are red, green, "
                       "blue");
  const Image resized = resize(image, in.width, in.height);
  Tensor input;
  input.shape = model.input_shape();
  input.values.resize(std::size_t(input.size()));
  const std::size_t C = in.channels.size(), plane = std::size_t(in.width) * in.height;
  for (std::size_t p = 0; p < plane; ++p)
    for (std::size_t c = 0; c < C; ++c) {
      const int k = in.channels[c] == Channel::red ? 0 : in.channels[c] == Channel::green ? 1 : 2;
      const double v = resized.pixels[p * std::size_t(resized.channels) + std::size_t(k)] / 255.0;
      const float x = float((v * in.scale - in.mean[c]) / in.std[c]);
      input.values[in.layout == Layout::nchw ? c * plane + p : p * C + c] = x;
    }
  const std::vector<Tensor> out = model.run(input);
  const Tensor& map = out.at(0);
  if (map.shape[1] != 1)
    throw InputError(who + ": output '" + card.outputs[0].name + "' has " + std::to_string(map.shape[1]) +
                     " channels; a foreground map has 1");
  const int h = int(map.shape[2]), w = int(map.shape[3]);
  Mask mask{image.width, image.height, std::vector<float>(std::size_t(image.width) * image.height)};
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const double mx = std::clamp((x + 0.5) * w / image.width - 0.5, 0.0, double(w - 1));
      const double my = std::clamp((y + 0.5) * h / image.height - 0.5, 0.0, double(h - 1));
      const int x0 = int(mx), y0 = int(my), x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
      const double fx = mx - x0, fy = my - y0;
      const float* m = map.values.data();
      const double v = (1 - fy) * ((1 - fx) * m[std::size_t(y0) * w + x0] + fx * m[std::size_t(y0) * w + x1]) +
                       fy * ((1 - fx) * m[std::size_t(y1) * w + x0] + fx * m[std::size_t(y1) * w + x1]);
      mask.values[std::size_t(y) * image.width + x] = float(std::clamp(std::isfinite(v) ? v : 0.0, 0.0, 1.0));
    }
  return mask;
}

}  // namespace twosq::onnx

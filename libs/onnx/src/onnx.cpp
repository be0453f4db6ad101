// twosquared::onnx: model cards (yaml-cpp) and checked ONNX Runtime sessions.
#include "twosq/onnx/onnx.hpp"

#include <onnxruntime_cxx_api.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <set>
#include <sstream>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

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
constexpr std::uintmax_t kMaxCardBytes = 1 << 20;

/// Errors of one card: "<card>:<line>:<col>: <key>: <problem>".
struct CardReader {
  fs::path file;

  [[noreturn]] void fail(const YAML::Node& node, const std::string& key, const std::string& problem) const {
    std::string where = file.string();
    if (node.IsDefined() && node.Mark().line >= 0)
      where += ":" + std::to_string(node.Mark().line + 1) + ":" + std::to_string(node.Mark().column + 1);
    throw InputError(where + ": " + (key.empty() ? "" : key + ": ") + problem);
  }

  /// What a value is, for messages: the scalar, or how many items a list or map holds ("[64]" and "[]" are both
  /// lists, but not of the length asked for).
  static std::string text(const YAML::Node& node) {
    if (!node.IsDefined()) return "nothing";
    if (node.IsScalar()) return "'" + node.Scalar() + "'";
    if (node.IsSequence()) return node.size() == 0 ? "an empty list" : "a list of " + std::to_string(node.size());
    if (node.IsMap())
      return node.size() == 0 ? "an empty map"
                              : "a map of " + std::to_string(node.size()) + (node.size() == 1 ? " key" : " keys");
    return "nothing";
  }

  void only_keys(const YAML::Node& map, const std::string& prefix, const std::vector<std::string>& keys) const {
    for (const auto& entry : map) {
      if (!entry.first.IsScalar())
        fail(entry.first, prefix.empty() ? "" : prefix.substr(0, prefix.size() - 1),
             "map keys must be plain scalars, got " + text(entry.first));
      const std::string key = entry.first.Scalar();
      if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
        std::string list;
        for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
        fail(entry.first, prefix + key, "unknown key (accepted: " + list + ")");
      }
    }
  }

  /// map[field] as a string; a missing one is an error at the map.
  std::string required(const YAML::Node& map, const char* field, const std::string& key) const {
    const YAML::Node node = map[field];
    if (!node.IsDefined() || node.IsNull()) fail(map, key, "missing (a string is required)");
    return string(node, key, true);
  }

  std::string string(const YAML::Node& node, const std::string& key, bool required) const {
    if (!node.IsDefined() || node.IsNull()) {
      if (required) fail(node, key, "missing (a string is required)");
      return {};
    }
    if (!node.IsScalar()) fail(node, key, "expected a string, got " + text(node));
    return node.Scalar();
  }

  double real(const YAML::Node& node, const std::string& key, double fallback, double low, double high,
              bool low_open) const {
    if (!node.IsDefined() || node.IsNull()) return fallback;
    double v = 0;
    if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v) ||
        (low_open ? !(v > low) : !(v >= low)) || !(v <= high))
      fail(node, key,
           "expected a number " + std::string(low_open ? "> " : ">= ") + format_number(low, 6) +
               (std::isfinite(high) ? " and <= " + format_number(high, 6) : "") + ", got " + text(node));
    return v;
  }

  std::vector<double> reals(const YAML::Node& node, const std::string& key, std::size_t n, double fallback, double low,
                            bool low_open) const {
    if (!node.IsDefined() || node.IsNull()) return std::vector<double>(n, fallback);
    if (!node.IsSequence() || node.size() != n)
      fail(node, key,
           "expected a list of " + std::to_string(n) + " numbers (one per input channel), got " + text(node));
    std::vector<double> out;
    for (std::size_t i = 0; i < n; ++i)
      out.push_back(real(node[i], key + "[" + std::to_string(i) + "]", fallback, low, HUGE_VAL, low_open));
    return out;
  }
};

InputSpec read_input(const CardReader& r, const YAML::Node& node) {
  if (!node.IsDefined() || !node.IsMap()) r.fail(node, "input", "expected a map (name, layout, size, channels, ...)");
  r.only_keys(node, "input.", {"name", "layout", "size", "channels", "scale", "mean", "std", "background"});
  InputSpec in;
  in.name = r.required(node, "name", "input.name");
  if (const YAML::Node layout = node["layout"]; layout.IsDefined()) {
    const auto value = enum_from_string<Layout>(r.string(layout, "input.layout", true));
    if (!value)
      r.fail(layout, "input.layout", "unknown layout " + CardReader::text(layout) + " (accepted: nchw, nhwc)");
    in.layout = *value;
  }
  const YAML::Node size = node["size"];
  int hw[2] = {0, 0};
  if (!size.IsSequence() || size.size() != 2)
    r.fail(
        size, "input.size",
        "expected [height, width], integers in [1, " + std::to_string(kMaxSide) + "], got " + CardReader::text(size));
  for (int i = 0; i < 2; ++i)
    if (!size[i].IsScalar() || !YAML::convert<int>::decode(size[i], hw[i]) || hw[i] < 1 || hw[i] > kMaxSide)
      r.fail(size[i], "input.size[" + std::to_string(i) + "]",
             std::string(i == 0 ? "the height" : "the width") + ": expected an integer in [1, " +
                 std::to_string(kMaxSide) + "], got " + CardReader::text(size[i]));
  in.height = hw[0], in.width = hw[1];
  const YAML::Node channels = node["channels"];
  if (!channels.IsSequence() || channels.size() == 0 || channels.size() > kMaxChannels)
    r.fail(channels, "input.channels",
           "expected a list of 1 to " + std::to_string(kMaxChannels) + " channel names (" +
               join(enum_names<Channel>(), ", ") + "), got " + CardReader::text(channels));
  for (std::size_t c = 0; c < channels.size(); ++c) {
    const std::string key = "input.channels[" + std::to_string(c) + "]";
    const auto value = enum_from_string<Channel>(r.string(channels[c], key, true));
    if (!value)
      r.fail(channels[c], key,
             "unknown channel " + CardReader::text(channels[c]) + " (accepted: " + join(enum_names<Channel>(), ", ") +
                 ")");
    in.channels.push_back(*value);
  }
  in.scale = r.real(node["scale"], "input.scale", 1.0, 0.0, HUGE_VAL, true);
  in.mean = r.reals(node["mean"], "input.mean", in.channels.size(), 0.0, -HUGE_VAL, false);
  in.std = r.reals(node["std"], "input.std", in.channels.size(), 1.0, 0.0, true);
  in.background = r.real(node["background"], "input.background", 1.0, 0.0, 1.0, false);
  return in;
}

}  // namespace

ModelCard read_model_card(const fs::path& card_file) {
  const std::string text = read_whole_file(card_file, "model card", kMaxCardBytes);
  CardReader r{card_file};
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(card_file.string() + ":" + std::to_string(e.mark.line + 1) + ":" +
                     std::to_string(e.mark.column + 1) + ": not valid YAML: " + e.msg);
  }
  if (!root.IsMap()) r.fail(root, "", "a model card is a map (model, name, licence, source, input, outputs)");
  r.only_keys(root, "", {"model", "name", "licence", "source", "input", "outputs"});
  ModelCard card;
  card.card_file = card_file;
  const YAML::Node model = root["model"];
  const std::string model_name = r.required(root, "model", "model");
  card.model_file =
      fs::absolute(fs::path(model_name).is_absolute() ? fs::path(model_name) : card_file.parent_path() / model_name);
  if (const std::string problem = regular_file_problem(card.model_file, "model file"); !problem.empty())
    r.fail(model, "model", problem);
  card.name = r.string(root["name"], "name", false);
  if (card.name.empty()) card.name = card.model_file.filename().string();
  card.licence = r.required(root, "licence", "licence");
  card.source = r.string(root["source"], "source", false);
  card.input = read_input(r, root["input"]);
  const YAML::Node outputs = root["outputs"];
  if (!outputs.IsSequence() || outputs.size() == 0 || outputs.size() > 64)
    r.fail(outputs, "outputs", "expected a list of 1 to 64 maps {name, weight}, got " + CardReader::text(outputs));
  std::set<std::string> seen;
  double total = 0;
  for (std::size_t k = 0; k < outputs.size(); ++k) {
    const std::string key = "outputs[" + std::to_string(k) + "]";
    const YAML::Node o = outputs[k];
    if (!o.IsMap()) r.fail(o, key, "expected a map {name, weight}, got " + CardReader::text(o));
    r.only_keys(o, key + ".", {"name", "weight"});
    OutputSpec spec{r.required(o, "name", key + ".name"),
                    r.real(o["weight"], key + ".weight", 1.0, 0.0, HUGE_VAL, false)};
    if (!seen.insert(spec.name).second) r.fail(o["name"], key + ".name", "output '" + spec.name + "' is listed twice");
    total += spec.weight;
    card.outputs.push_back(spec);
  }
  if (!(total > 0)) r.fail(outputs, "outputs", "every weight is 0: at least one output must have a weight > 0");
  return card;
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

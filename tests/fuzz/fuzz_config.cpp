// libFuzzer target: the config path, YAML text → ConfigNode → graph validation (structure, plugin types,
// inputs, cycles, every parameter type) → resolved config → YAML, with in-process stage types of every kind
// whose options cover every parameter type and builder. Every outcome but a graph or a twosq::Error is a
// finding.
#include <cstdint>
#include <string>

#include "twosq/core/config.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/registry.hpp"
#include "twosq/error.hpp"
#include "twosq/plugin.hpp"

namespace {

using namespace twosq;

TWOSQ_ENUM(Mode, fast, slow, auto_);

struct AllOptions {
  bool flag = false;
  int count = 3;
  std::int64_t big = 0;
  std::uint64_t seed = 0;
  double ratio = 0.5;
  std::string label = "x";
  Mode mode = Mode::fast;
  std::filesystem::path file;
  std::vector<double> range = {0.1, 1};
  struct Inner {
    double threshold = 0.05;
  } inner;
};

void declare_all(OptionSpecs<AllOptions>& s) {
  s.boolean("flag", &AllOptions::flag, "flag");
  s.integer("count", &AllOptions::count, "count").at_least(0).at_most(100);
  s.integer("big", &AllOptions::big, "big");
  s.integer("seed", &AllOptions::seed, "seed");
  s.real("ratio", &AllOptions::ratio, "ratio").greater_than(0).less_than(1);
  s.string("label", &AllOptions::label, "label");
  s.choice("mode", &AllOptions::mode, "mode");
  s.path("file", &AllOptions::file, "file");
  s.real_list("range", &AllOptions::range, "range").size(2).at_least(0);
  s.group(&AllOptions::inner).real("threshold", &AllOptions::Inner::threshold, "threshold").greater_than(0);
}

template <class Interface>
class Fuzzed : public WithOptions<Interface, AllOptions> {
  void declare(OptionSpecs<AllOptions>& s) const override { declare_all(s); }
};
struct Generator final : Fuzzed<twosq::Generator> {
  Mesh do_generate(Context&) override { return {}; }
};
struct Descriptor final : Fuzzed<twosq::Descriptor> {
  Features do_describe(const Mesh&, Context&) override { return {}; }
};
struct Matcher final : Fuzzed<twosq::Matcher> {
  bool needs_features() const override { return options().flag; }
  Correspondences do_match(const Mesh&, const Mesh&, const Features*, const Features*, Context&) override { return {}; }
};
struct Deformer final : Fuzzed<twosq::Deformer> {
  std::shared_ptr<const Deformation> do_deform(const Mesh&, const Mesh&, const Correspondences&, Context&) override {
    return nullptr;
  }
};
struct Exporter final : Fuzzed<twosq::Exporter> {
  std::vector<std::filesystem::path> do_write(const ExportInputs&, Context&) override { return {}; }
};

const core::Registry& registry() {
  static const core::Registry* r = [] {
    auto* reg = new core::Registry();
    reg->add_in_process({StageKind::generator, "gen", "", [] { return std::unique_ptr<Stage>(new Generator); }},
                        "fuzz");
    reg->add_in_process({StageKind::descriptor, "desc", "", [] { return std::unique_ptr<Stage>(new Descriptor); }},
                        "fuzz");
    reg->add_in_process({StageKind::matcher, "match", "", [] { return std::unique_ptr<Stage>(new Matcher); }}, "fuzz");
    reg->add_in_process({StageKind::deformer, "deform", "", [] { return std::unique_ptr<Stage>(new Deformer); }},
                        "fuzz");
    reg->add_in_process({StageKind::exporter, "export", "", [] { return std::unique_ptr<Stage>(new Exporter); }},
                        "fuzz");
    return reg;
  }();
  return *r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // An override after a NUL byte, the way `--set` gives one.
  const std::string input(reinterpret_cast<const char*>(data), size);
  const auto nul = input.find('\0');
  try {
    ConfigNode root = core::parse_yaml(input.substr(0, nul), "fuzz.yaml");
    if (nul != std::string::npos) core::apply_override(root, input.substr(nul + 1));
    const core::Graph graph = core::build_graph(root, registry());
    core::to_yaml(core::resolved_config(graph));
  } catch (const Error&) {
  }
  return 0;
}

// Golden tests of twosq::core::build_graph with the real built-in plugins, plus one in-test descriptor
// (`coordinates`) so that the feature-input checks need no real descriptor. Every failure mode asserts the full
// message.
#include "twosq/core/graph.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "test_support.hpp"
#include "twosq/core/config.hpp"
#include "twosq/core/loader.hpp"
#include "twosq/error.hpp"
#include "twosq/options.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

/// Vertex positions as features: a descriptor for the feature-input checks.
class Coordinates final : public Descriptor {
 public:
  ParamSpecs parameters() const override { return {}; }

 private:
  void do_configure(const Params&) override {}
  Features do_describe(const Mesh& mesh, Context&) override {
    return Features{"coordinates", mesh.vertices.cast<float>()};
  }
};

/// A matcher whose options say whether it needs features: `optional_features`.
struct OptionalFeaturesOptions {
  bool use_features = true;
};
class OptionalFeatures final : public WithOptions<Matcher, OptionalFeaturesOptions> {
 public:
  bool needs_features() const override { return options().use_features; }

 private:
  void declare(OptionSpecs<OptionalFeaturesOptions>& s) const override {
    s.boolean("use_features", &OptionalFeaturesOptions::use_features, "match by features (else i ↔ i)");
  }
  Correspondences do_match(const Mesh&, const Mesh&, const Features*, const Features*, Context&) override { return {}; }
};

/// The built-in plugins (TWOSQ_PLUGIN_PATH ignored, so messages list exactly these), `coordinates` and
/// `optional_features`.
const core::Registry& registry() {
  static const core::Registry* r = [] {
    ::unsetenv("TWOSQ_PLUGIN_PATH");
    auto* reg = new core::Registry();
    core::load_plugins(core::plugin_search_path(), *reg);
    reg->add_in_process(StageType{StageKind::descriptor, "coordinates", "vertex positions (graph_test)",
                                  [] { return std::unique_ptr<Stage>(new Coordinates()); }},
                        "graph_test");
    reg->add_in_process(StageType{StageKind::matcher, "optional_features", "features as its options say (graph_test)",
                                  [] { return std::unique_ptr<Stage>(new OptionalFeatures()); }},
                        "graph_test");
    return reg;
  }();
  return *r;
}

const char* kTetrahedron = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
const char* kTetrahedronMoved =
    "OFF\n4 4 0\n2 0.5 -1\n3 0.5 -1\n2 1.5 -1\n2 0.5 0\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

// Lines 1-11.
const std::string kLoads =
    "nodes:\n"
    "  load0:\n"
    "    stage: generator\n"
    "    plugin: mesh_file\n"
    "    params:\n"
    "      path: tet.off\n"
    "  load1:\n"
    "    stage: generator\n"
    "    plugin: mesh_file\n"
    "    params:\n"
    "      path: tet_moved.off\n";
// Lines 12-19 after kLoads.
std::string match_node(const std::string& source = "load0", const std::string& target = "load1") {
  return "  match:\n"
         "    stage: matcher\n"
         "    plugin: correspondence_file\n"
         "    inputs:\n"
         "      source: " +
         source +
         "\n"
         "      target: " +
         target +
         "\n"
         "    params:\n"
         "      mode: identity\n";
}
// Lines 20-26 after kLoads + match_node().
std::string deform_node(const std::string& correspondences = "match") {
  return "  deform:\n"
         "    stage: deformer\n"
         "    plugin: linear_interpolation\n"
         "    inputs:\n"
         "      source: load0\n"
         "      target: load1\n"
         "      correspondences: " +
         correspondences + "\n";
}
// Lines 27-33 after kLoads + match_node() + deform_node().
std::string export_node(const std::string& frames = "3") {
  return "  export:\n"
         "    stage: exporter\n"
         "    plugin: ply_sequence\n"
         "    inputs:\n"
         "      deformation: deform\n"
         "    params:\n"
         "      frames: " +
         frames + "\n";
}

class Graph : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = twosq::test::scratch_dir("graph");
    std::ofstream(dir_ / "tet.off") << kTetrahedron;
    std::ofstream(dir_ / "tet_moved.off") << kTetrahedronMoved;
    config_ = (dir_ / "graph.yaml").string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  core::Graph build(const std::string& yaml) const {
    std::ofstream(config_) << yaml;
    return core::build_graph(core::load_config(config_), registry());
  }
  /// The full what() of the ConfigError that building `yaml` throws.
  std::string error(const std::string& yaml) const {
    try {
      build(yaml);
    } catch (const ConfigError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no ConfigError for\n" << yaml;
    return "";
  }

  fs::path dir_;
  std::string config_;  ///< the config file's path, as messages print it
};

// ---- structure ----------------------------------------------------------------------------------------

TEST_F(Graph, UnknownTopLevelKey) {
  EXPECT_EQ(error(kLoads + "rnu:\n  seed: 1\n"),
            config_ + ":12:1: rnu: unknown top-level key 'rnu' (accepted: nodes, run); did you mean 'run'?");
}

TEST_F(Graph, NodesMissing) {
  EXPECT_EQ(error("run:\n  seed: 1\n"), config_ + ":1:1: nodes: missing 'nodes' (a map from node id to node)");
}

TEST_F(Graph, NodesEmpty) {
  EXPECT_EQ(error("nodes: {}\n"),
            config_ + ":1:8: nodes: expected a non-empty map from node id to node, got an empty map");
}

TEST_F(Graph, RunSettingOutOfRange) {
  EXPECT_EQ(error("run:\n  threads: -1\n" + kLoads),
            config_ + ":2:12: run.threads: threads = -1 violates the constraint threads >= 0");
}

TEST_F(Graph, BadNodeId) {
  EXPECT_EQ(
      error(kLoads + "  Match:\n    stage: matcher\n"),
      config_ +
          ":12:3: nodes.Match: node id 'Match' must start with a lower-case letter and contain only a-z, 0-9 and _");
}

TEST_F(Graph, UnknownNodeKey) {
  EXPECT_EQ(error(kLoads + "  match:\n    stage: matcher\n    plugn: correspondence_file\n"),
            config_ +
                ":14:5: nodes.match.plugn: unknown key 'plugn' in node 'match' (accepted: stage, plugin, params, "
                "inputs); did you mean 'plugin'?");
}

TEST_F(Graph, UnknownStage) {
  EXPECT_EQ(error(kLoads + "  match:\n    stage: matchr\n    plugin: correspondence_file\n"),
            config_ +
                ":13:12: nodes.match.stage: unknown stage 'matchr' (accepted: generator, descriptor, matcher, "
                "deformer, exporter, metric); did you mean 'matcher'?");
}

TEST_F(Graph, MissingPluginKey) {
  EXPECT_EQ(error("nodes:\n  load0:\n    stage: generator\n"),
            config_ + ":2:3: nodes.load0.plugin: missing 'plugin' (a generator plugin type)");
}

TEST_F(Graph, UnknownPluginWithSuggestion) {
  EXPECT_EQ(error("nodes:\n  load0:\n    stage: generator\n    plugin: mesh_fil\n"),
            config_ +
                ":4:13: nodes.load0.plugin: unknown generator plugin 'mesh_fil' (available: mesh_file, "
                "onnx_image_to_3d, silhouette_inflation); did you "
                "mean 'mesh_file'?");
}

TEST_F(Graph, PluginOfTheWrongStageKind) {
  EXPECT_EQ(error("nodes:\n  load0:\n    stage: generator\n    plugin: ply_sequence\n"),
            config_ +
                ":4:13: nodes.load0.plugin: plugin 'ply_sequence' is an exporter, not a generator (generator "
                "plugins: mesh_file, onnx_image_to_3d, silhouette_inflation)");
}

// ---- inputs -------------------------------------------------------------------------------------------

TEST_F(Graph, MissingInput) {
  const std::string match =
      "  match:\n    stage: matcher\n    plugin: correspondence_file\n    inputs:\n      source: load0\n"
      "    params:\n      mode: identity\n";
  EXPECT_EQ(error(kLoads + match),
            config_ +
                ":15:5: nodes.match.inputs: missing input 'target' (a generator node: target mesh) of "
                "correspondence_file");
}

TEST_F(Graph, NeedingFeaturesIsAnsweredByTheConfiguredMatcher) {
  const std::string match =
      "  match:\n    stage: matcher\n    plugin: optional_features\n    inputs:\n      source: load0\n"
      "      target: load1\n    params:\n      use_features: ";
  EXPECT_NO_THROW(build(kLoads + match + "false\n"));
  EXPECT_EQ(error(kLoads + match + "true\n"),
            config_ +
                ":15:5: nodes.match.inputs: missing input 'source_features' (a descriptor node: features of the "
                "source mesh) of optional_features");
}

TEST_F(Graph, AMetricNeedsWhatItsNeedsSayAndTakesTheRestFromItsDeformer) {
  const std::string chain =
      "  match:\n    stage: matcher\n    plugin: correspondence_file\n    inputs: {source: load0, target: load1}\n"
      "    params: {mode: identity}\n  deform:\n    stage: deformer\n    plugin: linear_interpolation\n"
      "    inputs: {source: load0, target: load1, correspondences: match}\n";
  // Lines 12-20 above; the metric at 21.
  EXPECT_EQ(error(kLoads + chain + "  area:\n    stage: metric\n    plugin: area_deviation\n    inputs: {}\n"),
            config_ +
                ":24:5: nodes.area.inputs: missing input 'deformation' (a deformer node: the deformation to "
                "evaluate) of area_deviation");
  // The source it needs comes through the deformation.
  EXPECT_NO_THROW(build(kLoads + chain +
                        "  area:\n    stage: metric\n    plugin: area_deviation\n"
                        "    inputs: {deformation: deform}\n"));
  EXPECT_EQ(error(kLoads + chain +
                  "  area:\n    stage: metric\n    plugin: area_deviation\n"
                  "    inputs: {deformation: match}\n"),
            config_ +
                ":24:27: nodes.area.inputs.deformation: input 'deformation' must be a deformer node, but "
                "'match' is a matcher");
}

TEST_F(Graph, DanglingInputWithSuggestion) {
  EXPECT_EQ(error(kLoads + match_node("load0", "laod1")),
            config_ +
                ":17:15: nodes.match.inputs.target: input 'target' refers to unknown node 'laod1'; did you mean "
                "'load1'?");
}

TEST_F(Graph, UnknownInputPort) {
  const std::string match =
      "  match:\n    stage: matcher\n    plugin: correspondence_file\n    inputs:\n      sorce: load0\n"
      "      target: load1\n    params:\n      mode: identity\n";
  EXPECT_EQ(error(kLoads + match),
            config_ +
                ":16:7: nodes.match.inputs.sorce: unknown input 'sorce' of a matcher (accepted: source, target, "
                "source_features, target_features); did you mean 'source'?");
}

TEST_F(Graph, InputOfTheWrongKind) {
  EXPECT_EQ(error(kLoads + match_node() + deform_node("load1")),
            config_ +
                ":26:24: nodes.deform.inputs.correspondences: input 'correspondences' must be a matcher node, but "
                "'load1' is a generator");
}

TEST_F(Graph, Cycle) {
  EXPECT_EQ(error(kLoads + match_node("load0", "deform") + deform_node("match")),
            config_ + ":26:24: nodes.deform.inputs.correspondences: the graph has a cycle: match -> deform -> match");
}

TEST_F(Graph, FeaturesOfAnotherMeshThanTheMatchersSource) {
  const std::string features =
      "  feat0:\n    stage: descriptor\n    plugin: coordinates\n    inputs:\n      mesh: load0\n"
      "  feat1:\n    stage: descriptor\n    plugin: coordinates\n    inputs:\n      mesh: load1\n";
  const std::string match =
      "  match:\n    stage: matcher\n    plugin: correspondence_file\n    inputs:\n      source: load0\n"
      "      target: load1\n      source_features: feat1\n      target_features: feat1\n"
      "    params:\n      mode: identity\n";
  EXPECT_EQ(error(kLoads + features + match),
            config_ +
                ":28:24: nodes.match.inputs.source_features: 'feat1' describes mesh 'load1', but the source mesh "
                "is 'load0'");
}

// ---- params -------------------------------------------------------------------------------------------

TEST_F(Graph, ParamsUnknownKey) {
  EXPECT_EQ(error("nodes:\n  load0:\n    stage: generator\n    plugin: mesh_file\n    params:\n      pth: tet.off\n"),
            config_ +
                ":6:7: nodes.load0.params.pth: unknown parameter 'pth' of mesh_file (accepted: path, centre, "
                "normalise_scale, normals); did you mean 'path'?");
}

TEST_F(Graph, ParamsWrongType) {
  EXPECT_EQ(error(kLoads + match_node() + deform_node() + export_node("many")),
            config_ + ":33:15: nodes.export.params.frames: expected an integer, got 'many'");
}

TEST_F(Graph, ParamsOutOfRange) {
  EXPECT_EQ(error(kLoads + match_node() + deform_node() + export_node("1")),
            config_ + ":33:15: nodes.export.params.frames: frames = 1 violates the constraint 2 <= frames <= 100000");
}

TEST_F(Graph, MissingMeshFile) {
  EXPECT_EQ(error("nodes:\n  load0:\n    stage: generator\n    plugin: mesh_file\n    params:\n      path: nope.off\n"),
            config_ + ":6:13: nodes.load0.params.path: mesh file '" + (dir_ / "nope.off").string() + "' not found");
}

// ---- a valid graph ------------------------------------------------------------------------------------

TEST_F(Graph, ValidGraphRunsInTopologicalOrderWithTiesInDeclarationOrder) {
  // Declared consumers first; load1 before load0.
  std::string yaml = "nodes:\n" + export_node() + deform_node() + match_node();
  yaml += kLoads.substr(kLoads.find("  load1:")) + kLoads.substr(7, kLoads.find("  load1:") - 7);
  const core::Graph g = build(yaml);
  std::vector<std::string> order;
  for (const auto& n : g.nodes) order.push_back(n.id);
  EXPECT_EQ(order, (std::vector<std::string>{"load1", "load0", "match", "deform", "export"}));
  EXPECT_EQ(g.node("export").inputs.at("deformation"), "deform");
  EXPECT_TRUE(g.node("load0").stage->configured());
}

TEST_F(Graph, ResolvedConfigContainsDefaults) {
  const core::Graph g = build(kLoads + match_node() + deform_node() + export_node());
  const ConfigNode resolved = core::resolved_config(g);
  auto value = [&](const std::string& node, const std::string& param) -> std::string {
    const ConfigNode* n = resolved.find("nodes")->find(node);
    if (!n || !n->find("params") || !n->find("params")->find(param)) return "<missing>";
    return n->find("params")->find(param)->scalar;
  };
  EXPECT_EQ(value("load0", "path"), (dir_ / "tet.off").string());  // resolved against the config's folder
  EXPECT_EQ(value("load0", "centre"), "none");
  EXPECT_EQ(value("load0", "normals"), "if_missing");
  EXPECT_EQ(value("match", "confidence"), "1");
  EXPECT_EQ(value("deform", "neighbours"), "4");
  EXPECT_EQ(value("export", "frames"), "3");
  EXPECT_EQ(value("export", "binary"), "true");
  ASSERT_NE(resolved.find("run"), nullptr);
  EXPECT_EQ(resolved.find("run")->find("seed")->scalar, "0");
  EXPECT_GE(g.settings.threads, 1);
  EXPECT_EQ(resolved.find("run")->find("threads")->scalar, std::to_string(g.settings.threads));
  EXPECT_EQ(resolved.find("nodes")->find("match")->find("inputs")->find("target")->scalar, "load1");
  EXPECT_EQ(resolved.find("nodes")->find("match")->find("plugin")->scalar, "correspondence_file");
}

}  // namespace

// Golden tests of the `twosq` executable: exit codes and the exact stderr line of every user error, the
// informational commands, and full runs with their run directory.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "test_support.hpp"
#include "twosq/core/config.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/version.hpp"

namespace fs = std::filesystem;

namespace {

const char* kTetrahedron = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
// The tetrahedron translated by (2, 0.5, -1).
const char* kTetrahedronMoved =
    "OFF\n4 4 0\n2 0.5 -1\n3 0.5 -1\n2 1.5 -1\n2 0.5 0\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

std::string load_node(const std::string& id, const std::string& path) {
  return "  " + id + ":\n    stage: generator\n    plugin: mesh_file\n    params:\n      path: " + path + "\n";
}
// Lines 1-11.
const std::string kLoads = "nodes:\n" + load_node("load0", "tet.off") + load_node("load1", "tet_moved.off");
// Lines 12-19 after kLoads.
std::string match_node(const std::string& target = "load1") {
  return "  match:\n    stage: matcher\n    plugin: correspondence_file\n    inputs:\n      source: load0\n"
         "      target: " +
         target + "\n    params:\n      mode: identity\n";
}
// Lines 20-26 after kLoads + match_node().
const std::string kDeform =
    "  deform:\n    stage: deformer\n    plugin: linear_interpolation\n    inputs:\n      source: load0\n"
    "      target: load1\n      correspondences: match\n";
// Lines 27-33 after kLoads + match_node() + kDeform.
std::string export_node(const std::string& frames = "3") {
  return "  export:\n    stage: exporter\n    plugin: ply_sequence\n    inputs:\n      deformation: deform\n"
         "    params:\n      frames: " +
         frames + "\n";
}
const std::string kPipeline = kLoads + match_node() + kDeform + export_node();

using twosq::test::quote;
using twosq::test::read_text;
using twosq::test::Result;

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = twosq::test::scratch_dir("cli");
    write("tet.off", kTetrahedron);
    write("tet_moved.off", kTetrahedronMoved);
    config_ = (dir_ / "graph.yaml").string();
    run_dir_ = dir_ / "run";
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& content) const {
    std::ofstream(dir_ / name, std::ios::binary) << content;
    return dir_ / name;
  }

  /// Runs `twosq <args>` in the test directory; TWOSQ_PLUGIN_PATH is `plugin_path` (unset when empty).
  Result twosq(const std::string& args, const std::string& plugin_path = "") const {
    return twosq::test::run_in(
        dir_, quote(TWOSQ_EXE) + " " + args,
        plugin_path.empty() ? "-u TWOSQ_PLUGIN_PATH" : "TWOSQ_PLUGIN_PATH=" + quote(plugin_path));
  }

  /// Writes `yaml` as the config and runs it into run_dir_.
  Result run_config(const std::string& yaml, const std::string& extra = "") const {
    std::ofstream(config_) << yaml;
    return twosq("run " + quote(config_) + " --out " + quote(run_dir_.string()) + extra);
  }

  /// Expects exit code 2, nothing written, and exactly this one line on stderr.
  void expect_config_error(const std::string& yaml, const std::string& line) const {
    const Result r = run_config(yaml);
    EXPECT_EQ(r.code, 2);
    EXPECT_EQ(r.err, line + "\n");
    EXPECT_FALSE(fs::exists(run_dir_)) << "a config error must be found before anything is written";
  }

  fs::path dir_, run_dir_;
  std::string config_;
};

// ---- config errors ------------------------------------------------------------------------------------

TEST_F(Cli, MalformedYaml) {
  expect_config_error("nodes:\n  a: b: c\n",
                      "twosq: config error: " + config_ + ":2:7: malformed YAML: illegal map value");
}

TEST_F(Cli, UnknownKey) {
  expect_config_error(kLoads + "  match:\n    stage: matcher\n    plugn: correspondence_file\n",
                      "twosq: config error: " + config_ +
                          ":14:5: nodes.match.plugn: unknown key 'plugn' in node 'match' (accepted: stage, plugin, "
                          "params, inputs); did you mean 'plugin'?");
}

TEST_F(Cli, WrongType) {
  expect_config_error(
      kLoads + match_node() + kDeform + export_node("many"),
      "twosq: config error: " + config_ + ":33:15: nodes.export.params.frames: expected an integer, got 'many'");
}

TEST_F(Cli, OutOfRange) {
  expect_config_error(
      kLoads + match_node() + kDeform + export_node("1"),
      "twosq: config error: " + config_ +
          ":33:15: nodes.export.params.frames: frames = 1 violates the constraint 2 <= frames <= 100000");
}

TEST_F(Cli, UnknownPluginWithSuggestion) {
  expect_config_error(
      "nodes:\n  load0:\n    stage: generator\n    plugin: mesh_fil\n",
      "twosq: config error: " + config_ +
          ":4:13: nodes.load0.plugin: unknown generator plugin 'mesh_fil' (available: mesh_file, onnx_image_to_3d, "
          "silhouette_inflation); did "
          "you mean 'mesh_file'?");
}

TEST_F(Cli, PluginOfTheWrongStageKind) {
  expect_config_error("nodes:\n  load0:\n    stage: generator\n    plugin: linear_interpolation\n",
                      "twosq: config error: " + config_ +
                          ":4:13: nodes.load0.plugin: plugin 'linear_interpolation' is a deformer, not a generator "
                          "(generator plugins: mesh_file, onnx_image_to_3d, silhouette_inflation)");
}

TEST_F(Cli, MissingInput) {
  const std::string deform =
      "  deform:\n    stage: deformer\n    plugin: linear_interpolation\n    inputs:\n      source: load0\n"
      "      target: load1\n";
  expect_config_error(kLoads + deform,
                      "twosq: config error: " + config_ +
                          ":15:5: nodes.deform.inputs: missing input 'correspondences' (a matcher node: matches from "
                          "source to target) of linear_interpolation");
}

TEST_F(Cli, Cycle) {
  expect_config_error(
      kLoads + match_node("deform") + kDeform,
      "twosq: config error: " + config_ +
          ":26:24: nodes.deform.inputs.correspondences: the graph has a cycle: match -> deform -> match");
}

TEST_F(Cli, MissingMeshFile) {
  expect_config_error("nodes:\n" + load_node("load0", "nope.off"), "twosq: config error: " + config_ +
                                                                       ":6:13: nodes.load0.params.path: mesh file '" +
                                                                       (dir_ / "nope.off").string() + "' not found");
}

TEST_F(Cli, BadOverride) {
  std::ofstream(config_) << kPipeline;
  const Result r = twosq("validate " + quote(config_) + " --set nodes.export.params.frames");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(
      r.err,
      "twosq: config error: <--set nodes.export.params.frames>: expected an override of the form key.path=value\n");
}

// ---- input errors found while running -------------------------------------------------------------------

TEST_F(Cli, TruncatedMeshIsAnInputErrorAndLeavesNoTemporaryFiles) {
  // A binary PLY whose header announces 100 vertices and 10 faces, followed by 12 bytes.
  const fs::path ply = write("truncated.ply",
                             "ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 10\n"
                             "property list uchar int vertex_indices\nend_header\n" +
                                 std::string(12, '\0'));
  // load1 is declared (and so runs) first: its mesh.ply is written before load0 fails.
  const Result r = run_config("nodes:\n" + load_node("load1", "tet.off") + load_node("load0", "truncated.ply"));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "twosq: input error: node 'load0' (generator mesh_file): " + ply.string() +
                ": truncated PLY file: the data ends before the 100 vertices and 10 faces its header announces\n");
  EXPECT_TRUE(fs::exists(run_dir_ / "load1" / "mesh.ply"));
  for (const auto& entry : fs::recursive_directory_iterator(run_dir_))
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos) << entry.path();
}

TEST_F(Cli, OffMeshWithNanCoordinate) {
  // The OFF reader cannot parse "nan" as a number: the file is rejected before validation.
  const fs::path off = write("nan.off", "OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n");
  const Result r = run_config("nodes:\n" + load_node("load0", "nan.off"));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: input error: node 'load0' (generator mesh_file): " + off.string() +
                       ": malformed OFF file: a value cannot be parsed\n");
}

TEST_F(Cli, PlyMeshWithNanVertex) {
  // Binary PLY stores raw float32, so a NaN coordinate reaches the mesh and validate() rejects it.
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  auto append = [&](const auto& value) { ply.append(reinterpret_cast<const char*>(&value), sizeof value); };
  for (float v : {0.0f, 0.0f, 0.0f, 1.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f, 1.0f, 0.0f}) append(v);
  append(std::uint8_t{3});
  for (std::int32_t i : {0, 1, 2}) append(i);
  const fs::path path = write("nan.ply", ply);
  const Result r = run_config("nodes:\n" + load_node("load0", "nan.ply"));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: input error: node 'load0' (generator mesh_file): " + path.string() +
                       ": vertex 1 has a non-finite coordinate (nan)\n");
}

TEST_F(Cli, MeshWithZeroFaces) {
  const fs::path off = write("faceless.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n");
  const Result r = run_config("nodes:\n" + load_node("load0", "faceless.off"));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: input error: node 'load0' (generator mesh_file): " + off.string() + ": contains no faces\n");
}

// ---- plugin errors ------------------------------------------------------------------------------------

TEST_F(Cli, PluginWithTheWrongAbi) {
  const std::string message = std::string(TWOSQ_BAD_ABI_LIB) + ": plugin ABI version " +
                              std::to_string(TWOSQ_ABI_VERSION + 1) + " does not match this twosq (ABI version " +
                              std::to_string(TWOSQ_ABI_VERSION) +
                              ", SDK " TWOSQ_SDK_VERSION "); rebuild the plugin against this SDK";
  // Found in a plugin directory: skipped with a warning, the other plugins still listed.
  const Result listed = twosq("plugins", TWOSQ_BAD_ABI_DIR);
  EXPECT_EQ(listed.code, 0);
  EXPECT_EQ(listed.err, "twosq: warning: " + message + "; skipped\n");
  EXPECT_NE(listed.out.find("generator mesh_file"), std::string::npos);
  // Named on the plugin path: an error.
  const Result named = twosq("plugins", TWOSQ_BAD_ABI_LIB);
  EXPECT_EQ(named.code, 2);
  EXPECT_EQ(named.err, "twosq: plugin error: " + message + "\n");
}

TEST_F(Cli, LibraryWithoutEntryPoint) {
  std::ofstream(config_) << kPipeline;
  const std::string message =
      std::string(TWOSQ_NO_ENTRY_LIB) +
      ": not a twosquared plugin: it exports no entry point 'twosq_plugin_info' (define one with TWOSQ_PLUGIN)";
  const Result r = twosq("validate " + quote(config_), TWOSQ_NO_ENTRY_DIR);
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.err, "twosq: warning: " + message + "; skipped\n");
  const Result named = twosq("validate " + quote(config_), TWOSQ_NO_ENTRY_LIB);
  EXPECT_EQ(named.code, 2);
  EXPECT_EQ(named.err, "twosq: plugin error: " + message + "\n");
}

TEST_F(Cli, TwoLibrariesRegisteringTheSameName) {
  const Result r = twosq("plugins", std::string(TWOSQ_DUP_A_DIR) + ":" + TWOSQ_DUP_B_DIR);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: plugin error: plugin type 'duplicate_type' is registered twice: by " +
                       std::string(TWOSQ_DUP_A_LIB) + " and by " + TWOSQ_DUP_B_LIB + "\n");
}

// ---- informational commands ---------------------------------------------------------------------------

TEST_F(Cli, UnknownCommand) {
  const Result r = twosq("rnu");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: unknown command 'rnu'; did you mean 'run'? (see twosq --help)\n");
}

TEST_F(Cli, NoCommandPrintsUsageToStderr) {
  const Result r = twosq("");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.rfind("usage: twosq <command> [options]\n", 0), 0u) << r.err;
}

TEST_F(Cli, Version) {
  const Result r = twosq("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out, "twosq " TWOSQ_SDK_VERSION " (plugin ABI " + std::to_string(TWOSQ_ABI_VERSION) + ")\n");
}

TEST_F(Cli, Help) {
  const Result r = twosq("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("usage: twosq <command> [options]\n", 0), 0u) << r.out;
  EXPECT_EQ(r.err, "");
}

TEST_F(Cli, PluginsListsTheBuiltInTypes) {
  const Result r = twosq("plugins");
  EXPECT_EQ(r.code, 0);
  for (const char* line : {"generator mesh_file — ", "matcher correspondence_file — ",
                           "deformer linear_interpolation — ", "exporter obj_sequence — ", "exporter ply_sequence — "})
    EXPECT_NE(("\n" + r.out).find(std::string("\n") + line), std::string::npos) << line << "\n" << r.out;
  EXPECT_EQ(r.out.rfind("generator mesh_file — ", 0), 0u);  // sorted by kind, then name
}

TEST_F(Cli, PluginsJsonOfOneType) {
  const Result r = twosq("plugins mesh_file --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // throws (fails the test) unless valid JSON
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0]["name"], "mesh_file");
  EXPECT_EQ(j[0]["kind"], "generator");
  EXPECT_EQ(fs::path(j[0]["library"].get<std::string>()).filename(), "twosq_mesh_file.so");
  const auto& params = j[0]["params"];
  ASSERT_EQ(params.size(), 4u);
  EXPECT_EQ(params[0]["name"], "path");
  EXPECT_EQ(params[0]["type"], "path");
  EXPECT_EQ(params[0]["required"], true);
  EXPECT_FALSE(params[0].contains("default"));
  EXPECT_EQ(params[1]["name"], "centre");
  EXPECT_EQ(params[1]["default"], "none");
  EXPECT_EQ(params[1]["choices"], nlohmann::json::array({"none", "bounding_box", "area_centroid"}));
  EXPECT_EQ(params[2]["name"], "normalise_scale");
  EXPECT_EQ(params[3]["name"], "normals");
}

TEST_F(Cli, PluginsWithAnUnknownName) {
  const Result r = twosq("plugins mesh_fil");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq plugins: no plugin type 'mesh_fil'; did you mean 'mesh_file'?\n");
}

TEST_F(Cli, ValidateAGoodConfig) {
  std::ofstream(config_) << kPipeline;
  const Result r = twosq("validate " + quote(config_));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, config_ + ": ok, 5 nodes in order: load0 load1 match deform export\n");
  EXPECT_EQ(r.err, "");
}

// ---- full runs ----------------------------------------------------------------------------------------

TEST_F(Cli, FullRunWritesTheRunDirectory) {
  const Result r = run_config(kPipeline);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* f :
       {"config.yaml", "overrides.yaml", "log.txt", "metrics.json", "load0/mesh.ply", "load1/mesh.ply",
        "match/correspondences.csv", "export/frame_0000.ply", "export/frame_0001.ply", "export/frame_0002.ply"})
    EXPECT_TRUE(fs::is_regular_file(run_dir_ / f)) << f;
  EXPECT_FALSE(fs::exists(run_dir_ / "export" / "frame_0003.ply"));
  EXPECT_EQ(read_text(run_dir_ / "overrides.yaml"), "[]\n");

  const std::string csv = read_text(run_dir_ / "match" / "correspondences.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "source,target,confidence");

  const nlohmann::json metrics = nlohmann::json::parse(read_text(run_dir_ / "metrics.json"));
  for (const char* id : {"load0", "load1", "match", "deform", "export"}) {
    ASSERT_TRUE(metrics["nodes"].contains(id)) << id;
    ASSERT_TRUE(metrics["nodes"][id]["wall_seconds"].is_number()) << id;
    EXPECT_GE(metrics["nodes"][id]["wall_seconds"].get<double>(), 0.0) << id;
  }

  const twosq::ConfigNode resolved = twosq::core::parse_yaml_file(run_dir_ / "config.yaml");
  EXPECT_EQ(resolved.find("nodes")->find("export")->find("params")->find("frames")->scalar, "3");

  // Frame 1 of 3 is t = 0.5: every vertex halfway between the tetrahedron and its translated copy.
  const twosq::Mesh middle = twosq::read_mesh(run_dir_ / "export" / "frame_0001.ply");
  const twosq::Mesh a = twosq::read_mesh(dir_ / "tet.off"), b = twosq::read_mesh(dir_ / "tet_moved.off");
  ASSERT_EQ(middle.num_vertices(), 4);
  const twosq::Points expected = 0.5 * (a.vertices + b.vertices);
  for (twosq::Index i = 0; i < 4; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(middle.vertices(i, k), expected(i, k), 1e-6) << i << "," << k;
  EXPECT_EQ(middle.triangles, a.triangles);
}

// On a terminal (a pseudo-terminal from script(1)) a long step's progress is a bar redrawn in place that the next
// line replaces; log.txt gets the plain lines instead.
TEST_F(Cli, ProgressIsABarOnATerminalAndLinesInTheLog) {
  if (std::system("command -v script > /dev/null") != 0) GTEST_SKIP() << "script(1) is not installed";
  std::ofstream(config_) << kPipeline;
  const std::string command = quote(TWOSQ_EXE) + " run " + quote(config_) + " --out " + quote(run_dir_.string());
  const Result r = twosq::test::run_in(dir_, "script -qec " + quote(command) + " /dev/null", "-u TWOSQ_PLUGIN_PATH");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("\r\33[K  export [########################] 3/3 frames\r\33[K[5/5] export (exporter "
                       "ply_sequence)"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("  export: 100% ("), std::string::npos) << r.out;
  EXPECT_NE(read_text(run_dir_ / "log.txt").find("\n  export: 100% (3/3 frames)\n[5/5] export (exporter ply_sequence)"),
            std::string::npos);
  // Without a terminal: the lines, no bar.
  const Result plain = twosq("run " + quote(config_) + " --out " + quote(run_dir_.string()) + " --overwrite");
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_NE(plain.out.find("\n  export: 100% (3/3 frames)\n[5/5] export"), std::string::npos) << plain.out;
  EXPECT_EQ(plain.out.find('\r'), std::string::npos);
}

// ---- twosq view (the browser side: tests/viewer/viewer_test.cjs) ---------------------------------------------

TEST_F(Cli, ViewRefusesWhatIsNotARunWithAnAnimation) {
  if (!TWOSQ_WITH_VIEWER) GTEST_SKIP() << "built without the viewer (TWOSQ_WITH_VIEWER=OFF)";
  EXPECT_EQ(twosq("view").err,
            "twosq view: missing the RUN_DIR argument (usage: twosq view RUN_DIR [--port N]; see twosq view --help)\n");
  const Result file = twosq("view tet.off");
  EXPECT_EQ(file.code, 2);
  EXPECT_EQ(file.err, "twosq: input error: tet.off: the run directory is a regular file, not a directory\n");
  ASSERT_EQ(run_config(kPipeline).code, 0);  // a run without a gltf exporter
  EXPECT_EQ(twosq("view run").err,
            "twosq: input error: run: no node folder holds an animation.glb (add a gltf "
            "exporter node to the graph and rerun it)\n");
  EXPECT_EQ(twosq("view run --node export").err,
            "twosq: input error: run/export/animation.glb: no such animation (a gltf exporter node's output)\n");
  EXPECT_EQ(twosq("view run --port 70000").err,
            "twosq view: --port 70000 is not a port (accepted: 0 … 65535, 0 = a free one)\n");
  EXPECT_FALSE(fs::exists(run_dir_ / "view.html"));
}

TEST_F(Cli, ViewWritesTheBundledPage) {
  if (!TWOSQ_WITH_VIEWER) GTEST_SKIP() << "built without the viewer (TWOSQ_WITH_VIEWER=OFF)";
  ASSERT_EQ(run_config(kPipeline + std::string("  animation: {stage: exporter, plugin: gltf, inputs: {deformation: "
                                               "deform}, params: {frames: 3}}\n"))
                .code,
            0);
  const Result r = twosq("view run --no-serve");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "twosq view: wrote run/view.html\n");
  const std::string page = read_text(run_dir_ / "view.html");
  // three.js and its loader and controls are inlined (no marker left), and the page loads the run's animation.
  EXPECT_EQ(page.find("/*@"), std::string::npos);
  EXPECT_NE(page.find("const e=\"147\""), std::string::npos);  // three.js r147
  EXPECT_NE(page.find("THREE.GLTFLoader = GLTFLoader"), std::string::npos);
  EXPECT_NE(page.find("THREE.OrbitControls = OrbitControls"), std::string::npos);
  EXPECT_NE(page.find("load('animation.glb'"), std::string::npos);
  EXPECT_EQ(page.find("<script src"), std::string::npos) << "no script from elsewhere";
}

TEST_F(Cli, SetOverrideChangesTheRunAndIsRecorded) {
  const Result r = run_config(kPipeline, " --set nodes.export.params.frames=4");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_regular_file(run_dir_ / "export" / "frame_0003.ply"));
  EXPECT_FALSE(fs::exists(run_dir_ / "export" / "frame_0004.ply"));
  EXPECT_EQ(read_text(run_dir_ / "overrides.yaml"), "[nodes.export.params.frames=4]\n");
  const twosq::ConfigNode resolved = twosq::core::parse_yaml_file(run_dir_ / "config.yaml");
  EXPECT_EQ(resolved.find("nodes")->find("export")->find("params")->find("frames")->scalar, "4");
}

// ---- an existing run directory ------------------------------------------------------------------------

TEST_F(Cli, ARunDirectoryIsNotOverwrittenByAccident) {
  ASSERT_EQ(run_config(kPipeline).code, 0);
  const std::string before = read_text(run_dir_ / "export" / "frame_0001.ply");
  const Result r = run_config(kPipeline);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: config error: " + run_dir_.string() +
                       ": the run directory already holds a run; pass --resume to continue it or --overwrite to "
                       "replace it\n");
  EXPECT_EQ(read_text(run_dir_ / "export" / "frame_0001.ply"), before);
}

TEST_F(Cli, ResumeKeepsCompletedNodes) {
  ASSERT_EQ(run_config(kPipeline).code, 0);
  fs::remove(run_dir_ / "export" / ".complete");  // as if the run had stopped inside the exporter
  fs::remove(run_dir_ / "export" / "frame_0002.ply");
  const Result r = run_config(kPipeline, " --resume");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("[3/5] match (matcher correspondence_file): resumed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("[5/5] export (exporter ply_sequence): 0."), std::string::npos) << "the exporter reran";
  EXPECT_TRUE(fs::is_regular_file(run_dir_ / "export" / "frame_0002.ply"));
  EXPECT_NE(read_text(run_dir_ / "log.txt").find("twosq: resuming 5 nodes"), std::string::npos);
}

TEST_F(Cli, ResumeRefusesAChangedConfig) {
  ASSERT_EQ(run_config(kPipeline).code, 0);
  const Result r = run_config(kPipeline, " --resume --set nodes.export.params.frames=4");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: config error: " + (run_dir_ / "config.yaml").string() +
                       ": cannot resume: the resolved config differs from the one this run was started with at "
                       "nodes.export.params.frames ('3' then, '4' now) (run into a new directory, or pass "
                       "--overwrite)\n");
}

TEST_F(Cli, OverwriteLeavesNoStaleFrames) {
  ASSERT_EQ(run_config(kPipeline, " --set nodes.export.params.frames=5").code, 0);
  ASSERT_TRUE(fs::exists(run_dir_ / "export" / "frame_0004.ply"));
  ASSERT_EQ(run_config(kPipeline, " --overwrite").code, 0);
  EXPECT_TRUE(fs::exists(run_dir_ / "export" / "frame_0002.ply"));
  EXPECT_FALSE(fs::exists(run_dir_ / "export" / "frame_0003.ply"));
}

}  // namespace

// The node cache through the `twosq` executable: `twosq run --cache DIR` reuses descriptor and matcher outputs
// across runs (and concurrent runs), misses exactly what a change reaches, recomputes corrupt entries; `twosq
// cache list | clear`.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "test_support.hpp"
#include "twosq/io.hpp"
#include "twosq/version.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using twosq::test::quote;
using twosq::test::read_text;
using twosq::test::Result;

namespace {

const fs::path kExample = fs::path(TWOSQ_SOURCE_DIR) / "examples" / "data";
const std::vector<std::string> kCachedNodes = {"features0", "features1", "match"};
const std::vector<std::string> kOtherNodes = {"source", "target", "deform", "export"};

// The classical graph with straight-line in-betweens: fpfh ×2 → nearest_neighbour are the cached nodes.
std::string graph_yaml() {
  return "run: {seed: 0, threads: 2}\n"
         "nodes:\n"
         "  source: {stage: generator, plugin: mesh_file, params: {path: " +
         (kExample / "bull_s0.off").string() +
         "}}\n"
         "  target: {stage: generator, plugin: mesh_file, params: {path: " +
         (kExample / "bull_s1.off").string() +
         "}}\n"
         "  features0: {stage: descriptor, plugin: fpfh, inputs: {mesh: source}}\n"
         "  features1: {stage: descriptor, plugin: fpfh, inputs: {mesh: target}}\n"
         "  match:\n"
         "    stage: matcher\n"
         "    plugin: nearest_neighbour\n"
         "    inputs: {source: source, target: target, source_features: features0, target_features: features1}\n"
         "    params: {metric: cosine, closed_loop_threshold: 0.02}\n"
         "  deform:\n"
         "    stage: deformer\n"
         "    plugin: linear_interpolation\n"
         "    inputs: {source: source, target: target, correspondences: match}\n"
         "  export: {stage: exporter, plugin: ply_sequence, inputs: {deformation: deform}, params: {frames: 2}}\n";
}

class NodeCache : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = twosq::test::scratch_dir("cache");
    cache_ = dir_ / "cache";
    config_ = dir_ / "graph.yaml";
    std::ofstream(config_) << graph_yaml();
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// `twosq <args>` in the test directory.
  Result twosq(const std::string& args, const std::string& environment = "") const {
    return twosq::test::run_in(dir_, quote(TWOSQ_EXE) + " " + args, "-u TWOSQ_PLUGIN_PATH " + environment);
  }
  /// The command line of a run of the graph into <dir>/<name> with the test's cache.
  std::string run_args(const std::string& name, const std::string& extra = "") const {
    return "run " + quote(config_.string()) + " --out " + quote((dir_ / name).string()) + " --cache " +
           quote(cache_.string()) + extra;
  }
  /// Runs the graph into <dir>/<name>; expects success.
  Result run(const std::string& name, const std::string& extra = "") const {
    Result r = twosq(run_args(name, extra));
    EXPECT_EQ(r.code, 0) << r.err;
    return r;
  }
  json metrics(const std::string& name) const {
    return json::parse(read_text(dir_ / name / "metrics.json")).at("nodes");
  }
  /// "hit", "stored" or "" (none recorded) for a node of a run.
  std::string cache_of(const std::string& name, const std::string& node) const {
    const json m = metrics(name).at(node);
    return m.contains("cache") ? m.at("cache").get<std::string>() : "";
  }
  std::string key_of(const std::string& name, const std::string& node) const {
    return metrics(name).at(node).at("cache_key").get<std::string>();
  }
  /// The cached nodes' output files of a run, and its last frame.
  std::vector<std::string> results(const std::string& name) const {
    return {
        read_text(dir_ / name / "features0" / "features.npy"), read_text(dir_ / name / "features1" / "features.npy"),
        read_text(dir_ / name / "match" / "correspondences.csv"), read_text(dir_ / name / "export" / "frame_0001.ply")};
  }
  void expect_same_results(const std::string& a, const std::string& b) const {
    const auto ra = results(a), rb = results(b);
    for (std::size_t i = 0; i < ra.size(); ++i) {
      EXPECT_FALSE(ra[i].empty()) << i;
      EXPECT_TRUE(ra[i] == rb[i]) << "output " << i << " of " << a << " and " << b << " differ";
    }
  }
  fs::path entry(const std::string& kind, const std::string& key) const { return cache_ / kind / key; }

  fs::path dir_, cache_, config_;
};

TEST_F(NodeCache, ASecondRunReadsTheDescriptorsAndTheMatcherFromTheCache) {
  const Result first = run("a");
  for (const auto& node : kCachedNodes) EXPECT_EQ(cache_of("a", node), "stored") << node;
  for (const auto& node : kOtherNodes) EXPECT_EQ(cache_of("a", node), "") << node;
  const std::string key0 = key_of("a", "features0");
  EXPECT_EQ(key0.size(), 32u);
  EXPECT_NE(first.out.find("[3/7] features0 (descriptor fpfh): "), std::string::npos) << first.out;
  EXPECT_NE(first.out.find("; stored in the node cache (key " + key0.substr(0, 8) + "…)"), std::string::npos)
      << first.out;

  const Result second = run("b");
  for (const auto& node : kCachedNodes) {
    EXPECT_EQ(cache_of("b", node), "hit") << node;
    EXPECT_EQ(key_of("b", node), key_of("a", node)) << node;
    // A hit reports the figures of the run that computed it.
    EXPECT_EQ(metrics("b").at(node).at("metrics"), metrics("a").at(node).at("metrics")) << node;
  }
  EXPECT_FALSE(metrics("a").at("match").at("metrics").empty());
  EXPECT_NE(second.out.find("[3/7] features0 (descriptor fpfh): cached (key " + key0.substr(0, 8) + "…)\n"),
            std::string::npos)
      << second.out;
  expect_same_results("a", "b");
  // The run directory is complete as without a cache: markers and manifest, so --resume keeps the nodes.
  EXPECT_NE(read_text(dir_ / "b" / ".twosq-manifest").find("features0/features.npy"), std::string::npos);
  const Result resumed = run("b", " --resume");
  EXPECT_NE(resumed.out.find("[5/7] match (matcher nearest_neighbour): resumed"), std::string::npos) << resumed.out;
}

TEST_F(NodeCache, ADescriptorParameterMissesThatNodeAndWhatFollowsIt) {
  run("a");
  run("b", " --set nodes.features0.params.radius=4");
  EXPECT_EQ(cache_of("b", "features0"), "stored");
  EXPECT_EQ(cache_of("b", "features1"), "hit");
  EXPECT_EQ(cache_of("b", "match"), "stored");
  EXPECT_NE(key_of("b", "features0"), key_of("a", "features0"));
  EXPECT_NE(key_of("b", "match"), key_of("a", "match"));
  EXPECT_NE(read_text(dir_ / "b" / "features0" / "features.npy"), read_text(dir_ / "a" / "features0" / "features.npy"));
}

TEST_F(NodeCache, ADeformerChangeHitsTheDescriptorsAndTheMatcher) {
  run("a");
  run("b", " --set nodes.deform.params.neighbours=8");
  for (const auto& node : kCachedNodes) EXPECT_EQ(cache_of("b", node), "hit") << node;
}

TEST_F(NodeCache, TheSeedIsPartOfTheKey) {
  run("a");
  run("b", " --set run.seed=1");
  for (const auto& node : kCachedNodes) EXPECT_EQ(cache_of("b", node), "stored") << node;
}

TEST_F(NodeCache, AChangedFileThatAParameterNamesMissesTheCache) {
  // correspondence_file reads `path`: its content is part of the key, not only its name.
  std::ofstream(dir_ / "matches.csv") << "source,target\n0,0\n1,1\n2,2\n";
  const std::string file_matcher = " --set nodes.match.plugin=correspondence_file --set " +
                                   quote("nodes.match.params={mode: file, path: matches.csv}");
  run("a", file_matcher);
  run("b", file_matcher);
  EXPECT_EQ(cache_of("b", "match"), "hit");
  std::ofstream(dir_ / "matches.csv") << "source,target\n0,0\n1,2\n2,1\n";
  run("c", file_matcher);
  EXPECT_EQ(cache_of("c", "match"), "stored");
  const std::string changed = read_text(dir_ / "c" / "match" / "correspondences.csv");
  EXPECT_NE(changed, read_text(dir_ / "b" / "match" / "correspondences.csv"));
  EXPECT_NE(changed.find("\n1,2,"), std::string::npos) << changed;
}

TEST_F(NodeCache, ATruncatedFileIsDetectedAndRecomputed) {
  run("a");
  const std::string key = key_of("a", "features0");
  const fs::path npy = entry("descriptor", key) / "features.npy";
  const auto size = fs::file_size(npy);
  fs::resize_file(npy, size / 2);
  const Result r = run("b");
  EXPECT_NE(
      r.out.find("twosq: cache entry descriptor/" + key + " is corrupt (features.npy has " + std::to_string(size / 2) +
                 " bytes, entry.json says " + std::to_string(size) + "); recomputed\n"),
      std::string::npos)
      << r.out;
  EXPECT_EQ(cache_of("b", "features0"), "stored");
  EXPECT_EQ(cache_of("b", "features1"), "hit");
  EXPECT_EQ(cache_of("b", "match"), "hit");
  expect_same_results("a", "b");
  EXPECT_EQ(fs::file_size(npy), size) << "republished";
  EXPECT_NE(read_text(dir_ / "b" / "log.txt").find("is corrupt (features.npy has"), std::string::npos);
}

TEST_F(NodeCache, AFlippedByteIsDetectedAndRecomputed) {
  run("a");
  const std::string key = key_of("a", "match");
  const fs::path csv = entry("matcher", key) / "correspondences.csv";
  std::string bytes = read_text(csv);
  bytes[bytes.size() / 2] ^= 1;
  std::ofstream(csv, std::ios::binary) << bytes;
  const Result r = run("b");
  EXPECT_NE(r.out.find("twosq: cache entry matcher/" + key +
                       " is corrupt (correspondences.csv does not match its hash); "
                       "recomputed\n"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(cache_of("b", "match"), "stored");
  expect_same_results("a", "b");
}

TEST_F(NodeCache, AGarbageOrMissingEntryJsonIsRecomputed) {
  run("a");
  const std::string key1 = key_of("a", "features1"), key0 = key_of("a", "features0");
  std::ofstream(entry("descriptor", key1) / "entry.json") << "{\"key\": [garbage";
  fs::remove(entry("descriptor", key0) / "entry.json");
  const Result r = run("b");
  EXPECT_NE(r.out.find("twosq: cache entry descriptor/" + key1 +
                       " is corrupt (entry.json is not valid JSON); "
                       "recomputed\n"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("twosq: cache entry descriptor/" + key0 + " is corrupt (no entry.json); recomputed\n"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(cache_of("b", "features0"), "stored");
  EXPECT_EQ(cache_of("b", "features1"), "stored");
  EXPECT_EQ(cache_of("b", "match"), "hit");
  expect_same_results("a", "b");
}

TEST_F(NodeCache, AnEntryOfAnotherKeyOrAMissingFileIsRecomputed) {
  run("a");
  const std::string key0 = key_of("a", "features0"), key1 = key_of("a", "features1");
  const fs::path meta = entry("descriptor", key0) / "entry.json";
  json j = json::parse(read_text(meta));
  j["key"] = key1;
  std::ofstream(meta) << j.dump();
  fs::remove(entry("descriptor", key1) / "features.npy");
  const Result r = run("b");
  EXPECT_NE(r.out.find("twosq: cache entry descriptor/" + key0 + " is corrupt (entry.json names the key '" + key1 +
                       "'); recomputed\n"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("twosq: cache entry descriptor/" + key1 + " is corrupt (features.npy is missing); recomputed\n"),
            std::string::npos)
      << r.out;
  expect_same_results("a", "b");
}

TEST_F(NodeCache, ConcurrentRunsComputeEachEntryOnce) {
  // Three runs started at once: one computes each entry while the others wait for its lock, then read it.
  std::string script;
  for (int i = 0; i < 3; ++i)
    script += "(" + quote(TWOSQ_EXE) + " " + run_args("r" + std::to_string(i)) + " >out" + std::to_string(i) +
              ".txt 2>&1; echo $? >code" + std::to_string(i) + ") & ";
  const Result r = twosq::test::run_in(dir_, "bash -c " + quote(script + "wait"), "-u TWOSQ_PLUGIN_PATH");
  ASSERT_EQ(r.code, 0) << r.err;
  for (int i = 0; i < 3; ++i) {
    const std::string name = "r" + std::to_string(i);
    ASSERT_EQ(read_text(dir_ / ("code" + std::to_string(i))), "0\n") << read_text(dir_ / ("out" + std::to_string(i)));
  }
  for (const auto& node : kCachedNodes) {
    int stored = 0, hits = 0;
    for (const char* name : {"r0", "r1", "r2"}) {
      const std::string c = cache_of(name, node);
      stored += c == "stored", hits += c == "hit";
    }
    EXPECT_EQ(stored, 1) << node;
    EXPECT_EQ(hits, 2) << node;
  }
  expect_same_results("r0", "r1");
  expect_same_results("r0", "r2");
  // Nothing half-published is left: three entries, no temporaries.
  int temporaries = 0;
  for (const auto& e : fs::recursive_directory_iterator(cache_))
    temporaries += e.path().filename().string().rfind(".tmp-", 0) == 0;
  EXPECT_EQ(temporaries, 0);
}

TEST_F(NodeCache, APluginRebuiltWithOtherCodeUnderTheSameVersionMissesTheCache) {
  // `rebuilt` (name, version and file name alike in both builds) scales the positions by 1, then, rebuilt, by 2.
  const fs::path plugins = dir_ / "plugins";
  fs::create_directories(plugins);
  const auto install = [&](const char* build) {
    fs::copy_file(build, plugins / "rebuilt.so.tmp", fs::copy_options::overwrite_existing);
    fs::rename(plugins / "rebuilt.so.tmp", plugins / "rebuilt.so");  // as a build replaces it
  };
  const fs::path graph = dir_ / "rebuilt.yaml";
  std::ofstream(graph) << "nodes:\n"
                          "  source: {stage: generator, plugin: mesh_file, params: {path: "
                       << (kExample / "bull_s0.off").string()
                       << "}}\n"
                          "  features: {stage: descriptor, plugin: scaled_positions, inputs: {mesh: source}}\n";
  const auto run_rebuilt = [&](const std::string& name) {
    const Result r = twosq("run " + quote(graph.string()) + " --out " + quote((dir_ / name).string()) + " --cache " +
                               quote(cache_.string()),
                           "TWOSQ_PLUGIN_PATH=" + quote(plugins.string()));
    EXPECT_EQ(r.code, 0) << r.err;
    return read_text(dir_ / name / "features" / "features.npy");
  };
  install(TWOSQ_REBUILT_1_LIB);
  const std::string first = run_rebuilt("a");
  EXPECT_EQ(cache_of("a", "features"), "stored");
  install(TWOSQ_REBUILT_2_LIB);
  const std::string second = run_rebuilt("b");
  EXPECT_EQ(cache_of("b", "features"), "stored");  // computed by the new code, not served from the old
  EXPECT_NE(key_of("b", "features"), key_of("a", "features"));
  EXPECT_FALSE(first.empty());
  EXPECT_TRUE(first != second) << "the rebuilt plugin was served its old features";
  // The same build again is the same code: a hit.
  EXPECT_EQ(run_rebuilt("c"), second);
  EXPECT_EQ(cache_of("c", "features"), "hit");
}

TEST_F(NodeCache, AParameterUnderItsFormerNameWorksWithAWarning) {
  // nearest_neighbour's `search` was called `index`: validate says so on stderr, a run in its log.
  const Result v = twosq("validate " + quote(config_.string()) + " --set nodes.match.params.index=kdtree");
  EXPECT_EQ(v.code, 0) << v.err;
  EXPECT_EQ(v.err,
            "twosq: warning: <--set nodes.match.params.index=kdtree>: nodes.match.params.index: 'index' is now "
            "called 'search' (the old name works in this release only)\n");
  run("a", " --set nodes.match.params.index=exact");
  EXPECT_NE(read_text(dir_ / "a" / "log.txt")
                .find("twosq: warning: <--set nodes.match.params.index=exact>: "
                      "nodes.match.params.index: 'index' is now called 'search'"),
            std::string::npos);
  const Result both = twosq("validate " + quote(config_.string()) +
                            " --set nodes.match.params.index=kdtree --set "
                            "nodes.match.params.search=exact");
  EXPECT_EQ(both.code, 2);
  EXPECT_NE(both.err.find("'index' is the former name of 'search', which is given too"), std::string::npos) << both.err;
}

TEST_F(NodeCache, ListShowsEachEntryAndClearRemovesThem) {
  run("a");
  const std::string key0 = key_of("a", "features0"), key1 = key_of("a", "features1"), key_m = key_of("a", "match");
  fs::resize_file(entry("descriptor", key1) / "features.npy", 10);
  const Result list = twosq("cache list --cache " + quote(cache_.string()));
  ASSERT_EQ(list.code, 0) << list.err;
  std::vector<std::string> lines;
  std::istringstream in(list.out);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 4u) << list.out;
  const std::string version = "1.3.0", nn_version = "1.2.0";  // pcl_descriptors' and nearest_neighbour's own versions
  // Sorted by kind, then key.
  const std::string first = std::min(key0, key1), second = std::max(key0, key1);
  for (const auto& [line, key] : {std::pair{lines[0], first}, std::pair{lines[1], second}}) {
    EXPECT_EQ(line.rfind("descriptor " + key + " fpfh (pcl_descriptors " + version + ") ", 0), 0u) << line;
    EXPECT_EQ(line.find("corrupt") != std::string::npos, key == key1) << line;
  }
  const std::string npy_size = std::to_string(fs::file_size(entry("descriptor", key0) / "features.npy"));
  EXPECT_NE(lines[key0 == first ? 1 : 0].find("  corrupt: features.npy has 10 bytes, entry.json says " + npy_size),
            std::string::npos)
      << list.out;
  EXPECT_EQ(lines[2].rfind("matcher " + key_m + " nearest_neighbour (nearest_neighbour " + nn_version + ") ", 0), 0u)
      << lines[2];
  EXPECT_EQ(lines[3].rfind("3 entries (1 corrupt), ", 0), 0u) << lines[3];
  EXPECT_NE(lines[3].find(" in " + cache_.string()), std::string::npos) << lines[3];

  // --json, and the default location from TWOSQ_NODE_CACHE.
  const Result js = twosq("cache list --json", "TWOSQ_NODE_CACHE=" + quote(cache_.string()));
  ASSERT_EQ(js.code, 0) << js.err;
  const json j = json::parse(js.out);
  EXPECT_EQ(j.at("cache"), cache_.string());
  ASSERT_EQ(j.at("entries").size(), 3u);
  EXPECT_EQ(j.at("entries")[2].at("kind"), "matcher");
  EXPECT_EQ(j.at("entries")[2].at("plugin"), "nearest_neighbour");
  EXPECT_EQ(j.at("entries")[2].at("library"), "nearest_neighbour");
  EXPECT_EQ(j.at("entries")[2].at("plugin_version"), nn_version);
  EXPECT_EQ(j.at("entries")[2].at("valid"), true);
  EXPECT_GT(j.at("entries")[2].at("bytes").get<std::uint64_t>(), 0u);
  EXPECT_EQ(j.at("entries")[key0 == first ? 1 : 0].at("valid"), false);

  std::ofstream(cache_ / "descriptor" / "user-notes.txt") << "kept";  // not the cache's: kept
  const Result clear = twosq("cache clear --cache " + quote(cache_.string()));
  ASSERT_EQ(clear.code, 0) << clear.err;
  EXPECT_EQ(clear.out, "twosq: removed 3 cache entries from " + cache_.string() + "\n");
  EXPECT_TRUE(fs::exists(cache_ / "descriptor" / "user-notes.txt"));
  EXPECT_FALSE(fs::exists(cache_ / "matcher")) << "an emptied kind folder is removed";
  EXPECT_FALSE(fs::exists(entry("descriptor", key0)));
  EXPECT_FALSE(fs::exists(cache_ / "descriptor" / (key0 + ".lock")));
  const Result empty = twosq("cache list --cache " + quote(cache_.string()));
  EXPECT_EQ(empty.out, "0 entries, 0 B in " + cache_.string() + "\n");
  // The next run computes everything again.
  run("b");
  for (const auto& node : kCachedNodes) EXPECT_EQ(cache_of("b", node), "stored") << node;
}

TEST_F(NodeCache, ClearRefusesADirectoryThatIsNotANodeCache) {
  const fs::path other = dir_ / "other";
  fs::create_directories(other / "descriptor");
  std::ofstream(other / "thesis.tex") << "mine";
  std::ofstream(other / "notes.txt") << "mine";
  const Result r = twosq("cache clear --cache " + quote(other.string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: config error: " + other.string() +
                       ": not a node cache: it holds 'notes.txt' and 1 more besides the kind folders (descriptor, "
                       "matcher); nothing removed\n");
  EXPECT_TRUE(fs::exists(other / "thesis.tex"));
  EXPECT_TRUE(fs::exists(other / "descriptor"));

  const fs::path file = dir_ / "file";
  std::ofstream(file) << "x";
  const Result f = twosq("cache clear --cache " + quote(file.string()));
  EXPECT_EQ(f.code, 2);
  EXPECT_EQ(f.err, "twosq: config error: " + file.string() + ": the node cache is a regular file, not a directory\n");
  const Result missing = twosq("cache clear --cache " + quote((dir_ / "none").string()));
  EXPECT_EQ(missing.code, 0);
  EXPECT_EQ(missing.out, "twosq: removed 0 cache entries from " + (dir_ / "none").string() + "\n");
}

TEST_F(NodeCache, UsageErrors) {
  Result r = twosq("cache");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "twosq cache: missing the action (usage: twosq cache list|clear [--cache DIR]; see twosq cache "
            "--help)\n");
  r = twosq("cache lst");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq cache: unknown action 'lst' (accepted: list, clear); did you mean 'list'?\n");
  r = twosq("cache list", "-u TWOSQ_NODE_CACHE -u XDG_CACHE_HOME -u HOME");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "twosq cache: no default node cache: set TWOSQ_NODE_CACHE, XDG_CACHE_HOME or HOME, or pass "
            "--cache DIR\n");
  std::ofstream(dir_ / "file") << "x";
  r = twosq("run " + quote(config_.string()) + " --out run --cache " + quote((dir_ / "file").string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq run: --cache " + (dir_ / "file").string() + " is a regular file, not a directory\n");
  EXPECT_FALSE(fs::exists(dir_ / "run"));
}

TEST_F(NodeCache, DefaultMeansTheDefaultLocation) {
  const fs::path xdg = dir_ / "xdg";
  const Result r = twosq(run_args("a").replace(run_args("a").find("--cache"), std::string::npos, "--cache default"),
                         "-u TWOSQ_NODE_CACHE XDG_CACHE_HOME=" + quote(xdg.string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_directory(xdg / "twosquared" / "nodes" / "descriptor" / key_of("a", "features0")));
}

}  // namespace

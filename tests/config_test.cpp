// Golden tests of config parsing: parse_yaml / parse_yaml_file / load_config (base: inheritance) /
// apply_override / to_yaml. Error messages are asserted in full: "<file>:<line>:<col>: <path>: <message>".
#include "twosq/core/config.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "test_support.hpp"
#include "twosq/error.hpp"

namespace fs = std::filesystem;
using twosq::ConfigError;
using twosq::ConfigNode;
using twosq::core::apply_override;
using twosq::core::load_config;
using twosq::core::parse_yaml;
using twosq::core::parse_yaml_file;
using twosq::core::to_yaml;

namespace {

/// The node at a dotted path of map keys, or null.
const ConfigNode* at(const ConfigNode& root, const std::string& dotted) {
  const ConfigNode* node = &root;
  std::size_t start = 0;
  while (node) {
    const auto dot = dotted.find('.', start);
    node = node->find(dotted.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  return node;
}

template <class F>
std::string config_error(F&& f) {
  return twosq::test::error_text<ConfigError>(f);
}

class Config : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = twosq::test::scratch_dir("config"); }
  void TearDown() override { fs::remove_all(dir_); }

  /// Writes `text` to dir/name (creating folders) and returns the path.
  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    fs::create_directories(path.parent_path());
    std::ofstream(path) << text;
    return path;
  }

  fs::path dir_;
};

// ---- parse_yaml / parse_yaml_file ---------------------------------------------------------------------

TEST_F(Config, MalformedYamlNamesLineAndColumn) {
  const fs::path f = write("bad.yaml", "x: 1\na: b: c\n");
  EXPECT_EQ(config_error([&] { parse_yaml_file(f); }), f.string() + ":2:5: malformed YAML: illegal map value");
}

TEST(ConfigText, MalformedYamlNamesTheGivenFile) {
  EXPECT_EQ(config_error([] { parse_yaml("a: b: c\n", "<text>"); }), "<text>:1:5: malformed YAML: illegal map value");
}

TEST_F(Config, DuplicateKeyNamesBothLines) {
  const fs::path f = write("dup.yaml", "n:\n  x: 1\n  y: 2\n  x: 3\n");
  EXPECT_EQ(config_error([&] { parse_yaml_file(f); }),
            f.string() + ":4:3: n.x: duplicate key 'x' (first given at line 2)");
}

TEST_F(Config, EmptyFile) {
  const fs::path f = write("empty.yaml", "# only a comment\n");
  EXPECT_EQ(config_error([&] { parse_yaml_file(f); }), f.string() + ": config file is empty");
}

TEST_F(Config, MissingFile) {
  const fs::path f = dir_ / "missing.yaml";
  EXPECT_EQ(config_error([&] { parse_yaml_file(f); }), f.string() + ": config file not found");
  EXPECT_EQ(config_error([&] { load_config(f); }), f.string() + ": config file not found");
}

TEST_F(Config, DirectoryInsteadOfFile) {
  EXPECT_EQ(config_error([&] { parse_yaml_file(dir_); }), dir_.string() + ": is a directory, expected a YAML file");
}

TEST_F(Config, TopLevelListIsRejected) {
  const fs::path f = write("list.yaml", "- 1\n- 2\n");
  EXPECT_EQ(config_error([&] { parse_yaml_file(f); }),
            f.string() + ":1:1: expected a map at the top level, got a list");
}

TEST_F(Config, TopLevelScalarIsRejected) {
  const fs::path f = write("scalar.yaml", "hello\n");
  EXPECT_EQ(config_error([&] { parse_yaml_file(f); }),
            f.string() + ":1:1: expected a map at the top level, got 'hello'");
}

// ---- marks --------------------------------------------------------------------------------------------

TEST(ConfigText, MarksAreOneBasedLineAndColumnOfValuesAndKeys) {
  const ConfigNode root = parse_yaml("a: 1\nb:\n  c: hello\n  d: [x, y]\n  e:\n", "m.yaml");
  const ConfigNode* a = at(root, "a");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->mark.str(), "m.yaml:1:4");
  EXPECT_EQ(a->key_mark.str(), "m.yaml:1:1");
  const ConfigNode* c = at(root, "b.c");
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->mark.str(), "m.yaml:3:6");
  EXPECT_EQ(c->key_mark.str(), "m.yaml:3:3");
  EXPECT_EQ(c->path, "b.c");
  const ConfigNode* d = at(root, "b.d");
  ASSERT_NE(d, nullptr);
  ASSERT_EQ(d->items.size(), 2u);
  EXPECT_EQ(d->items[1].mark.str(), "m.yaml:4:10");
  EXPECT_EQ(d->items[1].path, "b.d[1]");
  // An empty value has no position of its own: it takes its key's.
  const ConfigNode* e = at(root, "b.e");
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->is_null());
  EXPECT_EQ(e->mark.str(), "m.yaml:5:3");
}

// ---- base: inheritance --------------------------------------------------------------------------------

TEST_F(Config, BaseChildOverridesScalarAndBaseKeyIsRemoved) {
  write("base.yaml", "run:\n  seed: 1\n");
  const ConfigNode root = load_config(write("child.yaml", "base: base.yaml\nrun:\n  seed: 5\n"));
  ASSERT_NE(at(root, "run.seed"), nullptr);
  EXPECT_EQ(at(root, "run.seed")->scalar, "5");
  EXPECT_EQ(root.find("base"), nullptr);
}

TEST_F(Config, BaseMapsMergeKeyByKey) {
  write("base.yaml", "nodes:\n  a:\n    stage: generator\n    plugin: mesh_file\n");
  const ConfigNode root =
      load_config(write("child.yaml", "base: base.yaml\nnodes:\n  a:\n    plugin: other\n  b:\n    stage: matcher\n"));
  ASSERT_NE(at(root, "nodes.a.stage"), nullptr);
  EXPECT_EQ(at(root, "nodes.a.stage")->scalar, "generator");
  EXPECT_EQ(at(root, "nodes.a.plugin")->scalar, "other");
  ASSERT_NE(at(root, "nodes.b.stage"), nullptr);
  EXPECT_EQ(at(root, "nodes.b.stage")->path, "nodes.b.stage");
  ASSERT_EQ(at(root, "nodes")->entries.size(), 2u);
  EXPECT_EQ(at(root, "nodes")->entries[0].first, "a");  // base order first, new child keys after
  EXPECT_EQ(at(root, "nodes")->entries[1].first, "b");
}

TEST_F(Config, BaseListsAreReplacedNotConcatenated) {
  write("base.yaml", "list: [1, 2, 3]\n");
  const ConfigNode root = load_config(write("child.yaml", "base: base.yaml\nlist: [9]\n"));
  ASSERT_NE(at(root, "list"), nullptr);
  ASSERT_EQ(at(root, "list")->items.size(), 1u);
  EXPECT_EQ(at(root, "list")->items[0].scalar, "9");
}

TEST_F(Config, BaseValuesKeepTheMarksOfTheFileTheyCameFrom) {
  const fs::path base = write("base.yaml", "run:\n  seed: 1\n  threads: 2\n");
  const fs::path child = write("child.yaml", "base: base.yaml\nrun:\n  seed: 5\n");
  const ConfigNode root = load_config(child);
  EXPECT_EQ(at(root, "run.threads")->mark.str(), base.string() + ":3:12");
  EXPECT_EQ(at(root, "run.seed")->mark.str(), child.string() + ":3:9");
}

TEST_F(Config, RelativeBaseIsResolvedAgainstTheIncludingFile) {
  write("common/root.yaml", "y: from_root\n");
  write("common/base.yaml", "base: root.yaml\nx: from_base\n");  // relative to common/, not to configs/
  const ConfigNode root = load_config(write("configs/child.yaml", "base: ../common/base.yaml\nz: from_child\n"));
  ASSERT_NE(at(root, "x"), nullptr);
  ASSERT_NE(at(root, "y"), nullptr);
  EXPECT_EQ(at(root, "x")->scalar, "from_base");
  EXPECT_EQ(at(root, "y")->scalar, "from_root");
  EXPECT_EQ(at(root, "z")->scalar, "from_child");
}

TEST_F(Config, BaseMissing) {
  const fs::path child = write("child.yaml", "base: nope.yaml\n");
  EXPECT_EQ(config_error([&] { load_config(child); }),
            child.string() + ":1:7: base: base config '" + (dir_ / "nope.yaml").string() + "' not found");
}

TEST_F(Config, BaseNotAPath) {
  const fs::path child = write("child.yaml", "base: [a.yaml]\n");
  EXPECT_EQ(config_error([&] { load_config(child); }),
            child.string() + ":1:7: base: expected the path of a base config file, got a list");
}

TEST_F(Config, BaseCycle) {
  const fs::path a = write("a.yaml", "base: b.yaml\nx: 1\n");
  const fs::path b = write("b.yaml", "base: a.yaml\n");
  EXPECT_EQ(config_error([&] { load_config(a); }),
            b.string() + ":1:7: base: base config cycle: " + a.string() + " -> " + b.string() + " -> " + a.string());
}

// ---- overrides ----------------------------------------------------------------------------------------

TEST(Override, SetsAScalar) {
  ConfigNode root = parse_yaml("a:\n  b: 1\n", "c.yaml");
  apply_override(root, "a.b=3");
  const ConfigNode* b = at(root, "a.b");
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->scalar, "3");
  EXPECT_EQ(b->path, "a.b");
  EXPECT_EQ(b->mark.str(), "<--set a.b=3>");  // command-line values have no line
}

TEST(Override, ValueIsYamlSoAListIsAList) {
  ConfigNode root = parse_yaml("a:\n  b: 1\n", "c.yaml");
  apply_override(root, "a.c=[1,2]");
  const ConfigNode* c = at(root, "a.c");
  ASSERT_NE(c, nullptr);
  ASSERT_TRUE(c->is_sequence());
  ASSERT_EQ(c->items.size(), 2u);
  EXPECT_EQ(c->items[0].scalar, "1");
  EXPECT_EQ(c->items[1].scalar, "2");
  EXPECT_EQ(c->items[1].path, "a.c[1]");
  EXPECT_EQ(at(root, "a.b")->scalar, "1");  // siblings untouched
}

TEST(Override, CreatesMissingIntermediateMaps) {
  ConfigNode root = parse_yaml("a: 1\n", "c.yaml");
  apply_override(root, "x.y.z=hello");
  ASSERT_NE(at(root, "x.y"), nullptr);
  EXPECT_TRUE(at(root, "x.y")->is_map());
  ASSERT_NE(at(root, "x.y.z"), nullptr);
  EXPECT_EQ(at(root, "x.y.z")->scalar, "hello");
  EXPECT_EQ(at(root, "x.y.z")->path, "x.y.z");
}

TEST(Override, ThroughAScalarIsAnError) {
  ConfigNode root = parse_yaml("a:\n  b: 1\n", "c.yaml");
  EXPECT_EQ(config_error([&] { apply_override(root, "a.b.c=2"); }),
            "<--set a.b.c=2>: a.b: cannot set 'a.b.c': 'a.b' is '1', not a map");
}

TEST(Override, WithoutEqualsIsAnError) {
  ConfigNode root = parse_yaml("a: 1\n", "c.yaml");
  EXPECT_EQ(config_error([&] { apply_override(root, "a.b"); }),
            "<--set a.b>: expected an override of the form key.path=value");
}

TEST(Override, EmptyKeyIsAnError) {
  ConfigNode root = parse_yaml("a: 1\n", "c.yaml");
  EXPECT_EQ(config_error([&] { apply_override(root, "a..b=1"); }), "<--set a..b=1>: a..b: empty key in override path");
}

TEST(Override, MalformedValueIsAnError) {
  ConfigNode root = parse_yaml("a: 1\n", "c.yaml");
  EXPECT_EQ(config_error([&] { apply_override(root, "a=[1,"); }),
            "<--set a=[1,>: a: malformed YAML value: end of sequence flow not found");
}

// ---- to_yaml ------------------------------------------------------------------------------------------

TEST(ToYaml, EmitsBlockMapsAndFlowLists) {
  const std::string text = "a: 1\nb: [1, 2]\nc:\n  d: ~\n  e: hello\n";
  EXPECT_EQ(to_yaml(parse_yaml(text, "t.yaml")), text);
}

TEST(ToYaml, ScalarsThatLookLikeSyntaxSurviveARoundTrip) {
  ConfigNode root;
  for (const char* s : {"a: b", "#c", "[x]", "", "~", "null", "- d"}) {
    ConfigNode v;
    v.kind = ConfigNode::Kind::scalar;
    v.scalar = s;
    std::string key = "k";
    key += std::to_string(root.entries.size());
    root.set(key, v);
  }
  const ConfigNode back = parse_yaml(to_yaml(root), "back.yaml");
  ASSERT_EQ(back.entries.size(), root.entries.size());
  for (std::size_t i = 0; i < root.entries.size(); ++i) {
    EXPECT_TRUE(back.entries[i].second.is_scalar()) << "'" << root.entries[i].second.scalar << "'";
    EXPECT_EQ(back.entries[i].second.scalar, root.entries[i].second.scalar);
  }
}

}  // namespace

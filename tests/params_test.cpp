// Golden tests of twosq::Params: conversions, defaults, every rejection message (in full), and the
// read-side checks (undeclared names, wrong getters). Params come from twosq::testing::make_params,
// whose params map has the YAML path "params" (so a value's path is "params.<key>").
#include "twosq/params.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "test_support.hpp"
#include "twosq/error.hpp"
#include "twosq/testing/harness.hpp"

using twosq::ConfigError;
using twosq::Params;
using twosq::ParamSpecs;
using twosq::testing::make_params;

namespace {

/// The declared parameters of an imaginary plugin type "demo".
ParamSpecs demo_specs() {
  ParamSpecs s;
  s.boolean("flag", false, "a switch");
  s.integer("count", 3, "how many").at_least(1).at_most(10);
  s.real("ratio", 0.5, "a fraction").greater_than(0).less_than(1);
  s.real("scale", 1.0, "a positive factor").at_least(0);
  s.string("label", "none", "a name");
  s.choice("mode", "fast", {"fast", "slow", "exact"}, "how to do it");
  s.path("file", "default.txt", "an input file");
  s.real_list("weights", {1.0, 2.0}, "per-axis weights").at_least(0);
  return s;
}

Params demo(const std::string& yaml, const std::string& file = "<test>") {
  return make_params(demo_specs(), yaml, "demo", file);
}

template <class F>
std::string config_error(F&& f) {
  return twosq::test::error_text<ConfigError>(f);
}

// ---- conversions and defaults -------------------------------------------------------------------------

TEST(Params, ConvertsEveryType) {
  const Params p = demo(
      "flag: true\ncount: 7\nratio: 0.25\nscale: 2\nlabel: hello\nmode: slow\nfile: /data/in.off\n"
      "weights: [0.5, 3]\n");
  EXPECT_EQ(p.get_bool("flag"), true);
  EXPECT_EQ(p.get_int("count"), 7);
  EXPECT_EQ(p.get_real("ratio"), 0.25);
  EXPECT_EQ(p.get_real("scale"), 2.0);  // an integer literal is a valid float
  EXPECT_EQ(p.get_string("label"), "hello");
  EXPECT_EQ(p.get_string("mode"), "slow");  // choices are read as strings
  EXPECT_EQ(p.get_path("file"), "/data/in.off");
  EXPECT_EQ(p.get_real_list("weights"), (std::vector<double>{0.5, 3.0}));
}

TEST(Params, DefaultsApplyWhenNotGiven) {
  const Params p = demo("{}");
  EXPECT_EQ(p.get_bool("flag"), false);
  EXPECT_EQ(p.get_int("count"), 3);
  EXPECT_EQ(p.get_real("ratio"), 0.5);
  EXPECT_EQ(p.get_string("label"), "none");
  EXPECT_EQ(p.get_string("mode"), "fast");
  EXPECT_EQ(p.get_real_list("weights"), (std::vector<double>{1.0, 2.0}));
}

TEST(Params, NoParamsNodeMeansAllDefaults) {
  const Params p(demo_specs(), nullptr, "nodes.x.params", "demo");
  EXPECT_EQ(p.get_int("count"), 3);
  EXPECT_FALSE(p.is_set("count"));
}

TEST(Params, IsSetOnlyForGivenValues) {
  const Params p = demo("count: 3\n");  // equal to the default, but given
  EXPECT_TRUE(p.is_set("count"));
  EXPECT_FALSE(p.is_set("ratio"));
  EXPECT_FALSE(p.is_set("no_such_parameter"));
}

TEST(Params, ValuesListsEveryParameterInDeclarationOrder) {
  const auto values = demo("count: 9\n").values();
  ASSERT_EQ(values.size(), 8u);
  EXPECT_EQ(values[0].first, "flag");
  EXPECT_EQ(values[1].first, "count");
  EXPECT_EQ(twosq::format_value(values[1].second), "9");
  EXPECT_EQ(twosq::format_value(values[7].second), "[1, 2]");
}

// ---- paths --------------------------------------------------------------------------------------------

TEST(Params, RelativePathIsResolvedAgainstTheConfigFilesDirectory) {
  EXPECT_EQ(demo("file: meshes/../data/in.off\n", "/work/configs/graph.yaml").get_path("file"),
            "/work/configs/data/in.off");
}

TEST(Params, AbsolutePathIsKept) {
  EXPECT_EQ(demo("file: /abs/in.off\n", "/work/configs/graph.yaml").get_path("file"), "/abs/in.off");
}

TEST(Params, CommandLinePathIsResolvedAgainstTheWorkingDirectory) {
  EXPECT_EQ(demo("file: data/in.off\n", "<--set nodes.x.params.file=data/in.off>").get_path("file"),
            std::filesystem::absolute("data/in.off"));
}

TEST(Params, EmptyPathMeansNoFile) {
  const Params p = demo("file: ''\n", "/work/configs/graph.yaml");
  EXPECT_EQ(p.get_path("file"), "");
  EXPECT_TRUE(p.is_set("file"));
}

// ---- wrong types --------------------------------------------------------------------------------------

TEST(Params, WrongTypeBoolean) {
  EXPECT_EQ(config_error([] { demo("flag: yes\n"); }),
            "<test>:1:7: params.flag: expected a boolean (true or false), got 'yes'");
}

TEST(Params, WrongTypeInteger) {
  EXPECT_EQ(config_error([] { demo("count: 2.5\n"); }), "<test>:1:8: params.count: expected an integer, got '2.5'");
}

TEST(Params, WrongTypeNumberGivenAMap) {
  EXPECT_EQ(config_error([] { demo("ratio: {a: 1}\n"); }), "<test>:1:8: params.ratio: expected a number, got a map");
}

TEST(Params, NonFiniteNumberIsRejected) {
  EXPECT_EQ(config_error([] { demo("scale: nan\n"); }), "<test>:1:8: params.scale: expected a number, got 'nan'");
}

TEST(Params, WrongTypeStringGivenAList) {
  EXPECT_EQ(config_error([] { demo("label: [a]\n"); }), "<test>:1:8: params.label: expected a string, got a list");
}

TEST(Params, WrongTypeListGivenAScalar) {
  EXPECT_EQ(config_error([] { demo("weights: 3\n"); }),
            "<test>:1:10: params.weights: expected a list of numbers, got '3'");
}

TEST(Params, ListElementNotANumber) {
  EXPECT_EQ(config_error([] { demo("weights: [1, x]\n"); }),
            "<test>:1:14: params.weights[1]: expected a number, got 'x'");
}

TEST(Params, ParamsThatAreNotAMap) {
  EXPECT_EQ(config_error([] { demo("[1, 2]\n"); }), "<test>:1:1: params: expected a map of parameters, got a list");
}

// ---- ranges -------------------------------------------------------------------------------------------

TEST(Params, InclusiveRangeAboveMaximum) {
  EXPECT_EQ(config_error([] { demo("count: 11\n"); }),
            "<test>:1:8: params.count: count = 11 violates the constraint 1 <= count <= 10");
}

TEST(Params, InclusiveRangeBelowMinimum) {
  EXPECT_EQ(config_error([] { demo("count: 0\n"); }),
            "<test>:1:8: params.count: count = 0 violates the constraint 1 <= count <= 10");
}

TEST(Params, InclusiveBoundsThemselvesAreAccepted) {
  EXPECT_EQ(demo("count: 1\n").get_int("count"), 1);
  EXPECT_EQ(demo("count: 10\n").get_int("count"), 10);
}

TEST(Params, ExclusiveLowerBoundRejectsTheBound) {
  EXPECT_EQ(config_error([] { demo("ratio: 0\n"); }),
            "<test>:1:8: params.ratio: ratio = 0 violates the constraint 0 < ratio < 1");
}

TEST(Params, ExclusiveUpperBoundRejectsTheBound) {
  EXPECT_EQ(config_error([] { demo("ratio: 1\n"); }),
            "<test>:1:8: params.ratio: ratio = 1 violates the constraint 0 < ratio < 1");
}

TEST(Params, LowerBoundOnly) {
  EXPECT_EQ(config_error([] { demo("scale: -0.5\n"); }),
            "<test>:1:8: params.scale: scale = -0.5 violates the constraint scale >= 0");
}

TEST(Params, ListElementOutOfRange) {
  EXPECT_EQ(config_error([] { demo("weights: [1, -2]\n"); }),
            "<test>:1:14: params.weights[1]: weights element -2 violates the constraint weights >= 0");
}

// ---- choices, unknown and missing keys ----------------------------------------------------------------

TEST(Params, ChoiceWithSuggestion) {
  EXPECT_EQ(config_error([] { demo("mode: fsat\n"); }),
            "<test>:1:7: params.mode: 'fsat' is not one of: fast, slow, exact; did you mean 'fast'?");
}

TEST(Params, ChoiceWithoutSuggestionWhenNothingIsClose) {
  EXPECT_EQ(config_error([] { demo("mode: quadratic\n"); }),
            "<test>:1:7: params.mode: 'quadratic' is not one of: fast, slow, exact");
}

TEST(Params, UnknownKeyWithSuggestionAndAcceptedList) {
  EXPECT_EQ(
      config_error([] { demo("flag: true\ncoutn: 4\n"); }),
      "<test>:2:1: params.coutn: unknown parameter 'coutn' of demo (accepted: flag, count, ratio, scale, label, mode, "
      "file, weights); did you mean 'count'?");
}

TEST(Params, UnknownKeyOfATypeWithoutParameters) {
  EXPECT_EQ(config_error([] { make_params(ParamSpecs{}, "k: 1\n", "bare"); }),
            "<test>:1:1: params.k: unknown parameter 'k' of bare (it takes no parameters)");
}

TEST(Params, RequiredParameterMissing) {
  ParamSpecs specs;
  specs.path("input", "the mesh to read");
  specs.integer("k", 1, "neighbours");
  EXPECT_EQ(config_error([&] { make_params(specs, "k: 2\n", "reader"); }),
            "<test>:1:1: params: missing required parameter 'input' of reader (path: the mesh to read)");
}

TEST(Params, RequiredParameterMissingWithoutAParamsMap) {
  ParamSpecs specs;
  specs.real("radius", 1.0, "radius").required();
  EXPECT_EQ(config_error([&] { Params(specs, nullptr, "nodes.x.params", "reader"); }),
            "nodes.x.params: missing required parameter 'radius' of reader (float: radius)");
}

// ---- error() and the read side ------------------------------------------------------------------------

TEST(Params, ErrorPointsAtAGivenParameter) {
  const Params p = demo("flag: true\ncount: 4\n");
  EXPECT_EQ(std::string(p.error("count", "must be even").what()), "<test>:2:8: params.count: must be even");
}

TEST(Params, ErrorPointsAtTheParamsMapForADefault) {
  const Params p = demo("flag: true\n");
  EXPECT_EQ(std::string(p.error("count", "must be even").what()), "<test>:1:1: params: must be even");
}

TEST(Params, ReadingAnUndeclaredParameter) {
  const Params p = demo("flag: true\n");
  EXPECT_EQ(config_error([&] { p.get_int("nope"); }), "<test>:1:1: params: demo read undeclared parameter 'nope'");
}

TEST(Params, ReadingWithTheWrongGetter) {
  const Params p = demo("flag: true\n");
  EXPECT_EQ(config_error([&] { p.get_real("count"); }),
            "<test>:1:1: params: demo read parameter 'count' as float but declared it as int");
}

TEST(Params, ReadingAPathAsAString) {
  const Params p = demo("flag: true\n");
  EXPECT_EQ(config_error([&] { p.get_string("file"); }),
            "<test>:1:1: params: demo read parameter 'file' as string but declared it as path");
}

// ---- specs ----------------------------------------------------------------------------------------------

TEST(ParamSpecsTest, ConstraintTexts) {
  const ParamSpecs s = demo_specs();
  EXPECT_EQ(s.find("count")->constraint(), "1 <= count <= 10");
  EXPECT_EQ(s.find("ratio")->constraint(), "0 < ratio < 1");
  EXPECT_EQ(s.find("scale")->constraint(), "scale >= 0");
  EXPECT_EQ(s.find("mode")->constraint(), "one of: fast, slow, exact");
  EXPECT_EQ(s.find("label")->constraint(), "");
}

TEST(ParamSpecsTest, DeclaringANameTwiceIsAnError) {
  ParamSpecs s;
  s.integer("k", 1, "k");
  try {
    s.real("k", 1.0, "again");
    FAIL() << "no error";
  } catch (const twosq::Error& e) {
    EXPECT_EQ(std::string(e.what()), "parameter 'k' declared twice");
  }
}

}  // namespace

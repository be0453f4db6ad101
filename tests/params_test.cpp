// Golden tests of parameters: options structs declared once per parameter (twosq/options.hpp), the Params
// they are validated into, conversions, defaults, every rejection message (in full), and the declaration-side
// checks. Params come from twosq::testing::make_params, whose params map has the YAML path "params" (so a
// value's path is "params.<key>").
#include "twosq/params.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "test_support.hpp"
#include "twosq/error.hpp"
#include "twosq/options.hpp"
#include "twosq/testing/harness.hpp"

using twosq::BoundOptions;
using twosq::ConfigError;
using twosq::OptionSpecs;
using twosq::Params;
using twosq::ParamSpecs;
using twosq::testing::make_params;

namespace demo {

TWOSQ_ENUM(Mode, fast, slow, exact);
TWOSQ_ENUM(Keyword, auto_, manual);

/// The options of an imaginary plugin type "demo".
struct Options {
  bool flag = false;
  int count = 3;
  double ratio = 0.5;
  double scale = 1.0;
  std::string label = "none";
  Mode mode = Mode::fast;
  std::filesystem::path file = "default.txt";
  std::vector<double> weights = {1.0, 2.0};
};

void declare(OptionSpecs<Options>& s) {
  s.boolean("flag", &Options::flag, "a switch");
  s.integer("count", &Options::count, "how many").at_least(1).at_most(10);
  s.real("ratio", &Options::ratio, "a fraction").greater_than(0).less_than(1);
  s.real("scale", &Options::scale, "a positive factor").at_least(0).renamed_from("scale_factor");
  s.string("label", &Options::label, "a name");
  s.choice("mode", &Options::mode, "how to do it");
  s.path("file", &Options::file, "an input file");
  s.real_list("weights", &Options::weights, "per-axis weights").at_least(0);
}

}  // namespace demo

namespace {

const BoundOptions<demo::Options>& bound() {
  static const BoundOptions<demo::Options> b(demo::declare);
  return b;
}

Params demo_params(const std::string& yaml, const std::string& file = "<test>") {
  return make_params(bound().specs(), yaml, "demo", file);
}
demo::Options demo_options(const std::string& yaml, const std::string& file = "<test>") {
  return bound().read(demo_params(yaml, file));
}

template <class F>
std::string config_error(F&& f) {
  return twosq::test::error_text<ConfigError>(f);
}

// ---- conversions and defaults -------------------------------------------------------------------------

TEST(Options, ConvertsEveryType) {
  const demo::Options o = demo_options(
      "flag: true\ncount: 7\nratio: 0.25\nscale: 2\nlabel: hello\nmode: slow\nfile: /data/in.off\n"
      "weights: [0.5, 3]\n");
  EXPECT_EQ(o.flag, true);
  EXPECT_EQ(o.count, 7);
  EXPECT_EQ(o.ratio, 0.25);
  EXPECT_EQ(o.scale, 2.0);  // an integer literal is a valid float
  EXPECT_EQ(o.label, "hello");
  EXPECT_EQ(o.mode, demo::Mode::slow);
  EXPECT_EQ(o.file, "/data/in.off");
  EXPECT_EQ(o.weights, (std::vector<double>{0.5, 3.0}));
}

TEST(Options, DefaultsComeFromTheStruct) {
  const demo::Options o = demo_options("{}");
  const demo::Options d;
  EXPECT_EQ(o.flag, d.flag);
  EXPECT_EQ(o.count, d.count);
  EXPECT_EQ(o.ratio, d.ratio);
  EXPECT_EQ(o.label, d.label);
  EXPECT_EQ(o.mode, d.mode);
  EXPECT_EQ(o.weights, d.weights);
  // ... and are what the specs declare (what `twosq plugins` prints).
  EXPECT_EQ(twosq::format_value(*bound().specs().find("count")->default_value), "3");
  EXPECT_EQ(twosq::format_value(*bound().specs().find("mode")->default_value), "fast");
  EXPECT_EQ(bound().specs().find("mode")->choices, (std::vector<std::string>{"fast", "slow", "exact"}));
}

TEST(Options, NoParamsNodeMeansAllDefaults) {
  const Params p(bound().specs(), nullptr, "nodes.x.params", "demo");
  EXPECT_EQ(bound().read(p).count, 3);
  EXPECT_FALSE(p.is_set("count"));
}

TEST(Options, IsSetOnlyForGivenValues) {
  const Params p = demo_params("count: 3\n");  // equal to the default, but given
  EXPECT_TRUE(p.is_set("count"));
  EXPECT_FALSE(p.is_set("ratio"));
  EXPECT_FALSE(p.is_set("no_such_parameter"));
}

TEST(Options, ValuesListsEveryParameterInDeclarationOrder) {
  const auto values = demo_params("count: 9\n").values();
  ASSERT_EQ(values.size(), 8u);
  EXPECT_EQ(values[0].first, "flag");
  EXPECT_EQ(values[1].first, "count");
  EXPECT_EQ(twosq::format_value(values[1].second), "9");
  EXPECT_EQ(twosq::format_value(values[7].second), "[1, 2]");
}

TEST(Options, ATrailingUnderscoreIsDroppedFromAnEnumName) {
  EXPECT_EQ(twosq::enum_names<demo::Keyword>(), (std::vector<std::string>{"auto", "manual"}));
  EXPECT_EQ(twosq::to_string(demo::Keyword::auto_), "auto");
  EXPECT_EQ(twosq::enum_from_string<demo::Keyword>("auto"), demo::Keyword::auto_);
  EXPECT_EQ(twosq::enum_from_string<demo::Keyword>("auto_"), std::nullopt);
}

// ---- groups -------------------------------------------------------------------------------------------

struct Inner {
  double threshold = 0.05;
  demo::Mode mode = demo::Mode::exact;
};
struct Outer {
  int k = 2;
  Inner first;
  Inner second{.threshold = 0.5};  // a group's defaults are those of the outer struct's member
};

TEST(Options, GroupsAreKeysOfTheSameNodeWithTheOuterDefaults) {
  const BoundOptions<Outer> b([](OptionSpecs<Outer>& s) {
    s.integer("k", &Outer::k, "k");
    s.group(&Outer::first).real("first_threshold", &Inner::threshold, "first");
    OptionSpecs<Inner> second = s.group(&Outer::second);
    second.real("second_threshold", &Inner::threshold, "second");
    second.choice("second_mode", &Inner::mode, "second mode");
  });
  EXPECT_EQ(twosq::format_value(*b.specs().find("second_threshold")->default_value), "0.5");
  const Outer o = b.read(make_params(b.specs(), "{first_threshold: 0.1, second_mode: slow}", "outer"));
  EXPECT_EQ(o.k, 2);
  EXPECT_EQ(o.first.threshold, 0.1);
  EXPECT_EQ(o.second.threshold, 0.5);
  EXPECT_EQ(o.second.mode, demo::Mode::slow);
  EXPECT_EQ(o.first.mode, demo::Mode::exact);  // not declared: the struct's default
}

// ---- paths --------------------------------------------------------------------------------------------

TEST(Options, RelativePathIsResolvedAgainstTheConfigFilesDirectory) {
  EXPECT_EQ(demo_options("file: meshes/../data/in.off\n", "/work/configs/graph.yaml").file,
            "/work/configs/data/in.off");
}

TEST(Options, AbsolutePathIsKept) {
  EXPECT_EQ(demo_options("file: /abs/in.off\n", "/work/configs/graph.yaml").file, "/abs/in.off");
}

TEST(Options, CommandLinePathIsResolvedAgainstTheWorkingDirectory) {
  EXPECT_EQ(demo_options("file: data/in.off\n", "<--set nodes.x.params.file=data/in.off>").file,
            std::filesystem::absolute("data/in.off"));
}

TEST(Options, EmptyPathMeansNoFile) {
  const Params p = demo_params("file: ''\n", "/work/configs/graph.yaml");
  EXPECT_EQ(bound().read(p).file, "");
  EXPECT_TRUE(p.is_set("file"));
}

// ---- wrong types --------------------------------------------------------------------------------------

TEST(Options, WrongTypeBoolean) {
  EXPECT_EQ(config_error([] { demo_params("flag: yes\n"); }),
            "<test>:1:7: params.flag: expected a boolean (true or false), got 'yes'");
}

TEST(Options, WrongTypeInteger) {
  EXPECT_EQ(config_error([] { demo_params("count: 2.5\n"); }),
            "<test>:1:8: params.count: expected an integer, got '2.5'");
}

TEST(Options, WrongTypeNumberGivenAMap) {
  EXPECT_EQ(config_error([] { demo_params("ratio: {a: 1}\n"); }),
            "<test>:1:8: params.ratio: expected a number, got a map");
}

TEST(Options, NonFiniteNumberIsRejected) {
  EXPECT_EQ(config_error([] { demo_params("scale: nan\n"); }),
            "<test>:1:8: params.scale: expected a number, got 'nan'");
}

TEST(Options, WrongTypeStringGivenAList) {
  EXPECT_EQ(config_error([] { demo_params("label: [a]\n"); }),
            "<test>:1:8: params.label: expected a string, got a list");
}

TEST(Options, WrongTypeListGivenAScalar) {
  EXPECT_EQ(config_error([] { demo_params("weights: 3\n"); }),
            "<test>:1:10: params.weights: expected a list of numbers, got '3'");
}

TEST(Options, ListElementNotANumber) {
  EXPECT_EQ(config_error([] { demo_params("weights: [1, x]\n"); }),
            "<test>:1:14: params.weights[1]: expected a number, got 'x'");
}

TEST(Options, ParamsThatAreNotAMap) {
  EXPECT_EQ(config_error([] { demo_params("[1, 2]\n"); }),
            "<test>:1:1: params: expected a map of parameters, got a list");
}

// ---- ranges -------------------------------------------------------------------------------------------

TEST(Options, InclusiveRangeAboveMaximum) {
  EXPECT_EQ(config_error([] { demo_params("count: 11\n"); }),
            "<test>:1:8: params.count: count = 11 violates the constraint 1 <= count <= 10");
}

TEST(Options, InclusiveRangeBelowMinimum) {
  EXPECT_EQ(config_error([] { demo_params("count: 0\n"); }),
            "<test>:1:8: params.count: count = 0 violates the constraint 1 <= count <= 10");
}

TEST(Options, InclusiveBoundsThemselvesAreAccepted) {
  EXPECT_EQ(demo_options("count: 1\n").count, 1);
  EXPECT_EQ(demo_options("count: 10\n").count, 10);
}

TEST(Options, ExclusiveLowerBoundRejectsTheBound) {
  EXPECT_EQ(config_error([] { demo_params("ratio: 0\n"); }),
            "<test>:1:8: params.ratio: ratio = 0 violates the constraint 0 < ratio < 1");
}

TEST(Options, ExclusiveUpperBoundRejectsTheBound) {
  EXPECT_EQ(config_error([] { demo_params("ratio: 1\n"); }),
            "<test>:1:8: params.ratio: ratio = 1 violates the constraint 0 < ratio < 1");
}

TEST(Options, LowerBoundOnly) {
  EXPECT_EQ(config_error([] { demo_params("scale: -0.5\n"); }),
            "<test>:1:8: params.scale: scale = -0.5 violates the constraint scale >= 0");
}

TEST(Options, ListElementOutOfRange) {
  EXPECT_EQ(config_error([] { demo_params("weights: [1, -2]\n"); }),
            "<test>:1:14: params.weights[1]: weights element -2 violates the constraint weights >= 0");
}

struct Sized {
  int threads = 0;
  std::int64_t big = 0;
  std::uint64_t seed = 0;
  std::vector<double> range = {0.1, 1};
};
const BoundOptions<Sized>& sized() {
  static const BoundOptions<Sized> b([](OptionSpecs<Sized>& s) {
    s.integer("threads", &Sized::threads, "threads").at_least(0);
    s.integer("big", &Sized::big, "a 64-bit count");
    s.integer("seed", &Sized::seed, "a seed");
    s.real_list("range", &Sized::range, "first and last").size(2).greater_than(0);
  });
  return b;
}
Sized sized_options(const std::string& yaml) { return sized().read(make_params(sized().specs(), yaml, "sized")); }

TEST(Options, AnIntegerBeyondItsTypeIsRejectedNotWrapped) {
  EXPECT_EQ(config_error([] { sized_options("threads: 100000000000\n"); }),
            "<test>:1:10: params.threads: threads = 100000000000 is outside the range of its integer type "
            "(-2147483648 to 2147483647)");
  EXPECT_EQ(config_error([] { sized_options("threads: 4294967295\n"); }),
            "<test>:1:10: params.threads: threads = 4294967295 is outside the range of its integer type "
            "(-2147483648 to 2147483647)");
  EXPECT_EQ(sized_options("threads: 2147483647\n").threads, 2147483647);
  EXPECT_EQ(config_error([] { sized_options("big: 99999999999999999999\n"); }),
            "<test>:1:6: params.big: big = 99999999999999999999 is outside the range of its integer type "
            "(-9223372036854775808 to 9223372036854775807)");
  EXPECT_EQ(config_error([] { sized_options("seed: -1\n"); }),
            "<test>:1:7: params.seed: seed = -1 is outside the range of its integer type (0 to 9223372036854775807)");
  EXPECT_EQ(sized_options("big: -9223372036854775808\n").big, INT64_MIN);
}

TEST(Options, AListOfFixedLength) {
  EXPECT_EQ(sized_options("range: [0.2, 3]\n").range, (std::vector<double>{0.2, 3}));
  EXPECT_EQ(config_error([] { sized_options("range: [1, 2, 3]\n"); }),
            "<test>:1:8: params.range: expected a list of 2 numbers, got 3");
  EXPECT_EQ(sized().specs().find("range")->constraint(), "2 values, range > 0");
}

struct WithPaths {
  std::vector<std::filesystem::path> truth;
  std::vector<std::filesystem::path> pair = {"a.off", "b.off"};
};
const BoundOptions<WithPaths>& with_paths() {
  static const BoundOptions<WithPaths> b([](OptionSpecs<WithPaths>& s) {
    s.path_list("truth", &WithPaths::truth, "ground-truth files");
    s.path_list("pair", &WithPaths::pair, "two files").size(2);
  });
  return b;
}
WithPaths paths_options(const std::string& yaml, const std::string& file = "<test>") {
  return with_paths().read(make_params(with_paths().specs(), yaml, "paths", file));
}

TEST(Options, APathListResolvesEachPathLikeAPath) {
  const WithPaths o = paths_options("truth: [meshes/../a.off, /abs/b.off]\n", "/work/configs/graph.yaml");
  EXPECT_EQ(o.truth, (std::vector<std::filesystem::path>{"/work/configs/a.off", "/abs/b.off"}));
  EXPECT_EQ(paths_options("{}").pair, (std::vector<std::filesystem::path>{"a.off", "b.off"}));  // the default as given
  EXPECT_EQ(twosq::format_value(*with_paths().specs().find("pair")->default_value), "[a.off, b.off]");
  EXPECT_EQ(to_string(with_paths().specs().find("truth")->type), "path list");
}

TEST(Options, APathListRejectsNonPathsAndTheWrongLength) {
  EXPECT_EQ(config_error([] { paths_options("truth: a.off\n"); }),
            "<test>:1:8: params.truth: expected a list of paths, got 'a.off'");
  EXPECT_EQ(config_error([] { paths_options("truth: [a.off, [b.off]]\n"); }),
            "<test>:1:16: params.truth[1]: expected a path, got a list");
  EXPECT_EQ(config_error([] { paths_options("truth: [a.off, '']\n"); }),
            "<test>:1:16: params.truth[1]: expected a path, got ''");
  EXPECT_EQ(config_error([] { paths_options("pair: [a.off]\n"); }),
            "<test>:1:7: params.pair: expected a list of 2 paths, got 1");
}

// ---- choices, unknown and missing keys ----------------------------------------------------------------

TEST(Options, ChoiceWithSuggestion) {
  EXPECT_EQ(config_error([] { demo_params("mode: fsat\n"); }),
            "<test>:1:7: params.mode: 'fsat' is not one of: fast, slow, exact; did you mean 'fast'?");
}

TEST(Options, ChoiceWithoutSuggestionWhenNothingIsClose) {
  EXPECT_EQ(config_error([] { demo_params("mode: quadratic\n"); }),
            "<test>:1:7: params.mode: 'quadratic' is not one of: fast, slow, exact");
}

TEST(Options, UnknownKeyWithSuggestionAndAcceptedList) {
  EXPECT_EQ(
      config_error([] { demo_params("flag: true\ncoutn: 4\n"); }),
      "<test>:2:1: params.coutn: unknown parameter 'coutn' of demo (accepted: flag, count, ratio, scale, label, mode, "
      "file, weights); did you mean 'count'?");
}

TEST(Options, UnknownKeyOfATypeWithoutParameters) {
  EXPECT_EQ(config_error([] { make_params(ParamSpecs{}, "k: 1\n", "bare"); }),
            "<test>:1:1: params.k: unknown parameter 'k' of bare (it takes no parameters)");
}

struct Reader {
  std::filesystem::path input;
  int k = 1;
  double radius = 1;
};

TEST(Options, RequiredParameterMissing) {
  const BoundOptions<Reader> b([](OptionSpecs<Reader>& s) {
    s.path("input", &Reader::input, "the mesh to read").required();
    s.integer("k", &Reader::k, "neighbours");
  });
  EXPECT_EQ(config_error([&] { make_params(b.specs(), "k: 2\n", "reader"); }),
            "<test>:1:1: params: missing required parameter 'input' of reader (path: the mesh to read)");
}

TEST(Options, RequiredParameterMissingWithoutAParamsMap) {
  const BoundOptions<Reader> b(
      [](OptionSpecs<Reader>& s) { s.real("radius", &Reader::radius, "radius").greater_than(0).required(); });
  EXPECT_EQ(config_error([&] { Params(b.specs(), nullptr, "nodes.x.params", "reader"); }),
            "nodes.x.params: missing required parameter 'radius' of reader (float: radius)");
}

// ---- error() and the read side ------------------------------------------------------------------------

TEST(Options, ErrorPointsAtAGivenParameter) {
  const Params p = demo_params("flag: true\ncount: 4\n");
  EXPECT_EQ(std::string(p.error("count", "must be even").what()), "<test>:2:8: params.count: must be even");
}

TEST(Options, ErrorPointsAtTheParamsMapForADefault) {
  const Params p = demo_params("flag: true\n");
  EXPECT_EQ(std::string(p.error("count", "must be even").what()), "<test>:1:1: params: must be even");
}

TEST(Options, ReadingAnUndeclaredParameter) {
  const Params p = demo_params("flag: true\n");
  EXPECT_EQ(twosq::test::error_text([&] { p.value("nope"); }), "demo: no parameter 'nope' is declared");
}

// ---- declarations -------------------------------------------------------------------------------------

TEST(Options, ConstraintTexts) {
  const ParamSpecs& s = bound().specs();
  EXPECT_EQ(s.find("count")->constraint(), "1 <= count <= 10");
  EXPECT_EQ(s.find("ratio")->constraint(), "0 < ratio < 1");
  EXPECT_EQ(s.find("scale")->constraint(), "scale >= 0");
  EXPECT_EQ(s.find("mode")->constraint(), "one of: fast, slow, exact");
  EXPECT_EQ(s.find("label")->constraint(), "");
}

TEST(Options, DeclaringANameTwiceIsAnError) {
  EXPECT_EQ(twosq::test::error_text([] {
              BoundOptions<Reader> b([](OptionSpecs<Reader>& s) {
                s.integer("k", &Reader::k, "k");
                s.real("k", &Reader::radius, "again");
              });
            }),
            "parameter 'k' declared twice");
}

TEST(Options, AFormerNameStillWorksForOneReleaseWithAWarningNamingTheNewOne) {
  const Params p = demo_params("scale_factor: 2\n");
  EXPECT_EQ(bound().read(p).scale, 2.0);
  EXPECT_TRUE(p.is_set("scale"));
  EXPECT_EQ(p.warnings(), std::vector<std::string>{"<test>:1:1: params.scale_factor: 'scale_factor' is now called "
                                                   "'scale' (the old name works in this release only)"});
  EXPECT_EQ(demo_params("scale: 2\n").warnings(), std::vector<std::string>{});
  EXPECT_EQ(config_error([] { demo_params("scale_factor: 2\nscale: 3\n"); }),
            "<test>:1:1: params.scale_factor: 'scale_factor' is the former name of 'scale', which is given too: keep "
            "'scale' only");
  // A bad value under the former name is reported at it, under the new name.
  EXPECT_EQ(config_error([] { demo_params("scale_factor: -1\n"); }),
            "<test>:1:15: params.scale: scale = -1 violates the constraint scale >= 0");
  EXPECT_EQ(bound().specs().find("scale")->renamed_from, std::vector<std::string>{"scale_factor"});
}

TEST(Options, AFormerNameThatIsDeclaredIsAnErrorOfTheDeclaration) {
  EXPECT_EQ(twosq::test::error_text([] {
              BoundOptions<Reader> b([](OptionSpecs<Reader>& s) {
                s.integer("k", &Reader::k, "k");
                s.real("radius", &Reader::radius, "r").renamed_from("k");
              });
            }),
            "parameter 'radius': its former name 'k' is declared already");
  EXPECT_EQ(twosq::test::error_text([] {
              BoundOptions<Reader> b([](OptionSpecs<Reader>& s) {
                s.real("radius", &Reader::radius, "r").renamed_from("k");
                s.integer("k", &Reader::k, "k");
              });
            }),
            "parameter 'k' is the former name of another");
}

TEST(Options, ABoundTheDefaultViolatesIsAnErrorOfTheDeclaration) {
  EXPECT_EQ(twosq::test::error_text([] {
              BoundOptions<Reader> b([](OptionSpecs<Reader>& s) { s.integer("k", &Reader::k, "k").at_least(2); });
            }),
            "the default 1 of parameter 'k' violates its constraint k >= 2");
}

TEST(Options, ABuilderStaysValidWhileMoreParametersAreDeclared) {
  const BoundOptions<demo::Options> b([](OptionSpecs<demo::Options>& s) {
    auto count = s.integer("count", &demo::Options::count, "how many");
    for (const char* name : {"a", "b", "c", "d", "e", "f", "g", "h"}) s.real(name, &demo::Options::ratio, "filler");
    count.at_most(5);  // the specs have grown (and moved) since `count` was returned
  });
  EXPECT_EQ(b.specs().find("count")->constraint(), "count <= 5");
}

}  // namespace

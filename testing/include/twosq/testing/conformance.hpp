// The conformance suite every plugin's tests instantiate. Include this header in exactly ONE test file
// of a test executable, then:
//
//   TWOSQ_CONFORMANCE(MeshFile, twosq::testing::ConformanceCase{
//       .type = "mesh_file", .params = "{path: /tmp/x.ply}",
//       .bad_params = {{"{centre: middle}", "'middle' is not one of: none, bounding_box, area_centroid"}}});
//
// It checks: an unknown parameter and every listed bad parameter set are rejected with a ConfigError
// whose message contains the expected text; degenerate input (empty mesh, NaN vertex, zero faces,
// mismatched features, no correspondences, a metric's missing inputs) is rejected with an InputError; two runs with the
// same seed give identical output; no output is NaN.
#pragma once
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/testing/harness.hpp"

namespace twosq::testing {

struct BadParams {
  std::string yaml;      ///< params map
  std::string expected;  ///< text the ConfigError message must contain
};

struct ConformanceCase {
  std::string type;           ///< registered plugin type name
  std::string params = "{}";  ///< YAML params under which the stage runs on the fixtures
  std::vector<BadParams> bad_params = {};
  /// Fixtures (defaults: a 162-vertex icosphere and a stretched, rotated, shifted copy of it).
  std::function<Mesh()> source = [] { return icosphere(2); };
  std::function<Mesh()> target = [] {
    return transformed(icosphere(2),
                       Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                           Eigen::Vector3d(1.2, 1.0, 0.9).asDiagonal(),
                       Eigen::Vector3d(0.1, 0.0, -0.05));
  };
};

/// gtest prints a case by its type name (instead of its bytes).
inline void PrintTo(const ConformanceCase& c, std::ostream* os) { *os << c.type; }

inline std::string conformance_name(const ::testing::TestParamInfo<ConformanceCase>& info) { return info.param.type; }

class StageConformance : public ::testing::TestWithParam<ConformanceCase> {
 protected:
  std::unique_ptr<Stage> make() const { return create_stage(GetParam().type, GetParam().params); }

  static Features coordinate_features(const Mesh& m, int extra_columns = 0) {
    Features f;
    f.descriptor = "conformance_coordinates";
    f.values = FeatureMatrix::Ones(m.num_vertices(), 3 + extra_columns);
    f.values.leftCols(3) = m.vertices.cast<float>();
    return f;
  }

  std::filesystem::path scratch_dir(const std::string& tag) const {
    const auto dir = std::filesystem::temp_directory_path() /
                     ("twosq_conformance_" + GetParam().type + "_" + tag + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
  }

  /// Runs the stage once on the fixtures and returns every output number, flattened.
  std::vector<double> run_once(const std::string& tag) const {
    std::unique_ptr<Stage> stage = make();
    const auto dir = scratch_dir(tag);
    BasicContext context(dir, /*seed=*/7, /*threads=*/2);
    const Mesh source = GetParam().source(), target = GetParam().target();
    std::vector<double> out;
    auto append = [&](const auto& matrix) {
      for (Index i = 0; i < matrix.rows(); ++i)
        for (Index j = 0; j < matrix.cols(); ++j) out.push_back(double(matrix(i, j)));
    };
    switch (stage->kind()) {
      case StageKind::generator: {
        const Mesh m = static_cast<Generator&>(*stage).generate(context);
        append(m.vertices), append(m.triangles), append(m.normals), append(m.uvs), append(m.colours);
        break;
      }
      case StageKind::descriptor:
        append(static_cast<Descriptor&>(*stage).describe(source, context).values);
        break;
      case StageKind::matcher: {
        auto& matcher = static_cast<Matcher&>(*stage);
        const Features fs = coordinate_features(source), ft = coordinate_features(target);
        const bool f = matcher.needs_features();
        const Correspondences c = matcher.match(source, target, f ? &fs : nullptr, f ? &ft : nullptr, context);
        append(c.source), append(c.target), append(c.confidence);
        break;
      }
      case StageKind::deformer: {
        auto d = static_cast<Deformer&>(*stage).deform(source, target, identity_correspondences(source.num_vertices()),
                                                       context);
        for (const auto& frame : d->trajectory(source.vertices, 5)) append(frame);
        break;
      }
      case StageKind::exporter: {
        const auto files = static_cast<Exporter&>(*stage).write(
            *affine_deformation(Eigen::Matrix3d::Identity() * 1.1, Eigen::Vector3d(0.2, 0, 0)), source, context);
        EXPECT_FALSE(files.empty());
        for (const auto& file : files) {
          EXPECT_TRUE(std::filesystem::exists(file)) << file;
          out.push_back(double(std::filesystem::file_size(file)));
        }
        break;
      }
      case StageKind::metric: {
        const auto d = affine_deformation(Eigen::Matrix3d::Identity() * 1.1, Eigen::Vector3d(0.2, 0, 0));
        const Correspondences c = identity_correspondences(source.num_vertices());
        const Evaluation e = static_cast<Metric&>(*stage).evaluate(
            MetricInputs{.deformation = d.get(), .source = &source, .target = &target, .correspondences = &c}, context);
        EXPECT_FALSE(e.summary.empty());
        for (const auto& [name, value] : e.summary) out.push_back(value);
        for (const auto& [name, series] : e.per_frame) out.insert(out.end(), series.begin(), series.end());
        break;
      }
    }
    std::filesystem::remove_all(dir);
    return out;
  }
};

TEST_P(StageConformance, RejectsUnknownParameter) {
  try {
    create_stage(GetParam().type, "{conformance_no_such_parameter: 1}");
    FAIL() << "no error for an unknown parameter";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown parameter 'conformance_no_such_parameter' of " + GetParam().type),
              std::string::npos)
        << e.what();
  }
}

TEST_P(StageConformance, RejectsBadParameters) {
  for (const auto& bad : GetParam().bad_params) {
    try {
      create_stage(GetParam().type, bad.yaml);
      ADD_FAILURE() << "no error for params " << bad.yaml;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.expected), std::string::npos)
          << "params " << bad.yaml << "\n  message:  " << e.what() << "\n  expected: " << bad.expected;
    }
  }
}

TEST_P(StageConformance, DocumentsEveryParameter) {
  const ParamSpecs specs = make()->parameters();
  for (const auto& spec : specs.specs()) EXPECT_FALSE(spec.doc.empty()) << spec.name;
}

TEST_P(StageConformance, RejectsDegenerateInput) {
  std::unique_ptr<Stage> stage = make();
  const auto dir = scratch_dir("degenerate");
  struct Cleanup {
    std::filesystem::path dir;
    ~Cleanup() { std::filesystem::remove_all(dir); }
  } cleanup{dir};
  BasicContext context(dir);
  const Mesh good = GetParam().source();
  Mesh nan = good;
  nan.vertices(0, 1) = std::numeric_limits<double>::quiet_NaN();
  Mesh faceless = good;
  faceless.triangles.resize(0, 3);
  const Features fs = coordinate_features(good);
  auto rejects = [&](const char* what, auto&& call) { EXPECT_THROW(call(), InputError) << what; };
  switch (stage->kind()) {
    case StageKind::generator:
      GTEST_SKIP() << "generators take no input";
    case StageKind::descriptor: {
      auto& d = static_cast<Descriptor&>(*stage);
      rejects("empty mesh", [&] { d.describe(Mesh{}, context); });
      rejects("NaN vertex", [&] { d.describe(nan, context); });
      rejects("no faces", [&] { d.describe(faceless, context); });
      break;
    }
    case StageKind::matcher: {
      auto& m = static_cast<Matcher&>(*stage);
      const Features wide = coordinate_features(good, 2);
      rejects("NaN vertex", [&] { m.match(nan, good, &fs, &fs, context); });
      rejects("empty target", [&] { m.match(good, Mesh{}, &fs, &fs, context); });
      rejects("features of different dimension", [&] { m.match(good, good, &fs, &wide, context); });
      break;
    }
    case StageKind::deformer: {
      auto& d = static_cast<Deformer&>(*stage);
      rejects("no correspondences", [&] { d.deform(good, good, Correspondences{}, context); });
      rejects("NaN target", [&] { d.deform(good, nan, identity_correspondences(good.num_vertices()), context); });
      Correspondences out_of_range = identity_correspondences(good.num_vertices());
      out_of_range.target[0] = int(good.num_vertices());
      rejects("target id out of range", [&] { d.deform(good, good, out_of_range, context); });
      break;
    }
    case StageKind::exporter: {
      auto& x = static_cast<Exporter&>(*stage);
      const auto d = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
      rejects("NaN vertex", [&] { x.write(*d, nan, context); });
      rejects("no faces", [&] { x.write(*d, faceless, context); });
      break;
    }
    case StageKind::metric: {
      auto& m = static_cast<Metric&>(*stage);
      const auto d = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
      const Correspondences c = identity_correspondences(good.num_vertices());
      rejects("NaN source", [&] {
        m.evaluate(MetricInputs{.deformation = d.get(), .source = &nan, .target = &good, .correspondences = &c},
                   context);
      });
      rejects("nothing given", [&] { m.evaluate(MetricInputs{}, context); });
      break;
    }
  }
}

TEST_P(StageConformance, DeterministicUnderFixedSeed) { EXPECT_EQ(run_once("a"), run_once("b")); }

TEST_P(StageConformance, OutputIsFinite) {
  const std::vector<double> out = run_once("finite");
  EXPECT_FALSE(out.empty());
  for (std::size_t i = 0; i < out.size(); ++i) ASSERT_TRUE(std::isfinite(out[i])) << "output value " << i;
}

}  // namespace twosq::testing

// (gtest wants an unqualified fixture name, hence the namespace around the instantiation.)
#define TWOSQ_CONFORMANCE(NAME, ...)                                                                  \
  namespace twosq::testing {                                                                          \
  INSTANTIATE_TEST_SUITE_P(NAME, StageConformance, ::testing::Values(__VA_ARGS__), conformance_name); \
  }

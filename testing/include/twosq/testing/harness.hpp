// twosq::testing — construct any registered stage by name (plugins loaded exactly as `twosq` loads
// them), small fixtures with known answers, and helpers for asserting errors.
#pragma once
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "twosq/params.hpp"
#include "twosq/stage.hpp"

namespace twosq::testing {

/// Validated Params from YAML text (a map), as core would build them for a node; marks name `file`.
Params make_params(const ParamSpecs& specs, const std::string& yaml, const std::string& owner,
                   const std::string& file = "<test>");

/// Registered stage types, loaded once per process from the default plugin search path (the plugin
/// directory beside the twosq libraries, then TWOSQ_PLUGIN_PATH).
std::vector<std::string> registered_types(StageKind kind);

/// Creates the registered type `name` and configures it from YAML params text. Throws ConfigError (bad
/// params) or PluginError (unknown name).
std::unique_ptr<Stage> create_stage(const std::string& name, const std::string& params_yaml = "{}");

template <class S>
std::unique_ptr<S> create(const std::string& name, const std::string& params_yaml = "{}") {
  std::unique_ptr<Stage> stage = create_stage(name, params_yaml);
  if (!dynamic_cast<S*>(stage.get()))
    throw Error("plugin type '" + name + "' is a " + std::string(to_string(stage->kind())));
  return std::unique_ptr<S>(static_cast<S*>(stage.release()));
}

/// Icosphere with 10·4^s + 2 vertices on a sphere of `radius` (subdivided icosahedron).
Mesh icosphere(int subdivisions, double radius = 1.0);
/// The mesh with every vertex mapped by x ↦ A x + b (normals dropped).
Mesh transformed(const Mesh& mesh, const Eigen::Matrix3d& A, const Eigen::Vector3d& b);
/// Identity correspondences i ↔ i with confidence 1.
Correspondences identity_correspondences(Index n);
/// A deformation with known trajectories: x(t) = x + t (A x + b − x).
std::shared_ptr<const Deformation> affine_deformation(const Eigen::Matrix3d& A, const Eigen::Vector3d& b);

}  // namespace twosq::testing

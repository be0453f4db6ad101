// `mesh_file` generator: reads a keyframe mesh from OBJ, PLY, OFF, STL, glTF or GLB, optionally centred,
// scale-normalised and given vertex normals.
#pragma once
#include <filesystem>

#include "twosq/plugin.hpp"

namespace twosq::plugins {

TWOSQ_ENUM(Centre, none, bounding_box, area_centroid);
TWOSQ_ENUM(ScaleNormalisation, none, unit_area, unit_diagonal);
TWOSQ_ENUM(NormalsPolicy, if_missing, always, never);

struct MeshFileOptions {
  std::filesystem::path path;
  Centre centre = Centre::none;
  ScaleNormalisation normalise_scale = ScaleNormalisation::none;
  NormalsPolicy normals = NormalsPolicy::if_missing;
};

class MeshFile final : public WithOptions<Generator, MeshFileOptions> {
 private:
  void declare(OptionSpecs<MeshFileOptions>& s) const override;
  void check_options(MeshFileOptions& options, const Params& params) const override;
  Mesh do_generate(Context& context) override;
};

}  // namespace twosq::plugins

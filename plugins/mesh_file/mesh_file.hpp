// `mesh_file` generator: reads a keyframe mesh from OBJ, PLY, OFF, STL, glTF or GLB, optionally centred,
// scale-normalised and given vertex normals.
#pragma once
#include <filesystem>

#include "twosq/stage.hpp"

namespace twosq::plugins {

class MeshFile final : public Generator {
 public:
  ParamSpecs parameters() const override;

 private:
  void do_configure(const Params& params) override;
  Mesh do_generate(Context& context) override;

  std::filesystem::path path_;
  std::string centre_ = "none";           ///< none | bounding_box | area_centroid
  std::string normalise_scale_ = "none";  ///< none | unit_area | unit_diagonal
  std::string normals_ = "if_missing";    ///< if_missing | always | never
};

}  // namespace twosq::plugins

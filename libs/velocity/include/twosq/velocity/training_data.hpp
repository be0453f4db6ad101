// Training data for the velocity field from two keyframe meshes and their correspondences, in the normalised
// frame both keyframes share. Used by the velocity_mlp plugin and by bench/velocity_bench, so both train on
// exactly the same preparation.
#pragma once
#include <cstdint>

#include "twosq/types.hpp"
#include "twosq/velocity/velocity_field.hpp"

namespace twosq::velocity {

/// The similarity both keyframes are mapped by for training: x̂ = (x − centre) · scale.
struct TrainingFrame {
  Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();
  double scale = 1;
  RowPoints to_training(const Points& p) const { return ((p.rowwise() - centre) * scale).cast<float>(); }
  Points from_training(const RowPoints& p) const { return (p.cast<double>() / scale).rowwise() + centre; }
};

/// The union's bounding box centred at 0, its largest extent 1.
TrainingFrame training_frame(const Mesh& source, const Mesh& target);

/// P0/P1 = `samples` area-weighted surface samples with face normals plus the vertices with vertex normals;
/// the matched points, their vertex normals and confidences; all in `frame`. Samples are drawn from one
/// generator seeded with `seed` (source first, then target).
TrainingData training_data(const Mesh& source, const Mesh& target, const Correspondences& correspondences,
                           const TrainingFrame& frame, int samples, std::uint64_t seed);

}  // namespace twosq::velocity

// Principal components of two feature sets fitted together, so that both are expressed in one basis (the
// per-vertex features of a pair of meshes, reduced before matching).
#pragma once
#include <Eigen/Core>

#include "twosq/types.hpp"

namespace twosq {

struct JointPca {
  FeatureMatrix a, b;         ///< the inputs projected on the first `dimensions` components
  Eigen::VectorXd explained;  ///< fraction of the joint variance each kept component explains
};

/// PCA of the rows of a and b stacked (centred on their joint mean), keeping `dimensions` components in order of
/// decreasing variance; each component's sign makes its largest-magnitude coefficient positive, so the result does
/// not depend on the eigensolver. InputError unless a and b have the same number of columns and
/// 1 <= dimensions <= that number.
JointPca joint_pca(const FeatureMatrix& a, const FeatureMatrix& b, int dimensions);

}  // namespace twosq

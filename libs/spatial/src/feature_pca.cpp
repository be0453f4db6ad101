#include "twosq/spatial/feature_pca.hpp"

#include <Eigen/Eigenvalues>
#include <string>

#include "twosq/error.hpp"

namespace twosq {

JointPca joint_pca(const FeatureMatrix& a, const FeatureMatrix& b, int dimensions) {
  const Index d = a.cols();
  if (b.cols() != d)
    throw InputError("joint PCA: the features have " + std::to_string(a.cols()) + " and " + std::to_string(b.cols()) +
                     " columns");
  if (dimensions < 1 || dimensions > d)
    throw InputError("joint PCA to " + std::to_string(dimensions) + " dimensions: the features have " +
                     std::to_string(d) + " (the kept dimensions must be 1 to " + std::to_string(d) + ")");
  const Index n = a.rows() + b.rows();
  if (n < 2) throw InputError("joint PCA: fewer than two feature rows");
  const Eigen::RowVectorXd mean = (a.cast<double>().colwise().sum() + b.cast<double>().colwise().sum()) / double(n);
  const FeatureMatrix ca = a.rowwise() - mean.cast<float>(), cb = b.rowwise() - mean.cast<float>();
  // The scatter matrix in float GEMM (the cost: n·d²), accumulated in double.
  Eigen::MatrixXd scatter = (ca.transpose() * ca).cast<double>() + (cb.transpose() * cb).cast<double>();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(scatter);
  if (eigen.info() != Eigen::Success) throw RunError("joint PCA: the eigensolver did not converge");
  // Eigenvalues come in increasing order: the last `dimensions` columns, reversed.
  Eigen::MatrixXf basis(d, dimensions);
  JointPca out;
  out.explained.resize(dimensions);
  const double total = std::max(eigen.eigenvalues().sum(), 1e-300);
  for (int k = 0; k < dimensions; ++k) {
    Eigen::VectorXd v = eigen.eigenvectors().col(d - 1 - k);
    Index at = 0;
    v.cwiseAbs().maxCoeff(&at);
    if (v(at) < 0) v = -v;
    basis.col(k) = v.cast<float>();
    out.explained(k) = std::max(0.0, eigen.eigenvalues()(d - 1 - k)) / total;
  }
  out.a = ca * basis;
  out.b = cb * basis;
  return out;
}

}  // namespace twosq

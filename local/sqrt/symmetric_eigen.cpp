#include "local/sqrt/symmetric_eigen.hpp"

#include <Eigen/Eigenvalues>

namespace srslam {

Eigen::MatrixXd floored_pseudo_inverse(const Eigen::MatrixXd& P, double relative_floor) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(P);
  const double largest = es.eigenvalues().cwiseAbs().maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(P.rows());
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (es.eigenvalues()(i) > relative_floor * largest) inv(i) = 1.0 / es.eigenvalues()(i);
  return es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}

Eigen::MatrixXd semidefinite_square_root(const Eigen::MatrixXd& P) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(P);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}

}  // namespace srslam

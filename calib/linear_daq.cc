#include "calib/linear_daq.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "calib/util/check.h"

namespace quarch {
namespace {

// Coefficients of a' Q b in the 10 unknowns q (Q symmetric, upper triangle
// row by row: q00 q01 q02 q03 q11 q12 q13 q22 q23 q33).
Eigen::Matrix<double, 1, 10> BilinearRow(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  Eigen::Matrix<double, 1, 10> row;
  int k = 0;
  for (int r = 0; r < 4; ++r) {
    for (int c = r; c < 4; ++c) {
      row(k++) = r == c ? a(r) * b(c) : a(r) * b(c) + a(c) * b(r);
    }
  }
  return row;
}

Eigen::Matrix4d FromUnknowns(const Eigen::Matrix<double, 10, 1>& q) {
  Eigen::Matrix4d Q;
  int k = 0;
  for (int r = 0; r < 4; ++r) {
    for (int c = r; c < 4; ++c) {
      Q(r, c) = Q(c, r) = q(k++);
    }
  }
  return Q;
}

}  // namespace

LinearDaqResult EstimateLinearDaqWithPriors(const std::vector<Matrix34d>& P,
                                            const LinearDaqOptions& options) {
  THROW_CHECK(options.Check());
  LinearDaqResult result;
  const int n = static_cast<int>(P.size());
  if (n < 2) {
    result.message = "linear DAQ: fewer than 2 views";
    return result;
  }
  std::vector<Matrix34d> Pn(n);
  for (int i = 0; i < n; ++i) Pn[i] = P[i] / P[i].norm();
  std::vector<double> nu(n, 1.0);
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  for (int pass = 0; pass <= options.num_reweightings; ++pass) {
    Eigen::MatrixXd A(6 * n, 10);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector4d p1 = Pn[i].row(0).transpose(), p2 = Pn[i].row(1).transpose(),
                            p3 = Pn[i].row(2).transpose();
      const double w = 1.0 / std::max(std::abs(nu[i]), 1e-12);
      A.row(6 * i + 0) = w / 9.0 * (BilinearRow(p1, p1) - BilinearRow(p3, p3));
      A.row(6 * i + 1) = w / 9.0 * (BilinearRow(p2, p2) - BilinearRow(p3, p3));
      A.row(6 * i + 2) = w / 0.2 * (BilinearRow(p1, p1) - BilinearRow(p2, p2));
      A.row(6 * i + 3) = w / 0.01 * BilinearRow(p1, p2);
      A.row(6 * i + 4) = w / 0.1 * BilinearRow(p1, p3);
      A.row(6 * i + 5) = w / 0.1 * BilinearRow(p2, p3);
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    Q = FromUnknowns(svd.matrixV().col(9));
    // Sign: most views' p3 Q p3' (the DIAC's (3,3) entry) positive.
    int positive = 0;
    for (int i = 0; i < n; ++i) positive += Pn[i].row(2) * Q * Pn[i].row(2).transpose() > 0 ? 1 : -1;
    if (positive < 0) Q = -Q;
    for (int i = 0; i < n; ++i) nu[i] = Pn[i].row(2) * Q * Pn[i].row(2).transpose();
  }
  // Rank 3, positive semidefinite: the three largest eigenvalues kept.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(Q);
  const Eigen::Vector4d d = eig.eigenvalues();  // ascending
  if (!(d(1) > 0)) {
    result.message = "linear DAQ: fewer than 3 positive eigenvalues";
    return result;
  }
  Eigen::Vector4d d3 = d;
  d3(0) = 0;
  result.Q = eig.eigenvectors() * d3.asDiagonal() * eig.eigenvectors().transpose();
  result.plane_at_infinity = eig.eigenvectors().col(0);
  result.success = true;
  result.message = "linear DAQ with priors: eigenvalues " + std::to_string(d(0) / d(3)) + " " +
                   std::to_string(d(1) / d(3)) + " " + std::to_string(d(2) / d(3)) + " 1";
  return result;
}

}  // namespace quarch

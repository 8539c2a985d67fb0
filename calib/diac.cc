#include "calib/diac.h"

#include <Eigen/Dense>
#include <cmath>

#include "calib/util/check.h"

namespace quarch {
namespace {

// Index of the 6 unknowns of a symmetric 3x3: (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
constexpr int kRows[6] = {0, 0, 0, 1, 1, 2};
constexpr int kCols[6] = {0, 1, 2, 1, 2, 2};

Eigen::Matrix3d SymmetricBasis(int k) {
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  E(kRows[k], kCols[k]) = 1.0;
  E(kCols[k], kRows[k]) = 1.0;
  return E;
}

}  // namespace

const char* DiacStatusToString(DiacStatus status) {
  switch (status) {
    case DiacStatus::kSuccess:
      return "SUCCESS";
    case DiacStatus::kTooFewViews:
      return "TOO_FEW_VIEWS";
    case DiacStatus::kDegenerate:
      return "DEGENERATE";
    case DiacStatus::kNotPositiveDefinite:
      return "NOT_POSITIVE_DEFINITE";
  }
  return "UNKNOWN";
}

std::vector<Eigen::Matrix3d> InfiniteHomographies(const std::vector<Matrix34d>& P,
                                                  const Eigen::Vector4d& plane) {
  THROW_CHECK(!P.empty());
  THROW_CHECK_NE(plane(3), 0.0) << "the plane at infinity must have plane(3) != 0";
  const Eigen::Vector3d p = plane.head<3>() / plane(3);
  std::vector<Eigen::Matrix3d> H;
  const Eigen::Matrix3d H0 = P[0].leftCols<3>() - P[0].col(3) * p.transpose();
  const Eigen::Matrix3d H0inv = H0.inverse();
  for (const auto& Pi : P) H.push_back((Pi.leftCols<3>() - Pi.col(3) * p.transpose()) * H0inv);
  return H;
}

bool UpperCholesky(const Eigen::Matrix3d& omega, Eigen::Matrix3d* K) {
  // J omega J = (J K J)(J K J)' with J K J lower triangular.
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
  J(0, 2) = J(1, 1) = J(2, 0) = 1.0;
  const Eigen::Matrix3d flipped = J * (0.5 * (omega + omega.transpose())) * J;
  Eigen::LLT<Eigen::Matrix3d> llt(flipped);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix3d L = llt.matrixL();
  if (!(L.diagonal().minCoeff() > 0)) return false;
  *K = J * L * J;
  return true;
}

DiacResult EstimateDiac(const std::vector<Eigen::Matrix3d>& H) {
  DiacResult result;
  if (H.size() < 3) {
    result.status = DiacStatus::kTooFewViews;
    result.message = StrCat("the DIAC needs at least 3 views, got ", H.size());
    return result;
  }
  Eigen::MatrixXd A(6 * H.size(), 6);
  for (size_t i = 0; i < H.size(); ++i) {
    const double det = H[i].determinant();
    if (!(std::abs(det) > 0) || !std::isfinite(det)) {
      result.status = DiacStatus::kDegenerate;
      result.message = StrCat("the infinite homography of view ", i, " is singular");
      return result;
    }
    const Eigen::Matrix3d Hn = H[i] / std::cbrt(det);
    for (int k = 0; k < 6; ++k) {
      const Eigen::Matrix3d E = SymmetricBasis(k);
      const Eigen::Matrix3d D = Hn * E * Hn.transpose() - E;
      for (int e = 0; e < 6; ++e) A(6 * i + e, k) = D(kRows[e], kCols[e]);
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::VectorXd s = svd.singularValues();
  result.relative_residual = s(0) > 0 ? s(5) / s(0) : 0.0;
  result.null_space_ratio = s(4) > 0 ? s(5) / s(4) : 1.0;
  const Eigen::VectorXd w = svd.matrixV().col(5);
  Eigen::Matrix3d omega;
  for (int k = 0; k < 6; ++k) {
    omega(kRows[k], kCols[k]) = w(k);
    omega(kCols[k], kRows[k]) = w(k);
  }
  if (!(std::abs(omega(2, 2)) > 1e-12 * omega.norm())) {
    result.status = DiacStatus::kDegenerate;
    result.message = "the linear DIAC has omega*(2,2) = 0";
    result.omega = omega;
    return result;
  }
  omega /= omega(2, 2);
  result.omega = omega;
  result.min_eigenvalue = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(omega).eigenvalues()(0);
  Eigen::Matrix3d K;
  if (!(result.min_eigenvalue > 0) || !UpperCholesky(omega, &K)) {
    result.status = DiacStatus::kNotPositiveDefinite;
    result.message = StrCat("the DIAC is not positive definite (smallest eigenvalue ",
                            result.min_eigenvalue, ")");
    return result;
  }
  result.K = K / K(2, 2);
  result.status = DiacStatus::kSuccess;
  result.message = StrCat("DIAC from ", H.size(), " views, relative residual ",
                          result.relative_residual);
  return result;
}

}  // namespace quarch

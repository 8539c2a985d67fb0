// The dual image of the absolute conic (DIAC) from the infinite homographies,
// linearly (Hartley & Zisserman, 2nd ed., Sec. 19.5.2), then K by Cholesky.
//
// With the plane at infinity Pi = (p, 1) (any frame), the infinite homography
// of view i is M_i - m_i p' (P_i = [M_i | m_i]); relative to view 0,
// H_i = (M_i - m_i p') (M_0 - m_0 p')^-1 maps image 0 to image i (in the frame
// P_0 = [I | 0] it is A_i - a_i p'). Each H_i is scaled to det 1 (a real cube
// root, so the sign is kept), and the constant-intrinsics constraint
//   omega* = H_i omega* H_i'
// is linear in the 6 entries of the symmetric omega*: 6 equations per view,
// solved by SVD (null vector), then omega* is scaled to omega*(2,2) = 1.
// omega* = K K' with K upper triangular with a positive diagonal, K(2,2) = 1,
// from the Cholesky factor of the flipped matrix J omega* J.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/horopter.h"

namespace quarch {

// Infinite homographies H_i (image 0 -> image i), H_0 = I, for the plane Pi
// (Pi(3) != 0) in the frame of the cameras P. Not scaled.
std::vector<Eigen::Matrix3d> InfiniteHomographies(const std::vector<Matrix34d>& P,
                                                  const Eigen::Vector4d& plane);

enum class DiacStatus {
  kSuccess,
  kTooFewViews,          // fewer than 3 views (2 leave a 2-dimensional family)
  kDegenerate,           // a homography is singular, or omega*(2,2) ~ 0
  kNotPositiveDefinite,  // the linear omega* is not positive definite: no K
};

const char* DiacStatusToString(DiacStatus status);

struct DiacResult {
  DiacStatus status = DiacStatus::kDegenerate;
  std::string message;
  Eigen::Matrix3d omega = Eigen::Matrix3d::Zero();  // omega*, omega*(2,2) = 1
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // valid for kSuccess
  // Smallest singular value of the stacked system / largest: the algebraic
  // residual of the constant-intrinsics constraint (0 for exact data).
  double relative_residual = 0.0;
  // The smallest singular value over the second smallest: near 0 when the
  // views determine omega* (up to scale), near 1 when the solutions form a
  // (nearly) 2-dimensional family, e.g. every rotation about one axis
  // (planar motion: omega* + b (K a)(K a)' fits as well, a the axis), a
  // critical motion for constant intrinsics. Diagnostic only.
  double null_space_ratio = 0.0;
  double min_eigenvalue = 0.0;  // of omega*
  bool success() const { return status == DiacStatus::kSuccess; }
};

// H: the homographies image 0 -> image i for i = 0..n-1 (H[0] = I is allowed
// and carries no constraint).
DiacResult EstimateDiac(const std::vector<Eigen::Matrix3d>& H);

// omega = K K' with K upper triangular, positive diagonal. False if omega is
// not positive definite.
bool UpperCholesky(const Eigen::Matrix3d& omega, Eigen::Matrix3d* K);

}  // namespace quarch

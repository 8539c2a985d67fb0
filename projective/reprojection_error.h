// The projective reprojection residual in pixels, for Ceres:
//   r = (P X)_{1,2} / (P X)_3 - x,
// P a 3x4 camera stored row-major (12 doubles), X a homogeneous 4-vector.
// Two forms: the templated functor (autodiff) and an analytic-Jacobian cost
// (the one the solvers use; tests check both against numeric differentiation).
#pragma once

#include <ceres/autodiff_cost_function.h>
#include <ceres/cost_function.h>
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>

namespace quarch {

struct ProjectiveReprojectionError {
  explicit ProjectiveReprojectionError(const Eigen::Vector2d& xy) : x(xy.x()), y(xy.y()) {}

  template <typename T>
  bool operator()(const T* const P, const T* const X, T* residual) const {
    const T u = P[0] * X[0] + P[1] * X[1] + P[2] * X[2] + P[3] * X[3];
    const T v = P[4] * X[0] + P[5] * X[1] + P[6] * X[2] + P[7] * X[3];
    const T w = P[8] * X[0] + P[9] * X[1] + P[10] * X[2] + P[11] * X[3];
    residual[0] = u / w - T(x);
    residual[1] = v / w - T(y);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& xy) {
    return new ceres::AutoDiffCostFunction<ProjectiveReprojectionError, 2, 12, 4>(
        new ProjectiveReprojectionError(xy));
  }

  double x, y;
};

// Analytic Jacobian of the same residual, with u, v, w = P X:
//   d r / d P_row1 = X^T / w,   d r / d P_row3 = -(u / w^2) X^T (first residual),
//   d r / d X      = (P_row1 - (u / w) P_row3) / w  (and likewise with v, row 2).
class ProjectiveReprojectionCost : public ceres::SizedCostFunction<2, 12, 4> {
 public:
  // The residual is multiplied by scale (the bundle adjustment works in
  // normalised image coordinates and scales back to pixels with it).
  explicit ProjectiveReprojectionCost(const Eigen::Vector2d& xy, double scale = 1.0)
      : xy_(xy), scale_(scale) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* P = parameters[0];
    const double* X = parameters[1];
    const double u = P[0] * X[0] + P[1] * X[1] + P[2] * X[2] + P[3] * X[3];
    const double v = P[4] * X[0] + P[5] * X[1] + P[6] * X[2] + P[7] * X[3];
    const double w = P[8] * X[0] + P[9] * X[1] + P[10] * X[2] + P[11] * X[3];
    if (w == 0) return false;
    const double iw = 1.0 / w, siw = scale_ * iw;
    const double pu = u * iw, pv = v * iw;
    residuals[0] = scale_ * (pu - xy_.x());
    residuals[1] = scale_ * (pv - xy_.y());
    if (jacobians == nullptr) return true;
    if (jacobians[0] != nullptr) {
      double* J = jacobians[0];  // 2 x 12 row-major
      for (int k = 0; k < 4; ++k) {
        J[k] = X[k] * siw;
        J[4 + k] = 0;
        J[8 + k] = -pu * X[k] * siw;
        J[12 + k] = 0;
        J[16 + k] = X[k] * siw;
        J[20 + k] = -pv * X[k] * siw;
      }
    }
    if (jacobians[1] != nullptr) {
      double* J = jacobians[1];  // 2 x 4 row-major
      for (int k = 0; k < 4; ++k) {
        J[k] = (P[k] - pu * P[8 + k]) * siw;
        J[4 + k] = (P[4 + k] - pv * P[8 + k]) * siw;
      }
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& xy, double scale = 1.0) {
    return new ProjectiveReprojectionCost(xy, scale);
  }

 private:
  Eigen::Vector2d xy_;
  double scale_ = 1.0;
};

}  // namespace quarch

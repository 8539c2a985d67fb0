// How well the images determine the calibration: the covariance of the shared
// camera's parameters at the solution of a metric bundle adjustment, with the
// poses and points as nuisance parameters.
//
// First-order (Gauss-Newton) covariance of a least-squares estimate
// (Hartley & Zisserman, 2nd ed., Sec. 5.2.3 and A6.4; Triggs et al., "Bundle
// adjustment - a modern synthesis", 2000, Sec. 6): with J the Jacobian of the
// reprojection residuals (pixels) at the solution, the normal matrix J'J is
// reduced onto the camera parameters by eliminating the points (3x3 blocks,
// the Schur complement of bundle adjustment) and then the poses (a sparse
// LDL' of the reduced camera matrix):
//   Cov = s^2 (A - B C^-1 B')^-1,  s^2 = ||r||^2 / (#residuals - #parameters)
// (A: camera-camera, B: camera-poses, C: poses-poses blocks after the points'
// elimination; s^2 the a-posteriori variance of one residual coordinate,
// floored at min_sigma_px^2 so that noise-free data do not hide an
// undetermined direction). The intrinsics do not change under the
// similarity gauge, so their marginal covariance is the same in any gauge;
// the one of MetricBundleAdjust is used (the first view with observations
// held, and one translation coordinate of the view farthest from it).
//
// A (nearly) critical motion sequence for self-calibration with constant
// intrinsics (Sturm, CVPR 1997), e.g. a level orbit around an object (every
// relative rotation about the vertical: the focal length and principal point
// along the image's vertical are then determined only up to a one-parameter
// family, even with zero skew), makes the reduced matrix (nearly) singular:
// large standard deviations, which is what this measures.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/metric_bundle_adjustment.h"

namespace quarch {

struct IntrinsicsCovarianceOptions {
  // Floor of the a-posteriori residual standard deviation (pixels): keypoints
  // are not localised better than this, and noise-free data would otherwise
  // give s = 0 and hide an undetermined direction.
  double min_sigma_px = 0.1;
  // A point whose 3x3 normal block has a smaller reciprocal condition number
  // (a track of nearly parallel rays) is left out: it carries almost no
  // information, and leaving it out can only enlarge the covariance.
  double min_point_rcond = 1e-12;
  // The reduced intrinsics matrix (scaled to unit diagonal) with an
  // eigenvalue below this is singular: the standard deviations along that
  // direction are reported as infinite.
  double singular_eigenvalue = 1e-14;
  // A view whose 6x6 pose block of the reduced camera matrix (after the
  // points' elimination, scaled to unit diagonal) has a smaller reciprocal
  // condition number is not determined by its points: it is left out with
  // its observations and the estimate repeated, at most this many rounds.
  double min_pose_rcond = 1e-12;
  int max_rounds_leaving_out_views = 5;

  bool Check() const;
};

struct IntrinsicsCovariance {
  bool success = false;
  std::string message;  // why it failed, or a one-line summary
  // params x params, COLMAP's order of camera.params; rows and columns of
  // held parameters are 0. Entries may be +inf when the reduced matrix is
  // singular.
  Eigen::MatrixXd covariance;
  std::vector<double> stddev;  // sqrt of the diagonal (0 for held parameters)
  double sigma_px = 0.0;       // a-posteriori s (before the floor)
  int num_residuals = 0;       // 2 per observation
  int num_parameters = 0;      // estimated: free intrinsics, poses (gauge removed), points
  int num_points_left_out = 0;  // by min_point_rcond
  std::vector<int> views_left_out;  // by min_pose_rcond
  // max over the focal length(s) and principal point coordinates of
  // stddev / focal length (mean of fx, fy), and the index of that parameter.
  double max_relative_stddev = 0.0;
  int max_relative_stddev_param = -1;
  // The direction of the intrinsics the data determine least (unit vector in
  // params relative to the focal length; 0 for held parameters).
  Eigen::VectorXd weakest_direction;
};

// `held_params`: indices into camera.params held constant in the BA (not
// estimated). Observations behind their camera are skipped; views whose
// poses are not determined by their points are left out (min_pose_rcond).
// Fails (success false, a message) on fewer than 2 views with observations,
// or when the reduced camera matrix cannot be factored otherwise.
IntrinsicsCovariance EstimateIntrinsicsCovariance(const MetricReconstruction& reconstruction,
                                                  const MetricCamera& camera,
                                                  const std::vector<int>& held_params,
                                                  const IntrinsicsCovarianceOptions& options = {});

}  // namespace quarch

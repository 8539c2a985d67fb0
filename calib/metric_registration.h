// Re-registration of the views a self-calibration upgraded poorly.
//
// The upgrade H maps every projective camera to P_i H^-1 ~ K_i [R_i | t_i].
// Where the projective reconstruction is accurate, K_i is the self-calibrated
// K; where it has drifted (plane-dominated scenes: views far, along the order
// of registration, from the initial pair, whose projective cameras are
// determined by nearly coplanar points up to a few degrees of freedom), K_i
// is far from K and the pose R_i, t_i from the decomposition is wrong, which
// no bundle adjustment started there repairs. With K known these views are
// well determined: this re-registers them as a calibrated incremental
// reconstruction would (COLMAP's mapper, Schoenberger & Frahm, CVPR 2016):
//  1. seeds: the views whose K_i agrees with K (focal lengths within
//     max_focal_deviation, principal point within max_principal_point_deviation
//     of the focal length); they are bundle adjusted alone with one shared
//     camera (their decomposed poses fit their own K_i, not K);
//  2. every point seen by >= 2 registered views is triangulated (linear, from
//     x ~ K [R | t] X) and kept if in front and within max_reprojection_error_px
//     in at least 2 of them;
//  3. repeatedly, the unregistered view seeing most triangulated points is
//     resected by OpenCV's solvePnPRansac with K (a minimal solver in RANSAC,
//     then Levenberg-Marquardt on the inliers), and the points it makes
//     triangulable are triangulated.
//  4. the re-registered views' observations off their new pose are removed,
//     and so are the observations of points that no two registered views
//     triangulate (unless a view that could not be resected sees them): they
//     keep their upgraded position, which is off where the reconstruction
//     drifted.
// Views that cannot be resected keep their decomposed pose (the bundle
// adjustment's outlier removal then decides), and are reported.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/metric_bundle_adjustment.h"

namespace quarch {

struct MetricRegistrationOptions {
  double max_focal_deviation = 0.1;             // relative, both focal lengths
  double max_principal_point_deviation = 0.05;  // relative to the focal length
  double max_reprojection_error_px = 4.0;       // PnP inliers and triangulation
  int min_num_inliers = 20;                     // of a resection
  int min_num_seed_views = 2;
  int ransac_iterations = 1000;
  // The bundle adjustment of the seed views (shared camera, PINHOLE by
  // default) before any resection, on at most seed_max_num_points points (the
  // longest tracks among the seeds; 0: all): it only has to give the camera
  // and the seeds' poses, every other point is triangulated from them.
  MetricBundleAdjustmentOptions seed_bundle_adjustment;
  int seed_max_num_points = 4000;
  bool Check() const {
    return max_focal_deviation > 0 && max_principal_point_deviation > 0 &&
           max_reprojection_error_px > 0 && min_num_inliers >= 6 && min_num_seed_views >= 2 &&
           ransac_iterations > 0 && seed_max_num_points >= 0 && seed_bundle_adjustment.Check();
  }
};

struct MetricRegistrationSummary {
  int num_seed_views = 0;
  std::vector<int> resected_views;  // re-registered by PnP
  std::vector<int> failed_views;    // inconsistent and not resectable: pose kept
  int num_points_triangulated = 0;
  // Observations of re-registered views farther than max_reprojection_error_px
  // from their point (or behind), removed.
  int num_observations_removed = 0;
  // Observations of points not triangulated from the registered views (fewer
  // than two of them agree on a position) and seen by no unregistered view,
  // removed.
  int num_untriangulated_observations_removed = 0;
  std::string seed_bundle_adjustment;  // its summary, when run
  std::string message;
};

// Does the upgraded camera's K_i of one view agree with the shared K (focal
// lengths within max_focal_deviation, principal point within
// max_principal_point_deviation of the focal length)? A zero or non-finite
// K_i (no upgraded camera) does not.
bool ViewAgreesWithK(const Eigen::Matrix3d& K, const Eigen::Matrix3d& K_i,
                     const MetricRegistrationOptions& options);
int NumViewsAgreeingWithK(const Eigen::Matrix3d& K, const std::vector<Eigen::Matrix3d>& view_K,
                          const MetricRegistrationOptions& options);

// How far K_i is from K in units of the agreement thresholds: the largest of
// |fx_i / fx - 1| / max_focal_deviation, the same for fy, and
// |cx_i - cx| / (max_principal_point_deviation fx), the same for cy. K_i
// agrees with K (ViewAgreesWithK) iff this is <= 1; +inf without an upgraded
// camera.
double ViewKDiscrepancy(const Eigen::Matrix3d& K, const Eigen::Matrix3d& K_i,
                        const MetricRegistrationOptions& options);

// The agreement of a candidate K with the views' K_i as a truncated
// quadratic cost, sum_i min(e_i^2, 1) with e_i = ViewKDiscrepancy (the MSAC
// score of Torr & Zisserman, "MLESAC", CVIU 2000, Sec. 3, with the
// agreement threshold as its inlier threshold): lower is better. Unlike the
// count of agreeing views (RANSAC's score) it is continuous in the K_i, so
// two candidates that the count ties or splits by one view (one K_i moving
// across the threshold) are told apart by how closely the views agree.
double ViewAgreementCost(const Eigen::Matrix3d& K, const std::vector<Eigen::Matrix3d>& view_K,
                         const MetricRegistrationOptions& options);

// K: the shared intrinsics (skew allowed); view_K[i]: K_i of the
// decomposition of view i (a zero matrix: a view without an upgraded camera,
// e.g. one the projective front end could not register, to be resected);
// width, height: the image size. When some views
// disagree: the seeds are bundle adjusted (seed_bundle_adjustment, from K),
// then the others resected with the adjusted camera, whose K (no skew) is
// *K_out; otherwise *K_out = K and nothing changes.
MetricRegistrationSummary RegisterInconsistentViews(const Eigen::Matrix3d& K,
                                                    const std::vector<Eigen::Matrix3d>& view_K,
                                                    const MetricRegistrationOptions& options,
                                                    int width, int height,
                                                    MetricReconstruction* reconstruction,
                                                    Eigen::Matrix3d* K_out);

}  // namespace quarch

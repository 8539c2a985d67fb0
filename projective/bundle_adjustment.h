// Projective bundle adjustment (Ceres): every camera a 3x4 matrix on the unit
// sphere of R^12 (ceres::SphereManifold<12>), every point a homogeneous
// 4-vector on the unit sphere of R^4 (SphereManifold<4>), so that the scale
// gauge of each block cannot drift; the remaining 15-dof projective gauge is
// left free (Levenberg-Marquardt damps it). Residual in pixels:
//   r_ij = (P_i X_j)_{1,2} / (P_i X_j)_3 - x_ij   (reprojection_error.h),
// under a robust loss (Huber or Cauchy) of scale loss_scale_px; then the
// observations with error above outlier_threshold_px are removed (and points
// left with fewer than 2 observations) and a final pass is run.
#pragma once

#include <string>
#include <vector>

#include "projective/projective_reconstruction.h"

namespace quarch {

struct ProjectiveBundleAdjustmentOptions {
  enum class Loss { kTrivial, kHuber, kCauchy };
  Loss loss = Loss::kHuber;
  // Scale of the robust loss (px): residual norms below it count quadratically.
  double loss_scale_px = 2.0;
  // Inlier threshold (px) for the outlier removal between the passes (and the
  // reported one). <= 0 disables removal and the second pass.
  double outlier_threshold_px = 4.0;
  // Passes: the robust pass, then (after removal) a final pass with the same
  // loss. The final pass may use the trivial loss.
  bool final_pass_trivial_loss = true;
  int max_num_iterations = 100;
  double function_tolerance = 1e-8;  // the final pass (or the only one)
  // The robust first pass only locates the inliers: a looser tolerance (as
  // the metric BA's first pass). <= 0: function_tolerance.
  double first_pass_function_tolerance = 1e-6;
  double gradient_tolerance = 1e-12;
  double parameter_tolerance = 1e-10;
  // Each pass also stops when its cost fell by less than
  // slow_progress_tolerance (relative) over the last slow_progress_iterations
  // accepted steps: on long chains that drift, Levenberg-Marquardt creeps along
  // nearly flat directions for its whole iteration budget (a 150-view
  // sequence: 2 % of the cost over iterations 2-100 of each pass, half of
  // the whole self-calibration's time; with this stop 39-61 iterations in
  // all, the final metric K the same to 0.01 px). 0.1 % of the cost over 10
  // accepted steps is an RMS change of 0.05 %. slow_progress_tolerance <= 0:
  // off.
  int slow_progress_iterations = 10;
  double slow_progress_tolerance = 1e-3;
  // <= 0: std::thread::hardware_concurrency().
  int num_threads = -1;
  // Linear solver: SPARSE_SCHUR up to this many views, ITERATIVE_SCHUR
  // (SCHUR_JACOBI preconditioner) beyond.
  int max_views_sparse_schur = 1000;
  bool verbose = false;  // Ceres progress to stdout
  bool Check() const;
};

struct ProjectiveBundleAdjustmentSummary {
  bool success = false;
  std::string message;  // Ceres' termination of each pass
  double initial_rms_px = 0;   // all observations, before
  double first_pass_rms_px = 0;
  double final_rms_px = 0;     // remaining observations, after
  double outlier_threshold_px = 0;
  int num_observations_removed = 0;
  int num_points_removed = 0;
  int num_iterations = 0;      // both passes
  int num_negative_depths = 0; // after, observations with (P X)_3 <= 0
  double seconds = 0;
  std::string Summary() const;
};

// One pass of projective BA (no removal). Returns Ceres' usable flag; fills
// iterations and message.
bool RunProjectiveBundleAdjustmentPass(const ProjectiveBundleAdjustmentOptions& options,
                                       bool trivial_loss, ProjectiveReconstruction* reconstruction,
                                       int* iterations, std::string* message);

// The full stage: robust pass, removal, final pass. Cameras and points are
// rescaled to unit norm first.
// *new_point_index (if given): input point index -> output one, or -1 if
// removed.
bool ProjectiveBundleAdjust(const ProjectiveBundleAdjustmentOptions& options,
                            ProjectiveReconstruction* reconstruction,
                            ProjectiveBundleAdjustmentSummary* summary,
                            std::vector<int>* new_point_index = nullptr);

// Removes the observations with reprojection error above max_error_px or
// non-positive depth, then the points with fewer than min_observations
// observations (re-indexing points and observations). Returns the number of
// observations removed; *num_points_removed if given.
// *new_point_index (if given): old point index -> new one, or -1 if removed.
int FilterObservations(double max_error_px, int min_observations,
                       ProjectiveReconstruction* reconstruction, int* num_points_removed,
                       std::vector<int>* new_point_index = nullptr);

}  // namespace quarch

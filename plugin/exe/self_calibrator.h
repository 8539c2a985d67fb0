// quarch self_calibrator: a COLMAP database in, a calibrated metric model out.
//
//   1. read and validate the database (plugin/database.h), pick the camera;
//   2. refuse degenerate motion visible in the two-view geometries (most pairs
//      planar or panoramic: a planar scene or a pure rotation);
//   3. the projective front end (projective/projective_reconstructor.h);
//   4. the orientation prior of the QUARCH LMIs from the view graph: a
//      maximum spanning tree on the verified inlier counts (views sharing many
//      matches are rarely 120 degrees apart), each pair "under 120 degrees";
//   5. self-calibration (calib/self_calibration.h) and the metric upgrade; if
//      K is implausible, again with the plane from the views registered first
//      (retry_calibration_views); refuse a metric motion without rotation
//      (pure translation); views whose upgraded camera disagrees with K are
//      re-registered by PnP (calib/metric_registration.h);
//   6. a metric bundle adjustment with one shared camera of the chosen COLMAP
//      model (calib/metric_bundle_adjustment.h);
//   7. the sparse model (BIN or TXT) and report.json into the output folder;
//      with write_to_database, the camera into the database (backup, one
//      transaction, prior_focal_length = 1).
// On any failure nothing is written to the database.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "calib/distortion_check.h"
#include "calib/intrinsics_covariance.h"
#include "calib/metric_bundle_adjustment.h"
#include "calib/metric_registration.h"
#include "calib/self_calibration.h"
#include "projective/projective_reconstructor.h"

namespace quarch {

class OptionManager;

// The --DaqBranchAndPrune.* options of self_calibrator and
// calibrate_projective (the daq_branch_and_prune method): the bounds on the
// intrinsics (normalised image coordinates), the chirality LMIs, the
// resolution and the box budget; and the focal_max of the second search
// (SelfCalibrationOptions::daq_retry_focal_max).
void AddDaqBranchAndPruneOptions(OptionManager* manager, DaqBranchAndPruneOptions* options,
                                 double* retry_focal_max);

struct SelfCalibratorOptions {
  std::string database_path;  // required
  std::string output_path;    // required: the model folder
  std::string image_path;     // optional: colours of the points
  std::string output_type = "BIN";  // BIN or TXT
  // The camera to calibrate; -1: the database's only camera.
  int64_t camera_id = -1;
  // Self-calibration method name (SelfCalibrationMethodFromString); empty:
  // the library's default.
  std::string method;
  // COLMAP camera model of the output: auto, PINHOLE, SIMPLE_RADIAL, RADIAL,
  // OPENCV. auto (default): PINHOLE when the database's camera model has no
  // distortion parameters (SIMPLE_PINHOLE, PINHOLE), else OPENCV, the one of
  // these four that keeps both focal lengths, with the database model's
  // distortion terms free and the others held at 0 (SIMPLE_RADIAL, COLMAP's
  // default: k1; RADIAL: k1, k2; any other model with distortion: k1, k2,
  // p1, p2); a fisheye database model is refused. See ResolveOutputCameraModel.
  std::string camera_model = "auto";
  // Orientation prior: "view_graph" (maximum spanning tree on inlier
  // counts, default) or "consecutive" (consecutive registered views in the
  // database's image order, the paper's prior).
  std::string orientation_prior = "view_graph";
  // Write the final camera into the database (backup, prior_focal_length = 1).
  bool write_to_database = false;
  bool backup = true;
  // More than this fraction of the pairs with inliers planar, panoramic or
  // planar-or-panoramic is refused as degenerate. COLMAP calls a pair
  // PLANAR_OR_PANORAMIC when a homography explains most of the inliers of F
  // (80% by default); real scenes with large planar parts have many such
  // pairs (strecha entry-P10: 34 of 45), a planar scene or a pure rotation has
  // (nearly) all, hence the high default.
  double max_degenerate_pair_fraction = 0.9;
  // Largest relative rotation below this (degrees) is refused as a pure
  // translation.
  double min_rotation_deg = 2.0;
  // The camera is refused (degenerate motion) when, after the metric BA, the
  // standard deviation of a focal length or a principal point coordinate
  // exceeds this fraction of the focal length (calib/intrinsics_covariance.h:
  // first-order, from the BA's Jacobian): a (nearly) critical motion, e.g. a
  // level orbit; also when the deviations cannot be computed (the BA's
  // poses and points do not determine them). <= 0: no check (the deviations
  // are still reported).
  double max_intrinsics_relative_stddev = 0.02;
  // The camera is refused when the metric BA keeps fewer than this fraction
  // of its input observations (the rest removed as outliers, behind their
  // camera or on points left with one view): the self-calibrated camera does
  // not explain the images, and the BA has wandered to a model that fits
  // what it kept (a 16-view telephoto render, session 34: 66 % kept, the
  // focal length 7 % off with a standard deviation of 0.2 %). Good runs keep
  // 99.7-99.99 % (the strecha sequences, the demo). 0: no check.
  double min_kept_observation_fraction = 0.9;
  // With a PINHOLE output camera: after the metric BA, adjust its longest
  // tracks again with one radial term free (calib/distortion_check.h) and
  // warn, with the options to use, when the images show lens distortion the
  // camera cannot model (the focal length is then biased: 4.5 % on a render
  // with k1 = -0.15 at a 75 degree field of view). The model is written
  // either way, as asked.
  bool check_distortion = true;
  // When the self-calibration fails, its K is implausible (IsPlausibleK), or
  // fewer than retry_min_agreeing_fraction of the upgraded views agree with
  // it (calib/metric_registration.h: ViewAgreesWithK), retry with the plane
  // and the DIAC from windows of this many views along the projective
  // registration order (the first window is the best determined; drift grows
  // along it), every view still upgraded, and keep the candidate of lowest
  // agreement cost (calib/metric_registration.h: ViewAgreementCost). 0: no
  // retry.
  int retry_calibration_views = 6;
  double retry_min_agreeing_fraction = 0.5;
  // Then, when K is still not found, implausible or supported by fewer than
  // retry_min_agreeing_fraction of the views: the other of the two main
  // methods (quarch_multistart <-> daq_branch_and_prune; not for the paper's
  // single-start variants) on every view and on the same windows, its K kept
  // when its agreement cost is lower. The two fail on different databases:
  // on six COLMAP databases of one 8-view telephoto render (session 35) the
  // multistart's first K was supported by 1 of 8 views on four, and the DAQ
  // search's retries found 7 of 8 on two of those; on another the DAQ
  // search's K (1 of 8, every retry window at its bounds) led the metric BA
  // to a wrong minimum (camera centres 5 % of the scene off, 0.293 px RMS)
  // where the multistart's windows (4 of 8) led to the right one (0.272 px).
  bool retry_other_method = true;
  // The bounds of a plausible camera (calib/self_calibration.h: IsPlausibleK;
  // the multistart keeps only such K): fy / fx within [1 / max_aspect_ratio,
  // max_aspect_ratio] and |skew| <= max_relative_skew * fx. A self-calibrated
  // K outside them, after the retries, is refused: the images did not
  // determine the camera (e.g. a narrow field of view with few views).
  double max_aspect_ratio = 1.5;    // default 1.5 (>= 1)
  double max_relative_skew = 0.1;   // default 0.1 (>= 0)
  ProjectiveReconstructorOptions projective;
  // Views whose upgraded camera disagrees with K are re-registered by PnP
  // before the metric BA (calib/metric_registration.h).
  MetricRegistrationOptions metric_registration;
  MetricBundleAdjustmentOptions metric_ba;
  // The daq_branch_and_prune method's search (--DaqBranchAndPrune.*), and
  // the focal_max of its second search when the first finds no DAQ or one at
  // its bounds (SelfCalibrationOptions::daq_retry_focal_max).
  DaqBranchAndPruneOptions daq_branch_and_prune;
  double daq_retry_focal_max = 10.0;

  bool Check() const;
};

// The output camera for `requested` (SelfCalibratorOptions::camera_model) and
// the database camera's COLMAP model id: `requested` itself (all its
// distortion terms free) unless it is "auto" (see camera_model). "auto"
// with a fisheye database model (*FISHEYE*, FOV) throws InputError.
struct OutputCameraModel {
  std::string name;  // PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV
  // Distortion parameters held at 0 (MetricBundleAdjustmentOptions::
  // fixed_distortion_params), e.g. {1, 2, 3} = OPENCV's k2, p1, p2.
  std::vector<int> fixed_distortion_params;
};
OutputCameraModel ResolveOutputCameraModel(const std::string& requested, int database_model_id);

struct SelfCalibratorResult {
  nlohmann::json report;  // what report.json holds
  Eigen::Matrix3d K_self_calibrated = Eigen::Matrix3d::Identity();
  MetricCamera camera;  // after the metric BA
  // One line each, also in the log (prefixed "WARNING: ") and in report.json
  // ("warnings"): what the user should know about a model that was written.
  std::vector<std::string> warnings;
};

// The warning for a PINHOLE camera whose images show lens distortion
// (check.distortion_found), naming what to do, or "" when there is none.
std::string DistortionWarning(const DistortionCheckResult& check);

// Pairs (i, j), i < j, of a maximum spanning tree (Kruskal) of the graph on
// num_views nodes whose edge weights are given; ties by lower indices. Views
// left unconnected stay out.
std::vector<std::pair<int, int>> MaximumSpanningTree(
    int num_views, const std::vector<std::pair<std::pair<int, int>, double>>& weighted_edges);

// Why the camera is refused after the metric BA, or "" when it is not
// (SelfCalibratorOptions::max_intrinsics_relative_stddev; <= 0: never): the
// covariance could not be computed, or a focal length's or a principal point
// coordinate's standard deviation exceeds max_relative_stddev of the focal
// length (a NaN one too). param_names: the camera model's, in params order.
std::string IntrinsicsUncertaintyRefusal(const IntrinsicsCovariance& cov,
                                         const std::vector<std::string>& param_names,
                                         double max_relative_stddev);

// What a user can do about a failed self-calibration of `status` by
// `method` (the options that matter, what the images lack), as "; ..." to
// append to the error, or "" when there is nothing to add.
// (other_method_tried: the other method ran too, SelfCalibratorOptions::
// retry_other_method, and is named as tried rather than suggested.)
std::string SelfCalibrationFailureHint(SelfCalibrationStatus status, SelfCalibrationMethod method,
                                       bool other_method_tried = false);

// quarch_multistart <-> daq_branch_and_prune; false for the other methods.
bool OtherSelfCalibrationMethod(SelfCalibrationMethod method, SelfCalibrationMethod* other);

// Why the camera is refused after the metric BA for the observations it
// removed, or "" when it is not (SelfCalibratorOptions::
// min_kept_observation_fraction; <= 0: never).
std::string KeptObservationsRefusal(const MetricBundleAdjustmentSummary& summary,
                                    double min_kept_fraction);

// Throws InputError with a one-line message on bad input or a failed stage.
SelfCalibratorResult RunSelfCalibratorImpl(const SelfCalibratorOptions& options,
                                           std::ostream& log);

int RunSelfCalibrator(int argc, char** argv);

}  // namespace quarch

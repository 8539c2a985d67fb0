// Does a camera without distortion (PINHOLE) leave lens distortion in the
// images unexplained?
//
// A real lens photographed into a database whose camera model is PINHOLE
// (the user's choice, or images believed to be undistorted) cannot be
// modelled: the metric BA then absorbs the radial distortion into the focal
// length and the poses (a rendered 10-view scene with k1 = -0.15 at a 75 degree
// field of view, session 34: the focal length 4.5 % off; `colmap mapper` on
// the same PINHOLE database 3.7 %). The check adjusts the same reconstruction
// twice on its longest tracks, from the same start: with the camera as it is,
// and with one radial term k1 free (COLMAP's OPENCV model with k2, p1, p2 held
// at 0, both focal lengths kept). Distortion is reported as found when both
//   |k1| r_max^3 (fx + fy) / 2 >= min_displacement_px,
// the displacement k1 causes at the observation farthest from the principal
// point (r_max its normalised radius; x_d = x (1 + k1 r^2)), and
//   sqrt(rms^2 - rms_k1^2) >= min_explained_rms_px,
// the term explains a clear part of the residuals (the RMS of what it
// removes; one parameter fitted to noise alone removes ~sigma / sqrt(N)). The displacement is taken
// where the images have points, not at the image corners: beyond the
// observed radius k1 is an extrapolation (the QUARCH paper's layout, its
// points in the middle of a 256 x 256 image, fitted to 1 px of noise alone a
// k1 of 1.1-1.7 px at the image corners).
// Where the points do not reach far from the centre, the structure and the
// focal length absorb the distortion (a low RMS without k1) and nothing is
// reported: the PINHOLE model then explains the images. This is beyond both
// papers, which assume a linear camera.
#pragma once

#include <string>

#include "calib/metric_bundle_adjustment.h"

namespace quarch {

struct DistortionCheckOptions {
  // The adjustments run on the points with the longest tracks
  // (LongestTrackPoints) and, for each view with fewer of their observations,
  // its longest-track points until it has this many.
  int num_points = 2000;                 // default 2000
  int min_observations_per_view = 50;    // default 50
  // Thresholds of "found" (see the header).
  double min_displacement_px = 1.0;  // default 1 px
  double min_explained_rms_px = 0.1;  // default 0.1 px
  int max_num_iterations = 50;
  double function_tolerance = 1e-7;
  int num_threads = -1;  // <= 0: all hardware threads

  bool Check() const;
};

struct DistortionCheckResult {
  // False when the check could not run (not a PINHOLE camera, too few
  // observations, a gauge-less subset, a failed adjustment): `message` says why.
  bool ran = false;
  bool distortion_found = false;
  std::string message;
  int num_points = 0;        // of the subset
  int num_observations = 0;  // of the subset
  // The two adjustments of the subset: the camera as it is, and with k1 free.
  MetricCamera camera;     // PINHOLE
  MetricCamera camera_k1;  // OPENCV, k2 = p1 = p2 = 0
  double rms_px = 0.0;
  double rms_k1_px = 0.0;
  double explained_rms_px = 0.0;  // sqrt(max(0, rms^2 - rms_k1^2))
  double k1 = 0.0;
  // r_max: the largest normalised radius of the subset's observations
  // ((x - cx) / fx, (y - cy) / fy of the camera with k1).
  double max_observed_radius = 0.0;
  double max_displacement_px = 0.0;  // |k1| r_max^3 (fx + fy) / 2
  // (f_k1 - f) / f, f = (fx + fy) / 2: how far the focal length moves when
  // the distortion is modelled.
  double relative_focal_change = 0.0;
};

// `reconstruction` and `camera` are the metric BA's result (its kept
// observations, refined poses and points); neither is changed.
DistortionCheckResult CheckUnmodelledDistortion(const MetricReconstruction& reconstruction,
                                                const MetricCamera& camera,
                                                const DistortionCheckOptions& options);

}  // namespace quarch

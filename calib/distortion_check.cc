#include "calib/distortion_check.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "calib/util/check.h"

namespace quarch {

bool DistortionCheckOptions::Check() const {
  return num_points >= 3 && min_observations_per_view >= 0 && min_displacement_px >= 0 &&
         min_explained_rms_px >= 0 && max_num_iterations > 0 &&
         function_tolerance > 0;
}

namespace {

// Least squares on the given observations (they are the metric BA's inliers:
// no robust loss, no removal, no warm-up).
MetricBundleAdjustmentOptions AdjustmentOptions(const DistortionCheckOptions& o) {
  MetricBundleAdjustmentOptions ba;
  ba.loss = MetricBundleAdjustmentOptions::Loss::kTrivial;
  ba.outlier_threshold_px = 0.0;
  ba.warmup_num_points = 0;
  ba.max_num_iterations = o.max_num_iterations;
  ba.function_tolerance = o.function_tolerance;
  ba.num_threads = o.num_threads;
  return ba;
}

}  // namespace

DistortionCheckResult CheckUnmodelledDistortion(const MetricReconstruction& reconstruction,
                                                const MetricCamera& camera,
                                                const DistortionCheckOptions& options) {
  THROW_CHECK(options.Check()) << "invalid DistortionCheckOptions";
  DistortionCheckResult out;
  if (camera.model != MetricCameraModel::kPinhole || !camera.Check()) {
    out.message = "not run: the camera is not a valid PINHOLE camera";
    return out;
  }
  // The subset: the longest tracks.
  MetricReconstruction sub = reconstruction;
  {
    const std::vector<char> chosen = LongestTrackPoints(reconstruction, options.num_points,
                                                        options.min_observations_per_view);
    sub.observations.clear();
    for (const auto& o : reconstruction.observations) {
      if (chosen[o.point]) sub.observations.push_back(o);
    }
  }
  if (sub.observations.size() < 20) {
    out.message = StrCat("not run: ", sub.observations.size(), " observations");
    return out;
  }
  const MetricBundleAdjustmentOptions ba = AdjustmentOptions(options);

  MetricReconstruction r0 = sub;
  MetricCamera c0 = camera;
  MetricBundleAdjustmentSummary s0;
  if (!MetricBundleAdjustCamera(ba, &r0, &c0, &s0)) {
    out.message = StrCat("not run: the adjustment without distortion failed (", s0.message, ")");
    return out;
  }
  MetricBundleAdjustmentOptions ba1 = ba;
  ba1.fixed_distortion_params = {1, 2, 3};  // OPENCV's k2, p1, p2
  MetricReconstruction r1 = sub;
  MetricCamera c1;
  c1.model = MetricCameraModel::kOpenCV;
  c1.width = camera.width;
  c1.height = camera.height;
  c1.params = {camera.params[0], camera.params[1], camera.params[2], camera.params[3], 0, 0, 0, 0};
  MetricBundleAdjustmentSummary s1;
  if (!MetricBundleAdjustCamera(ba1, &r1, &c1, &s1)) {
    out.message = StrCat("not run: the adjustment with k1 failed (", s1.message, ")");
    return out;
  }
  out.ran = true;
  out.num_points = s0.num_points_kept;
  out.num_observations = s0.num_observations_kept;
  out.camera = c0;
  out.camera_k1 = c1;
  out.rms_px = s0.final_rms_px;
  out.rms_k1_px = s1.final_rms_px;
  out.k1 = c1.params[4];
  const double f0 = 0.5 * (c0.FocalLengthX() + c0.FocalLengthY());
  const double f1 = 0.5 * (c1.FocalLengthX() + c1.FocalLengthY());
  out.relative_focal_change = (f1 - f0) / f0;
  for (const auto& o : r1.observations) {
    out.max_observed_radius = std::max(
        out.max_observed_radius, std::hypot((o.xy(0) - c1.PrincipalPointX()) / c1.FocalLengthX(),
                                            (o.xy(1) - c1.PrincipalPointY()) / c1.FocalLengthY()));
  }
  out.max_displacement_px = std::abs(out.k1) * std::pow(out.max_observed_radius, 3) * f1;
  const bool displaces = out.max_displacement_px >= options.min_displacement_px;
  out.explained_rms_px =
      std::sqrt(std::max(0.0, out.rms_px * out.rms_px - out.rms_k1_px * out.rms_k1_px));
  const bool explains = out.explained_rms_px >= options.min_explained_rms_px;
  out.distortion_found = displaces && explains;
  out.message = StrCat(
      out.distortion_found ? "lens distortion found" : "no lens distortion found",
      ": with k1 free (", out.num_points, " longest tracks) k1 = ", out.k1, ", ",
      out.max_displacement_px, " px at the farthest observation, RMS ", out.rms_px, " -> ",
      out.rms_k1_px, " px (", out.explained_rms_px, " px explained), focal length ", f0, " -> ",
      f1, " (", 100.0 * out.relative_focal_change,
      " %)");
  return out;
}

}  // namespace quarch

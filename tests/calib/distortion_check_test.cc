#include "calib/distortion_check.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <iostream>

#include "tests/calib/metric_scene.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

// The scene's observations through COLMAP's SIMPLE_RADIAL (f, cx, cy, k1),
// written out independently of the library (test::HandProject), plus noise.
void DistortedObservations(const SyntheticScene& scene, double f, double cx, double cy,
                           double k1, double noise, uint64_t seed, MetricReconstruction* r) {
  test::Reproject(scene, MetricCameraModel::kSimpleRadial, {f, cx, cy, k1}, noise, seed, r);
}

struct Adjusted {
  MetricReconstruction r;
  MetricCamera camera;
};

// The stage's situation: a PINHOLE metric BA of the scene (from the true
// poses and a K 2 % off), then the check on its result.
Adjusted PinholeBundleAdjustment(const SyntheticScene& scene, MetricReconstruction r) {
  Eigen::Matrix3d K = scene.K;
  K(0, 0) *= 1.02;
  K(1, 1) *= 1.02;
  MetricBundleAdjustmentOptions options;
  options.num_threads = 2;
  Adjusted out;
  MetricBundleAdjustmentSummary summary;
  EXPECT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &out.camera, &summary))
      << summary.message;
  out.r = std::move(r);
  return out;
}

// The check on the adjusted scene (2 threads), its message printed.
DistortionCheckResult Check(const Adjusted& a) {
  DistortionCheckOptions options;
  options.num_threads = 2;
  DistortionCheckResult c = CheckUnmodelledDistortion(a.r, a.camera, options);
  std::cout << c.message << "\n";
  return c;
}

SyntheticScene Scene() {
  SyntheticSceneOptions so;
  so.num_views = 10;
  so.num_points = 800;
  so.seed = 43;
  // Nearer than the paper's 2.75-3.45: the points fill the image (those
  // outside are clipped), where distortion is largest.
  so.min_distance = 1.6;
  so.max_distance = 2.0;
  return GenerateSyntheticScene(so);
}

TEST(DistortionCheck, FindsTheDistortionAPinholeCameraAbsorbs) {
  const SyntheticScene scene = Scene();
  const double f = scene.K(0, 0), cx = scene.K(0, 2), cy = scene.K(1, 2);
  MetricReconstruction r = test::TrueMetricReconstruction(scene);
  DistortedObservations(scene, f, cx, cy, -0.1, 0.5, 7, &r);
  const Adjusted a = PinholeBundleAdjustment(scene, r);
  const DistortionCheckResult c = Check(a);
  SCOPED_TRACE(c.message);
  ASSERT_TRUE(c.ran);
  EXPECT_TRUE(c.distortion_found);
  EXPECT_NEAR(c.k1, -0.1, 0.02);
  // With k1 the focal length comes back to the truth; without, it is off.
  const double f_k1 = 0.5 * (c.camera_k1.FocalLengthX() + c.camera_k1.FocalLengthY());
  const double f_pin = 0.5 * (c.camera.FocalLengthX() + c.camera.FocalLengthY());
  EXPECT_NEAR(f_k1 / f, 1.0, 0.005);
  EXPECT_GT(std::abs(f_pin / f - 1.0), 2 * std::abs(f_k1 / f - 1.0));
  EXPECT_NEAR(c.relative_focal_change, (f_k1 - f_pin) / f_pin, 1e-12);
  EXPECT_LT(c.rms_k1_px, 0.75);
  EXPECT_NEAR(c.explained_rms_px,
              std::sqrt(c.rms_px * c.rms_px - c.rms_k1_px * c.rms_k1_px), 1e-12);
  EXPECT_GT(c.explained_rms_px, 0.2);
  // The displacement at the farthest observation, recomputed: |k1| r^3 f.
  double rmax = 0;
  for (const auto& o : a.r.observations) {
    const MetricCamera& k = c.camera_k1;
    rmax = std::max(rmax, std::hypot((o.xy(0) - k.PrincipalPointX()) / k.FocalLengthX(),
                                     (o.xy(1) - k.PrincipalPointY()) / k.FocalLengthY()));
  }
  EXPECT_GT(rmax, 0.5);
  EXPECT_NEAR(c.max_observed_radius, rmax, 1e-12);
  EXPECT_NEAR(c.max_displacement_px, std::abs(c.k1) * rmax * rmax * rmax * f_k1, 1e-9);
  EXPECT_GT(c.max_displacement_px, 1.0);
  // The input is not changed: the check works on copies.
  EXPECT_EQ(c.camera.model, MetricCameraModel::kPinhole);
  EXPECT_EQ(c.camera_k1.model, MetricCameraModel::kOpenCV);
  for (int i : {5, 6, 7}) EXPECT_EQ(c.camera_k1.params[i], 0.0);
}

TEST(DistortionCheck, NoDistortionIsNotReported) {
  const SyntheticScene scene = Scene();
  for (uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE(seed);
    MetricReconstruction r = test::TrueMetricReconstruction(scene);
    DistortedObservations(scene, scene.K(0, 0), scene.K(0, 2), scene.K(1, 2), 0.0, 1.0, seed, &r);
    const Adjusted a = PinholeBundleAdjustment(scene, r);
    const MetricCamera before = a.camera;
    const DistortionCheckResult c = Check(a);
    SCOPED_TRACE(c.message);
    ASSERT_TRUE(c.ran);
    EXPECT_FALSE(c.distortion_found);
    EXPECT_LT(c.max_displacement_px, 1.0);
    EXPECT_LT(c.explained_rms_px, 0.05);
    EXPECT_LT(std::abs(c.relative_focal_change), 0.005);
    EXPECT_EQ(a.camera.params, before.params);
  }
}

TEST(DistortionCheck, OnlyForAPinholeCamera) {
  const SyntheticScene scene = Scene();
  const Adjusted a = PinholeBundleAdjustment(scene, test::TrueMetricReconstruction(scene));
  MetricCamera radial = MetricCameraFromK(MetricCameraModel::kSimpleRadial, a.camera.K(),
                                          scene.width, scene.height);
  const DistortionCheckResult c = CheckUnmodelledDistortion(a.r, radial, DistortionCheckOptions());
  EXPECT_FALSE(c.ran);
  EXPECT_FALSE(c.distortion_found);
  EXPECT_NE(c.message.find("PINHOLE"), std::string::npos) << c.message;
  MetricReconstruction empty = a.r;
  empty.observations.resize(5);
  const DistortionCheckResult e =
      CheckUnmodelledDistortion(empty, a.camera, DistortionCheckOptions());
  EXPECT_FALSE(e.ran);
  DistortionCheckOptions bad;
  bad.min_explained_rms_px = -1.0;
  EXPECT_FALSE(bad.Check());
}

}  // namespace
}  // namespace quarch

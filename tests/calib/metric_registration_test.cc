// Re-registration of poorly upgraded views (calib/metric_registration.h) and
// the linear DAQ with priors (calib/linear_daq.h), on synthetic scenes.
#include "calib/metric_registration.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "calib/linear_daq.h"
#include "calib/self_calibration.h"
#include "tests/calib/metric_scene.h"
#include "tests/calib/projective_scene.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

SyntheticScene Scene(int views, double noise, uint64_t seed) {
  SyntheticSceneOptions o;
  o.num_views = views;
  o.num_points = 300;
  o.pixel_noise = noise;
  o.seed = seed;
  return GenerateSyntheticScene(o);
}

MetricRegistrationOptions Options() {
  MetricRegistrationOptions o;
  o.seed_bundle_adjustment.num_threads = 1;
  return o;
}

TEST(MetricRegistration, ReRegistersTheViewsThatDisagreeWithK) {
  const SyntheticScene s = Scene(8, 0.0, 3);
  MetricReconstruction r = test::TrueMetricReconstruction(s);
  // Views 5 and 6 were upgraded badly: a wrong pose and a K_i far from K;
  // the points they alone would fix are perturbed too.
  std::vector<Eigen::Matrix3d> view_K(8, s.K);
  for (int i : {5, 6}) {
    r.views[i].R = AxisAngleRotation(Eigen::Vector3d(0.3, 1, 0.2).normalized(), 0.4) * r.views[i].R;
    r.views[i].t += Eigen::Vector3d(0.5, -0.3, 0.2);
    view_K[i](0, 0) *= 0.5;
  }
  Eigen::Matrix3d K_out;
  const MetricRegistrationSummary summary =
      RegisterInconsistentViews(s.K, view_K, Options(), s.width, s.height, &r, &K_out);
  EXPECT_EQ(summary.num_seed_views, 6) << summary.message;
  EXPECT_EQ(summary.resected_views, (std::vector<int>{5, 6})) << summary.message;
  EXPECT_TRUE(summary.failed_views.empty()) << summary.message;
  EXPECT_FALSE(summary.seed_bundle_adjustment.empty());
  // Exact data: the seeds' bundle adjustment keeps the true frame (its gauge
  // holds a true pose and a true baseline coordinate), the resections are exact.
  EXPECT_LT((K_out - s.K).norm(), 1e-6 * s.K.norm());
  for (int i : {5, 6}) {
    EXPECT_LT((r.views[i].Center() - s.Center(i)).norm(), 1e-6) << i;
    EXPECT_LT((r.views[i].R - s.R[i]).norm(), 1e-6) << i;
  }
}

// Points that no two registered views triangulate keep their upgraded
// position, far off where a reconstruction drifted: their observations are
// removed (and counted), the other points' kept. Here 10 extra points with a
// position 100 units away, seen by three seed views at random image
// positions (no 3D point fits them).
TEST(MetricRegistration, RemovesTheObservationsOfUntriangulatedPoints) {
  const SyntheticScene s = Scene(8, 0.0, 3);
  MetricReconstruction r = test::TrueMetricReconstruction(s);
  std::vector<Eigen::Matrix3d> view_K(8, s.K);
  view_K[6](0, 0) *= 0.5;  // one view to re-register
  r.views[6].t += Eigen::Vector3d(0.5, -0.3, 0.2);
  const int num_true_points = r.num_points();
  const size_t num_true_observations = r.observations.size();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int k = 0; k < 10; ++k) {
    r.points.push_back(Eigen::Vector3d(100.0, 100.0, 100.0));
    for (int view : {0, 2, 4}) {
      ProjectiveObservation o;
      o.view = view;
      o.point = num_true_points + k;
      o.xy = Eigen::Vector2d(u(rng) * s.width, u(rng) * s.height);
      r.observations.push_back(o);
    }
  }
  Eigen::Matrix3d K_out;
  const MetricRegistrationSummary summary =
      RegisterInconsistentViews(s.K, view_K, Options(), s.width, s.height, &r, &K_out);
  EXPECT_EQ(summary.resected_views, (std::vector<int>{6})) << summary.message;
  EXPECT_EQ(summary.num_untriangulated_observations_removed, 30) << summary.message;
  EXPECT_EQ(summary.num_observations_removed, 0) << summary.message;
  EXPECT_EQ(r.observations.size(), num_true_observations);
  for (const auto& o : r.observations) EXPECT_LT(o.point, num_true_points);
  EXPECT_NE(summary.message.find("30 observations of points no two registered views triangulate"),
            std::string::npos)
      << summary.message;
}

TEST(MetricRegistration, NothingToDoOrTooFewSeeds) {
  const SyntheticScene s = Scene(6, 0.5, 4);
  MetricReconstruction r = test::TrueMetricReconstruction(s);
  const MetricReconstruction before = r;
  std::vector<Eigen::Matrix3d> view_K(6, s.K);
  Eigen::Matrix3d K_out;
  MetricRegistrationSummary summary =
      RegisterInconsistentViews(s.K, view_K, Options(), s.width, s.height, &r, &K_out);
  EXPECT_EQ(summary.num_seed_views, 6);
  EXPECT_TRUE(summary.resected_views.empty());
  EXPECT_EQ(K_out, s.K);
  EXPECT_EQ(r.points, before.points);
  // One seed only: nothing changes.
  for (int i = 1; i < 6; ++i) view_K[i](1, 1) *= 2.0;
  summary = RegisterInconsistentViews(s.K, view_K, Options(), s.width, s.height, &r, &K_out);
  EXPECT_EQ(summary.num_seed_views, 1);
  EXPECT_NE(summary.message.find("nothing re-registered"), std::string::npos) << summary.message;
  EXPECT_EQ(r.points, before.points);
}

TEST(MetricRegistration, AgreementDiscrepancyAndCost) {
  MetricRegistrationOptions o;  // 10 % focal, 5 % of f principal point
  Eigen::Matrix3d K;
  K << 1000, 0, 320, 0, 1100, 240, 0, 0, 1;
  EXPECT_EQ(ViewKDiscrepancy(K, K, o), 0.0);
  // Each entry on its own, at half and at twice its threshold; K_i's scale
  // does not matter.
  auto moved = [&](int r, int c, double by) {
    Eigen::Matrix3d k = K;
    k(r, c) += by;
    return k;
  };
  EXPECT_NEAR(ViewKDiscrepancy(K, 3.0 * moved(0, 0, 50), o), 0.5, 1e-12);
  EXPECT_NEAR(ViewKDiscrepancy(K, moved(1, 1, -220), o), 2.0, 1e-12);
  EXPECT_NEAR(ViewKDiscrepancy(K, moved(0, 2, 25), o), 0.5, 1e-12);
  EXPECT_NEAR(ViewKDiscrepancy(K, moved(1, 2, -110), o), 2.0, 1e-12);
  // The largest of them; no upgraded camera: +inf.
  Eigen::Matrix3d k = moved(0, 0, 50);
  k(1, 2) += 41.25;  // 0.75
  EXPECT_NEAR(ViewKDiscrepancy(K, k, o), 0.75, 1e-12);
  EXPECT_TRUE(std::isinf(ViewKDiscrepancy(K, Eigen::Matrix3d::Zero(), o)));
  Eigen::Matrix3d nan = K;
  nan(0, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isinf(ViewKDiscrepancy(K, nan, o)));
  // Agreement is discrepancy <= 1.
  EXPECT_TRUE(ViewAgreesWithK(K, moved(0, 0, 99.999), o));
  EXPECT_FALSE(ViewAgreesWithK(K, moved(0, 0, 100.001), o));
  // The cost: sum of min(e^2, 1). Two candidates with the same count of
  // agreeing views are ordered by how closely they agree.
  const std::vector<Eigen::Matrix3d> views = {K, moved(0, 0, 50), moved(1, 2, -110),
                                              Eigen::Matrix3d::Zero()};
  EXPECT_EQ(NumViewsAgreeingWithK(K, views, o), 2);
  EXPECT_NEAR(ViewAgreementCost(K, views, o), 0.0 + 0.25 + 1.0 + 1.0, 1e-12);
  const Eigen::Matrix3d K2 = moved(1, 1, 50);  // fy 1150: views 0, 1 still agree
  EXPECT_EQ(NumViewsAgreeingWithK(K2, views, o), 2);
  EXPECT_GT(ViewAgreementCost(K2, views, o), ViewAgreementCost(K, views, o));
}

TEST(LinearDaq, ExactWhenThePriorsHold) {
  // In normalised coordinates with K = I the priors hold exactly: the DAQ is
  // H diag(1, 1, 1, 0) H' and its null vector the plane at infinity H^-T e4.
  SyntheticSceneOptions o;
  o.num_views = 5;
  o.num_points = 20;
  o.seed = 8;
  const SyntheticScene s = GenerateSyntheticScene(o);
  std::mt19937_64 rng(9);
  const Eigen::Matrix4d H = RandomProjectiveTransform(&rng, 0.5);
  std::vector<Matrix34d> P;
  for (int i = 0; i < s.num_views(); ++i) {
    Matrix34d Rt;
    Rt << s.R[i], s.t[i];
    P.push_back(Rt * H.inverse());
  }
  const LinearDaqResult daq = EstimateLinearDaqWithPriors(P);
  ASSERT_TRUE(daq.success) << daq.message;
  Eigen::Vector4d truth = H.inverse().transpose() * Eigen::Vector4d::UnitW();
  truth.normalize();
  const double d = std::min((daq.plane_at_infinity - truth).norm(),
                            (daq.plane_at_infinity + truth).norm());
  EXPECT_LT(d, 1e-8);
  EXPECT_LT((daq.Q * daq.plane_at_infinity).norm(), 1e-10 * daq.Q.norm());
  // Too few views.
  EXPECT_FALSE(EstimateLinearDaqWithPriors({P[0]}).success);
}

TEST(SelfCalibration, CalibrationViewsSubset) {
  SyntheticSceneOptions o;
  o.num_views = 8;
  o.num_points = 100;
  o.seed = 31;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(o, 0.3);
  SelfCalibrationOptions options;
  options.method = SelfCalibrationMethod::kQuarchStarM;
  options.calibration_views = {0, 1, 2, 3, 4};
  options.orientation_pairs = {{0, 1, false}, {1, 2, false}, {2, 3, false}, {3, 4, false}};
  const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, options);
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_LT((r.K - ps.scene.K).norm(), 1e-6 * ps.scene.K.norm());
  // Every view is upgraded, the ones outside the subset too.
  ASSERT_EQ(r.metric_decompositions.size(), 8u);
  for (const auto& d : r.metric_decompositions) {
    EXPECT_LT((d.K / d.K(2, 2) - ps.scene.K).norm(), 1e-6 * ps.scene.K.norm());
  }
  options.calibration_views = {0, 9, 2};
  EXPECT_EQ(SelfCalibrate(ps.reconstruction, options).status, SelfCalibrationStatus::kInvalidInput);
  options.calibration_views = {0, 1};
  EXPECT_EQ(SelfCalibrate(ps.reconstruction, options).status, SelfCalibrationStatus::kTooFewViews);
}

TEST(SelfCalibration, PlausibleK) {
  SelfCalibrationOptions options;
  Eigen::Matrix3d K;
  K << 1000, 5, 500, 0, 1100, 400, 0, 0, 1;
  EXPECT_TRUE(IsPlausibleK(K, options));
  K(0, 1) = 200;  // skew above 0.1 fx
  EXPECT_FALSE(IsPlausibleK(K, options));
  K(0, 1) = 0;
  K(1, 1) = 400;  // aspect 0.4
  EXPECT_FALSE(IsPlausibleK(K, options));
  K(1, 1) = -1000;
  EXPECT_FALSE(IsPlausibleK(K, options));
}

}  // namespace
}  // namespace quarch

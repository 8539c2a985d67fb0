#include "projective/bundle_adjustment.h"

#include <ceres/numeric_diff_cost_function.h>
#include <gtest/gtest.h>

#include <random>

#include "projective/normalization.h"
#include "projective/reprojection_error.h"
#include "tests/projective/synthetic_input.h"

namespace quarch {
namespace {

SyntheticScene Scene(int views, int points, double noise, uint64_t seed) {
  SyntheticSceneOptions o;
  o.num_views = views;
  o.num_points = points;
  o.pixel_noise = noise;
  o.missing_fraction = 0.2;
  o.seed = seed;
  return GenerateSyntheticScene(o);
}

// The truth in a random projective frame, cameras and points perturbed.
ProjectiveReconstruction Perturbed(const SyntheticScene& s, double magnitude, uint64_t seed) {
  ProjectiveReconstruction r = test::TruthReconstruction(s);
  std::mt19937_64 rng(seed);
  const Eigen::Matrix4d H = RandomProjectiveTransform(&rng, 0.3);
  const Eigen::Matrix4d Hinv = H.inverse();
  std::normal_distribution<double> normal(0, 1);
  for (auto& v : r.views) {
    v.P = v.P * Hinv;
    v.P /= v.P.norm();
    for (int k = 0; k < 12; ++k) v.P(k / 4, k % 4) += magnitude * 1e-3 * normal(rng);
  }
  for (auto& X : r.points) {
    X = H * X;
    X /= X.norm();
    for (int k = 0; k < 4; ++k) X(k) += magnitude * 1e-3 * normal(rng);
  }
  return r;
}

TEST(ProjectiveReprojectionError, ZeroAtTheTruth) {
  const SyntheticScene s = Scene(4, 50, 0.0, 1);
  const ProjectiveReconstruction r = test::TruthReconstruction(s);
  for (const auto& o : r.observations) {
    Eigen::Matrix<double, 3, 4, Eigen::RowMajor> P = r.views[o.view].P;
    Eigen::Vector4d X = r.points[o.point];
    double residual[2];
    ProjectiveReprojectionError f(o.xy);
    ASSERT_TRUE(f(P.data(), X.data(), residual));
    EXPECT_LT(std::abs(residual[0]) + std::abs(residual[1]), 1e-9);
  }
}

TEST(ProjectiveReprojectionError, JacobiansMatchNumericDifferentiation) {
  const SyntheticScene s = Scene(3, 20, 1.0, 2);
  const ProjectiveReconstruction r = Perturbed(s, 1.0, 3);
  std::unique_ptr<ceres::CostFunction> analytic;
  for (size_t k = 0; k < r.observations.size(); k += 7) {
    const auto& o = r.observations[k];
    Eigen::Matrix<double, 3, 4, Eigen::RowMajor> P = r.views[o.view].P;
    Eigen::Vector4d X = r.points[o.point];
    analytic.reset(ProjectiveReprojectionError::Create(o.xy));
    // Central differences with a small relative step (the function has a pole
    // at (P X)_3 = 0, so Ridders' large initial steps are not suitable here).
    ceres::NumericDiffOptions nd;
    nd.relative_step_size = 1e-7;
    ceres::NumericDiffCostFunction<ProjectiveReprojectionError, ceres::CENTRAL, 2, 12, 4> numeric(
        new ProjectiveReprojectionError(o.xy), ceres::TAKE_OWNERSHIP, 2, nd);
    const double* params[2] = {P.data(), X.data()};
    double ra[2], rn[2];
    Eigen::Matrix<double, 2, 12, Eigen::RowMajor> JPa, JPn;
    Eigen::Matrix<double, 2, 4, Eigen::RowMajor> JXa, JXn;
    double* ja[2] = {JPa.data(), JXa.data()};
    double* jn[2] = {JPn.data(), JXn.data()};
    ASSERT_TRUE(analytic->Evaluate(params, ra, ja));
    ASSERT_TRUE(numeric.Evaluate(params, rn, jn));
    EXPECT_NEAR(ra[0], rn[0], 1e-12);
    EXPECT_NEAR(ra[1], rn[1], 1e-12);
    EXPECT_LT((JPa - JPn).norm(), 1e-6 * JPa.norm());
    EXPECT_LT((JXa - JXn).norm(), 1e-6 * JXa.norm());
    // The analytic Jacobian (the one the solvers use) too.
    ProjectiveReprojectionCost exact(o.xy);
    double re[2];
    Eigen::Matrix<double, 2, 12, Eigen::RowMajor> JPe;
    Eigen::Matrix<double, 2, 4, Eigen::RowMajor> JXe;
    double* je[2] = {JPe.data(), JXe.data()};
    ASSERT_TRUE(exact.Evaluate(params, re, je));
    EXPECT_NEAR(re[0], rn[0], 1e-12);
    EXPECT_NEAR(re[1], rn[1], 1e-12);
    EXPECT_LT((JPe - JPn).norm(), 1e-6 * JPe.norm());
    EXPECT_LT((JXe - JXn).norm(), 1e-6 * JXe.norm());
    EXPECT_LT((JPe - JPa).norm(), 1e-12 * JPe.norm());
    EXPECT_LT((JXe - JXa).norm(), 1e-12 * JXe.norm());
    // With a scale (the BA's normalised coordinates): residual and Jacobians scale.
    ProjectiveReprojectionCost scaled(o.xy, 0.25);
    double rs[2];
    Eigen::Matrix<double, 2, 12, Eigen::RowMajor> JPs;
    Eigen::Matrix<double, 2, 4, Eigen::RowMajor> JXs;
    double* js[2] = {JPs.data(), JXs.data()};
    ASSERT_TRUE(scaled.Evaluate(params, rs, js));
    EXPECT_NEAR(rs[0], 0.25 * re[0], 1e-12);
    EXPECT_NEAR(rs[1], 0.25 * re[1], 1e-12);
    EXPECT_LT((JPs - 0.25 * JPe).norm(), 1e-12 * JPe.norm());
    EXPECT_LT((JXs - 0.25 * JXe).norm(), 1e-12 * JXe.norm());
  }
}

ProjectiveBundleAdjustmentOptions Options() {
  ProjectiveBundleAdjustmentOptions o;
  o.num_threads = 1;
  return o;
}

TEST(ProjectiveBundleAdjustment, ExactDataConvergesToZero) {
  const SyntheticScene s = Scene(6, 200, 0.0, 4);
  ProjectiveReconstruction r = Perturbed(s, 1.0, 5);
  ProjectiveBundleAdjustmentSummary summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(Options(), &r, &summary)) << summary.message;
  EXPECT_GT(summary.initial_rms_px, 0.1);
  EXPECT_LT(summary.final_rms_px, 1e-6) << summary.Summary();
  EXPECT_EQ(summary.num_negative_depths, 0);
  // Unit-norm gauge kept.
  for (const auto& v : r.views) EXPECT_NEAR(v.P.norm(), 1.0, 1e-12);
  for (const auto& X : r.points) EXPECT_NEAR(X.norm(), 1.0, 1e-12);
}

TEST(ProjectiveBundleAdjustment, NoisyDataReachesTheMaximumLikelihood) {
  const SyntheticScene s = Scene(6, 200, 1.0, 6);
  // ML value: BA started from the truth.
  ProjectiveReconstruction ml = test::TruthReconstruction(s);
  ProjectiveBundleAdjustmentOptions o = Options();
  o.outlier_threshold_px = 0;  // no removal: same observations
  ProjectiveBundleAdjustmentSummary ml_summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(o, &ml, &ml_summary));
  ProjectiveReconstruction r = Perturbed(s, 1.0, 7);
  ProjectiveBundleAdjustmentSummary summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(o, &r, &summary));
  // RMS of the 2D residual norms: sqrt(2 (1 - dof / (2N))) px for 1 px noise.
  EXPECT_GT(ml_summary.final_rms_px, 1.0);
  EXPECT_LT(ml_summary.final_rms_px, 1.3);
  EXPECT_NEAR(summary.final_rms_px, ml_summary.final_rms_px, 1e-4 * ml_summary.final_rms_px);
}

// The slow-progress stop: with a tolerance no iterate near the minimum can
// meet (90 % over 2 iterations) both passes stop after a few iterations and
// say why; off (0), they run to Ceres' own tolerances.
TEST(ProjectiveBundleAdjustment, SlowProgressStopsAPass) {
  const SyntheticScene s = Scene(6, 200, 1.0, 6);
  const ProjectiveReconstruction start = Perturbed(s, 1.0, 7);
  ProjectiveBundleAdjustmentOptions o = Options();
  o.slow_progress_iterations = 2;
  o.slow_progress_tolerance = 0.9;
  ProjectiveReconstruction r = start;
  ProjectiveBundleAdjustmentSummary summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(o, &r, &summary)) << summary.message;
  EXPECT_NE(summary.message.find("pass 1: Slow progress"), std::string::npos) << summary.message;
  EXPECT_NE(summary.message.find("pass 2: Slow progress"), std::string::npos) << summary.message;
  EXPECT_LE(summary.num_iterations, 2 * 8) << summary.message;
  EXPECT_LT(summary.final_rms_px, summary.initial_rms_px);
  o.slow_progress_tolerance = 0;
  r = start;
  ProjectiveBundleAdjustmentSummary full;
  ASSERT_TRUE(ProjectiveBundleAdjust(o, &r, &full)) << full.message;
  EXPECT_EQ(full.message.find("Slow progress"), std::string::npos) << full.message;
  EXPECT_GT(full.num_iterations, summary.num_iterations);
  EXPECT_NEAR(full.final_rms_px, summary.final_rms_px, 1e-3 * full.final_rms_px);
  ProjectiveBundleAdjustmentOptions bad = Options();
  bad.slow_progress_iterations = 0;
  EXPECT_FALSE(bad.Check());
}

TEST(ProjectiveBundleAdjustment, RemovesOutliers) {
  const SyntheticScene s = Scene(6, 200, 1.0, 8);
  ProjectiveReconstruction ml = test::TruthReconstruction(s);
  ProjectiveBundleAdjustmentOptions ml_options = Options();
  ml_options.outlier_threshold_px = 0;
  ProjectiveBundleAdjustmentSummary ml_summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(ml_options, &ml, &ml_summary));
  ProjectiveReconstruction r = Perturbed(s, 0.5, 9);
  int injected = 0;
  for (size_t k = 0; k < r.observations.size(); k += 20) {  // 5% gross outliers
    r.observations[k].xy += Eigen::Vector2d(25, -15);
    ++injected;
  }
  ProjectiveBundleAdjustmentOptions o = Options();
  o.loss = ProjectiveBundleAdjustmentOptions::Loss::kCauchy;
  ProjectiveBundleAdjustmentSummary summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(o, &r, &summary)) << summary.message;
  EXPECT_GE(summary.num_observations_removed, injected);
  EXPECT_LE(summary.num_observations_removed, injected + 10);
  EXPECT_LT(summary.final_rms_px, 1.02 * ml_summary.final_rms_px);
  EXPECT_NEAR(ReprojectionRMS(r), summary.final_rms_px, 1e-12);
  EXPECT_EQ(summary.outlier_threshold_px, o.outlier_threshold_px);
}

TEST(FilterObservations, ReindexesPoints) {
  const SyntheticScene s = Scene(3, 10, 0.0, 10);
  ProjectiveReconstruction r = test::TruthReconstruction(s);
  // Spoil every observation of point 0 but one, and one of point 1.
  for (auto& o : r.observations) {
    if (o.point == 0 && o.view > 0) o.xy.x() += 100;
  }
  int removed_points = 0;
  std::vector<int> index;
  const int before = static_cast<int>(r.observations.size());
  const int removed = FilterObservations(4.0, 2, &r, &removed_points, &index);
  EXPECT_GE(removed, 1);
  EXPECT_EQ(removed_points, 1);
  EXPECT_EQ(index[0], -1);
  EXPECT_EQ(index[1], 0);
  EXPECT_EQ(r.num_points(), s.num_points() - 1);
  EXPECT_EQ(static_cast<int>(r.observations.size()), before - removed - 1);
  EXPECT_LT(ReprojectionRMS(r), 1e-9);
}

}  // namespace
}  // namespace quarch

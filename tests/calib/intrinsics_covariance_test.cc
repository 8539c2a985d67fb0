#include "calib/intrinsics_covariance.h"

#include <gtest/gtest.h>

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <cmath>
#include <memory>
#include <random>

#include "tests/calib/metric_scene.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

// The paper's protocol (synthetic_scene.h) with these sizes, noise and seed.
SyntheticScene Scene(int views, int points, double noise, uint64_t seed) {
  SyntheticSceneOptions so;
  so.num_views = views;
  so.num_points = points;
  so.pixel_noise = noise;
  so.seed = seed;
  return GenerateSyntheticScene(so);
}

MetricCamera TrueCamera(MetricCameraModel model, const SyntheticScene& scene) {
  return MetricCameraFromK(model, scene.K, scene.width, scene.height);
}

void AddNoise(double sigma, uint64_t seed, MetricReconstruction* r) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  for (auto& o : r->observations) {
    const double a = normal(rng), b = normal(rng);
    o.xy += Eigen::Vector2d(a, b);
  }
}

// The same covariance from Ceres (ceres::Covariance, dense SVD of the whole
// Jacobian) on the problem of the BA's gauge: the reference pose constant,
// one translation coordinate of the farthest view held. Returns
// (J'J)^-1 for the camera parameters (without s^2), free ones only in `free`.
Eigen::MatrixXd CeresCameraCovariance(const MetricReconstruction& r, MetricCamera camera,
                                      const std::vector<int>& held) {
  std::vector<Eigen::Vector4d> q(r.num_views());
  std::vector<Eigen::Vector3d> t(r.num_views());
  std::vector<Eigen::Vector3d> X = r.points;
  for (int i = 0; i < r.num_views(); ++i) {
    Eigen::Quaterniond qq(r.views[i].R);
    q[i] << qq.w(), qq.x(), qq.y(), qq.z();
    t[i] = r.views[i].t;
  }
  ceres::Problem problem;
  for (const auto& o : r.observations) {
    problem.AddResidualBlock(CreateMetricReprojectionCost(camera.model, o.xy), nullptr,
                             q[o.view].data(), t[o.view].data(), X[o.point].data(),
                             camera.params.data());
  }
  int sv = -1;
  double best = -1;
  for (int i = 1; i < r.num_views(); ++i) {
    const double d = (r.views[i].Center() - r.views[0].Center()).norm();
    if (d > best) {
      best = d;
      sv = i;
    }
  }
  int sc = 0;
  (r.views[sv].R * (r.views[0].Center() - r.views[sv].Center())).cwiseAbs().maxCoeff(&sc);
  for (int i = 0; i < r.num_views(); ++i) {
    if (i == 0) {
      problem.SetParameterBlockConstant(q[i].data());
      problem.SetParameterBlockConstant(t[i].data());
      continue;
    }
    problem.SetManifold(q[i].data(), new ceres::QuaternionManifold());
    if (i == sv) problem.SetManifold(t[i].data(), new ceres::SubsetManifold(3, {sc}));
  }
  if (!held.empty()) {
    problem.SetManifold(camera.params.data(),
                        new ceres::SubsetManifold(static_cast<int>(camera.params.size()), held));
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> blocks = {
      {camera.params.data(), camera.params.data()}};
  EXPECT_TRUE(covariance.Compute(blocks, &problem));
  const int n = static_cast<int>(camera.params.size());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> C(n, n);
  EXPECT_TRUE(covariance.GetCovarianceBlock(camera.params.data(), camera.params.data(), C.data()));
  return C;
}

// A level orbit (planar motion) of 8 views, noise-free, every point seen by
// every view; wobble_deg > 0 tilts the views (elevation and roll oscillate).
SyntheticScene OrbitScene(double wobble_deg) {
  SyntheticSceneOptions so;
  so.path = SyntheticSceneOptions::Path::kOrbit;
  so.orbit_wobble_deg = wobble_deg;
  so.num_views = 8;
  so.num_points = 600;
  so.seed = 5;
  return GenerateSyntheticScene(so);
}

TEST(IntrinsicsCovariance, MatchesCeresCovariance) {
  // The Schur reduction against Ceres' dense covariance of the whole problem,
  // for a two-focal model and a distortion model with held parameters.
  const SyntheticScene scene = Scene(6, 150, 0.5, 3);
  MetricReconstruction r = test::TrueMetricReconstruction(scene);
  for (MetricCameraModel model : {MetricCameraModel::kPinhole, MetricCameraModel::kOpenCV}) {
    const MetricCamera camera = TrueCamera(model, scene);
    const std::vector<int> held =
        model == MetricCameraModel::kOpenCV ? std::vector<int>{5, 6, 7} : std::vector<int>{};
    IntrinsicsCovarianceOptions options;
    options.min_sigma_px = 0;
    const IntrinsicsCovariance cov = EstimateIntrinsicsCovariance(r, camera, held, options);
    ASSERT_TRUE(cov.success) << cov.message;
    const Eigen::MatrixXd ceres_cov = CeresCameraCovariance(r, camera, held);
    const double s2 = cov.sigma_px * cov.sigma_px;
    ASSERT_GT(s2, 0);
    const Eigen::MatrixXd ours = cov.covariance / s2;
    EXPECT_LT((ours - ceres_cov).norm(), 1e-6 * ceres_cov.norm())
        << "ours\n" << ours << "\nceres\n" << ceres_cov;
    for (int i : held) EXPECT_EQ(cov.stddev[i], 0.0);
    EXPECT_EQ(cov.num_residuals, 2 * static_cast<int>(r.observations.size()));
  }
}

TEST(IntrinsicsCovariance, PredictsTheSpreadOfTheBundleAdjustment) {
  // Monte Carlo: the BA on independent noise draws; the spread of its focal
  // lengths and principal point matches the predicted standard deviations.
  const SyntheticScene scene = Scene(8, 300, 0.0, 11);  // noise added per trial
  const double sigma = 0.5;
  const int trials = 40;
  std::vector<Eigen::Vector4d> estimates;
  Eigen::Vector4d predicted = Eigen::Vector4d::Zero();
  for (int k = 0; k < trials; ++k) {
    MetricReconstruction r = test::TrueMetricReconstruction(scene);
    AddNoise(sigma, 100 + k, &r);
    MetricBundleAdjustmentOptions options;
    options.outlier_threshold_px = 0;  // one least-squares pass
    options.loss = MetricBundleAdjustmentOptions::Loss::kTrivial;
    options.num_threads = 1;
    MetricCamera camera;
    MetricBundleAdjustmentSummary summary;
    ASSERT_TRUE(MetricBundleAdjust(options, scene.K, scene.width, scene.height, &r, &camera,
                                   &summary))
        << summary.message;
    const IntrinsicsCovariance cov = EstimateIntrinsicsCovariance(r, camera, {});
    ASSERT_TRUE(cov.success) << cov.message;
    estimates.push_back(Eigen::Map<const Eigen::Vector4d>(camera.params.data()));
    for (int i = 0; i < 4; ++i) predicted(i) += cov.stddev[i] / trials;
    EXPECT_NEAR(cov.sigma_px, sigma, 0.05);
  }
  Eigen::Vector4d mean = Eigen::Vector4d::Zero();
  for (const auto& e : estimates) mean += e / trials;
  Eigen::Vector4d spread = Eigen::Vector4d::Zero();
  for (const auto& e : estimates) spread += (e - mean).cwiseAbs2() / (trials - 1);
  spread = spread.cwiseSqrt();
  for (int i = 0; i < 4; ++i) {
    // 40 draws: the sample deviation is within ~25 % of the true one (2 sigma).
    EXPECT_GT(spread(i), 0.6 * predicted(i)) << i;
    EXPECT_LT(spread(i), 1.4 * predicted(i)) << i;
  }
}

TEST(IntrinsicsCovariance, PlanarMotionIsUndetermined) {
  // A level orbit is critical (zero skew does not help: fy and cy move along
  // a one-parameter family); a few degrees of tilt and roll resolve it.
  const MetricCameraModel model = MetricCameraModel::kPinhole;
  const SyntheticScene orbit = OrbitScene(0.0);
  const IntrinsicsCovariance critical = EstimateIntrinsicsCovariance(
      test::TrueMetricReconstruction(orbit), TrueCamera(model, orbit), {});
  ASSERT_TRUE(critical.success) << critical.message;
  EXPECT_GT(critical.max_relative_stddev, 1.0) << critical.message;
  // The undetermined direction (PINHOLE: fx, fy, cx, cy): with the rotation
  // axis a = (0, a_y, a_z) in the camera frame (no roll), omega* + b K a a' K'
  // is K U U' K' with U upper triangular, U(0, 1) = U(0, 2) = 0, U(0, 0) = 1,
  // and K U / U(2, 2) keeps cx and zero skew: fx, fy and cy move, cx does not.
  SCOPED_TRACE(::testing::Message() << "weakest direction "
                                    << critical.weakest_direction.transpose());
  EXPECT_LT(std::abs(critical.weakest_direction(2)), 1e-3);
  EXPECT_GT(std::abs(critical.weakest_direction(1)), 0.1);
  EXPECT_GT(std::abs(critical.weakest_direction(3)), 0.1);

  const SyntheticScene tilted = OrbitScene(10.0);
  const IntrinsicsCovariance determined = EstimateIntrinsicsCovariance(
      test::TrueMetricReconstruction(tilted), TrueCamera(model, tilted), {});
  ASSERT_TRUE(determined.success) << determined.message;
  // Noise-free: s is floored at 0.1 px.
  EXPECT_LT(determined.max_relative_stddev, 0.01) << determined.message;
}

TEST(IntrinsicsCovariance, GaugeAndViewOrderDoNotMatter) {
  const SyntheticScene scene = Scene(7, 200, 0.3, 8);
  MetricReconstruction r = test::TrueMetricReconstruction(scene);
  const MetricCamera camera = TrueCamera(MetricCameraModel::kPinhole, scene);
  const IntrinsicsCovariance a = EstimateIntrinsicsCovariance(r, camera, {});
  // Reverse the views (another reference and scale view) and move the whole
  // reconstruction by a similarity.
  MetricReconstruction s = r;
  std::reverse(s.views.begin(), s.views.end());
  for (auto& o : s.observations) o.view = r.num_views() - 1 - o.view;
  const Eigen::Matrix3d Q = AxisAngleRotation(Eigen::Vector3d(1, 2, 3).normalized(), 0.7);
  const Eigen::Vector3d T(0.3, -1.0, 2.0);
  const double scale = 2.5;
  for (auto& X : s.points) X = scale * Q * X + T;
  for (auto& v : s.views) {
    // x = R X + t = R Q' (X' - T) / scale + t  ->  R' = R Q', t' = scale t - R' T.
    v.R = v.R * Q.transpose();
    v.t = scale * v.t - v.R * T;
  }
  const IntrinsicsCovariance b = EstimateIntrinsicsCovariance(s, camera, {});
  ASSERT_TRUE(a.success && b.success);
  EXPECT_LT((a.covariance - b.covariance).norm(), 1e-6 * a.covariance.norm());
}

TEST(IntrinsicsCovariance, LeavesOutViewsItsPointsDoNotDetermine) {
  // View 3 keeps two of its observations (a pose of 6 unknowns from 4
  // residuals): its pose block is singular, the view is left out, and the
  // result is the estimate without its observations, which can only be less
  // certain than with all of view 3's observations.
  const SyntheticScene scene = Scene(7, 200, 0.3, 8);
  const MetricReconstruction full = test::TrueMetricReconstruction(scene);
  const MetricCamera camera = TrueCamera(MetricCameraModel::kPinhole, scene);
  MetricReconstruction weak = full, without = full;
  weak.observations.clear();
  without.observations.clear();
  int kept_of_view3 = 0;
  for (const auto& o : full.observations) {
    if (o.view != 3) {
      weak.observations.push_back(o);
      without.observations.push_back(o);
    } else if (kept_of_view3 < 2) {
      weak.observations.push_back(o);
      ++kept_of_view3;
    }
  }
  ASSERT_EQ(kept_of_view3, 2);
  const IntrinsicsCovariance a = EstimateIntrinsicsCovariance(weak, camera, {});
  ASSERT_TRUE(a.success) << a.message;
  EXPECT_EQ(a.views_left_out, std::vector<int>{3});
  EXPECT_NE(a.message.find("left out"), std::string::npos) << a.message;
  const IntrinsicsCovariance b = EstimateIntrinsicsCovariance(without, camera, {});
  ASSERT_TRUE(b.success) << b.message;
  EXPECT_TRUE(b.views_left_out.empty());
  EXPECT_LT((a.covariance - b.covariance).norm(), 1e-9 * b.covariance.norm());
  // Less certain than with every observation of view 3 (on the same s).
  const IntrinsicsCovariance c = EstimateIntrinsicsCovariance(full, camera, {});
  ASSERT_TRUE(c.success) << c.message;
  const double ra = a.sigma_px * a.sigma_px, rc = c.sigma_px * c.sigma_px;
  const Eigen::MatrixXd diff = a.covariance / std::max(ra, 0.01) - c.covariance / std::max(rc, 0.01);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(diff);
  EXPECT_GT(es.eigenvalues().minCoeff(), -1e-9 * c.covariance.norm() / std::max(rc, 0.01));
  // Without leaving out (no rounds) it fails and says why.
  IntrinsicsCovarianceOptions no_rounds;
  no_rounds.max_rounds_leaving_out_views = 0;
  const IntrinsicsCovariance d = EstimateIntrinsicsCovariance(weak, camera, {}, no_rounds);
  EXPECT_FALSE(d.success);
  EXPECT_NE(d.message.find("not determined"), std::string::npos) << d.message;
}

TEST(IntrinsicsCovariance, RefusesTooFewViews) {
  const SyntheticScene scene = Scene(3, 50, 0.0, 0);
  MetricReconstruction r = test::TrueMetricReconstruction(scene);
  // Keep only the observations of view 0.
  std::vector<ProjectiveObservation> kept;
  for (const auto& o : r.observations) {
    if (o.view == 0) kept.push_back(o);
  }
  r.observations = kept;
  const IntrinsicsCovariance cov =
      EstimateIntrinsicsCovariance(r, TrueCamera(MetricCameraModel::kPinhole, scene), {});
  EXPECT_FALSE(cov.success);
  EXPECT_FALSE(cov.message.empty());
}

}  // namespace
}  // namespace quarch

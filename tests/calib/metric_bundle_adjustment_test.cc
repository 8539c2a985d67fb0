#include "calib/metric_bundle_adjustment.h"

#include <gtest/gtest.h>

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <random>
#include <set>

#include "calib/self_calibration.h"
#include "calib/util/check.h"
#include "tests/calib/metric_scene.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

const MetricCameraModel kAllModels[] = {MetricCameraModel::kPinhole,
                                        MetricCameraModel::kSimpleRadial,
                                        MetricCameraModel::kRadial, MetricCameraModel::kOpenCV};

SyntheticSceneOptions SceneOptions(uint64_t seed) {
  SyntheticSceneOptions o;
  o.num_views = 12;
  o.num_points = 800;
  o.seed = seed;
  return o;
}

MetricReconstruction ToMetric(const SyntheticScene& scene) {
  return test::TrueMetricReconstruction(scene);
}

using test::HandProject;
using test::Reproject;

void Perturb(uint64_t seed, double rotation_deg, double translation, double point,
             MetricReconstruction* r) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto random_vector = [&]() {
    const double a = normal(rng), b = normal(rng), c = normal(rng);
    return Eigen::Vector3d(a, b, c);
  };
  for (auto& v : r->views) {
    const Eigen::Vector3d axis = random_vector().normalized();
    v.R = AxisAngleRotation(axis, rotation_deg * M_PI / 180.0) * v.R;
    v.t += translation * random_vector();
  }
  for (auto& X : r->points) X += point * random_vector();
}

// K with both focal lengths times focal_factor and the principal point moved
// by (+pp_offset, -pp_offset).
Eigen::Matrix3d OffsetK(const Eigen::Matrix3d& K, double focal_factor, double pp_offset) {
  Eigen::Matrix3d out = K;
  out(0, 0) *= focal_factor;
  out(1, 1) *= focal_factor;
  out(0, 2) += pp_offset;
  out(1, 2) -= pp_offset;
  return out;
}

std::vector<double> RandomParams(MetricCameraModel model, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  MetricCamera c;
  Eigen::Matrix3d K;
  K << 300 + 20 * u(*rng), 0, 128 + 10 * u(*rng), 0, 310 + 20 * u(*rng), 120 + 10 * u(*rng), 0,
      0, 1;
  c = MetricCameraFromK(model, K, 256, 256);
  const std::vector<int> extra = MetricCameraModelExtraIdxs(model);
  for (size_t i = 0; i < extra.size(); ++i) {
    c.params[extra[i]] = (i < 2 ? 0.1 : 0.005) * u(*rng);
  }
  return c.params;
}

// ---------------------------------------------------------------------------

TEST(MetricCameraModels, NamesIdsAndColmapConversion) {
  const char* names[] = {"PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"};
  const int ids[] = {1, 2, 3, 4};
  const int sizes[] = {4, 4, 5, 8};
  for (int i = 0; i < 4; ++i) {
    const MetricCameraModel m = kAllModels[i];
    EXPECT_STREQ(MetricCameraModelName(m), names[i]);
    EXPECT_EQ(static_cast<int>(m), ids[i]);
    EXPECT_EQ(MetricCameraModelNumParams(m), sizes[i]);
    MetricCameraModel parsed;
    ASSERT_TRUE(MetricCameraModelFromName(names[i], &parsed));
    EXPECT_EQ(parsed, m);
    ASSERT_TRUE(MetricCameraModelFromId(ids[i], &parsed));
    EXPECT_EQ(parsed, m);
    const size_t total = MetricCameraModelFocalIdxs(m).size() +
                         MetricCameraModelPrincipalPointIdxs(m).size() +
                         MetricCameraModelExtraIdxs(m).size();
    EXPECT_EQ(static_cast<int>(total), sizes[i]);

    std::mt19937_64 rng(i);
    MetricCamera camera;
    camera.model = m;
    camera.width = 256;
    camera.height = 200;
    camera.params = RandomParams(m, &rng);
    int id = -1;
    std::vector<double> params;
    MetricCameraToColmap(camera, &id, &params);
    EXPECT_EQ(id, ids[i]);
    EXPECT_EQ(params, camera.params);
    MetricCamera back;
    ASSERT_TRUE(MetricCameraFromColmap(id, params, 256, 200, &back));
    EXPECT_EQ(back.model, m);
    EXPECT_EQ(back.params, camera.params);
    EXPECT_FALSE(MetricCameraFromColmap(id, std::vector<double>(params.size() + 1), 256, 200,
                                        &back));
  }
  MetricCameraModel m;
  EXPECT_FALSE(MetricCameraModelFromName("SIMPLE_PINHOLE", &m));
  EXPECT_FALSE(MetricCameraModelFromName("pinhole", &m));
  EXPECT_FALSE(MetricCameraModelFromId(0, &m));  // SIMPLE_PINHOLE: not offered
  EXPECT_FALSE(MetricCameraModelFromId(5, &m));
  MetricCamera c;
  EXPECT_FALSE(MetricCameraFromColmap(0, {300, 128, 128}, 256, 256, &c));
}

TEST(MetricCameraModels, FromKDropsSkewAndAveragesFocal) {
  Eigen::Matrix3d K;
  K << 310, 2.5, 130, 0, 290, 120, 0, 0, 1;
  double skew = 0;
  MetricCamera pinhole = MetricCameraFromK(MetricCameraModel::kPinhole, 2 * K, 256, 256, &skew);
  EXPECT_DOUBLE_EQ(skew, 2.5);
  EXPECT_EQ(pinhole.params, (std::vector<double>{310, 290, 130, 120}));
  MetricCamera sr = MetricCameraFromK(MetricCameraModel::kSimpleRadial, K, 256, 256);
  EXPECT_EQ(sr.params, (std::vector<double>{300, 130, 120, 0}));
  MetricCamera radial = MetricCameraFromK(MetricCameraModel::kRadial, K, 256, 256);
  EXPECT_EQ(radial.params, (std::vector<double>{300, 130, 120, 0, 0}));
  MetricCamera opencv = MetricCameraFromK(MetricCameraModel::kOpenCV, K, 256, 256);
  EXPECT_EQ(opencv.params, (std::vector<double>{310, 290, 130, 120, 0, 0, 0, 0}));
  Eigen::Matrix3d K0 = K;
  K0(0, 1) = 0;
  EXPECT_LT((opencv.K() - K0).norm(), 1e-12);
}

// (c) Each model's projection against COLMAP's formula written out by hand,
// and against values computed with pycolmap 4.2.1 (Camera.img_from_cam; these
// four models are unchanged since COLMAP 3.8).
TEST(MetricCameraModels, ProjectionMatchesColmap) {
  struct Case {
    MetricCameraModel model;
    std::vector<double> params;
    double expected[3][2];
  };
  const Case cases[] = {
      {MetricCameraModel::kPinhole,
       {310.5, 295.25, 130.75, 121.5},
       {{161.8, 62.45}, {22.075, 201.2175}, {261.16, 213.0275}}},
      {MetricCameraModel::kSimpleRadial,
       {301.0, 127.5, 131.25, -0.12},
       {{157.4194, 71.4112}, {24.6202468, 210.61438104}, {249.786066, 221.508763}}},
      {MetricCameraModel::kRadial,
       {299.0, 126.0, 129.5, -0.15, 0.04},
       {{155.67874, 70.14252}, {24.25746516424, 207.987098301872}, {246.819921495, 218.6766087225}}},
      {MetricCameraModel::kOpenCV,
       {305.0, 298.0, 125.5, 133.0, -0.11, 0.03, 0.002, -0.0015},
       {{155.7781125, 73.81869},
        {20.6054363351, 212.110592644008},
        {249.91833851875, 222.97726567125}}},
  };
  const double uv[3][2] = {{0.1, -0.2}, {-0.35, 0.27}, {0.42, 0.31}};
  for (const Case& c : cases) {
    MetricCamera camera;
    camera.model = c.model;
    camera.width = camera.height = 256;
    camera.params = c.params;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d x = camera.WorldToImage(Eigen::Vector2d(uv[k][0], uv[k][1]));
      EXPECT_NEAR(x(0), c.expected[k][0], 1e-9) << MetricCameraModelName(c.model);
      EXPECT_NEAR(x(1), c.expected[k][1], 1e-9) << MetricCameraModelName(c.model);
      const Eigen::Vector2d h = HandProject(c.model, c.params, uv[k][0], uv[k][1]);
      EXPECT_NEAR(x(0), h(0), 1e-9);
      EXPECT_NEAR(x(1), h(1), 1e-9);
      // Through a camera-frame point at depth 2.5.
      const Eigen::Vector2d y = camera.CamToImage(2.5 * Eigen::Vector3d(uv[k][0], uv[k][1], 1));
      EXPECT_NEAR((y - x).norm(), 0, 1e-9);
    }
    // Random points against the hand formula.
    std::mt19937_64 rng(static_cast<int>(c.model));
    std::uniform_real_distribution<double> u(-0.6, 0.6);
    for (int k = 0; k < 100; ++k) {
      const double a = u(rng), b = u(rng);
      EXPECT_LT((camera.WorldToImage(Eigen::Vector2d(a, b)) - HandProject(c.model, c.params, a, b))
                    .norm(),
                1e-9);
    }
  }
}

// (b) The autodiff Jacobian of the residual against central numeric differences.
template <typename Model>
void CheckJacobians(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  using Functor = MetricReprojectionError<Model>;
  constexpr int N = Model::kNumParams;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::Quaterniond q(Eigen::AngleAxisd(0.5 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
    Eigen::Vector4d qvec(q.w(), q.x(), q.y(), q.z());
    Eigen::Vector3d tvec(0.2 * u(rng), 0.2 * u(rng), 3 + u(rng));
    Eigen::Vector3d X(u(rng), u(rng), u(rng));
    std::vector<double> params = RandomParams(Model::kModel, &rng);
    const Eigen::Vector2d xy(128 + 50 * u(rng), 128 + 50 * u(rng));
    ceres::AutoDiffCostFunction<Functor, 2, 4, 3, 3, N> autodiff(new Functor(xy));
    ceres::NumericDiffOptions nd_options;
    nd_options.relative_step_size = 1e-7;
    ceres::NumericDiffCostFunction<Functor, ceres::CENTRAL, 2, 4, 3, 3, N> numeric(
        new Functor(xy), ceres::TAKE_OWNERSHIP, 2, nd_options);
    const double* blocks[] = {qvec.data(), tvec.data(), X.data(), params.data()};
    const int sizes[] = {4, 3, 3, N};
    double ra[2], rn[2];
    std::vector<std::vector<double>> ja(4), jn(4);
    double* pa[4];
    double* pn[4];
    for (int b = 0; b < 4; ++b) {
      ja[b].resize(2 * sizes[b]);
      jn[b].resize(2 * sizes[b]);
      pa[b] = ja[b].data();
      pn[b] = jn[b].data();
    }
    ASSERT_TRUE(autodiff.Evaluate(blocks, ra, pa));
    ASSERT_TRUE(numeric.Evaluate(blocks, rn, pn));
    EXPECT_NEAR(ra[0], rn[0], 1e-12);
    EXPECT_NEAR(ra[1], rn[1], 1e-12);
    for (int b = 0; b < 4; ++b) {
      double scale = 1.0;
      for (double v : ja[b]) scale = std::max(scale, std::abs(v));
      for (int k = 0; k < 2 * sizes[b]; ++k) {
        EXPECT_NEAR(ja[b][k], jn[b][k], 1e-6 * scale)
            << MetricCameraModelName(Model::kModel) << " block " << b << " entry " << k;
      }
    }
  }
}

TEST(MetricReprojectionError, JacobianMatchesNumericDifferentiation) {
  CheckJacobians<PinholeModel>(1);
  CheckJacobians<SimpleRadialModel>(2);
  CheckJacobians<RadialModel>(3);
  CheckJacobians<OpenCVModel>(4);
}

// (a) Noise-free data at the truth: zero residual and zero gradient (Ceres'
// evaluation of the full problem), for each model (with distortion in the data).
TEST(MetricBundleAdjustment, NoiseFreeTruthHasZeroResidualAndGradient) {
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(11));
  for (MetricCameraModel model : kAllModels) {
    MetricCamera camera = MetricCameraFromK(model, scene.K, scene.width, scene.height);
    for (int i : MetricCameraModelExtraIdxs(model)) camera.params[i] = 0.01 * (i % 2 ? -1 : 1);
    MetricReconstruction r = ToMetric(scene);
    Reproject(scene, model, camera.params, 0.0, 0, &r);
    std::vector<Eigen::Vector4d> qvec;
    std::vector<Eigen::Vector3d> tvec = scene.t;
    for (const auto& R : scene.R) {
      const Eigen::Quaterniond q(R);
      qvec.emplace_back(q.w(), q.x(), q.y(), q.z());
    }
    ceres::Problem problem;
    for (const auto& o : r.observations) {
      problem.AddResidualBlock(CreateMetricReprojectionCost(model, o.xy), nullptr,
                               qvec[o.view].data(), tvec[o.view].data(), r.points[o.point].data(),
                               camera.params.data());
    }
    double cost = -1;
    std::vector<double> gradient;
    ASSERT_TRUE(problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, &gradient,
                                 nullptr));
    EXPECT_LT(cost, 1e-18) << MetricCameraModelName(model);
    double max_gradient = 0;
    for (double g : gradient) max_gradient = std::max(max_gradient, std::abs(g));
    EXPECT_LT(max_gradient, 1e-7) << MetricCameraModelName(model);

    // The BA from the truth stays there.
    MetricBundleAdjustmentOptions options;
    options.camera_model = model;
    options.num_threads = 1;
    MetricCamera refined = camera;
    MetricBundleAdjustmentSummary summary;
    MetricReconstruction r2 = r;
    ASSERT_TRUE(MetricBundleAdjustCamera(options, &r2, &refined, &summary)) << summary.message;
    EXPECT_LT(summary.initial_rms_px, 1e-9);
    EXPECT_LT(summary.final_rms_px, 1e-6);
    EXPECT_EQ(summary.num_observations_removed, 0);
    EXPECT_EQ(summary.num_observations_kept, static_cast<int>(r.observations.size()));
    for (size_t i = 0; i < camera.params.size(); ++i) {
      EXPECT_NEAR(refined.params[i], camera.params[i], 1e-6 * std::max(1.0, std::abs(camera.params[i])));
    }
  }
}

// (d) 0.5 px noise, perturbed start (focal +3%, principal point 10 px off,
// poses and points perturbed): K recovered (focal within 0.5%, principal point
// within 2 px), final RMS at the noise level.
TEST(MetricBundleAdjustment, RecoversKFromPerturbedStart) {
  // 2000 points in 12 views: the focal length's standard deviation at 0.5 px is
  // then about 0.1% (about 0.25% with 800 points), well inside the tolerance.
  SyntheticSceneOptions so = SceneOptions(21);
  so.num_points = 2000;
  so.pixel_noise = 0.5;
  so.aspect_ratio = 1.05;
  so.principal_point_x = 120;
  so.principal_point_y = 135;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  for (MetricCameraModel model : {MetricCameraModel::kPinhole, MetricCameraModel::kOpenCV}) {
    MetricReconstruction r = ToMetric(scene);
    Perturb(5, 0.5, 0.02, 0.02, &r);
    const MetricView view0 = r.views[0];
    Eigen::Matrix3d K = scene.K;
    K(0, 0) *= 1.03;
    K(1, 1) *= 1.03;
    K(0, 2) += 10;
    K(1, 2) -= 10;
    K(0, 1) = 1.5;  // a small self-calibrated skew: dropped
    MetricBundleAdjustmentOptions options;
    options.camera_model = model;
    options.num_threads = 2;
    MetricCamera camera;
    MetricBundleAdjustmentSummary summary;
    std::vector<int> index;
    ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary,
                                   &index))
        << summary.message;
    SCOPED_TRACE(summary.Summary());
    std::cout << summary.Summary() << "\n";
    EXPECT_DOUBLE_EQ(summary.dropped_skew, 1.5);
    EXPECT_NE(summary.input_rms_px, summary.initial_rms_px);
    EXPECT_GT(summary.initial_rms_px, 5.0);
    EXPECT_NEAR(camera.FocalLengthX() / scene.K(0, 0), 1.0, 0.005);
    EXPECT_NEAR(camera.FocalLengthY() / scene.K(1, 1), 1.0, 0.005);
    EXPECT_NEAR(camera.PrincipalPointX(), scene.K(0, 2), 2.0);
    EXPECT_NEAR(camera.PrincipalPointY(), scene.K(1, 2), 2.0);
    // 2D residual norm RMS for 0.5 px per coordinate: 0.5 sqrt(2) = 0.707 (less
    // the degrees of freedom fitted).
    EXPECT_GT(summary.final_rms_px, 0.55);
    EXPECT_LT(summary.final_rms_px, 0.75);
    EXPECT_EQ(summary.termination_type, "CONVERGENCE");
    EXPECT_EQ(summary.num_views, scene.num_views());
    EXPECT_LE(summary.num_observations_removed, static_cast<int>(0.01 * r.observations.size()));
    EXPECT_EQ(static_cast<int>(index.size()), scene.num_points());
    EXPECT_EQ(summary.final_params, camera.params);
    EXPECT_GT(summary.num_iterations_first_pass, 1);
    // Gauge: the reference pose is exactly where it started.
    EXPECT_EQ(summary.gauge_reference_view, 0);
    EXPECT_LT((r.views[0].R - view0.R).norm(), 1e-12);
    EXPECT_LT((r.views[0].t - view0.t).norm(), 1e-12);
    ASSERT_GT(summary.gauge_scale_view, 0);
    EXPECT_GE(summary.gauge_scale_coordinate, 0);
  }
}

// Noise-free data with distortion, perturbed start: every model converges to
// the truth exactly (no bias in the model or the gauge).
TEST(MetricBundleAdjustment, NoiseFreeConvergesToTruthFromPerturbedStart) {
  SyntheticSceneOptions so = SceneOptions(25);
  so.aspect_ratio = 1.05;
  so.principal_point_x = 120;
  so.principal_point_y = 135;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  for (MetricCameraModel model : kAllModels) {
    SCOPED_TRACE(MetricCameraModelName(model));
    MetricCamera truth = MetricCameraFromK(model, scene.K, scene.width, scene.height);
    const std::vector<int> extra = MetricCameraModelExtraIdxs(model);
    for (size_t i = 0; i < extra.size(); ++i) {
      truth.params[extra[i]] = i == 0 ? -0.1 : (i == 1 ? 0.02 : 0.001);
    }
    MetricReconstruction r = ToMetric(scene);
    Reproject(scene, model, truth.params, 0.0, 0, &r);
    Perturb(5, 0.5, 0.02, 0.02, &r);
    MetricCamera camera = truth;
    for (int i : MetricCameraModelFocalIdxs(model)) camera.params[i] *= 1.03;
    for (int i : MetricCameraModelPrincipalPointIdxs(model)) camera.params[i] += 10;
    for (int i : extra) camera.params[i] = 0;
    MetricBundleAdjustmentOptions options;
    options.num_threads = 2;
    MetricBundleAdjustmentSummary summary;
    ASSERT_TRUE(MetricBundleAdjustCamera(options, &r, &camera, &summary)) << summary.message;
    EXPECT_LT(summary.final_rms_px, 1e-6) << summary.Summary();
    EXPECT_EQ(summary.num_observations_removed, 0);
    for (size_t i = 0; i < truth.params.size(); ++i) {
      EXPECT_NEAR(camera.params[i], truth.params[i], 1e-6 * std::max(1.0, std::abs(truth.params[i])))
          << i;
    }
  }
}

// A one-focal model from a K with fx != fy: f = (fx + fy) / 2 at the start.
TEST(MetricBundleAdjustment, OneFocalModelFromAnisotropicK) {
  SyntheticSceneOptions so = SceneOptions(31);
  so.pixel_noise = 0.5;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  MetricReconstruction r = ToMetric(scene);
  Eigen::Matrix3d K = scene.K;
  K(0, 0) *= 1.02;
  K(1, 1) *= 0.99;
  MetricBundleAdjustmentOptions options;
  options.camera_model = MetricCameraModel::kSimpleRadial;
  options.num_threads = 1;
  MetricCamera camera;
  MetricBundleAdjustmentSummary summary;
  ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary))
      << summary.message;
  EXPECT_DOUBLE_EQ(summary.initial_params[0], 0.5 * (K(0, 0) + K(1, 1)));
  EXPECT_NEAR(summary.dropped_focal_difference, K(0, 0) - K(1, 1), 1e-9);
  EXPECT_NEAR(camera.params[0] / scene.K(0, 0), 1.0, 0.005);
  EXPECT_NEAR(camera.params[3], 0.0, 0.01);
  EXPECT_LT(summary.final_rms_px, 0.75);
}

// (e) Distortion in the data (COLMAP's, applied in the test) is recovered.
TEST(MetricBundleAdjustment, RecoversDistortion) {
  SyntheticSceneOptions so = SceneOptions(41);
  so.num_views = 10;
  so.num_points = 800;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  struct Case {
    MetricCameraModel model;
    std::vector<double> params;
  };
  const Case cases[] = {
      {MetricCameraModel::kSimpleRadial, {300, 128, 128, -0.12}},
      {MetricCameraModel::kRadial, {300, 128, 128, -0.12, 0.05}},
      {MetricCameraModel::kOpenCV, {300, 305, 128, 128, -0.10, 0.03, 0.002, -0.0015}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(MetricCameraModelName(c.model));
    MetricReconstruction r = ToMetric(scene);
    Reproject(scene, c.model, c.params, 0.5, 7, &r);
    Perturb(6, 0.3, 0.01, 0.01, &r);
    Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
    K(0, 0) = 1.02 * c.params[0];
    K(1, 1) = 1.02 * c.params[MetricCameraModelFocalIdxs(c.model).back()];
    const std::vector<int> pp = MetricCameraModelPrincipalPointIdxs(c.model);
    K(0, 2) = c.params[pp[0]] + 5;
    K(1, 2) = c.params[pp[1]] - 5;
    MetricBundleAdjustmentOptions options;
    options.camera_model = c.model;
    options.num_threads = 2;
    MetricCamera camera;
    MetricBundleAdjustmentSummary summary;
    ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary))
        << summary.message;
    SCOPED_TRACE(summary.Summary());
    std::cout << summary.Summary() << "\n";
    EXPECT_LT(summary.final_rms_px, 0.75);
    for (int i : MetricCameraModelFocalIdxs(c.model)) {
      EXPECT_NEAR(camera.params[i] / c.params[i], 1.0, 0.005);
    }
    for (int i : pp) EXPECT_NEAR(camera.params[i], c.params[i], 2.0);
    // The distortion, compared as the displacement it causes at the image
    // corners (k1 and k2 trade off against each other), and k1 itself.
    MetricCamera truth = camera;
    truth.params = c.params;
    MetricCamera undistorted = camera;
    for (int i : MetricCameraModelExtraIdxs(c.model)) undistorted.params[i] = 0;
    for (double a : {-0.4, 0.4}) {
      for (double b : {-0.4, 0.4}) {
        const Eigen::Vector2d uv(a, b);
        MetricCamera truth_linear = truth;
        for (int i : MetricCameraModelExtraIdxs(c.model)) truth_linear.params[i] = 0;
        const Eigen::Vector2d d_true = truth.WorldToImage(uv) - truth_linear.WorldToImage(uv);
        const Eigen::Vector2d d_est = camera.WorldToImage(uv) - undistorted.WorldToImage(uv);
        EXPECT_LT((d_est - d_true).norm(), 0.1 * d_true.norm() + 0.3);
      }
    }
    const int k1 = MetricCameraModelExtraIdxs(c.model)[0];
    EXPECT_NEAR(camera.params[k1], c.params[k1], 0.02);
  }
}

// (f) 10% outliers: removed, and K unbiased.
TEST(MetricBundleAdjustment, RemovesOutliers) {
  SyntheticSceneOptions so = SceneOptions(51);
  so.pixel_noise = 0.5;
  so.outlier_fraction = 0.1;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  MetricReconstruction r = ToMetric(scene);
  Perturb(8, 0.3, 0.01, 0.01, &r);
  Eigen::Matrix3d K = scene.K;
  K(0, 0) *= 0.97;
  K(1, 1) *= 0.97;
  K(0, 2) += 8;
  MetricBundleAdjustmentOptions options;
  options.num_threads = 2;
  MetricCamera camera;
  MetricBundleAdjustmentSummary summary;
  const MetricReconstruction input = r;
  std::vector<int> index;
  ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary,
                                 &index))
      << summary.message;
  SCOPED_TRACE(summary.Summary());
  std::cout << summary.Summary() << "\n";
  int num_outliers = 0;
  for (const auto& o : scene.observations) num_outliers += o.outlier;
  ASSERT_GT(num_outliers, 0);
  // Which input observations were kept: match by (view, new point index).
  std::set<std::pair<int, int>> kept;
  for (const auto& o : r.observations) kept.insert({o.view, o.point});
  int outliers_kept = 0, inliers_removed = 0;
  for (size_t k = 0; k < input.observations.size(); ++k) {
    const auto& o = input.observations[k];
    const bool is_kept = index[o.point] >= 0 && kept.count({o.view, index[o.point]});
    if (scene.observations[k].outlier && is_kept) {
      // An outlier landing within the threshold of the truth is not one.
      if ((scene.observations[k].xy - scene.observations[k].xy_true).norm() > 4.0) ++outliers_kept;
    }
    if (!scene.observations[k].outlier && !is_kept) ++inliers_removed;
  }
  EXPECT_EQ(outliers_kept, 0);
  EXPECT_LT(inliers_removed, static_cast<int>(0.01 * input.observations.size()));
  EXPECT_GE(summary.num_observations_removed, static_cast<int>(0.9 * num_outliers));
  // The observations of removed short tracks count as removed.
  EXPECT_EQ(summary.num_observations_kept + summary.num_observations_removed,
            summary.num_observations_input);
  EXPECT_GT(summary.first_pass_rms_px, 5.0);  // the outliers are still in
  EXPECT_LT(summary.final_rms_px, 0.75);
  EXPECT_NEAR(camera.FocalLengthX() / scene.K(0, 0), 1.0, 0.005);
  EXPECT_NEAR(camera.FocalLengthY() / scene.K(1, 1), 1.0, 0.005);
  EXPECT_NEAR(camera.PrincipalPointX(), scene.K(0, 2), 2.0);
  EXPECT_NEAR(camera.PrincipalPointY(), scene.K(1, 2), 2.0);
}

// From a distant start (focal 15 % off, principal point 20 px off: RMS far
// above warmup_min_rms_px) on more than 2 warmup_num_points points, the
// warm-up pass on the longest tracks replaces the robust pass on all points.
// Noise-free, the BA still ends at the truth; with noise and outliers it
// ends where the BA without a warm-up does (to the flat valley's width) and
// removes the same outliers.
TEST(MetricBundleAdjustment, WarmUpFromADistantStart) {
  for (const bool noisy : {false, true}) {
    SCOPED_TRACE(noisy ? "noise 0.5 px, 5 % outliers" : "noise-free");
    SyntheticSceneOptions so = SceneOptions(61);
    so.num_points = 5000;
    so.pixel_noise = noisy ? 0.5 : 0.0;
    so.outlier_fraction = noisy ? 0.05 : 0.0;
    const SyntheticScene scene = GenerateSyntheticScene(so);
    MetricReconstruction r0 = ToMetric(scene);
    Perturb(9, 0.5, 0.02, 0.02, &r0);
    const Eigen::Matrix3d K = OffsetK(scene.K, 1.15, 20);
    MetricBundleAdjustmentSummary with, without;
    MetricCamera cam_with, cam_without;
    MetricReconstruction r_with = r0, r_without = r0;
    MetricBundleAdjustmentOptions options;
    options.num_threads = 1;
    ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r_with, &cam_with,
                                   &with))
        << with.message;
    SCOPED_TRACE(with.Summary());
    EXPECT_GT(with.initial_rms_px, options.warmup_min_rms_px);
    EXPECT_GT(with.num_iterations_warmup, 0);
    EXPECT_GE(with.num_points_warmup, options.warmup_num_points);
    EXPECT_LT(with.num_points_warmup, so.num_points);
    EXPECT_EQ(with.num_iterations_first_pass, 0);  // replaced by the warm-up
    options.warmup_num_points = 0;
    ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r_without,
                                   &cam_without, &without))
        << without.message;
    SCOPED_TRACE(without.Summary());
    EXPECT_EQ(without.num_iterations_warmup, 0);
    EXPECT_GT(without.num_iterations_first_pass, 0);
    if (!noisy) {
      EXPECT_LT(with.final_rms_px, 1e-6);
      EXPECT_NEAR(cam_with.FocalLengthX(), scene.K(0, 0), 1e-6 * scene.K(0, 0));
      EXPECT_NEAR(cam_with.FocalLengthY(), scene.K(1, 1), 1e-6 * scene.K(1, 1));
      EXPECT_NEAR(cam_with.PrincipalPointX(), scene.K(0, 2), 1e-5);
      EXPECT_NEAR(cam_with.PrincipalPointY(), scene.K(1, 2), 1e-5);
      EXPECT_EQ(with.num_observations_removed, 0);
    } else {
      for (size_t i = 0; i < cam_with.params.size(); ++i) {
        EXPECT_NEAR(cam_with.params[i], cam_without.params[i], 0.5) << i;
      }
      EXPECT_NEAR(with.final_rms_px, without.final_rms_px, 0.01 * without.final_rms_px);
      EXPECT_NEAR(with.num_observations_kept, without.num_observations_kept,
                  0.002 * without.num_observations_kept);
    }
  }
}

// The warm-up with lens distortion (OPENCV, k1 -0.1, k2 0.02, noise-free):
// the points' linear triangulation ignores the distortion (a start only),
// their re-estimation and the final pass do not: the BA still ends at the
// truth.
TEST(MetricBundleAdjustment, WarmUpWithDistortion) {
  SyntheticSceneOptions so = SceneOptions(62);
  so.num_points = 5000;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  const MetricCameraModel model = MetricCameraModel::kOpenCV;
  MetricCamera truth = MetricCameraFromK(model, scene.K, scene.width, scene.height);
  truth.params[4] = -0.1;
  truth.params[5] = 0.02;
  MetricReconstruction r = ToMetric(scene);
  Reproject(scene, model, truth.params, 0.0, 0, &r);
  Perturb(11, 0.5, 0.02, 0.02, &r);
  MetricCamera camera = MetricCameraFromK(model, OffsetK(scene.K, 1.1, 10), scene.width,
                                          scene.height);
  MetricBundleAdjustmentOptions options;
  options.num_threads = 1;
  MetricBundleAdjustmentSummary summary;
  ASSERT_TRUE(MetricBundleAdjustCamera(options, &r, &camera, &summary)) << summary.message;
  SCOPED_TRACE(summary.Summary());
  EXPECT_GT(summary.num_iterations_warmup, 0);
  EXPECT_EQ(summary.num_observations_removed, 0);
  EXPECT_LT(summary.final_rms_px, 1e-6);
  for (size_t i = 0; i < truth.params.size(); ++i) {
    EXPECT_NEAR(camera.params[i], truth.params[i], 1e-6 * std::max(1.0, std::abs(truth.params[i])))
        << i;
  }
}

TEST(MetricBundleAdjustment, RefineFlagsHoldIntrinsics) {
  SyntheticSceneOptions so = SceneOptions(61);
  so.pixel_noise = 0.5;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  Eigen::Matrix3d K = scene.K;
  K(0, 0) *= 1.01;
  K(1, 2) += 3;
  for (int flags = 0; flags < 3; ++flags) {
    MetricReconstruction r = ToMetric(scene);
    MetricBundleAdjustmentOptions options;
    options.camera_model = MetricCameraModel::kOpenCV;
    options.refine_focal = flags != 0;
    options.refine_principal_point = flags != 1;
    options.refine_distortion = flags != 2;
    options.num_threads = 1;
    MetricCamera camera;
    MetricBundleAdjustmentSummary summary;
    ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary))
        << summary.message;
    const std::vector<double>& p0 = summary.initial_params;
    for (int i = 0; i < 8; ++i) {
      const bool held = (flags == 0 && i < 2) || (flags == 1 && (i == 2 || i == 3)) ||
                        (flags == 2 && i >= 4);
      if (held) {
        EXPECT_EQ(camera.params[i], p0[i]) << flags << " " << i;
      } else {
        EXPECT_NE(camera.params[i], p0[i]) << flags << " " << i;
      }
    }
  }
}

// The ITERATIVE_SCHUR path (used beyond max_views_sparse_schur views) reaches
// the optimum of SPARSE_SCHUR; the Cauchy loss.
TEST(MetricBundleAdjustment, IterativeSchurAndCauchy) {
  SyntheticSceneOptions so = SceneOptions(81);
  so.pixel_noise = 0.5;
  so.outlier_fraction = 0.05;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  MetricReconstruction input = ToMetric(scene);
  Perturb(9, 0.3, 0.01, 0.01, &input);
  Eigen::Matrix3d K = scene.K;
  K(0, 0) *= 1.02;
  K(1, 1) *= 1.02;
  MetricBundleAdjustmentOptions options;
  options.loss = MetricBundleAdjustmentOptions::Loss::kCauchy;
  options.loss_scale_px = 1.0;
  options.num_threads = 2;
  MetricCamera cameras[2];
  for (int iterative = 0; iterative < 2; ++iterative) {
    options.max_views_sparse_schur = iterative ? 1 : 1000;
    MetricReconstruction r = input;
    MetricCamera& camera = cameras[iterative];
    MetricBundleAdjustmentSummary summary;
    ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary))
        << summary.message;
    SCOPED_TRACE(summary.Summary());
    EXPECT_NEAR(camera.FocalLengthX() / scene.K(0, 0), 1.0, 0.005);
    EXPECT_NEAR(camera.FocalLengthY() / scene.K(1, 1), 1.0, 0.005);
    EXPECT_NEAR(camera.PrincipalPointX(), scene.K(0, 2), 2.0);
    EXPECT_NEAR(camera.PrincipalPointY(), scene.K(1, 2), 2.0);
    EXPECT_LT(summary.final_rms_px, 0.75);
  }
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(cameras[0].params[i], cameras[1].params[i], 0.01);
}

// Scale check (not run by default: --gtest_also_run_disabled_tests): 200
// views, 100k points, about 1M observations, all threads. The environment
// variables QUARCH_MBA_VIEWS, QUARCH_MBA_POINTS, QUARCH_MBA_MISSING override the
// size, QUARCH_MBA_VERBOSE=1 prints Ceres' progress.
TEST(MetricBundleAdjustment, DISABLED_LargeScale) {
  auto env = [](const char* name, double value) {
    const char* v = std::getenv(name);
    return v ? std::atof(v) : value;
  };
  SyntheticSceneOptions so;
  so.num_views = static_cast<int>(env("QUARCH_MBA_VIEWS", 200));
  so.num_points = static_cast<int>(env("QUARCH_MBA_POINTS", 100000));
  so.missing_fraction = env("QUARCH_MBA_MISSING", 0.95);
  so.pixel_noise = 0.5;
  so.outlier_fraction = 0.02;
  so.seed = 91;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  MetricReconstruction r = ToMetric(scene);
  Perturb(10, 0.2, 0.01, 0.01, &r);
  const Eigen::Matrix3d K = OffsetK(scene.K, 1.03, 10);
  MetricBundleAdjustmentOptions options;
  options.camera_model = MetricCameraModel::kOpenCV;
  options.verbose = env("QUARCH_MBA_VERBOSE", 0) != 0;
  MetricCamera camera;
  MetricBundleAdjustmentSummary summary;
  std::cout << r.num_views() << " views, " << r.num_points() << " points, "
            << r.observations.size() << " observations\n";
  ASSERT_TRUE(MetricBundleAdjust(options, K, scene.width, scene.height, &r, &camera, &summary))
      << summary.message;
  std::cout << summary.Summary() << "\n";
  EXPECT_NEAR(camera.FocalLengthX() / scene.K(0, 0), 1.0, 0.005);
  EXPECT_NEAR(camera.PrincipalPointX(), scene.K(0, 2), 2.0);
  EXPECT_LT(summary.final_rms_px, 0.75);
}

// From a self-calibration result: the metric decompositions, points and the
// projective reconstruction's observations and image ids; then the BA with
// result.K (with skew: dropped).
TEST(MetricBundleAdjustment, FromSelfCalibrationResult) {
  SyntheticSceneOptions so = SceneOptions(101);
  so.pixel_noise = 0.5;
  so.skew = 0.8;
  const SyntheticScene scene = GenerateSyntheticScene(so);
  ProjectiveReconstruction projective;
  projective.width = scene.width;
  projective.height = scene.height;
  SelfCalibrationResult result;
  result.status = SelfCalibrationStatus::kSuccess;
  result.K = scene.K;
  for (int i = 0; i < scene.num_views(); ++i) {
    ProjectiveView v;
    v.image_id = 10 + i;
    v.name = "image" + std::to_string(i);
    v.P = scene.P(i);
    projective.views.push_back(v);
    CameraDecomposition d;
    d.K = scene.K;
    d.R = scene.R[i];
    d.t = scene.t[i];
    result.metric_decompositions.push_back(d);
  }
  for (const auto& X : scene.points) projective.points.push_back(X.homogeneous());
  result.metric_points = scene.points;
  projective.observations = ProjectiveObservations(scene, /*first_point2D_idx=*/1000);
  MetricReconstruction r = MetricReconstructionFromSelfCalibration(projective, result);
  ASSERT_EQ(r.num_views(), scene.num_views());
  EXPECT_EQ(r.views[3].image_id, 13);
  EXPECT_EQ(r.views[3].name, "image3");
  EXPECT_EQ(r.views[3].R, scene.R[3]);
  EXPECT_EQ(r.points, scene.points);
  ASSERT_EQ(r.observations.size(), projective.observations.size());
  EXPECT_EQ(r.observations[5].point2D_idx, projective.observations[5].point2D_idx);
  MetricBundleAdjustmentOptions options;
  options.num_threads = 2;
  MetricCamera camera;
  MetricBundleAdjustmentSummary summary;
  ASSERT_TRUE(MetricBundleAdjust(options, result.K, projective.width, projective.height, &r,
                                 &camera, &summary))
      << summary.message;
  std::cout << summary.Summary() << "\n";
  // The data have a skew of 0.8 px: the input K fits them at the noise level,
  // the skew-free start does not quite, and the BA absorbs most of it.
  EXPECT_DOUBLE_EQ(summary.dropped_skew, 0.8);
  EXPECT_LT(summary.input_rms_px, 0.75);
  EXPECT_GT(summary.initial_rms_px, summary.input_rms_px);
  EXPECT_LT(summary.final_rms_px, 0.75);
  // Mismatched sizes are a programmer error.
  result.metric_decompositions.pop_back();
  EXPECT_THROW(MetricReconstructionFromSelfCalibration(projective, result), CheckError);
}

TEST(MetricBundleAdjustment, BadInputIsRefusedAndUntouched) {
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(71));
  MetricBundleAdjustmentOptions options;
  options.num_threads = 1;
  MetricCamera camera;
  MetricBundleAdjustmentSummary summary;
  // One view only.
  MetricReconstruction r = ToMetric(scene);
  std::vector<ProjectiveObservation> first;
  for (const auto& o : r.observations) {
    if (o.view == 0) first.push_back(o);
  }
  r.observations = first;
  const MetricReconstruction copy = r;
  EXPECT_FALSE(MetricBundleAdjust(options, scene.K, 256, 256, &r, &camera, &summary));
  EXPECT_FALSE(summary.success);
  EXPECT_FALSE(summary.message.empty());
  EXPECT_EQ(r.points, copy.points);
  EXPECT_EQ(r.observations.size(), copy.observations.size());
  // Invalid K.
  r = ToMetric(scene);
  Eigen::Matrix3d K = scene.K;
  K(0, 0) = -300;
  EXPECT_FALSE(MetricBundleAdjust(options, K, 256, 256, &r, &camera, &summary));
  K(0, 0) = std::nan("");
  EXPECT_FALSE(MetricBundleAdjust(options, K, 256, 256, &r, &camera, &summary));
  // Every point behind the cameras.
  r = ToMetric(scene);
  for (auto& v : r.views) v.t(2) = -10;
  EXPECT_FALSE(MetricBundleAdjust(options, scene.K, 256, 256, &r, &camera, &summary));
  // Options.
  MetricBundleAdjustmentOptions bad = options;
  bad.loss_scale_px = 0;
  EXPECT_FALSE(bad.Check());
  bad = options;
  bad.min_track_length = 1;
  EXPECT_FALSE(bad.Check());
  EXPECT_TRUE(options.Check());
}

}  // namespace
}  // namespace quarch

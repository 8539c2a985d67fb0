#include "calib/diac.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "calib/metric_upgrade.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

double RelativeError(const Eigen::Matrix3d& K, const Eigen::Matrix3d& truth) {
  return (K - truth).norm() / truth.norm();
}

// Zero noise: the true plane gives K to 1e-9 relative, with skew and aspect,
// in pixels and through the image normalisation and its undoing.
TEST(Diac, TruePlaneGivesK) {
  for (int trial = 0; trial < 30; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 3 + trial % 6;
    options.num_points = 10;
    options.skew = 2.0 * (trial % 3);
    options.aspect_ratio = 1.0 + 0.1 * (trial % 4);
    options.focal_length = 300 + 50 * (trial % 5);
    options.seed = 6000 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    const auto P = test::Cameras(ps.reconstruction);
    const DiacResult r = EstimateDiac(InfiniteHomographies(P, ps.plane_at_infinity));
    ASSERT_TRUE(r.success()) << r.message;
    EXPECT_LT(RelativeError(r.K, ps.scene.K), 1e-9) << r.K;
    EXPECT_LT(r.relative_residual, 1e-12);

    const Eigen::Matrix3d T = ImageSizeNormalization(options.width, options.height);
    std::vector<Matrix34d> Pn;
    for (const auto& Pi : P) Pn.push_back(T * Pi);
    const DiacResult rn = EstimateDiac(InfiniteHomographies(Pn, ps.plane_at_infinity));
    ASSERT_TRUE(rn.success()) << rn.message;
    Eigen::Matrix3d K = T.inverse() * rn.K;
    K /= K(2, 2);
    EXPECT_LT(RelativeError(K, ps.scene.K), 1e-9) << K;
  }
}

// Infinite homographies K R_i K^-1 with a perturbation of relative size 1e-4:
// for rotations about varied axes the DIAC's null space is one-dimensional
// (null_space_ratio small); for rotations about one axis (planar motion,
// omega* + b (K a)(K a)' fits as well) it is two-dimensional (ratio O(1)).
TEST(Diac, NullSpaceRatioFlagsRotationsAboutOneAxis) {
  // In normalised image coordinates (as SelfCalibrate uses them).
  Eigen::Matrix3d K;
  K << 1.2, 0, 0.03, 0, 1.23, -0.02, 0, 0, 1;
  std::mt19937_64 rng(17);
  std::normal_distribution<double> normal(0.0, 1e-4);
  auto homographies = [&](bool one_axis) {
    std::vector<Eigen::Matrix3d> H = {Eigen::Matrix3d::Identity()};
    for (int i = 1; i < 6; ++i) {
      const Eigen::Vector3d axis =
          one_axis ? Eigen::Vector3d(0.0, 1.0, 0.3) : Eigen::Vector3d(std::sin(i), 1.0, std::cos(2 * i));
      Eigen::Matrix3d Hi = K * AxisAngleRotation(axis, 0.2 * i) * K.inverse();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Hi(r, c) += normal(rng) * Hi.norm();
      H.push_back(Hi);
    }
    return H;
  };
  const DiacResult general = EstimateDiac(homographies(false));
  const DiacResult planar = EstimateDiac(homographies(true));
  EXPECT_LT(general.null_space_ratio, 0.01) << general.message;
  EXPECT_GT(planar.null_space_ratio, 0.2) << planar.message;
}

TEST(Diac, UpperCholesky) {
  Eigen::Matrix3d K;
  K << 300, 3, 120, 0, 310, 130, 0, 0, 1;
  Eigen::Matrix3d R;
  ASSERT_TRUE(UpperCholesky(K * K.transpose(), &R));
  EXPECT_LT((R - K).norm(), 1e-9 * K.norm());
  EXPECT_FALSE(UpperCholesky(Eigen::Vector3d(1, 1, -1).asDiagonal(), &R));
}

TEST(Diac, FailureStatuses) {
  EXPECT_EQ(EstimateDiac({Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()}).status,
            DiacStatus::kTooFewViews);
  // Homographies preserving the indefinite conic diag(1, 1, -1) (Lorentz
  // boosts and rotations): the only solution is that conic, not positive
  // definite.
  auto boost = [](double a) {
    Eigen::Matrix3d B;
    B << std::cosh(a), 0, std::sinh(a), 0, 1, 0, std::sinh(a), 0, std::cosh(a);
    return B;
  };
  auto rot = [](double a) {
    Eigen::Matrix3d Rz;
    Rz << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
    return Rz;
  };
  const DiacResult r =
      EstimateDiac({Eigen::Matrix3d::Identity(), 2.0 * boost(0.3) * rot(0.5), rot(0.7) * boost(-0.4)});
  EXPECT_EQ(r.status, DiacStatus::kNotPositiveDefinite) << r.message << "\n" << r.omega;
  EXPECT_NE(r.message.find("not positive definite"), std::string::npos);
  Eigen::Matrix3d singular = Eigen::Matrix3d::Identity();
  singular(2, 2) = 0;
  EXPECT_EQ(EstimateDiac({Eigen::Matrix3d::Identity(), singular, singular}).status,
            DiacStatus::kDegenerate);
}

}  // namespace
}  // namespace quarch

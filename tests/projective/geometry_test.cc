// Two-view geometry, factorization, resection and triangulation on synthetic
// scenes (tests/synthetic/synthetic_scene.h).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <iostream>
#include <random>

#include "projective/factorization.h"
#include "projective/initial_pair.h"
#include "projective/normalization.h"
#include "projective/resection.h"
#include "projective/triangulation.h"
#include "projective/two_view_geometry.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

SyntheticScene Scene(int views, int points, double noise, uint64_t seed) {
  SyntheticSceneOptions o;
  o.num_views = views;
  o.num_points = points;
  o.pixel_noise = noise;
  o.seed = seed;
  return GenerateSyntheticScene(o);
}

// Observation of point j in view i, or nullptr.
const SyntheticObservation* Find(const SyntheticScene& s, int i, int j) {
  for (const auto& o : s.observations)
    if (o.view == i && o.point == j) return &o;
  return nullptr;
}

TEST(TwoViewGeometry, MagsacFindsInliersAndF) {
  const SyntheticScene s = Scene(2, 300, 0.5, 1);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 256);
  std::vector<Eigen::Vector2d> x1, x2;
  std::vector<int> truth;
  for (int j = 0; j < s.num_points(); ++j) {
    const auto* a = Find(s, 0, j);
    const auto* b = Find(s, 1, j);
    if (!a || !b) continue;
    const bool outlier = x1.size() % 5 == 0;  // 20% wrong matches
    x1.push_back(a->xy);
    x2.push_back(outlier ? Eigen::Vector2d(u(rng), u(rng)) : b->xy);
    truth.push_back(outlier ? 0 : 1);
  }
  TwoViewGeometryOptions options;
  const TwoViewGeometryResult r = EstimateFundamentalMatrix(x1, x2, options);
  ASSERT_TRUE(r.success) << r.message;
  int correct_inliers = 0, false_inliers = 0, num_true = 0;
  for (size_t k = 0; k < truth.size(); ++k) {
    num_true += truth[k];
    if (r.inlier_mask[k] && truth[k]) ++correct_inliers;
    if (r.inlier_mask[k] && !truth[k]) ++false_inliers;
  }
  EXPECT_GE(correct_inliers, 0.95 * num_true);
  EXPECT_LE(false_inliers, 0.05 * (truth.size() - num_true) + 2);
  // The true matches satisfy the estimated F within the noise.
  double sum = 0;
  for (size_t k = 0; k < truth.size(); ++k)
    if (truth[k]) sum += std::pow(SampsonDistance(r.F, x1[k], x2[k]), 2);
  EXPECT_LT(std::sqrt(sum / num_true), 1.0);
  // Deterministic.
  const TwoViewGeometryResult r2 = EstimateFundamentalMatrix(x1, x2, options);
  EXPECT_EQ(r.inlier_mask, r2.inlier_mask);
}

// Complete measurements of the scene's points seen in every view.
void CompleteBlock(const SyntheticScene& s, std::vector<Eigen::Matrix2Xd>* x,
                   std::vector<int>* points) {
  points->clear();
  for (int j = 0; j < s.num_points(); ++j) {
    bool all = true;
    for (int i = 0; i < s.num_views(); ++i) all = all && Find(s, i, j) != nullptr;
    if (all) points->push_back(j);
  }
  x->assign(s.num_views(), Eigen::Matrix2Xd(2, points->size()));
  for (int i = 0; i < s.num_views(); ++i)
    for (size_t k = 0; k < points->size(); ++k) (*x)[i].col(k) = Find(s, i, (*points)[k])->xy;
}

double BlockRMS(const std::vector<Eigen::Matrix2Xd>& x, const std::vector<Matrix34d>& P,
                const std::vector<Eigen::Vector4d>& X) {
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < x.size(); ++i)
    for (int j = 0; j < x[i].cols(); ++j, ++n) sum += std::pow(ReprojectionError(P[i], X[j], x[i].col(j)), 2);
  return std::sqrt(sum / n);
}

// Matches of the two views of a scene whose points are on the plane z = 0
// except the first num_off_plane ones, which keep their depth.
void PlanePlusParallax(int num_off_plane, std::vector<Eigen::Vector2d>* x1,
                       std::vector<Eigen::Vector2d>* x2, SyntheticScene* scene_out) {
  SyntheticScene s = Scene(2, 400, 0.0, 11);
  for (int j = num_off_plane; j < s.num_points(); ++j) s.points[j].z() = 0;
  x1->clear();
  x2->clear();
  for (int j = 0; j < s.num_points(); ++j) {
    const Eigen::Vector3d a = s.P(0) * s.points[j].homogeneous();
    const Eigen::Vector3d b = s.P(1) * s.points[j].homogeneous();
    x1->push_back(a.hnormalized());
    x2->push_back(b.hnormalized());
  }
  *scene_out = s;
}

TEST(InitialPair, ParallaxCountsTheMatchesOffTheDominantPlane) {
  std::vector<Eigen::Vector2d> x1, x2;
  SyntheticScene s;
  InitialPairOptions options;
  options.homography_error_px = 0.5;
  PlanePlusParallax(0, &x1, &x2, &s);
  const InitialPairScore planar = ScoreInitialPair(x1, x2, options);
  EXPECT_EQ(planar.num_matches, 400);
  EXPECT_EQ(planar.num_parallax, 0);
  PlanePlusParallax(100, &x1, &x2, &s);
  const InitialPairScore mixed = ScoreInitialPair(x1, x2, options);
  // The off-plane points (depth up to the unit sphere's radius) leave the
  // plane's homography by more than 0.5 px, but for a few near the plane.
  EXPECT_GE(mixed.num_parallax, 85);
  EXPECT_LE(mixed.num_parallax, 100);
  EXPECT_EQ(mixed.num_parallax + mixed.num_homography_inliers, 400);
  // Deterministic.
  EXPECT_EQ(ScoreInitialPair(x1, x2, options).num_parallax, mixed.num_parallax);
}

TEST(InitialPair, CanonicalCamerasReproduceF) {
  const SyntheticScene s = Scene(2, 50, 0.0, 12);
  // F = [e2]_x P2 P1^+ of the true cameras.
  const Matrix34d P1 = s.P(0), P2 = s.P(1);
  Eigen::FullPivLU<Eigen::Matrix<double, 3, 4>> lu(P1);
  const Eigen::Vector4d C = lu.kernel().col(0);
  const Eigen::Vector3d e2 = P2 * C;
  Eigen::Matrix3d ex;
  ex << 0, -e2.z(), e2.y(), e2.z(), 0, -e2.x(), -e2.y(), e2.x(), 0;
  const Eigen::Matrix<double, 4, 3> P1pinv =
      P1.transpose() * (P1 * P1.transpose()).inverse();
  const Eigen::Matrix3d F = ex * P2 * P1pinv;
  Matrix34d Q1, Q2;
  CanonicalCameras(F, ImageNormalization(s.width, s.height), &Q1, &Q2);
  // Every match triangulated from the canonical pair reprojects exactly.
  for (int j = 0; j < s.num_points(); ++j) {
    const Eigen::Vector2d a = (P1 * s.points[j].homogeneous()).hnormalized();
    const Eigen::Vector2d b = (P2 * s.points[j].homogeneous()).hnormalized();
    const Eigen::Vector4d X = TriangulateDLT({Q1, Q2}, {a, b}, ImageNormalization(s.width, s.height));
    EXPECT_LT(ReprojectionError(Q1, X, a), 1e-8);
    EXPECT_LT(ReprojectionError(Q2, X, b), 1e-8);
  }
}

TEST(Factorization, ExactDataIsReproduced) {
  const SyntheticScene s = Scene(6, 100, 0.0, 2);
  std::vector<Eigen::Matrix2Xd> x;
  std::vector<int> points;
  CompleteBlock(s, &x, &points);
  ASSERT_GE(points.size(), 50u);
  std::vector<Matrix34d> P;
  std::vector<Eigen::Vector4d> X;
  FactorizationOptions options;
  options.max_iterations = 500;
  FactorizationSummary summary;
  ASSERT_TRUE(FactorizeProjective(x, options, &P, &X, &summary)) << summary.message;
  EXPECT_LT(summary.final_objective, 1e-14) << summary.message;
  std::cout << summary.message << " rms " << BlockRMS(x, P, X) << "\n";
  EXPECT_LT(summary.final_objective, summary.initial_objective);
  EXPECT_LT(BlockRMS(x, P, X), 1e-6);
  EXPECT_EQ(summary.num_negative_depths, 0);
  // Chirality: every depth positive.
  for (size_t i = 0; i < P.size(); ++i)
    for (const auto& Xj : X) EXPECT_GT(ProjectiveDepth(P[i], Xj), 0);
}

TEST(Factorization, NoisyDataIsCloseToTheNoise) {
  const SyntheticScene s = Scene(8, 200, 1.0, 3);
  std::vector<Eigen::Matrix2Xd> x;
  std::vector<int> points;
  CompleteBlock(s, &x, &points);
  std::vector<Matrix34d> P;
  std::vector<Eigen::Vector4d> X;
  FactorizationSummary summary;
  ASSERT_TRUE(FactorizeProjective(x, FactorizationOptions(), &P, &X, &summary));
  // Monitored objective: the returned iterate is the best seen.
  for (double o : summary.objective_history) EXPECT_GE(o, summary.final_objective);
  EXPECT_LT(BlockRMS(x, P, X), 2.0);
  EXPECT_EQ(summary.num_negative_depths, 0);
}

TEST(Resection, DLTIsExactWithExactData) {
  const SyntheticScene s = Scene(1, 50, 0.0, 4);
  std::mt19937_64 rng(5);
  const Eigen::Matrix4d H = RandomProjectiveTransform(&rng);
  std::vector<Eigen::Vector2d> x;
  std::vector<Eigen::Vector4d> X;
  for (const auto& o : s.observations) {
    x.push_back(o.xy);
    X.push_back(H * s.points[o.point].homogeneous());
  }
  const Matrix34d P = ResectDLT(x, X);
  for (size_t k = 0; k < x.size(); ++k) EXPECT_LT(ReprojectionError(P, X[k], x[k]), 1e-8);
  // Six points are enough.
  std::vector<Eigen::Vector2d> x6(x.begin(), x.begin() + 6);
  std::vector<Eigen::Vector4d> X6(X.begin(), X.begin() + 6);
  const Matrix34d P6 = ResectDLT(x6, X6);
  for (size_t k = 0; k < x.size(); ++k) EXPECT_LT(ReprojectionError(P6, X[k], x[k]), 1e-6);
}

TEST(Resection, RansacRejectsOutliersAndChoosesTheSign) {
  const SyntheticScene s = Scene(1, 200, 0.5, 6);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(0, 256);
  Eigen::Matrix4d H = RandomProjectiveTransform(&rng);
  std::vector<Eigen::Vector2d> x;
  std::vector<Eigen::Vector4d> X;
  std::vector<char> truth;
  for (const auto& o : s.observations) {
    const bool outlier = x.size() % 10 < 3;  // 30%
    x.push_back(outlier ? Eigen::Vector2d(u(rng), u(rng)) : o.xy);
    // Random point signs and scales must not matter; the true camera P H^-1
    // has positive depth for +X.
    X.push_back(H * s.points[o.point].homogeneous() * (1.0 + o.point % 3));
    truth.push_back(!outlier);
  }
  const Matrix34d P_true = s.P(0) * H.inverse();
  ASSERT_GT(ProjectiveDepth(P_true, X[0]), 0);
  Matrix34d P;
  ResectionSummary summary;
  ASSERT_TRUE(ResectProjectiveCamera(x, X, ResectionOptions(), &P, &summary)) << summary.message;
  int correct = 0, wrong = 0, num_true = 0;
  for (size_t k = 0; k < x.size(); ++k) {
    num_true += truth[k];
    correct += summary.inlier_mask[k] && truth[k];
    wrong += summary.inlier_mask[k] && !truth[k];
  }
  EXPECT_GE(correct, 0.98 * num_true);
  EXPECT_LE(wrong, 3);
  EXPECT_LT(summary.inlier_rms_px, 1.0);
  // Same camera as the truth up to a positive scale.
  const Matrix34d a = P / P.norm(), b = P_true / P_true.norm();
  EXPECT_LT((a - b).norm(), 0.02);
  for (size_t k = 0; k < x.size(); ++k) {
    if (truth[k]) {
      EXPECT_GT(ProjectiveDepth(P, X[k]), 0);
    }
  }
}

TEST(Triangulation, ExactAndChiralityConsistent) {
  const SyntheticScene s = Scene(5, 20, 0.0, 9);
  std::mt19937_64 rng(10);
  const Eigen::Matrix4d H = RandomProjectiveTransform(&rng);
  const Eigen::Matrix4d Hinv = H.inverse();
  std::vector<Matrix34d> cameras;
  for (int i = 0; i < s.num_views(); ++i) cameras.push_back(s.P(i) * Hinv);
  const Eigen::Matrix3d T = ImageNormalization(s.width, s.height);
  for (int j = 0; j < s.num_points(); ++j) {
    std::vector<Matrix34d> P;
    std::vector<Eigen::Vector2d> x;
    for (int i = 0; i < s.num_views(); ++i) {
      if (const auto* o = Find(s, i, j)) {
        P.push_back(cameras[i]);
        x.push_back(o->xy);
      }
    }
    ASSERT_GE(P.size(), 2u);
    const Eigen::Vector4d X = TriangulateDLT(P, x, T);
    const Eigen::Vector4d X_true = (H * s.points[j].homogeneous()).normalized();
    EXPECT_LT((X - X_true).norm(), 1e-8) << "sign or value wrong for point " << j;
    for (size_t k = 0; k < P.size(); ++k) {
      EXPECT_LT(ReprojectionError(P[k], X, x[k]), 1e-8);
      EXPECT_GT(ProjectiveDepth(P[k], X), 0);
    }
  }
}

TEST(Triangulation, RobustDropsTheOutlier) {
  const SyntheticScene s = Scene(6, 10, 0.3, 11);
  std::vector<Matrix34d> P;
  std::vector<Eigen::Vector2d> x;
  for (int i = 0; i < s.num_views(); ++i) {
    const auto* o = Find(s, i, 0);
    ASSERT_NE(o, nullptr);
    P.push_back(s.P(i));
    x.push_back(i == 2 ? Eigen::Vector2d(o->xy + Eigen::Vector2d(30, -20)) : o->xy);
  }
  const TriangulationResult r =
      TriangulateRobust(P, x, TriangulationOptions(), ImageNormalization(s.width, s.height));
  ASSERT_TRUE(r.success);
  EXPECT_EQ(r.num_inliers, 5);
  EXPECT_FALSE(r.inlier_mask[2]);
  EXPECT_LT((r.X.hnormalized() - s.points[0]).norm(), 0.05);
}

}  // namespace
}  // namespace quarch

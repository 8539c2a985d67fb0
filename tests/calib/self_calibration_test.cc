#include "calib/self_calibration.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdio>

#include "calib/sign_correction.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

double PlaneError(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  const Eigen::Vector4d u = a.normalized(), v = b.normalized();
  return std::min((u - v).norm(), (u + v).norm());
}

struct Rates {
  int trials = 0;
  int success = 0;
  int reached = 0;
};

// Noise-free: whenever a method reaches the true plane at infinity, K is
// recovered to 1e-6 relative (and the metric cameras decompose to it); the
// ground-truth plane satisfies every QUARCH LMI (checked in quarch_lmi_test);
// QUARCH*M iterates satisfy the LMIs at every step.
TEST(SelfCalibration, NoiseFreeRecoversKWheneverTheTrueMinimumIsReached) {
  const SelfCalibrationMethod methods[] = {SelfCalibrationMethod::kQuarcM,
                                           SelfCalibrationMethod::kQuarchM,
                                           SelfCalibrationMethod::kQuarchStarM};
  Rates rates[3];
  const int kTrials = 30;
  for (int trial = 0; trial < kTrials; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 3;
    options.num_points = 100;
    options.seed = 8000 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    for (int m = 0; m < 3; ++m) {
      SelfCalibrationOptions so;
      so.method = methods[m];
      const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
      ++rates[m].trials;
      if (!r.success()) continue;
      ++rates[m].success;
      EXPECT_EQ(r.stages.size(), 4u);
      if (methods[m] == SelfCalibrationMethod::kQuarchStarM) {
        EXPECT_GE(r.min_lmi_eigenvalue_final, 0.0) << "trial " << trial;
        EXPECT_GE(r.min_lmi_eigenvalue_iterates, 0.0) << "trial " << trial;
      }
      if (methods[m] != SelfCalibrationMethod::kQuarcM) {
        EXPECT_GT(r.min_lmi_eigenvalue_initial, 0.0) << "trial " << trial;
      }
      if (PlaneError(r.plane_at_infinity, ps.plane_at_infinity) > 1e-7) continue;
      ++rates[m].reached;
      EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6)
          << SelfCalibrationMethodToString(methods[m]) << " trial " << trial << "\n" << r.K;
      for (const auto& d : r.metric_decompositions)
        EXPECT_LT((d.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6);
      // Metric points: distances ratios of the truth, in front of the cameras.
      const double a = (r.metric_points[0] - r.metric_points[1]).norm();
      const double b = (ps.scene.points[0] - ps.scene.points[1]).norm();
      for (int p = 2; p < 10; ++p) {
        EXPECT_NEAR((r.metric_points[0] - r.metric_points[p]).norm() / a,
                    (ps.scene.points[0] - ps.scene.points[p]).norm() / b, 1e-5);
      }
      const auto& obs = ps.reconstruction.observations[0];
      const Eigen::Vector3d x = r.metric_cameras[obs.view] * r.metric_points[obs.point].homogeneous();
      EXPECT_GT(x(2), 0);
      EXPECT_LT((x.hnormalized() - obs.xy).norm(), 1e-6);
    }
  }
  for (int m = 0; m < 3; ++m) {
    std::printf("%s: %d / %d succeeded, %d reached the true plane\n",
                SelfCalibrationMethodToString(methods[m]), rates[m].success, rates[m].trials,
                rates[m].reached);
    EXPECT_GT(rates[m].reached, 0);
  }
}

// Noise-free constrained LM from the QUARCH plane: the iterates never leave
// the QUARCH set.
TEST(SelfCalibration, ConstrainedLmIteratesSatisfyTheLmis) {
  for (int trial = 0; trial < 10; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 4;
    options.num_points = 100;
    options.seed = 8500 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    std::vector<Matrix34d> P;
    const SignCorrectionResult signs = CorrectSigns(ps.reconstruction);
    ASSERT_TRUE(signs.success);
    for (int i = 0; i < options.num_views; ++i)
      P.push_back(signs.camera_signs[i] * ps.reconstruction.views[i].P);
    const auto pairs = ConsecutivePairsUnder120(options.num_views);
    const QuarchPlaneResult q = SolveQuarchLogDetSdp(P, pairs);
    ASSERT_TRUE(q.success()) << q.message;
    // The QUARCH frame.
    const Eigen::Matrix4d HQ = QuarchTransform(P[0], q.plane);
    auto PQ = TransformCameras(P, HQ);
    if (HQ.determinant() < 0) for (auto& Pi : PQ) Pi = -Pi;
    const ModulusCost cost(PQ);
    const auto lmis = QuarchLmis(PQ, pairs);
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    ASSERT_GT(MinLmiEigenvalue(lmis, Eigen::Vector4d::UnitW()), 0);
    const ConstrainedLmSummary s = MinimizeConstrainedLm(cost, lmis, &x);
    EXPECT_NE(s.termination_type, TerminationType::kFailure) << s.message;
    EXPECT_GE(s.min_lmi_eigenvalue, 0.0);
    EXPECT_GE(MinLmiEigenvalue(lmis, Eigen::Vector4d(x(0), x(1), x(2), 1)), 0.0);
    for (size_t k = 1; k < s.cost_history.size(); ++k)
      EXPECT_LT(s.cost_history[k], s.cost_history[k - 1]);
  }
}

// The max-margin SDP (17) as the QUARCH plane, and a user prior with a pair
// over 120 degrees (views 0 and 2 of a scene turning by 65-80 degrees a step).
TEST(SelfCalibration, MaxMarginPlaneAndUserPairs) {
  int reached = 0, trials = 0;
  for (int trial = 0; trial < 8; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 5;
    options.num_points = 100;
    options.min_rotation_deg = 65;
    options.max_rotation_deg = 80;
    options.seed = 8800 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    SelfCalibrationOptions so;
    so.quarch_sdp = QuarchPlaneSdp::kMaxMargin;
    so.orientation_pairs = ConsecutivePairsUnder120(5);
    for (int i = 0; i + 2 < 5; ++i) {
      const double angle = ps.scene.RelativeRotationDeg(i, i + 2);
      if (std::abs(angle - 120) > 5) so.orientation_pairs.push_back({i, i + 2, angle > 120});
    }
    const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
    ++trials;
    ASSERT_TRUE(r.success() || r.status == SelfCalibrationStatus::kDiacNotPositiveDefinite)
        << r.message;
    if (!r.success()) continue;
    // The (17) plane can lie on the boundary of the LMIs (within the solver's
    // tolerance; ConstrainedLmOptions::initial_lmi_tolerance); the iterates
    // never go below its smallest eigenvalue.
    EXPECT_GE(r.min_lmi_eigenvalue_initial, -so.constrained_lm.initial_lmi_tolerance);
    EXPECT_GE(r.min_lmi_eigenvalue_iterates, std::min(0.0, r.min_lmi_eigenvalue_initial));
    if (PlaneError(r.plane_at_infinity, ps.plane_at_infinity) < 1e-7) {
      ++reached;
      EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6);
    }
  }
  std::printf("max-margin plane + user pairs: %d / %d reached the true plane\n", reached, trials);
  EXPECT_GT(reached, 0);
}

// Cameras perturbed by 1e-4 (relative, in normalised image coordinates): K
// degrades gracefully where the plane is found.
TEST(SelfCalibration, PerturbedCameras) {
  int near = 0;
  for (int trial = 0; trial < 8; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 6;
    options.num_points = 100;
    options.seed = 30000 + trial;
    test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    std::mt19937_64 rng(trial);
    std::normal_distribution<double> normal(0.0, 1.0);
    const Eigen::Matrix3d T = ImageSizeNormalization(options.width, options.height);
    for (auto& view : ps.reconstruction.views) {
      Matrix34d Q = T * view.P, E;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) E(r, c) = normal(rng);
      Q += 1e-4 * Q.norm() * E;
      view.P = T.inverse() * Q;
    }
    const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction);
    // A wrong local minimum ends in a clear failure status, never a crash.
    ASSERT_TRUE(r.success() || r.status == SelfCalibrationStatus::kDiacNotPositiveDefinite)
        << r.message;
    if (!r.success()) continue;
    if (PlaneError(r.plane_at_infinity, ps.plane_at_infinity) > 1e-2) continue;
    ++near;
    EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 2e-2) << "trial " << trial;
  }
  EXPECT_GE(near, 6);
}

TEST(SelfCalibration, CamerasOnlyInput) {
  SyntheticSceneOptions options;
  options.num_views = 6;
  options.num_points = 100;
  options.seed = 8600;
  test::ProjectiveScene ps = test::MakeProjectiveScene(options, 0.5, /*random_signs=*/false);
  ps.reconstruction.points.clear();
  ps.reconstruction.observations.clear();
  SelfCalibrationOptions so;
  const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_TRUE(r.metric_points.empty());
  EXPECT_NE(r.stages[0].message.find("no points"), std::string::npos);
}

// calibration_views with anchor_upgrade_at_calibration_view: the upgrade is
// anchored at the subset, so that its views decompose to K even when another view (here view 0, the frame's
// reference, with its image warped by a homography: another camera) is
// inconsistent with them, as in a drifting reconstruction; view 0 itself
// then does not.
TEST(SelfCalibration, SubsetUpgradeIsAnchoredAtTheSubset) {
  SyntheticSceneOptions options;
  options.num_views = 7;
  options.num_points = 100;
  options.seed = 8700;
  test::ProjectiveScene ps = test::MakeProjectiveScene(options, 0.5, /*random_signs=*/false);
  ps.reconstruction.points.clear();
  ps.reconstruction.observations.clear();
  Eigen::Matrix3d A;
  A << 1.15, 0.05, -20, 0, 0.9, 15, 0, 0, 1;
  ps.reconstruction.views[0].P = A * ps.reconstruction.views[0].P;
  SelfCalibrationOptions so;
  so.method = SelfCalibrationMethod::kQuarchStarM;
  so.calibration_views = {1, 2, 3, 4, 5, 6};
  for (int i = 1; i < 6; ++i) so.orientation_pairs.push_back({i, i + 1, false});
  so.start_plane = ps.plane_at_infinity;
  so.anchor_upgrade_at_calibration_view = true;
  const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
  ASSERT_TRUE(r.success()) << r.message;
  const Eigen::Matrix3d& K = ps.scene.K;
  EXPECT_LT((r.K - K).norm(), 1e-6 * K.norm()) << r.K;
  for (int i = 1; i < 7; ++i) {
    const Eigen::Matrix3d Ki = r.metric_decompositions[i].K / r.metric_decompositions[i].K(2, 2);
    EXPECT_LT((Ki - K).norm(), 1e-6 * K.norm()) << "view " << i << "\n" << Ki;
  }
  const Eigen::Matrix3d K0 = r.metric_decompositions[0].K / r.metric_decompositions[0].K(2, 2);
  EXPECT_GT((K0 - K).norm(), 1e-2 * K.norm()) << K0;
  // Anchored at view 0 (the default), the same K, but the subset's views do
  // not decompose to it.
  so.anchor_upgrade_at_calibration_view = false;
  const SelfCalibrationResult r0 = SelfCalibrate(ps.reconstruction, so);
  ASSERT_TRUE(r0.success()) << r0.message;
  EXPECT_LT((r0.K - K).norm(), 1e-6 * K.norm()) << r0.K;
  const Eigen::Matrix3d K1 = r0.metric_decompositions[1].K / r0.metric_decompositions[1].K(2, 2);
  EXPECT_GT((K1 - K).norm(), 1e-2 * K.norm()) << K1;
}

TEST(SelfCalibration, FailureStatuses) {
  SyntheticSceneOptions options;
  options.num_views = 4;
  options.num_points = 100;
  options.seed = 8700;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);

  ProjectiveReconstruction two = ps.reconstruction;
  two.views.resize(2);
  two.observations.clear();
  two.points.clear();
  EXPECT_EQ(SelfCalibrate(two).status, SelfCalibrationStatus::kTooFewViews);

  SelfCalibrationOptions contradictory;
  contradictory.method = SelfCalibrationMethod::kQuarchStarM;
  contradictory.orientation_pairs = {{0, 1, false}, {0, 1, true}, {1, 2, false}, {2, 3, false}};
  const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, contradictory);
  EXPECT_EQ(r.status, SelfCalibrationStatus::kQuarchInfeasible) << r.message;

  SelfCalibrationOptions bad_pair;
  bad_pair.orientation_pairs = {{0, 7, false}};
  EXPECT_EQ(SelfCalibrate(ps.reconstruction, bad_pair).status,
            SelfCalibrationStatus::kInvalidInput);

  ProjectiveReconstruction disconnected = ps.reconstruction;
  auto& obs = disconnected.observations;
  obs.erase(std::remove_if(obs.begin(), obs.end(), [](const auto& o) { return o.view == 3; }),
            obs.end());
  EXPECT_EQ(SelfCalibrate(disconnected).status, SelfCalibrationStatus::kSignCorrectionFailed);

  ProjectiveReconstruction rank_deficient = ps.reconstruction;
  rank_deficient.views[1].P.row(2) = rank_deficient.views[1].P.row(0);
  EXPECT_EQ(SelfCalibrate(rank_deficient).status, SelfCalibrationStatus::kInvalidInput);
}

TEST(SelfCalibration, MethodNames) {
  SelfCalibrationMethod m;
  ASSERT_TRUE(SelfCalibrationMethodFromString("quarch_star_m", &m));
  EXPECT_EQ(m, SelfCalibrationMethod::kQuarchStarM);
  ASSERT_TRUE(SelfCalibrationMethodFromString("QUARC-M", &m));
  EXPECT_EQ(m, SelfCalibrationMethod::kQuarcM);
  EXPECT_FALSE(SelfCalibrationMethodFromString("quarch_n", &m));
  ASSERT_TRUE(SelfCalibrationMethodFromString("quarch_multistart", &m));
  EXPECT_EQ(m, SelfCalibrationMethod::kQuarchMultistart);
  EXPECT_STREQ(SelfCalibrationMethodToString(m), "quarch_multistart");
  EXPECT_EQ(SelfCalibrationOptions().method, SelfCalibrationMethod::kQuarchMultistart);
  EXPECT_STREQ(SelfCalibrationStatusToString(SelfCalibrationStatus::kDiacNotPositiveDefinite),
               "DIAC_NOT_POSITIVE_DEFINITE");
}

}  // namespace
}  // namespace quarch

namespace quarch {
namespace {

// The frame of the projective front end (a projective BA): cameras of unit
// Frobenius norm in pixel coordinates, points of unit norm. With image
// normalisation J'J of (18) in the QUARCH frame is ~1e-4 there, so the paper's
// mu_0 = 0.5 ||F_0|| (~0.75) made every constrained-LM step a tiny gradient
// step: 50 accepted SDPs, cost 2.23 -> 2.19, a wrong K reported as SUCCESS.
test::ProjectiveScene FrontEndFrameScene(int num_views, uint64_t seed) {
  SyntheticSceneOptions options;
  options.num_views = num_views;
  options.num_points = 200;
  options.seed = seed;
  test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  for (auto& v : ps.reconstruction.views) v.P /= v.P.norm();
  for (auto& X : ps.reconstruction.points) X.normalize();
  return ps;
}

TEST(SelfCalibration, ConstrainedLmDoesNotStallInTheFrontEndFrame) {
  int paper_rule_stalls = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const test::ProjectiveScene ps = FrontEndFrameScene(8, 9100 + trial);
    SelfCalibrationOptions so;
    so.method = SelfCalibrationMethod::kQuarchStarM;
    const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
    ASSERT_TRUE(r.success()) << "trial " << trial << ": " << r.message;
    EXPECT_EQ(r.termination_type, TerminationType::kConvergence) << r.message;
    EXPECT_LT(r.iterations, 20) << r.message;
    EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6) << r.K;
    EXPECT_GE(r.min_lmi_eigenvalue_iterates, 0.0);
    // The paper's mu rule alone (mu_0 = 0.5 ||F||, no gain ratio): it used to
    // stall here (iteration limit) because the QUARCH frame's chart x had the
    // scale of the unit-norm pixel cameras; with H_Q built from the
    // unit-Frobenius P~_1 and the unit plane it converges too. A stall would
    // be reported as a failure, never as SUCCESS with a wrong K.
    SelfCalibrationOptions paper = so;
    paper.constrained_lm.damping = ConstrainedLmDamping::kPaper;
    paper.constrained_lm.gain_ratio_update = false;
    paper.constrained_lm.scale_aware_mu = false;
    const SelfCalibrationResult rp = SelfCalibrate(ps.reconstruction, paper);
    std::printf("trial %d: %d SDPs (paper's rule: %s, %d SDPs, cost %g -> %g)\n", trial,
                r.iterations, SelfCalibrationStatusToString(rp.status), rp.iterations,
                rp.initial_cost, rp.final_cost);
    if (rp.termination_type == TerminationType::kNoConvergence) {
      ++paper_rule_stalls;
      EXPECT_EQ(rp.status, SelfCalibrationStatus::kOptimizationFailed);
    }
    EXPECT_TRUE(rp.success()) << rp.message;
    if (rp.success()) {
      EXPECT_LT((rp.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6) << rp.K;
    }
  }
  EXPECT_EQ(paper_rule_stalls, 0);
}

}  // namespace
}  // namespace quarch

namespace quarch {
namespace {

// The multistart default: noise-free at 4 and 5 views it reaches the true
// plane (K to 1e-6) in every trial where QUARCH*M alone may stop at another
// minimum of (18) inside the QUARCH set; its kept iterates satisfy the LMIs.
TEST(SelfCalibration, MultistartReachesTheTrueMinimum) {
  int reached = 0, star_reached = 0, trials = 0;
  for (int trial = 0; trial < 16; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 2;
    options.num_points = 100;
    options.seed = 9300 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    SelfCalibrationOptions so;  // default: quarch_multistart
    const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
    so.method = SelfCalibrationMethod::kQuarchStarM;
    const SelfCalibrationResult rs = SelfCalibrate(ps.reconstruction, so);
    ++trials;
    if (rs.success() && PlaneError(rs.plane_at_infinity, ps.plane_at_infinity) < 1e-7)
      ++star_reached;
    ASSERT_TRUE(r.success()) << "trial " << trial << ": " << r.message;
    EXPECT_GE(r.min_lmi_eigenvalue_iterates, -1e-9);
    if (PlaneError(r.plane_at_infinity, ps.plane_at_infinity) > 1e-7) continue;
    ++reached;
    EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6) << r.K;
  }
  std::printf("multistart: %d / %d reached the true plane (QUARCH*M: %d)\n", reached, trials,
              star_reached);
  EXPECT_EQ(reached, trials);
  EXPECT_GE(reached, star_reached);
}

}  // namespace
}  // namespace quarch

namespace quarch {
namespace {

// The multistart's choice among its minima: a positive-definite DIAC, then
// chirality (the fewest points behind the cameras, up to
// multistart_chirality_slack), then a plausible K, then the lowest cost. The
// points-behind fraction is the minority side of the plane, so a frame of
// negative determinant (a mirrored projective frame) gives the same choice
// and K; at the true plane no point is behind.
TEST(SelfCalibration, MultistartChoosesByChiralityThenKThenCost) {
  int checked = 0;
  for (int trial = 0; trial < 8; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 2;
    options.num_points = 100;
    options.seed = 9400 + trial;
    test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    SelfCalibrationOptions so;  // default: quarch_multistart
    const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
    ASSERT_TRUE(r.success()) << r.message;
    ASSERT_FALSE(r.multistart_candidates.empty());
    double min_behind = 1.0;
    for (const auto& c : r.multistart_candidates) {
      EXPECT_GE(c.behind_fraction, 0.0);
      EXPECT_LE(c.behind_fraction, 0.5);
      if (c.diac_positive_definite) min_behind = std::min(min_behind, c.behind_fraction);
      if (PlaneError(c.plane, ps.plane_at_infinity) < 1e-7) {
        EXPECT_EQ(c.behind_fraction, 0.0);
      }
    }
    if (r.multistart_chosen >= 0) {
      const MultistartCandidate& k = r.multistart_candidates[r.multistart_chosen];
      const double limit = min_behind + so.multistart_chirality_slack;
      EXPECT_TRUE(k.diac_positive_definite);
      EXPECT_LE(k.behind_fraction, limit);
      for (const auto& c : r.multistart_candidates) {
        if (!c.diac_positive_definite || c.behind_fraction > limit) continue;
        if (!k.plausible) {
          EXPECT_FALSE(c.plausible);
        }
        if (c.plausible == k.plausible) {
          EXPECT_GE(c.cost, k.cost);
        }
      }
      EXPECT_LT((r.K - k.K).norm() / r.K.norm(), 1e-9);
    }
    // The same reconstruction in a mirrored frame (det G < 0).
    Eigen::Matrix4d G = Eigen::Matrix4d::Identity();
    G(0, 0) = -1.0;
    const Eigen::Matrix4d Ginv = G.inverse();
    for (auto& v : ps.reconstruction.views) v.P = v.P * Ginv;
    for (auto& X : ps.reconstruction.points) X = G * X;
    const SelfCalibrationResult m = SelfCalibrate(ps.reconstruction, so);
    ASSERT_TRUE(m.success()) << m.message;
    EXPECT_LT((m.K - r.K).norm() / r.K.norm(), 1e-6) << m.K << "\n" << r.K;
    ASSERT_EQ(m.multistart_chosen >= 0, r.multistart_chosen >= 0);
    if (r.multistart_chosen >= 0) {
      EXPECT_NEAR(m.multistart_candidates[m.multistart_chosen].behind_fraction,
                  r.multistart_candidates[r.multistart_chosen].behind_fraction, 1.5 / 100);
    }
    ++checked;
  }
  EXPECT_EQ(checked, 8);
}

}  // namespace
}  // namespace quarch

namespace quarch {
namespace {

// The second paper's method through SelfCalibrate: noise-free scenes in the
// protocol's pixel frame (normalised inside), every trial recovers K and the
// plane, the metric cameras decompose to K, and its stages are reported.
TEST(SelfCalibration, DaqBranchAndPruneRecoversKNoiseFree) {
  for (int trial = 0; trial < 6; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 3;
    options.num_points = 100;
    options.seed = 8100 + trial;
    options.skew = trial % 2 == 0 ? 0.0 : 3.0;
    options.aspect_ratio = trial % 2 == 0 ? 1.0 : 1.05;
    options.principal_point_x = 128.0 + 6.0 * (trial - 3);
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    SelfCalibrationOptions so;
    so.method = SelfCalibrationMethod::kDaqBranchAndPrune;
    so.daq_branch_and_prune.use_chirality = trial % 3 != 2;
    const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
    ASSERT_TRUE(r.success()) << r.message;
    ASSERT_EQ(r.stages.size(), 3u);
    EXPECT_EQ(r.stages[1].name, "daq_branch_and_prune");
    EXPECT_LT(PlaneError(r.plane_at_infinity, ps.plane_at_infinity), 1e-7) << "trial " << trial;
    EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6) << "trial " << trial << "\n"
                                                                     << r.K;
    for (const auto& d : r.metric_decompositions)
      EXPECT_LT((d.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6);
  }
  // Bounds that exclude the true focal length (300 px, 1.17 normalised).
  SyntheticSceneOptions options;
  options.num_views = 5;
  options.num_points = 100;
  options.seed = 8200;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  SelfCalibrationOptions so;
  so.method = SelfCalibrationMethod::kDaqBranchAndPrune;
  so.daq_branch_and_prune.bounds.focal_min = 2.0;
  so.daq_branch_and_prune.bounds.focal_max = 3.0;
  const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
  EXPECT_EQ(r.status, SelfCalibrationStatus::kNoFeasibleDaq) << r.message;
  // The true focal length (zero skew, centred principal point) on the
  // bounds' face: the DIAC found is at the bounds, a failure, not a K.
  const Eigen::Matrix3d T = ImageSizeNormalization(options.width, options.height);
  so.daq_branch_and_prune.bounds.focal_min = T(0, 0) * options.focal_length;
  so.daq_branch_and_prune.bounds.focal_max = 3.0;
  const SelfCalibrationResult at = SelfCalibrate(ps.reconstruction, so);
  EXPECT_EQ(at.status, SelfCalibrationStatus::kDaqAtBounds) << at.message;
  EXPECT_STREQ(SelfCalibrationStatusToString(at.status), "DAQ_AT_BOUNDS");
  EXPECT_NE(at.message.find("at the bounds"), std::string::npos) << at.message;
  SelfCalibrationMethod m;
  ASSERT_TRUE(SelfCalibrationMethodFromString("daq_branch_and_prune", &m));
  EXPECT_EQ(m, SelfCalibrationMethod::kDaqBranchAndPrune);
  EXPECT_STREQ(SelfCalibrationMethodToString(m), "daq_branch_and_prune");
}

// A camera beyond the default bounds (fx 900 px on 256 x 256, 3.5
// normalised: a telephoto lens): the first search finds no DAQ within
// focal_max 3, the second, to daq_retry_focal_max, recovers K; without the
// second search the camera is not found.
TEST(SelfCalibration, DaqSearchesAgainForANarrowFieldOfView) {
  SyntheticSceneOptions options;
  options.num_views = 5;
  options.num_points = 100;
  options.seed = 8250;
  options.focal_length = 900.0;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  SelfCalibrationOptions so;
  so.method = SelfCalibrationMethod::kDaqBranchAndPrune;
  const SelfCalibrationResult r = SelfCalibrate(ps.reconstruction, so);
  ASSERT_TRUE(r.success()) << r.message;
  EXPECT_LT((r.K - ps.scene.K).norm() / ps.scene.K.norm(), 1e-6) << r.K;
  ASSERT_GE(r.stages.size(), 2u);
  EXPECT_NE(r.stages[1].message.find("searched again to focal_max 10"), std::string::npos)
      << r.stages[1].message;
  so.daq_retry_focal_max = 0.0;
  const SelfCalibrationResult off = SelfCalibrate(ps.reconstruction, so);
  EXPECT_FALSE(off.success());
  EXPECT_EQ(off.message.find("searched again"), std::string::npos) << off.message;
  // A camera within the default bounds: one search, as before.
  options.focal_length = 300.0;
  const test::ProjectiveScene normal = test::MakeProjectiveScene(options);
  so.daq_retry_focal_max = 10.0;
  const SelfCalibrationResult once = SelfCalibrate(normal.reconstruction, so);
  ASSERT_TRUE(once.success()) << once.message;
  EXPECT_EQ(once.stages[1].message.find("searched again"), std::string::npos);
}

// A badly conditioned input frame (the reconstruction under a 4x4 H of
// condition ~1e10): the frame is whitened first and every output mapped back,
// so that each method gives the K of the well-conditioned frame and the same
// plane at infinity and upgrade, mapped by H; in the well-conditioned frame
// nothing changes (no conditioning stage).
TEST(SelfCalibration, ABadlyConditionedInputFrameIsWhitened) {
  SyntheticSceneOptions options;
  options.num_views = 5;
  options.num_points = 100;
  options.seed = 8300;
  options.pixel_noise = 0.5;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  Eigen::Matrix4d N;
  N << 0.9, -0.3, 0.5, 0.2, 0.1, 1.1, -0.4, 0.3, -0.2, 0.4, 0.8, -0.6, 0.3, -0.5, 0.2, 1.2;
  const Eigen::Matrix4d H = Eigen::Vector4d(1.0, 1e3, 1e6, 1e10).asDiagonal() * N;
  ASSERT_GT(H.determinant(), 0.0);
  ProjectiveReconstruction bad = ps.reconstruction;
  const Eigen::Matrix4d H_inv = H.inverse();
  for (ProjectiveView& v : bad.views) v.P = v.P * H_inv;
  for (Eigen::Vector4d& X : bad.points) X = H * X;
  for (const SelfCalibrationMethod method :
       {SelfCalibrationMethod::kQuarchStarM, SelfCalibrationMethod::kQuarchMultistart,
        SelfCalibrationMethod::kDaqBranchAndPrune}) {
    SCOPED_TRACE(SelfCalibrationMethodToString(method));
    SelfCalibrationOptions so;
    so.method = method;
    const SelfCalibrationResult good = SelfCalibrate(ps.reconstruction, so);
    ASSERT_TRUE(good.success()) << good.message;
    for (const auto& stage : good.stages) EXPECT_NE(stage.name, "frame_conditioning");
    const SelfCalibrationResult r = SelfCalibrate(bad, so);
    ASSERT_TRUE(r.success()) << r.message;
    ASSERT_FALSE(r.stages.empty());
    EXPECT_EQ(r.stages[0].name, "frame_conditioning");
    EXPECT_LT((r.K - good.K).norm() / good.K.norm(), 1e-6) << r.K << "\n" << good.K;
    // pi_bad = H^-T pi, and the same sign (positive on the centres).
    const Eigen::Vector4d expected = (H_inv.transpose() * good.plane_at_infinity).normalized();
    EXPECT_LT((r.plane_at_infinity - expected).norm(), 1e-6) << r.plane_at_infinity.transpose();
    // The upgrade maps the input points (metric point ~ H_bad X_bad), and
    // the metric reconstruction is the same up to a similarity (the metric
    // frame's gauge follows the initial plane, which is frame-dependent):
    // the same ratios of distances.
    ASSERT_EQ(r.metric_points.size(), good.metric_points.size());
    for (size_t p = 0; p < 5; ++p) {
      const Eigen::Vector4d Y = r.H * bad.points[p];
      EXPECT_LT((Y.hnormalized() - r.metric_points[p]).norm(), 1e-6 * (1 + r.metric_points[p].norm()));
    }
    const double a = (r.metric_points[0] - r.metric_points[1]).norm();
    const double b = (good.metric_points[0] - good.metric_points[1]).norm();
    for (size_t p = 2; p < 20; ++p) {
      EXPECT_NEAR((r.metric_points[0] - r.metric_points[p]).norm() / a,
                  (good.metric_points[0] - good.metric_points[p]).norm() / b, 1e-5);
    }
    for (size_t i = 0; i < r.metric_decompositions.size(); ++i) {
      EXPECT_LT((r.metric_decompositions[i].K - good.metric_decompositions[i].K).norm() /
                    good.K.norm(), 1e-6);
    }
  }
  // With the conditioning off there is no conditioning stage.
  SelfCalibrationOptions off;
  off.max_frame_condition = 0;
  const SelfCalibrationResult r = SelfCalibrate(bad, off);
  for (const auto& stage : r.stages) EXPECT_NE(stage.name, "frame_conditioning");
  std::printf("conditioning off: %s\n", r.message.c_str());
}

}  // namespace
}  // namespace quarch

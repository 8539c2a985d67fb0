#include "calib/daq_branch_and_prune.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "calib/metric_upgrade.h"
#include "calib/sign_correction.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

struct NormalisedInstance {
  std::vector<Matrix34d> P;  // sign-corrected, normalised image coordinates
  Eigen::Matrix3d K;         // true K in the same coordinates (K33 = 1)
  Eigen::Vector4d plane;     // true plane at infinity
  Eigen::Matrix4d daq;       // true DAQ H diag(1, 1, 1, 0) H'
};

NormalisedInstance MakeInstance(int views, int seed, double noise = 0.0) {
  SyntheticSceneOptions options;
  options.num_views = views;
  options.num_points = 200;
  options.seed = seed;
  options.pixel_noise = noise;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  const SignCorrectionResult signs = CorrectSigns(ps.reconstruction);
  EXPECT_TRUE(signs.success);
  const Eigen::Matrix3d T = ImageSizeNormalization(options.width, options.height);
  NormalisedInstance out;
  for (int i = 0; i < views; ++i) {
    out.P.push_back(signs.camera_signs[i] * T * ps.reconstruction.views[i].P);
  }
  Eigen::Matrix3d K;
  K << options.focal_length, options.skew, options.principal_point_x, 0,
      options.focal_length * options.aspect_ratio, options.principal_point_y, 0, 0, 1;
  out.K = T * K;
  out.K /= out.K(2, 2);
  out.plane = ps.plane_at_infinity.normalized();
  out.daq = ps.H * Eigen::Vector4d(1, 1, 1, 0).asDiagonal() * ps.H.transpose();
  return out;
}

double PlaneAngle(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized()))));
}

TEST(DaqBranchAndPrune, NoiseFreeRecoversKWithAndWithoutChirality) {
  for (bool chirality : {true, false}) {
    for (int seed = 1; seed <= 3; ++seed) {
      const NormalisedInstance inst = MakeInstance(5, 100 + seed);
      DaqBranchAndPruneOptions o;
      o.use_chirality = chirality;
      const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P, o);
      ASSERT_TRUE(r.usable()) << DaqBranchAndPruneStatusToString(r.status) << ": " << r.message;
      ASSERT_TRUE(r.has_K);
      EXPECT_TRUE(r.status == DaqBranchAndPruneStatus::kConverged ||
                  r.status == DaqBranchAndPruneStatus::kResolved)
          << r.message;
      EXPECT_FALSE(r.at_bounds);
      EXPECT_LT((r.K - inst.K).norm() / inst.K.norm(), 1e-6);
      EXPECT_LT(PlaneAngle(r.plane_at_infinity, inst.plane), 1e-6);
      EXPECT_LT(r.cost, 1e-9);
    }
  }
}

// The true DAQ in the search's frame (DaqFrame), omega_33 = 1, and its
// lambda_i of (3).
struct FrameTruth {
  std::vector<Matrix34d> P;
  Eigen::Matrix4d daq;
  std::vector<double> lambda;  // views 2..n
};

FrameTruth TruthInFrame(const NormalisedInstance& inst) {
  FrameTruth t;
  Eigen::Matrix4d H;
  EXPECT_TRUE(DaqFrame(inst.P, &t.P, &H));
  const Eigen::Matrix4d Hi = H.inverse();
  t.daq = Hi * inst.daq * Hi.transpose();
  t.daq /= t.daq(2, 2);
  const Eigen::Matrix3d omega = t.daq.topLeftCorner<3, 3>();
  for (size_t i = 1; i < t.P.size(); ++i) {
    const Eigen::Matrix3d A = t.P[i] * t.daq * t.P[i].transpose();
    t.lambda.push_back(A.trace() / omega.trace());
    EXPECT_LT((A - t.lambda.back() * omega).norm(), 1e-9 * A.norm());  // (3)
  }
  return t;
}

// The search alone (no refinement, so that no cost reaches the tolerance):
// exhaustive to a resolution of 0.01, its best witness is the truth's within
// that resolution, with and without chirality; the default stop (the
// lowest-cost box at the resolution) gets there too.
TEST(DaqBranchAndPrune, TheSearchAloneEndsNearTheTruth) {
  for (bool exhaustive : {true, false}) {
    for (bool chirality : {true, false}) {
      const NormalisedInstance inst = MakeInstance(5, 101);
      DaqBranchAndPruneOptions o;
      o.refine = false;
      o.min_box_width = 1e-2;
      o.exhaustive = exhaustive;
      o.use_chirality = chirality;
      const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P, o);
      ASSERT_EQ(r.status, DaqBranchAndPruneStatus::kResolved) << r.message;
      ASSERT_TRUE(r.has_K);
      EXPECT_LT((r.K - inst.K).norm() / inst.K.norm(), 1e-2);
      EXPECT_LT(r.cost, 1e-2);
      EXPECT_GT(r.boxes_discarded, 0);
      EXPECT_GT(r.boxes_evaluated, 50);  // 79 (default stop) and ~1500 (exhaustive)
      if (exhaustive) {
        EXPECT_GT(r.boxes_at_resolution, 1);
      }
    }
  }
}

TEST(DaqBranchAndPrune, TheTruthSatisfiesTheProjectionEquationsAndHasZeroCost) {
  for (int seed = 1; seed <= 5; ++seed) {
    const FrameTruth t = TruthInFrame(MakeInstance(4 + seed % 4, 300 + seed));
    EXPECT_EQ(t.P[0], (Matrix34d() << Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()).finished());
    EXPECT_LT(DaqProjectionCost(t.P, t.daq), 1e-9);
    for (double l : t.lambda) EXPECT_GT(l, 0);
  }
}

// Soundness of the pruning (Prop. 3.1 - 3.5): a box that holds the true DIAC
// is never discarded, and its GEV bounds are at least the true lambda_i.
TEST(DaqBranchAndPrune, BoxesHoldingTheTruthAreNeverDiscarded) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  int tested = 0;
  for (int seed = 1; seed <= 4; ++seed) {
    const FrameTruth t = TruthInFrame(MakeInstance(4 + seed % 3, 400 + seed));
    const Eigen::Matrix3d w = t.daq.topLeftCorner<3, 3>();
    const double truth[5] = {w(0, 0), w(0, 1), w(0, 2), w(1, 1), w(1, 2)};
    for (int b = 0; b < 8; ++b) {
      DiacBox box;
      for (int k = 0; k < 5; ++k) {
        const double half = std::pow(10.0, -3.0 + 2.5 * u01(rng));  // 1e-3 .. 0.3
        const double c = truth[k] + (2.0 * u01(rng) - 1.0) * half;  // truth inside
        box.lo(k) = c - half;
        box.hi(k) = c + half;
      }
      for (bool chirality : {true, false}) {
        DaqBranchAndPruneOptions o;
        o.use_chirality = chirality;
        const DaqBoxTest r = TestDaqBox(t.P, box, o);
        EXPECT_TRUE(r.alive) << "seed " << seed << " box " << b << " chirality " << chirality;
        ASSERT_EQ(r.lambda_bounds.size(), t.lambda.size());
        for (size_t i = 0; i < t.lambda.size(); ++i) {
          EXPECT_GE(r.lambda_bounds[i], t.lambda[i] * (1 - 1e-9)) << "view " << i + 1;
        }
        ++tested;
      }
    }
  }
  EXPECT_EQ(tested, 64);
}

// Bounds that exclude the true focal length by a wide margin: the search
// discards every box (or, if some box survives the relaxation, its K is
// inside the wrong bounds and its cost (14) is far from 0).
TEST(DaqBranchAndPrune, BoundsExcludingTheTruthAreDiscarded) {
  int discarded = 0;
  for (int seed = 1; seed <= 3; ++seed) {
    const NormalisedInstance inst = MakeInstance(6, 500 + seed);
    DaqBranchAndPruneOptions o;
    o.bounds.focal_min = 2.0;  // truth 1.17
    o.bounds.focal_max = 3.0;
    const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P, o);
    if (r.status == DaqBranchAndPruneStatus::kNoFeasibleBox ||
        r.status == DaqBranchAndPruneStatus::kExhausted) {
      ++discarded;
      if (r.status == DaqBranchAndPruneStatus::kNoFeasibleBox &&
          r.message.find("initial box") != std::string::npos) {
        // The message names the bounds the camera may lie outside of.
        EXPECT_NE(r.message.find("fx, fy 2-3"), std::string::npos) << r.message;
        EXPECT_NE(r.message.find("widen them"), std::string::npos) << r.message;
      }
    } else {
      EXPECT_GT(r.cost, 1e-3) << DaqBranchAndPruneStatusToString(r.status);
    }
  }
  EXPECT_GE(discarded, 2);
}

// The refinement alone: from a perturbed plane and DIAC it converges to the
// noise-free truth (the benchmarks' "same minimum" reference).
TEST(DaqBranchAndPrune, RefinementFromNearTheTruthReachesIt) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int seed = 1; seed <= 4; ++seed) {
    const NormalisedInstance inst = MakeInstance(4 + seed % 3, 600 + seed);
    Eigen::Vector4d plane = inst.plane;
    for (int k = 0; k < 4; ++k) plane(k) += 0.01 * g(rng);
    Eigen::Matrix3d K = inst.K;
    K(0, 0) *= 1.05;
    K(1, 1) *= 0.97;
    K(0, 2) += 0.02;
    const DaqBranchAndPruneResult r = RefineDaqFrom(inst.P, plane, K * K.transpose());
    ASSERT_EQ(r.status, DaqBranchAndPruneStatus::kConverged) << r.message;
    ASSERT_TRUE(r.has_K);
    EXPECT_GT(r.search_cost, 1e-3);
    EXPECT_LT(r.cost, 1e-9);
    EXPECT_LT((r.K - inst.K).norm() / inst.K.norm(), 1e-6);
    EXPECT_LT(PlaneAngle(r.plane_at_infinity, inst.plane), 1e-6);
    // The result's DAQ is rank 3, with the plane as its null vector.
    EXPECT_LT((r.daq * r.plane_at_infinity).norm(), 1e-9 * r.daq.norm());
  }
}

// The true focal length on the bounds' face: still found (a box whose face
// holds the truth is only non-strictly feasible, and kept), and flagged.
TEST(DaqBranchAndPrune, ADiacOnTheBoundsIsFoundAndFlagged) {
  const NormalisedInstance inst = MakeInstance(5, 700);
  DaqBranchAndPruneOptions o;
  o.bounds.focal_min = inst.K(0, 0);  // omega11 >= fx^2 (= the truth, zero skew and u)
  const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P, o);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_LT((r.K - inst.K).norm() / inst.K.norm(), 1e-6);
  EXPECT_TRUE(r.at_bounds);
  EXPECT_NE(r.message.find("at the bounds"), std::string::npos) << r.message;
}

// A 4-view scene whose cameras (unit Frobenius norm) P_2..P_4 are perturbed
// by 1e-2 of their norm (seeded).
NormalisedInstance PerturbedInstance(int seed) {
  NormalisedInstance inst = MakeInstance(4, 9000 + seed);
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  for (size_t i = 0; i < inst.P.size(); ++i) {
    inst.P[i] /= inst.P[i].norm();
    if (i == 0) continue;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) inst.P[i](r, c) += 1e-2 * g(rng) / std::sqrt(12.0);
  }
  return inst;
}

// With noisy cameras the (unconstrained) refinement can take a witness to a
// degenerate DAQ beyond the bounds (focal lengths near 0); the result is then
// one of the candidates it left inside them. Cameras P_2..P_4 of three 4-view
// scenes perturbed by 1e-2 of their norm: without the rule each of these
// ended at the bounds with a focal length of 0.11 (truth 1.17); now every
// result is inside.
TEST(DaqBranchAndPrune, PrefersCandidatesInsideTheBounds) {
  int at_bounds = 0;
  for (int seed : {6, 28, 35}) {
    const NormalisedInstance inst = PerturbedInstance(seed);
    const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P);
    ASSERT_TRUE(r.usable()) << r.message;
    EXPECT_GT(r.refined_candidates, r.candidates_at_bounds) << "seed " << seed;
    EXPECT_FALSE(r.at_bounds) << "seed " << seed << ": " << r.message;
    at_bounds += r.candidates_at_bounds;
  }
  EXPECT_GT(at_bounds, 0);  // the rule was exercised
}

// refine_every_witness only adds candidates (the search's path is the same
// with noisy cameras, where no cost reaches the tolerance), so its result is
// at least as good: inside the bounds whenever the other is, and then of no
// higher cost.
TEST(DaqBranchAndPrune, RefiningEveryWitnessOnlyAddsCandidates) {
  int more = 0;
  for (int seed : {13, 30, 37}) {
    const NormalisedInstance inst = PerturbedInstance(seed);
    // Without the stall stop, which counts the boxes since the result last
    // improved, so that the path depends on the candidates refined.
    DaqBranchAndPruneOptions o;
    o.max_boxes_without_improvement = 0;
    DaqBranchAndPruneOptions o_every = o;
    o.refine_every_witness = false;
    const DaqBranchAndPruneResult best_only = BranchAndPruneDaq(inst.P, o);
    const DaqBranchAndPruneResult every = BranchAndPruneDaq(inst.P, o_every);
    ASSERT_TRUE(best_only.usable() && every.usable()) << best_only.message << "; " << every.message;
    EXPECT_EQ(every.boxes_evaluated, best_only.boxes_evaluated) << "seed " << seed;
    EXPECT_GE(every.refined_candidates, best_only.refined_candidates) << "seed " << seed;
    more += every.refined_candidates > best_only.refined_candidates;
    EXPECT_LE(every.at_bounds, best_only.at_bounds) << "seed " << seed;
    if (every.at_bounds == best_only.at_bounds) {
      EXPECT_LE(every.cost, best_only.cost + 1e-12) << "seed " << seed;
    }
  }
  EXPECT_EQ(more, 3);
}

// The initial box holds the DIAC of every K within the bounds (interval
// arithmetic on omega = K K').
TEST(DaqBranchAndPrune, InitialBoxHoldsEveryDiacWithinTheBounds) {
  IntrinsicsBounds b;
  b.focal_min = 0.5;
  b.focal_max = 2.5;
  b.skew_max = 0.05;
  b.principal_point_max = 0.2;
  const DiacBox box = DiacBoxFromIntrinsics(b);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> f(b.focal_min, b.focal_max), s(-b.skew_max, b.skew_max),
      p(-b.principal_point_max, b.principal_point_max);
  for (int t = 0; t < 2000; ++t) {
    Eigen::Matrix3d K;
    // Corners of the bounds too (every 4th draw).
    const bool corner = t % 4 == 0;
    const double fx = corner ? (t % 8 ? b.focal_max : b.focal_min) : f(rng);
    const double fy = corner ? b.focal_max : f(rng);
    const double sk = corner ? b.skew_max : s(rng);
    const double u = corner ? b.principal_point_max : p(rng);
    const double v = corner ? (t % 16 ? b.principal_point_max : -b.principal_point_max) : p(rng);
    K << fx, sk, u, 0, fy, v, 0, 0, 1;
    EXPECT_TRUE(box.Contains(K * K.transpose())) << K;
  }
  IntrinsicsBounds bad = b;
  bad.focal_max = bad.focal_min;
  EXPECT_FALSE(bad.Check());
}

// The input's projective frame, as a projective bundle adjustment can leave
// it: the cameras times a random transform and diag(1, 1, 1, 1e-4), i.e. the
// scene's points at coordinates ~1e4 (the plane at infinity nearly through
// the first camera's centre in a frame [P_1^+ | C_1]); the DAQ accordingly.
NormalisedInstance InIllConditionedFrame(NormalisedInstance inst, int seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) += 0.3 * n01(rng);
  }
  T = T * Eigen::Vector4d(1, 1, 1, 1e-4).asDiagonal();
  for (Matrix34d& Pi : inst.P) Pi = Pi * T;
  const Eigen::Matrix4d Ti = T.inverse();
  inst.daq = Ti * inst.daq * Ti.transpose();
  return inst;
}

// The search's frame is not invariant to the input's frame (P_1^+ and the
// per-camera scaling depend on it), but the search's answer is: from the
// ill-conditioned frame it recovers the same K, noise-free, with and without
// the chirality LMIs.
TEST(DaqBranchAndPrune, TheSearchRecoversKFromAnIllConditionedInputFrame) {
  for (bool chirality : {true, false}) {
    for (int seed = 1; seed <= 2; ++seed) {
      const NormalisedInstance inst = InIllConditionedFrame(MakeInstance(5, 600 + seed), seed);
      DaqBranchAndPruneOptions o;
      o.use_chirality = chirality;
      const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P, o);
      ASSERT_TRUE(r.usable()) << DaqBranchAndPruneStatusToString(r.status) << ": " << r.message;
      ASSERT_TRUE(r.has_K);
      EXPECT_LT((r.K - inst.K).norm() / inst.K.norm(), 1e-6)
          << "seed " << seed << " chirality " << chirality << "\n" << r.K;
      EXPECT_LT(r.cost, 1e-9);
    }
  }
}

// In that ill-conditioned input frame the true DAQ in the search's frame is
// O(1) (with [P_1^+ | C_1] alone its n and s grow to ~1e4 and ~1e8), and
// the pruning test of a box around the truth is decided: strictly feasible,
// with and without the chirality LMIs.
TEST(DaqBranchAndPrune, AnIllConditionedInputFrameIsConditioned) {
  for (int seed = 1; seed <= 4; ++seed) {
    const FrameTruth t = TruthInFrame(InIllConditionedFrame(MakeInstance(5, 700 + seed), seed));
    EXPECT_LT(t.daq.cwiseAbs().maxCoeff(), 10.0) << t.daq;
    const Eigen::Matrix3d w = t.daq.topLeftCorner<3, 3>();
    DiacBox box;
    box.lo << w(0, 0), w(0, 1), w(0, 2), w(1, 1), w(1, 2);
    box.hi = box.lo;
    box.lo.array() -= 0.02;
    box.hi.array() += 0.02;
    for (bool chirality : {true, false}) {
      DaqBranchAndPruneOptions o;
      o.use_chirality = chirality;
      const DaqBoxTest r = TestDaqBox(t.P, box, o);
      EXPECT_TRUE(r.alive) << "seed " << seed << " chirality " << chirality;
      EXPECT_EQ(r.feasibility, "strictly feasible")
          << "seed " << seed << " chirality " << chirality << ": " << r.sdp_status;
    }
  }
}

// The stall stop (max_boxes_without_improvement): with noisy cameras the
// search without it re-finds its result's minimum until every box is
// discarded; with it the search ends N boxes after the result last improved,
// at the same result. 4 views, cameras 2..4 perturbed (PerturbedInstance).
TEST(DaqBranchAndPrune, TheStallStopEndsANoisySearchAtTheSameResult) {
  int stalled = 0;
  for (int seed : {1, 4, 7}) {  // 891, 749, 623 boxes without the stall stop
    const NormalisedInstance inst = PerturbedInstance(seed);
    DaqBranchAndPruneOptions full_options;
    full_options.max_boxes_without_improvement = 0;
    const DaqBranchAndPruneResult full = BranchAndPruneDaq(inst.P, full_options);
    const DaqBranchAndPruneResult r = BranchAndPruneDaq(inst.P);
    ASSERT_TRUE(full.usable() && r.usable()) << full.message << "; " << r.message;
    EXPECT_NE(full.status, DaqBranchAndPruneStatus::kStalled);
    EXPECT_LE(r.boxes_evaluated, full.boxes_evaluated) << "seed " << seed;
    if (r.status == DaqBranchAndPruneStatus::kStalled) {
      ++stalled;
      const int n = DaqBranchAndPruneOptions().max_boxes_without_improvement;
      EXPECT_GE(r.boxes_evaluated - r.boxes_at_result, n) << "seed " << seed;
      EXPECT_LE(r.boxes_evaluated - r.boxes_at_result, n + 1) << "seed " << seed;  // 2 per split
    }
    EXPECT_EQ(r.boxes_at_result, full.boxes_at_result) << "seed " << seed;
    EXPECT_LT((r.omega - full.omega).norm(), 1e-6 * full.omega.norm()) << "seed " << seed;
    EXPECT_NEAR(r.cost, full.cost, 1e-6 * full.cost) << "seed " << seed;
  }
  EXPECT_EQ(stalled, 3);
}

// The stall stop does not apply to the exhaustive search.
TEST(DaqBranchAndPrune, TheExhaustiveSearchIgnoresTheStallStop) {
  const NormalisedInstance inst = MakeInstance(5, 101);
  DaqBranchAndPruneOptions o;
  o.refine = false;
  o.min_box_width = 1e-2;
  o.max_boxes_without_improvement = 1;
  o.cost_tolerance = 0;
  const DaqBranchAndPruneResult stalled = BranchAndPruneDaq(inst.P, o);
  EXPECT_EQ(stalled.status, DaqBranchAndPruneStatus::kStalled) << stalled.message;
  EXPECT_TRUE(stalled.usable());
  o.exhaustive = true;
  const DaqBranchAndPruneResult exhaustive = BranchAndPruneDaq(inst.P, o);
  EXPECT_EQ(exhaustive.status, DaqBranchAndPruneStatus::kResolved) << exhaustive.message;
  EXPECT_GT(exhaustive.boxes_evaluated, stalled.boxes_evaluated);
}

TEST(DaqBranchAndPrune, FewerThanThreeViewsIsInvalidInput) {
  const NormalisedInstance inst = MakeInstance(4, 7);
  const std::vector<Matrix34d> two(inst.P.begin(), inst.P.begin() + 2);
  const DaqBranchAndPruneResult r = BranchAndPruneDaq(two);
  EXPECT_EQ(r.status, DaqBranchAndPruneStatus::kInvalidInput);
  EXPECT_FALSE(r.usable());
}

}  // namespace
}  // namespace quarch

#include "calib/constrained_lm.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "calib/metric_upgrade.h"
#include "calib/quarch_plane.h"
#include "calib/sign_correction.h"
#include "calib/util/check.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

struct Frame {
  std::vector<Matrix34d> P;  // sign-corrected, in a frame where truth = (x*, 1)
  Eigen::Vector3d truth;
};

Frame MakeFrame(int num_views, uint64_t seed) {
  SyntheticSceneOptions options;
  options.num_views = num_views;
  options.num_points = 100;
  options.seed = seed;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  const SignCorrectionResult signs = CorrectSigns(ps.reconstruction);
  THROW_CHECK(signs.success);
  Frame f;
  for (int i = 0; i < num_views; ++i)
    f.P.push_back(signs.camera_signs[i] * ps.reconstruction.views[i].P);
  Eigen::Vector4d plane = ps.plane_at_infinity;
  if (plane.dot(AlgebraicNullSpace(f.P[0])) < 0) plane = -plane;
  // (x, 1) must be the plane with its sign: if plane(3) < 0, negate every
  // camera (N(-P) = -N(P), T flips too), so that -plane is the positive one.
  if (plane(3) < 0) {
    for (auto& P : f.P) P = -P;
    plane = -plane;
  }
  f.truth = plane.head<3>() / plane(3);
  return f;
}

// Where the LMIs are inactive, one step of (22) is the closed-form LM step
// -(J'J + mu_0 I)^-1 J'F, with mu_0 = initial_lambda max diag(J'J) (default
// damping, the unconstrained LM's) or mu_0 = mu ||F(x_0)|| max diag(J'J)
// (kPaper with scale_aware_mu); with or without the SDP.
TEST(ConstrainedLm, InteriorStepIsTheLevenbergMarquardtStep) {
  int tested = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Frame f = MakeFrame(5, 9500 + trial);
    const ModulusCost cost(f.P);
    const auto lmis = QuarchLmis(f.P, ConsecutivePairsUnder120(5));
    const Eigen::Vector3d x0 = f.truth + 1e-3 * Eigen::Vector3d(1, -2, 1.5);
    if (!(MinLmiEigenvalue(lmis, Eigen::Vector4d(x0(0), x0(1), x0(2), 1)) > 1e-3)) continue;
    Eigen::VectorXd F;
    Eigen::MatrixXd J;
    ASSERT_TRUE(cost.Evaluate(x0, &F, &J));
    const double max_diag = (J.transpose() * J).diagonal().maxCoeff();
    for (const ConstrainedLmDamping damping :
         {ConstrainedLmDamping::kLevenbergMarquardt, ConstrainedLmDamping::kPaper}) {
      for (const bool skip : {false, true}) {
        const double mu0 = damping == ConstrainedLmDamping::kPaper ? 0.5 * F.norm() * max_diag
                                                                   : 1e-3 * max_diag;
        const Eigen::Matrix3d A = J.transpose() * J + mu0 * Eigen::Matrix3d::Identity();
        const Eigen::Vector3d expected = -A.ldlt().solve(J.transpose() * F);
        ConstrainedLmOptions options;
        options.damping = damping;
        options.skip_sdp_for_feasible_steps = skip;
        options.max_steps = 1;
        Eigen::Vector3d x = x0;
        const ConstrainedLmSummary s = MinimizeConstrainedLm(cost, lmis, &x, options);
        ASSERT_EQ(s.accepted_steps, 1) << s.message;
        EXPECT_EQ(s.iterations, skip ? 0 : 1);
        EXPECT_LT((x - x0 - expected).norm(), (skip ? 1e-12 : 1e-5) * expected.norm())
            << s.message;
        // Run to convergence: the true plane, LMIs satisfied all along.
        options.max_steps = ConstrainedLmOptions().max_steps;
        x = x0;
        const ConstrainedLmSummary full = MinimizeConstrainedLm(cost, lmis, &x, options);
        EXPECT_TRUE(full.converged()) << full.message;
        EXPECT_GE(full.min_lmi_eigenvalue, 0.0);
        EXPECT_LT((x - f.truth).norm(), 1e-7 * (1 + f.truth.norm())) << full.message;
      }
    }
    ++tested;
  }
  EXPECT_GE(tested, 3);
}

// With the unconstrained LM's damping (kLevenbergMarquardt): from a start whose LM path
// stays inside the QUARCH set, the constrained LM takes the same steps
// (cost after every accepted step equal to rounding; exactly the same steps
// when feasible LM steps skip the SDP, and up to the SDP's tolerance
// otherwise) and reaches the same minimum. From starts whose LM path leaves
// the set, the iterates stay in it.
TEST(ConstrainedLm, FollowsTheUnconstrainedLmInsideTheSet) {
  int inside = 0, leaves = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const Frame f = MakeFrame(4, 9700 + trial);
    const ModulusCost cost(f.P);
    const auto lmis = QuarchLmis(f.P, ConsecutivePairsUnder120(4));
    // A start between the truth and a point well away from it.
    const Eigen::Vector3d x0 = f.truth + 0.3 * (1 + f.truth.norm()) * Eigen::Vector3d(0.6, -0.5, 0.4);
    if (!(MinLmiEigenvalue(lmis, Eigen::Vector4d(x0(0), x0(1), x0(2), 1)) > 0)) continue;
    // The unconstrained LM, recording whether every accepted iterate is in C.
    bool path_inside = true;
    const ResidualFunction fn = [&](const Eigen::VectorXd& v, Eigen::VectorXd* r,
                                    Eigen::MatrixXd* J) { return cost.Evaluate(v, r, J); };
    Eigen::VectorXd xu = x0;
    const LevenbergMarquardtSummary u = MinimizeLevenbergMarquardt(
        [&](const Eigen::VectorXd& v, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
          if (!(MinLmiEigenvalue(lmis, Eigen::Vector4d(v(0), v(1), v(2), 1)) >= 0))
            path_inside = false;  // a trial step outside C (accepted or not)
          return fn(v, r, J);
        },
        &xu);
    for (const bool skip : {true, false}) {
      ConstrainedLmOptions options;
      options.damping = ConstrainedLmDamping::kLevenbergMarquardt;
      options.skip_sdp_for_feasible_steps = skip;
      options.max_iterations = 200;
      Eigen::Vector3d x = x0;
      const ConstrainedLmSummary s = MinimizeConstrainedLm(cost, lmis, &x, options);
      EXPECT_GE(s.min_lmi_eigenvalue, 0.0) << s.message;
      if (!path_inside || !u.converged()) continue;
      ASSERT_TRUE(s.converged()) << s.message;
      if (skip) {
        EXPECT_EQ(s.iterations, 0);
        ASSERT_EQ(s.cost_history.size(), u.cost_history.size());
        for (size_t k = 0; k < u.cost_history.size(); ++k)
          EXPECT_NEAR(s.cost_history[k], u.cost_history[k], 1e-9 * u.cost_history[0]);
      }
      EXPECT_LT((x - Eigen::Vector3d(xu)).norm(), 1e-6 * (1 + xu.norm()));
    }
    (path_inside && u.converged() ? inside : leaves) += 1;
  }
  EXPECT_GE(inside, 3);
}

TEST(ConstrainedLm, RejectsAnInfeasibleStart) {
  const Frame f = MakeFrame(4, 9600);
  const ModulusCost cost(f.P);
  // LMIs of the wrong orientation (over 120 degrees) exclude the truth.
  std::vector<OrientedPair> over = ConsecutivePairsUnder120(4);
  for (auto& p : over) p.over_120 = true;
  const auto lmis = QuarchLmis(f.P, over);
  Eigen::Vector3d x = f.truth;
  const ConstrainedLmSummary s = MinimizeConstrainedLm(cost, lmis, &x);
  EXPECT_EQ(s.termination_type, TerminationType::kFailure);
  EXPECT_NE(s.message.find("violates the LMIs"), std::string::npos);
}

// Where the LMIs exclude the cost's minimum (one pair given the wrong
// orientation), the constrained LM ends on C's boundary, where the step SDP's
// answer is d ~ 0 to its tolerance: it must stop there on the function
// tolerance (ModelDecreaseToleranceReached), not by rejecting steps until the
// parameter tolerance or the rejection limit ends it.
TEST(ConstrainedLm, StopsAtABoundaryMinimum) {
  int boundary = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const Frame f = MakeFrame(4, 9800 + trial);
    const ModulusCost cost(f.P);
    std::vector<OrientedPair> pairs = ConsecutivePairsUnder120(4);
    pairs[trial % 3].over_120 = true;
    const auto lmis = QuarchLmis(f.P, pairs);
    // A strictly feasible start: the log-det SDP (19) plane of these LMIs.
    const QuarchPlaneResult start = SolveQuarchLogDetSdp(f.P, pairs);
    if (!start.success() || !(std::abs(start.plane(3)) > 1e-9)) continue;
    Eigen::Vector3d x = start.plane.head<3>() / start.plane(3);
    if (!(MinLmiEigenvalue(lmis, Eigen::Vector4d(x(0), x(1), x(2), 1)) > 0)) continue;
    const ConstrainedLmSummary s = MinimizeConstrainedLm(cost, lmis, &x);
    ASSERT_TRUE(s.converged()) << s.message;
    EXPECT_GE(s.min_lmi_eigenvalue, 0.0);
    // On the boundary: the smallest LMI eigenvalue at the end is ~0 relative
    // to the start's, and the cost is above the true plane's 0.
    const double end_margin = MinLmiEigenvalue(lmis, Eigen::Vector4d(x(0), x(1), x(2), 1));
    if (!(end_margin < 1e-6 * MinLmiEigenvalue(lmis, start.plane / start.plane(3)))) continue;
    ++boundary;
    EXPECT_GT(s.final_cost, 1e-12);
    EXPECT_LE(s.steps - s.accepted_steps, 5) << s.message;
  }
  EXPECT_GE(boundary, 3);
}

}  // namespace
}  // namespace quarch

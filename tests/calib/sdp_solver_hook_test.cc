// SelfCalibrationOptions::sdp_solver (and the sdp_solver fields of
// QuarchPlaneOptions / ConstrainedLmOptions): the hook receives every SDP of
// the method and the result does not depend on which (correct) solver is
// plugged in. The SDPA adapter itself is exercised by quarch_stage_benchmark
// (it needs SDPA linked; this test does not).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "calib/self_calibration.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

struct HookCounts {
  int calls = 0;
  int log_det_calls = 0;
};

// Forwards to the bundled solver, counting calls.
SdpSolverFunction CountingSolver(HookCounts* counts) {
  return [counts](const SdpModel& model, const SdpOptions& options) {
    ++counts->calls;
    counts->log_det_calls += model.has_log_det();
    return SolveSdp(model, options);
  };
}

// A solver "without a log-det objective", following the hook's contract (as
// the SDPA adapter does): it solves LinearizeLogDet(model) with the bundled
// solver, cuts x back to the model's variables and re-evaluates the objective.
SdpSolverFunction LinearizingSolver(HookCounts* counts) {
  return [counts](const SdpModel& model, const SdpOptions& options) {
    ++counts->calls;
    counts->log_det_calls += model.has_log_det();
    const SdpModel lin = LinearizeLogDet(model);
    EXPECT_FALSE(lin.has_log_det());
    SdpResult r = SolveSdp(lin, options);
    if (r.x.size() >= model.num_vars()) {
      r.x = Eigen::VectorXd(r.x.head(model.num_vars()));
      r.objective = model.EvaluateObjective(r.x);
    }
    return r;
  };
}

test::ProjectiveScene SmallScene() {
  SyntheticSceneOptions options;
  options.num_views = 5;
  options.num_points = 100;
  options.seed = 8101;
  return test::MakeProjectiveScene(options);
}

double RelativeKDifference(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return (a - b).norm() / b.norm();
}

TEST(SdpSolverHook, QuarchStarMUsesTheHookAndGivesTheSameK) {
  const test::ProjectiveScene ps = SmallScene();
  SelfCalibrationOptions options;
  options.method = SelfCalibrationMethod::kQuarchStarM;
  const SelfCalibrationResult def = SelfCalibrate(ps.reconstruction, options);
  ASSERT_TRUE(def.success()) << def.message;
  // The default reaches the truth on this instance (noise-free).
  EXPECT_LT(RelativeKDifference(def.K, ps.scene.K), 1e-6);

  HookCounts counting;
  SelfCalibrationOptions hooked = options;
  hooked.sdp_solver = CountingSolver(&counting);
  const SelfCalibrationResult a = SelfCalibrate(ps.reconstruction, hooked);
  ASSERT_TRUE(a.success()) << a.message;
  // One (19) plane, then one SDP (22) per constrained LM iteration.
  EXPECT_EQ(counting.log_det_calls, 1);
  EXPECT_EQ(counting.calls, 1 + a.iterations);
  EXPECT_GT(a.iterations, 0);
  EXPECT_LT(RelativeKDifference(a.K, def.K), 1e-12);

  HookCounts linearizing;
  hooked.sdp_solver = LinearizingSolver(&linearizing);
  const SelfCalibrationResult b = SelfCalibrate(ps.reconstruction, hooked);
  ASSERT_TRUE(b.success()) << b.message;
  EXPECT_EQ(linearizing.log_det_calls, 1);
  EXPECT_EQ(linearizing.calls, 1 + b.iterations);
  EXPECT_LT(RelativeKDifference(b.K, def.K), 1e-6);
}

TEST(SdpSolverHook, SubOptionHooksAndMultistart) {
  const test::ProjectiveScene ps = SmallScene();
  SelfCalibrationOptions options;
  options.method = SelfCalibrationMethod::kQuarchMultistart;
  const SelfCalibrationResult def = SelfCalibrate(ps.reconstruction, options);
  ASSERT_TRUE(def.success()) << def.message;

  // Without SelfCalibrationOptions::sdp_solver, the sub-options' hooks are
  // used: the planes ((19) and the multistart's (17)) and the LM steps.
  HookCounts plane_counts, lm_counts;
  SelfCalibrationOptions hooked = options;
  hooked.quarch_plane.sdp_solver = CountingSolver(&plane_counts);
  hooked.constrained_lm.sdp_solver = CountingSolver(&lm_counts);
  const SelfCalibrationResult a = SelfCalibrate(ps.reconstruction, hooked);
  ASSERT_TRUE(a.success()) << a.message;
  EXPECT_EQ(plane_counts.calls, 2);
  EXPECT_EQ(plane_counts.log_det_calls, 1);
  EXPECT_EQ(lm_counts.calls, a.iterations);
  EXPECT_EQ(lm_counts.log_det_calls, 0);
  EXPECT_LT(RelativeKDifference(a.K, def.K), 1e-12);

  // SelfCalibrationOptions::sdp_solver overrides both.
  HookCounts all;
  hooked.sdp_solver = CountingSolver(&all);
  plane_counts = lm_counts = HookCounts();
  const SelfCalibrationResult b = SelfCalibrate(ps.reconstruction, hooked);
  ASSERT_TRUE(b.success()) << b.message;
  EXPECT_EQ(plane_counts.calls, 0);
  EXPECT_EQ(lm_counts.calls, 0);
  EXPECT_EQ(all.calls, 2 + b.iterations);
  EXPECT_LT(RelativeKDifference(b.K, def.K), 1e-12);
}

TEST(SdpSolverHook, EmptyHookIsTheBundledSolver) {
  SdpModel model(1);
  model.AddBounds(0, -1.0, 2.0);
  model.SetObjective(-AffineExpr::Var(0));
  const SdpResult a = SolveSdpWith(SdpSolverFunction(), model, SdpOptions());
  const SdpResult b = SolveSdp(model, SdpOptions());
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a.x(0), b.x(0));
  EXPECT_NEAR(a.x(0), 2.0, 1e-6);
}

}  // namespace
}  // namespace quarch

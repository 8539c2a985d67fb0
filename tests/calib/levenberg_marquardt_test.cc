#include "calib/levenberg_marquardt.h"

#include <gtest/gtest.h>

#include "calib/modulus_cost.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

bool Rosenbrock(const Eigen::VectorXd& x, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
  r->resize(2);
  (*r) << 10 * (x(1) - x(0) * x(0)), 1 - x(0);
  if (J) {
    J->resize(2, 2);
    *J << -20 * x(0), 10, -1, 0;
  }
  return true;
}

TEST(LevenbergMarquardt, Rosenbrock) {
  Eigen::VectorXd x(2);
  x << -1.2, 1.0;
  const auto summary = MinimizeLevenbergMarquardt(Rosenbrock, &x);
  EXPECT_EQ(summary.termination_type, TerminationType::kConvergence) << summary.message;
  EXPECT_FALSE(summary.message.empty());
  EXPECT_NEAR(x(0), 1.0, 1e-8);
  EXPECT_NEAR(x(1), 1.0, 1e-8);
  for (size_t k = 1; k < summary.cost_history.size(); ++k)
    EXPECT_LT(summary.cost_history[k], summary.cost_history[k - 1]);
}

TEST(LevenbergMarquardt, IterationLimitAndFailure) {
  Eigen::VectorXd x(2);
  x << -1.2, 1.0;
  LevenbergMarquardtOptions options;
  options.max_iterations = 2;
  auto summary = MinimizeLevenbergMarquardt(Rosenbrock, &x, options);
  EXPECT_EQ(summary.termination_type, TerminationType::kNoConvergence);
  EXPECT_NE(summary.message.find("Maximum number of iterations"), std::string::npos);
  summary = MinimizeLevenbergMarquardt(
      [](const Eigen::VectorXd&, Eigen::VectorXd*, Eigen::MatrixXd*) { return false; }, &x);
  EXPECT_EQ(summary.termination_type, TerminationType::kFailure);
}

TEST(LevenbergMarquardt, StoppingRules) {
  std::string why;
  EXPECT_TRUE(CostBelowTolerance(0.0, 1e-30, &why));
  EXPECT_NE(why.find("Cost"), std::string::npos);
  EXPECT_FALSE(CostBelowTolerance(1.0, 1e-30, &why));
  EXPECT_TRUE(GradientToleranceReached(Eigen::Vector2d(1e-20, -1e-20), 1e-16, &why));
  EXPECT_FALSE(GradientToleranceReached(Eigen::Vector2d(1e-10, 0), 1e-16, &why));
  EXPECT_TRUE(FunctionToleranceReached(1.0, 1.0 - 1e-13, 1e-12, &why));
  EXPECT_FALSE(FunctionToleranceReached(1.0, 0.5, 1e-12, &why));
  // A rejected step the model does not expect to help.
  EXPECT_TRUE(ModelDecreaseToleranceReached(1.0, -1e-9, 1e-12, &why));
  EXPECT_NE(why.find("predicted"), std::string::npos);
  EXPECT_TRUE(ModelDecreaseToleranceReached(2.0, 1e-12, 1e-12, &why));
  EXPECT_FALSE(ModelDecreaseToleranceReached(1.0, 1e-6, 1e-12, &why));
  EXPECT_TRUE(ParameterToleranceReached(Eigen::Vector2d(1e-14, 0), Eigen::Vector2d(1, 0), 1e-12, &why));
  EXPECT_FALSE(ParameterToleranceReached(Eigen::Vector2d(1e-3, 0), Eigen::Vector2d(1, 0), 1e-12, &why));
  EXPECT_TRUE(IterationLimitReached(5, 5, &why));
  EXPECT_FALSE(IterationLimitReached(4, 5, &why));
}

// Noise-free: started near the true plane, LM on (18) reaches it exactly.
TEST(LevenbergMarquardt, ModulusCostReachesTheTruePlane) {
  for (int trial = 0; trial < 20; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 5;
    options.num_points = 10;
    options.seed = 5000 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    const ModulusCost cost(test::Cameras(ps.reconstruction));
    const Eigen::Vector3d truth = ps.plane_at_infinity.head<3>() / ps.plane_at_infinity(3);
    Eigen::VectorXd x = truth + Eigen::Vector3d(0.01, -0.02, 0.015);
    const auto summary = MinimizeLevenbergMarquardt(
        [&](const Eigen::VectorXd& v, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
          return cost.Evaluate(v, r, J);
        },
        &x);
    EXPECT_TRUE(summary.converged()) << summary.message;
    EXPECT_LT((x - truth).norm(), 1e-9 * (1 + truth.norm())) << summary.message;
  }
}

}  // namespace
}  // namespace quarch

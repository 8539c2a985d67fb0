#include "calib/quarch_plane.h"

#include <gtest/gtest.h>

#include <Eigen/SVD>

#include "calib/quarc.h"
#include "calib/sign_correction.h"
#include "calib/util/check.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

std::vector<Matrix34d> Corrected(const test::ProjectiveScene& ps) {
  const SignCorrectionResult signs = CorrectSigns(ps.reconstruction);
  THROW_CHECK(signs.success);
  std::vector<Matrix34d> P;
  for (int i = 0; i < ps.reconstruction.num_views(); ++i)
    P.push_back(signs.camera_signs[i] * ps.reconstruction.views[i].P);
  return P;
}

test::ProjectiveScene Scene(int views, int points, uint64_t seed) {
  SyntheticSceneOptions options;
  options.num_views = views;
  options.num_points = points;
  options.seed = seed;
  return test::MakeProjectiveScene(options);
}

TEST(QuarchPlane, LogDetAndMaxMarginPlanesAreQuarchPlanes) {
  for (int trial = 0; trial < 20; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 6;
    options.num_points = 50;
    options.seed = 7000 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    const auto P = Corrected(ps);
    const auto pairs = ConsecutivePairsUnder120(options.num_views);
    const auto lmis = QuarchLmis(P, pairs);
    const QuarchPlaneResult r19 = SolveQuarchLogDetSdp(P, pairs);
    ASSERT_TRUE(r19.success()) << "trial " << trial << ": " << r19.message;
    EXPECT_GE(MinLmiEigenvalue(lmis, r19.plane), -1e-9);
    EXPECT_GT(MinCentreMargin(P, r19.plane), 0);
    EXPECT_LE(r19.plane.cwiseAbs().maxCoeff(), 1 + 1e-7);
    const QuarchPlaneResult r17 = SolveQuarchMaxMarginSdp(P, pairs);
    ASSERT_TRUE(r17.success()) << r17.message;
    EXPECT_GE(MinLmiEigenvalue(lmis, r17.plane), -1e-9);
    EXPECT_GT(r17.objective, 0);
    EXPECT_GE(MinCentreMargin(P, r17.plane) * r17.plane.norm(), r17.objective * (1 - 1e-6));
    // (17) without its LMIs is the QUARC LP: the SDP solver and CGAL's exact
    // LP agree; the LMIs can only lower the margin.
    const QuarchPlaneResult lp_sdp = SolveQuarchMaxMarginSdp(P, {});
    ASSERT_TRUE(lp_sdp.success()) << lp_sdp.message;
    const QuarcResult lp = SolveQuarcLp(P);
    ASSERT_TRUE(lp.success());
    EXPECT_NEAR(lp_sdp.objective, lp.delta, 1e-6 * (1 + lp.delta));
    EXPECT_LE(r17.objective, lp.delta * (1 + 1e-6));
  }
}

// A camera with centre C (the plane's coordinates in the projective frame):
// three rows spanning C's orthogonal complement, signed so that its algebraic
// null space is +C.
Matrix34d CameraWithCentre(const Eigen::Vector4d& C) {
  const Eigen::JacobiSVD<Eigen::Matrix<double, 1, 4>> svd(C.transpose(), Eigen::ComputeFullV);
  Matrix34d P = svd.matrixV().rightCols<3>().transpose();
  if (AlgebraicNullSpace(P).dot(C) < 0) P = -P;
  return P;
}

// A camera in no pair whose centre is on the (19) plane of the others (the
// situation of an optimum of (19) whose centre inequality is active):
// MoveIntoQuarchSet moves the plane strictly inside, next to where it was;
// with a second camera of the opposite centre no plane is strictly inside.
// With a centre that cuts off the (19) optimum, (19) itself returns a
// QUARCH plane.
TEST(QuarchPlane, MoveIntoQuarchSetAndUncoveredViews) {
  for (int trial = 0; trial < 10; ++trial) {
    const test::ProjectiveScene ps = Scene(4, 50, 7200 + trial);
    const std::vector<Matrix34d> P4 = Corrected(ps);
    const auto pairs = ConsecutivePairsUnder120(4);
    const QuarchPlaneResult r4 = SolveQuarchLogDetSdp(P4, pairs);
    ASSERT_TRUE(r4.success()) << r4.message;
    const Eigen::Vector4d opt = r4.plane.normalized();
    Eigen::Vector4d truth = ps.plane_at_infinity.normalized();
    if (MinCentreMargin(P4, truth) < 0) truth = -truth;
    ASSERT_GT(MinCentreMargin(P4, truth), 0);
    // C = a opt + b truth with C'opt = c_opt, C'truth = 1.
    auto centre = [&](double c_opt) {
      Eigen::Matrix2d G;
      G << opt.dot(opt), opt.dot(truth), truth.dot(opt), truth.dot(truth);
      const Eigen::Vector2d ab = G.inverse() * Eigen::Vector2d(c_opt, 1.0);
      return Eigen::Vector4d(ab(0) * opt + ab(1) * truth);
    };
    std::vector<Matrix34d> P = P4;
    P.push_back(CameraWithCentre(centre(0.0)));
    EXPECT_NEAR(MinCentreMargin(P, opt), 0.0, 1e-12);
    const QuarchPlaneResult moved = MoveIntoQuarchSet(P, pairs, opt);
    ASSERT_TRUE(moved.success()) << "trial " << trial << ": " << moved.message;
    EXPECT_GT(MinLmiEigenvalue(QuarchLmis(P, pairs), moved.plane), 0);
    EXPECT_GT(MinCentreMargin(P, moved.plane), 0);
    EXPECT_EQ(moved.min_centre_margin, MinCentreMargin(P, moved.plane));
    EXPECT_LE(moved.plane.cwiseAbs().maxCoeff(), 1.0 + 1e-12);
    EXPECT_NE(moved.message.find("moved by"), std::string::npos) << moved.message;
    std::vector<Matrix34d> opposite = P;
    opposite.push_back(-P.back());  // the same centre with the other sign
    const QuarchPlaneResult none = MoveIntoQuarchSet(opposite, pairs, opt);
    EXPECT_EQ(none.status, QuarchPlaneStatus::kInfeasible) << none.message;

    std::vector<Matrix34d> cut = P4;
    cut.push_back(CameraWithCentre(centre(-1e-3)));
    const QuarchPlaneResult r = SolveQuarchLogDetSdp(cut, pairs);
    ASSERT_TRUE(r.success()) << "trial " << trial << ": " << r.message;
    EXPECT_GT(MinLmiEigenvalue(QuarchLmis(cut, pairs), r.plane), 0) << r.message;
    EXPECT_GT(MinCentreMargin(cut, r.plane), 0) << r.message;
  }
}

// (19) stopped early (few solver iterations): when its last iterate is not
// a QUARCH plane but the LMIs and the centres are strictly feasible, the
// plane comes from the strict-feasibility witness; either way the result is
// a QUARCH plane or a failure, never a plane outside the set.
TEST(QuarchPlane, LogDetSolverFailureFallsBackToAFeasiblePlane) {
  int from_witness = 0;
  for (int trial = 0; trial < 5; ++trial) {
    const test::ProjectiveScene ps = Scene(5, 50, 7300 + trial);
    const std::vector<Matrix34d> P = Corrected(ps);
    const auto pairs = ConsecutivePairsUnder120(5);
    const auto lmis = QuarchLmis(P, pairs);
    for (int iterations = 1; iterations <= 12; ++iterations) {
      QuarchPlaneOptions options;
      options.sdp.max_iterations = iterations;
      const QuarchPlaneResult r = SolveQuarchLogDetSdp(P, pairs, options);
      if (!r.success()) {
        EXPECT_EQ(r.status, QuarchPlaneStatus::kSolverFailure) << r.message;
        continue;
      }
      EXPECT_GT(MinLmiEigenvalue(lmis, r.plane), 0) << r.message;
      EXPECT_GT(MinCentreMargin(P, r.plane), 0) << r.message;
      if (r.message.find("from its last iterate") != std::string::npos) ++from_witness;
    }
  }
  EXPECT_GT(from_witness, 0);
}

TEST(QuarchPlane, Infeasible) {
  SyntheticSceneOptions options;
  options.num_views = 4;
  options.num_points = 50;
  options.seed = 7100;
  const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  auto P = Corrected(ps);
  // A pair both under and over 120 degrees: (11) and (15) leave no interior.
  const std::vector<OrientedPair> contradictory = {{0, 1, false}, {0, 1, true}, {1, 2, false}};
  const QuarchPlaneResult r19 = SolveQuarchLogDetSdp(P, contradictory);
  EXPECT_EQ(r19.status, QuarchPlaneStatus::kInfeasible) << r19.message;
  // The same centre with both signs: no QUARC plane at all.
  P.push_back(-P[0]);
  const QuarchPlaneResult r17 = SolveQuarchMaxMarginSdp(P, ConsecutivePairsUnder120(4));
  EXPECT_EQ(r17.status, QuarchPlaneStatus::kInfeasible) << r17.message;
}

}  // namespace
}  // namespace quarch

#include "calib/sign_correction.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>

#include "calib/horopter.h"
#include "tests/calib/projective_scene.h"

namespace quarch {
namespace {

// All corrected centres on one side of the true plane at infinity.
void ExpectCentresOnOneSide(const test::ProjectiveScene& ps, const SignCorrectionResult& r) {
  ASSERT_TRUE(r.success) << r.message;
  int side = 0;
  for (int i = 0; i < ps.reconstruction.num_views(); ++i) {
    const double d = ps.plane_at_infinity.dot(
        AlgebraicNullSpace(r.camera_signs[i] * ps.reconstruction.views[i].P));
    const int s = d > 0 ? 1 : -1;
    if (i == 0) side = s;
    EXPECT_EQ(s, side) << "view " << i;
  }
  // The corrected points are on the same side as the centres.
  int wrong = 0;
  for (int p = 0; p < ps.reconstruction.num_points(); ++p) {
    if (r.point_signs[p] == 0) continue;
    const double d = ps.plane_at_infinity.dot(r.point_signs[p] * ps.reconstruction.points[p]);
    if ((d > 0 ? 1 : -1) != side) ++wrong;
  }
  EXPECT_EQ(wrong, 0);
}

TEST(SignCorrection, NoiseFree) {
  for (int trial = 0; trial < 20; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 4 + trial % 5;
    options.num_points = 200;
    options.seed = 500 + trial;
    const test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    const SignCorrectionResult r = CorrectSigns(ps.reconstruction);
    ExpectCentresOnOneSide(ps, r);
    EXPECT_EQ(r.num_inconsistent_votes, 0);
    EXPECT_EQ(r.camera_signs[0], 1);
  }
}

// A few points with a wrong depth sign: each is moved just behind one camera
// (0.2 units behind its centre, so in front of the others), its observations
// kept.
TEST(SignCorrection, RobustToAFewPointsWithWrongDepthSigns) {
  for (int trial = 0; trial < 20; ++trial) {
    SyntheticSceneOptions options;
    options.num_views = 5;
    options.num_points = 200;
    options.seed = 700 + trial;
    test::ProjectiveScene ps = test::MakeProjectiveScene(options);
    std::mt19937_64 rng(trial);
    std::uniform_int_distribution<int> view(0, options.num_views - 1);
    std::vector<bool> corrupted(options.num_points, false);
    for (int p = 0; p < options.num_points; p += 10) {  // 10% of the points
      const Eigen::Vector3d C = ps.scene.Center(view(rng));
      const Eigen::Vector3d bad = C + 0.2 * C.normalized();
      ps.reconstruction.points[p] = ps.H * bad.homogeneous();
      corrupted[p] = true;
    }
    const SignCorrectionResult r = CorrectSigns(ps.reconstruction);
    ASSERT_TRUE(r.success) << r.message;
    EXPECT_GT(r.num_inconsistent_votes, 0);
    int side = 0;
    for (int i = 0; i < options.num_views; ++i) {
      const double d = ps.plane_at_infinity.dot(
          AlgebraicNullSpace(r.camera_signs[i] * ps.reconstruction.views[i].P));
      if (i == 0) side = d > 0 ? 1 : -1;
      EXPECT_EQ(d > 0 ? 1 : -1, side) << "trial " << trial << " view " << i;
    }
  }
}

// More views than the dense vote table takes (kMaxDenseViews = 1024 in
// sign_correction.cc): the votes go to the sparse map. A chain of 1100 views,
// each point seen by the views within 3 of its home view (random signs of
// cameras and points, from MakeProjectiveScene).
TEST(SignCorrection, LongChainUsesTheSparseVotes) {
  SyntheticSceneOptions options;
  options.num_views = 1100;
  options.num_points = 2200;
  options.clip_to_image = false;
  options.seed = 11;
  test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  auto& obs = ps.reconstruction.observations;
  obs.erase(std::remove_if(obs.begin(), obs.end(),
                           [&](const auto& o) {
                             const int home = o.point * options.num_views / options.num_points;
                             return std::abs(o.view - home) > 3;
                           }),
            obs.end());
  const SignCorrectionResult r = CorrectSigns(ps.reconstruction);
  ExpectCentresOnOneSide(ps, r);
  EXPECT_EQ(r.num_inconsistent_votes, 0);
  EXPECT_EQ(r.num_tree_edges, options.num_views - 1);
}

TEST(SignCorrection, DisconnectedViewsFail) {
  SyntheticSceneOptions options;
  options.num_views = 4;
  options.num_points = 50;
  options.seed = 3;
  test::ProjectiveScene ps = test::MakeProjectiveScene(options);
  auto& obs = ps.reconstruction.observations;
  obs.erase(std::remove_if(obs.begin(), obs.end(), [](const auto& o) { return o.view == 3; }),
            obs.end());
  const SignCorrectionResult r = CorrectSigns(ps.reconstruction);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.message.find("not connected"), std::string::npos);
}

}  // namespace
}  // namespace quarch

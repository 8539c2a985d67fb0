#include "projective/projective_reconstructor.h"

#include <gtest/gtest.h>

#include <iostream>
#include <map>

#include "projective/normalization.h"
#include "tests/projective/synthetic_input.h"

namespace quarch {
namespace {

SyntheticSceneOptions SceneOptions(int views, double noise, double missing, double outliers,
                                   uint64_t seed) {
  SyntheticSceneOptions o;
  o.num_views = views;
  o.num_points = 500;
  o.pixel_noise = noise;
  o.missing_fraction = missing;
  o.outlier_fraction = outliers;
  o.seed = seed;
  return o;
}

ProjectiveReconstructorOptions Options() {
  ProjectiveReconstructorOptions o;
  o.bundle_adjustment.num_threads = 2;
  return o;
}

TEST(ProjectiveReconstructor, ExactDataIsReconstructedExactly) {
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(10, 0.0, 0.3, 0.0, 1));
  const test::SyntheticInput in = test::MakeSyntheticInput(scene, 0, /*with_F=*/false);
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  const auto status = ReconstructProjective(in.input, Options(), &rec, &report);
  std::cout << report.Summary();
  ASSERT_EQ(status, ProjectiveReconstructorStatus::kSuccess) << report.message;
  EXPECT_EQ(rec.num_views(), scene.num_views());
  EXPECT_EQ(report.num_views_registered, scene.num_views());
  EXPECT_LT(ReprojectionRMS(rec), 1e-6);
  EXPECT_EQ(report.num_negative_depths, 0);
  EXPECT_GE(rec.num_points(), 0.95 * scene.num_points());
  EXPECT_EQ(report.num_observations, static_cast<int>(rec.observations.size()));
  // Views carry the input's ids and names; observations the keypoint index.
  for (const auto& v : rec.views) {
    EXPECT_GE(v.image_id, 1);
    EXPECT_EQ(v.name, "image" + std::to_string(v.image_id - 1) + ".png");
  }
  for (const auto& o : rec.observations) {
    const int image = static_cast<int>(rec.views[o.view].image_id - 1);
    EXPECT_EQ(o.xy, in.input.images[image].keypoints.row(o.point2D_idx).transpose());
  }
  // The report has every stage.
  std::vector<std::string> names;
  for (const auto& st : report.stages) names.push_back(st.name);
  EXPECT_EQ(names, (std::vector<std::string>{"two_view_geometry", "view_graph", "tracks",
                                             "initial_pair", "registration",
                                             "bundle_adjustment"}));
}

TEST(ProjectiveReconstructor, NoisyDataWithMissingAndOutliersReachesTheMLValue) {
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(12, 1.0, 0.3, 0.1, 2));
  const test::SyntheticInput in = test::MakeSyntheticInput(scene, 0, /*with_F=*/false);
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  const auto status = ReconstructProjective(in.input, Options(), &rec, &report);
  std::cout << report.Summary();
  ASSERT_EQ(status, ProjectiveReconstructorStatus::kSuccess) << report.message;
  EXPECT_EQ(rec.num_views(), scene.num_views());
  EXPECT_TRUE(report.unregistered_images.empty());
  EXPECT_EQ(report.num_negative_depths, 0);
  // Which observations are true ones: map back to the scene.
  int kept_outliers = 0, kept_inliers = 0;
  for (const auto& o : rec.observations) {
    const int image = static_cast<int>(rec.views[o.view].image_id - 1);
    const SyntheticObservation& so = scene.observations[in.keypoint_obs[image][o.point2D_idx]];
    (so.outlier ? kept_outliers : kept_inliers)++;
  }
  int true_inliers = 0;
  for (const auto& so : scene.observations) true_inliers += !so.outlier;
  std::cout << "kept " << kept_inliers << " / " << true_inliers << " inlier observations, "
            << kept_outliers << " outliers\n";
  EXPECT_GE(kept_inliers, 0.9 * true_inliers);
  EXPECT_LE(kept_outliers, 0.01 * kept_inliers);
  // The ML value: BA started from the truth on all the true observations.
  ProjectiveReconstruction ml = test::TruthReconstruction(scene);
  ProjectiveBundleAdjustmentOptions ml_options = Options().bundle_adjustment;
  ml_options.outlier_threshold_px = 0;
  ProjectiveBundleAdjustmentSummary ml_summary;
  ASSERT_TRUE(ProjectiveBundleAdjust(ml_options, &ml, &ml_summary));
  const double rms = ReprojectionRMS(rec);
  std::cout << "final RMS " << rms << " px, ML " << ml_summary.final_rms_px << " px\n";
  EXPECT_GT(ml_summary.final_rms_px, 1.0);  // 2D-norm RMS, 1 px per coordinate
  EXPECT_LT(ml_summary.final_rms_px, 1.45);
  EXPECT_NEAR(rms, ml_summary.final_rms_px, 0.1 * ml_summary.final_rms_px);
}

TEST(ProjectiveReconstructor, WithGivenFundamentalMatrices) {
  // Sequence-like pairs (window 3) and F given: no estimation.
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(15, 0.5, 0.2, 0.0, 3));
  const test::SyntheticInput in = test::MakeSyntheticInput(scene, 3, /*with_F=*/true);
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  ASSERT_EQ(ReconstructProjective(in.input, Options(), &rec, &report),
            ProjectiveReconstructorStatus::kSuccess)
      << report.message;
  EXPECT_EQ(report.num_pairs_estimated, 0);
  EXPECT_EQ(rec.num_views(), scene.num_views());
  EXPECT_LT(ReprojectionRMS(rec), 0.8);
}

TEST(ProjectiveReconstructor, TooFewViews) {
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(2, 0.0, 0.0, 0.0, 4));
  const test::SyntheticInput in = test::MakeSyntheticInput(scene, 0, false);
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  EXPECT_EQ(ReconstructProjective(in.input, Options(), &rec, &report),
            ProjectiveReconstructorStatus::kTooFewViews);
  EXPECT_NE(report.message.find("at least 3"), std::string::npos) << report.message;
}

TEST(ProjectiveReconstructor, SeveralComponentsKeepsTheLargest) {
  // Views 0-5 and 6-8 are two separate scenes' pair graphs: drop pairs across.
  const SyntheticScene scene = GenerateSyntheticScene(SceneOptions(9, 0.0, 0.2, 0.0, 5));
  test::SyntheticInput in = test::MakeSyntheticInput(scene, 0, false);
  std::vector<ProjectiveImagePair> pairs;
  for (auto& p : in.input.pairs) {
    if ((p.image1 < 6) == (p.image2 < 6)) pairs.push_back(p);
  }
  in.input.pairs = pairs;
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  ASSERT_EQ(ReconstructProjective(in.input, Options(), &rec, &report),
            ProjectiveReconstructorStatus::kSuccess)
      << report.message;
  EXPECT_EQ(rec.num_views(), 6);
  EXPECT_EQ(report.left_out_images, (std::vector<int>{6, 7, 8}));
  EXPECT_NE(report.message.find("image7.png"), std::string::npos) << report.message;
  EXPECT_LT(ReprojectionRMS(rec), 1e-6);
}

TEST(ProjectiveReconstructor, TooFewTracks) {
  SyntheticSceneOptions o = SceneOptions(5, 0.0, 0.0, 0.0, 6);
  o.num_points = 20;
  const SyntheticScene scene = GenerateSyntheticScene(o);
  const test::SyntheticInput in = test::MakeSyntheticInput(scene, 0, true);
  ProjectiveReconstructorOptions options = Options();
  options.min_num_matches = 10;
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  EXPECT_EQ(ReconstructProjective(in.input, options, &rec, &report),
            ProjectiveReconstructorStatus::kTooFewTracks);
  EXPECT_NE(report.message.find("tracks"), std::string::npos);
}

TEST(ProjectiveReconstructor, InvalidInput) {
  ProjectiveInput in;
  ProjectiveReconstruction rec;
  ProjectiveReconstructorReport report;
  EXPECT_EQ(ReconstructProjective(in, Options(), &rec, &report),
            ProjectiveReconstructorStatus::kInvalidInput);
}

}  // namespace
}  // namespace quarch

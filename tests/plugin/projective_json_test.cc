#include "plugin/projective_json.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "calib/util/check.h"
#include "tests/synthetic/synthetic_scene.h"
#include "tests/synthetic/projective_observations.h"

namespace quarch {
namespace {

namespace fs = std::filesystem;

ProjectiveReconstruction MakeReconstruction() {
  SyntheticSceneOptions options;
  options.num_views = 5;
  options.num_points = 50;
  options.pixel_noise = 0.5;
  options.seed = 11;
  const SyntheticScene scene = GenerateSyntheticScene(options);
  std::mt19937_64 rng(5);
  const Eigen::Matrix4d H = RandomProjectiveTransform(&rng);
  ProjectiveReconstruction rec;
  rec.width = scene.width;
  rec.height = scene.height;
  for (int i = 0; i < scene.num_views(); ++i) {
    ProjectiveView v;
    v.image_id = i + 1;
    v.name = "image" + std::to_string(i) + ".png";
    v.P = scene.P(i) * H.inverse();
    rec.views.push_back(v);
  }
  for (const auto& X : scene.points) rec.points.push_back(H * X.homogeneous());
  rec.observations = ProjectiveObservations(scene, /*first_point2D_idx=*/0);
  return rec;
}

fs::path TempDir() {
  const fs::path dir = fs::temp_directory_path() /
                       ("quarch_projective_json_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

TEST(ProjectiveJson, RoundTripIsExact) {
  const ProjectiveReconstruction rec = MakeReconstruction();
  const fs::path path = TempDir() / "P.json";
  nlohmann::json report = {{"views_registered", 5}};
  WriteProjectiveReconstructionJson(path.string(), rec, report);
  nlohmann::json report_read;
  const ProjectiveReconstruction back =
      ReadProjectiveReconstructionJson(path.string(), &report_read);
  EXPECT_EQ(report_read, report);
  ASSERT_EQ(back.num_views(), rec.num_views());
  ASSERT_EQ(back.num_points(), rec.num_points());
  ASSERT_EQ(back.observations.size(), rec.observations.size());
  EXPECT_EQ(back.width, rec.width);
  EXPECT_EQ(back.height, rec.height);
  for (int i = 0; i < rec.num_views(); ++i) {
    EXPECT_EQ(back.views[i].P, rec.views[i].P);  // bit-exact
    EXPECT_EQ(back.views[i].name, rec.views[i].name);
    EXPECT_EQ(back.views[i].image_id, rec.views[i].image_id);
  }
  for (int k = 0; k < rec.num_points(); ++k) EXPECT_EQ(back.points[k], rec.points[k]);
  for (size_t k = 0; k < rec.observations.size(); ++k) {
    EXPECT_EQ(back.observations[k].xy, rec.observations[k].xy);
    EXPECT_EQ(back.observations[k].view, rec.observations[k].view);
    EXPECT_EQ(back.observations[k].point, rec.observations[k].point);
    EXPECT_EQ(back.observations[k].point2D_idx, rec.observations[k].point2D_idx);
  }
  fs::remove_all(path.parent_path());
}

TEST(ProjectiveJson, CamerasOnlyIsAccepted) {
  nlohmann::json j = ProjectiveReconstructionToJson(MakeReconstruction());
  j.erase("points");
  j.erase("observations");
  const ProjectiveReconstruction rec = ProjectiveReconstructionFromJson(j);
  EXPECT_EQ(rec.num_views(), 5);
  EXPECT_EQ(rec.num_points(), 0);
}

void ExpectRejected(const nlohmann::json& j, const std::string& fragment) {
  try {
    ProjectiveReconstructionFromJson(j);
    ADD_FAILURE() << "accepted: " << fragment;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(ProjectiveJson, BadInputIsRejectedWithItsPath) {
  const nlohmann::json good = ProjectiveReconstructionToJson(MakeReconstruction());
  {
    auto j = good;
    j["format"] = "something else";
    ExpectRejected(j, "/format");
  }
  {
    auto j = good;
    j["version"] = 2;
    ExpectRejected(j, "unsupported version 2");
  }
  {
    auto j = good;
    j["views"][2]["P"][1] = {1, 2, 3};
    ExpectRejected(j, "/views/2/P/1: expected 4 columns");
  }
  {
    auto j = good;
    j["views"][0]["P"][0][0] = "x";
    ExpectRejected(j, "/views/0/P/0/0: expected a number");
  }
  {
    auto j = good;
    j["observations"][3][0] = 99;
    ExpectRejected(j, "/observations/3/0: view index out of range");
  }
  {
    auto j = good;
    j["points"][1] = {1, 2, 3};
    ExpectRejected(j, "/points/1");
  }
  {
    auto j = good;
    j.erase("image_size");
    ExpectRejected(j, "missing \"image_size\"");
  }
}

TEST(ProjectiveJson, MissingOrInvalidFile) {
  EXPECT_THROW(ReadProjectiveReconstructionJson("/nonexistent/P.json"), InputError);
  const fs::path path = TempDir() / "bad.json";
  std::ofstream(path) << "{ not json";
  EXPECT_THROW(ReadProjectiveReconstructionJson(path.string()), InputError);
  fs::remove_all(path.parent_path());
}

}  // namespace
}  // namespace quarch

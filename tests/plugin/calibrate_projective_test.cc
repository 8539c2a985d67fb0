// quarch calibrate_projective, end to end through the JSON files and the
// executable.
#include "plugin/exe/calibrate_projective.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "calib/util/check.h"
#include "tests/plugin/command_test_util.h"
#include "plugin/projective_json.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

namespace fs = std::filesystem;
using test::CommandResult;
using test::ErrorLine;
using test::FileBytes;
using test::RunQuarch;

ProjectiveReconstruction ProjectiveScene(int num_views, uint64_t seed, double noise = 0.0) {
  SyntheticSceneOptions options;
  options.num_views = num_views;
  options.num_points = 200;
  options.pixel_noise = noise;
  options.seed = seed;
  const SyntheticScene scene = GenerateSyntheticScene(options);
  std::mt19937_64 rng(seed + 1000);
  const Eigen::Matrix4d H = RandomProjectiveTransform(&rng, 0.3);
  const Eigen::Matrix4d Hinv = H.inverse();
  ProjectiveReconstruction rec;
  rec.width = scene.width;
  rec.height = scene.height;
  for (int i = 0; i < scene.num_views(); ++i) {
    ProjectiveView v;
    v.image_id = i + 1;
    v.name = "view" + std::to_string(i);
    v.P = scene.P(i) * Hinv;
    rec.views.push_back(v);
  }
  for (const auto& X : scene.points) rec.points.push_back(H * X.homogeneous());
  for (const auto& o : scene.observations) {
    rec.observations.push_back({o.view, o.point, o.xy, -1});
  }
  return rec;
}

class CalibrateProjectiveTest : public test::TestDirFixture {};

TEST_F(CalibrateProjectiveTest, RecoversTheCameraThroughTheExecutable) {
  const ProjectiveReconstruction rec = ProjectiveScene(8, 3);
  const fs::path in = dir_ / "P.json";
  const fs::path out = dir_ / "K.json";
  WriteProjectiveReconstructionJson(in.string(), rec);
  const CommandResult r = RunQuarch("calibrate_projective --input_path " + in.string() +
                                    " --output_path " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = ReadJsonFile(out.string());
  ASSERT_TRUE(j["success"].get<bool>()) << j.dump(1);
  EXPECT_NEAR(j["intrinsics"]["fx"].get<double>(), 300.0, 300.0 * 1e-6);
  EXPECT_NEAR(j["intrinsics"]["fy"].get<double>(), 300.0, 300.0 * 1e-6);
  EXPECT_NEAR(j["intrinsics"]["cx"].get<double>(), 128.0, 128.0 * 1e-6);
  EXPECT_NEAR(j["intrinsics"]["cy"].get<double>(), 128.0, 128.0 * 1e-6);
  EXPECT_NEAR(j["intrinsics"]["skew"].get<double>(), 0.0, 1e-4);
  EXPECT_EQ(j["metric_cameras"].size(), 8u);
  EXPECT_EQ(j["metric_points"].size(), 200u);
  EXPECT_EQ(j["upgrade_H"].size(), 4u);
  EXPECT_EQ(j["options"]["method"], "quarch_multistart");
  EXPECT_FALSE(j["stages"].empty());
}

TEST_F(CalibrateProjectiveTest, EveryMethodRuns) {
  const ProjectiveReconstruction rec = ProjectiveScene(6, 5);
  const fs::path in = dir_ / "P.json";
  WriteProjectiveReconstructionJson(in.string(), rec);
  for (const std::string method :
       {"quarc_m", "quarch_m", "quarch_star_m", "quarch_multistart", "daq_branch_and_prune"}) {
    CalibrateProjectiveOptions options;
    options.input_path = in.string();
    options.output_path = (dir_ / (method + ".json")).string();
    options.method = method;
    std::ostringstream log;
    const SelfCalibrationResult result = RunCalibrateProjectiveImpl(options, log);
    EXPECT_EQ(result.status, SelfCalibrationStatus::kSuccess) << method << "\n" << log.str();
    EXPECT_TRUE(fs::exists(options.output_path));
  }
}

// The second paper's search from the command line, with its options: the
// bounds reach the JSON's options, K is the truth's (noise-free), and bounds
// that exclude the truth fail with a one-line error and exit 1.
TEST_F(CalibrateProjectiveTest, DaqBranchAndPruneFromTheCommandLine) {
  const ProjectiveReconstruction rec = ProjectiveScene(5, 11);
  const fs::path in = dir_ / "P.json";
  WriteProjectiveReconstructionJson(in.string(), rec);
  const fs::path out = dir_ / "daq.json";
  CommandResult r = RunQuarch("calibrate_projective --input_path " + in.string() +
                              " --output_path " + out.string() +
                              " --SelfCalibration.method daq_branch_and_prune"
                              " --DaqBranchAndPrune.use_chirality 0"
                              " --DaqBranchAndPrune.refine_every_witness 0"
                              " --DaqBranchAndPrune.max_boxes_without_improvement 50"
                              " --DaqBranchAndPrune.focal_min 0.5 --DaqBranchAndPrune.focal_max 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = ReadJsonFile(out.string());
  EXPECT_EQ(j["status"], "SUCCESS");
  EXPECT_EQ(j["options"]["method"], "daq_branch_and_prune");
  EXPECT_NEAR(j["K"][0][0].get<double>(), 300.0, 1e-4);
  EXPECT_NE(r.output.find("daq_branch_and_prune"), std::string::npos) << r.output;

  // The search with `flags`, writing `name`.
  auto run_daq = [&](const std::string& name, const std::string& flags) {
    return RunQuarch("calibrate_projective --input_path " + in.string() + " --output_path " +
                     (dir_ / name).string() + " --SelfCalibration.method daq_branch_and_prune " +
                     flags);
  };
  r = run_daq("daq2.json", "--DaqBranchAndPrune.focal_min 2 --DaqBranchAndPrune.focal_max 3");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("ERROR: self-calibration failed: NO_FEASIBLE_DAQ"), std::string::npos)
      << r.output;

  r = run_daq("daq3.json", "--DaqBranchAndPrune.focal_min 2 --DaqBranchAndPrune.focal_max 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("ERROR: --DaqBranchAndPrune"), std::string::npos) << r.output;

  r = run_daq("daq4.json", "--DaqBranchAndPrune.max_boxes_without_improvement -1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("ERROR: --DaqBranchAndPrune"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "daq4.json"));
}

// A reconstruction in a badly conditioned frame (a 4x4 of condition ~1e10
// applied to a noise-free one): whitened first, the true K, the plane mapped
// back to that frame; a negative max_frame_condition is refused.
TEST_F(CalibrateProjectiveTest, ABadlyConditionedFrameIsWhitened) {
  ProjectiveReconstruction rec = ProjectiveScene(5, 12);
  Eigen::Matrix4d N;
  N << 0.9, -0.3, 0.5, 0.2, 0.1, 1.1, -0.4, 0.3, -0.2, 0.4, 0.8, -0.6, 0.3, -0.5, 0.2, 1.2;
  const Eigen::Matrix4d G = Eigen::Vector4d(1.0, 1e3, 1e6, 1e10).asDiagonal() * N;
  const Eigen::Matrix4d G_inv = G.inverse();
  const fs::path good_in = dir_ / "P.json", bad_in = dir_ / "P_bad.json";
  WriteProjectiveReconstructionJson(good_in.string(), rec);
  for (ProjectiveView& v : rec.views) v.P = v.P * G_inv;
  for (Eigen::Vector4d& X : rec.points) X = G * X;
  WriteProjectiveReconstructionJson(bad_in.string(), rec);
  auto run = [&](const fs::path& in, const std::string& name, const std::string& flags) {
    return RunQuarch("calibrate_projective --input_path " + in.string() + " --output_path " +
                     (dir_ / name).string() + flags);
  };
  CommandResult r = run(good_in, "good.json", "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run(bad_in, "bad.json", "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json good = ReadJsonFile((dir_ / "good.json").string());
  const nlohmann::json bad = ReadJsonFile((dir_ / "bad.json").string());
  EXPECT_EQ(bad["stages"][0]["name"], "frame_conditioning");
  EXPECT_NE(good["stages"][0]["name"], "frame_conditioning");
  EXPECT_NEAR(bad["K"][0][0].get<double>(), 300.0, 1e-4);
  EXPECT_NEAR(bad["K"][1][1].get<double>(), good["K"][1][1].get<double>(), 1e-4);
  Eigen::Vector4d pg, pb;
  for (int k = 0; k < 4; ++k) {
    pg(k) = good["plane_at_infinity"][k].get<double>();
    pb(k) = bad["plane_at_infinity"][k].get<double>();
  }
  EXPECT_LT((pb - (G_inv.transpose() * pg).normalized()).norm(), 1e-6) << pb.transpose();
  EXPECT_EQ(bad["options"]["max_frame_condition"].get<double>(), 1e6);

  r = run(bad_in, "off.json", " --SelfCalibration.max_frame_condition -1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("ERROR: --SelfCalibration.max_frame_condition"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "off.json"));
}

TEST_F(CalibrateProjectiveTest, BadInputIsAOneLineErrorAndExitOne) {
  // Missing input.
  CommandResult r = RunQuarch("calibrate_projective --input_path " + (dir_ / "none.json").string() +
                              " --output_path " + (dir_ / "o.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("ERROR: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("no such file"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "o.json"));

  // Not JSON.
  std::ofstream(dir_ / "bad.json") << "{";
  r = RunQuarch("calibrate_projective --input_path " + (dir_ / "bad.json").string() +
                " --output_path " + (dir_ / "o.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("not valid JSON"), std::string::npos) << r.output;

  // Unknown method.
  WriteProjectiveReconstructionJson((dir_ / "P.json").string(), ProjectiveScene(5, 9));
  r = RunQuarch("calibrate_projective --input_path " + (dir_ / "P.json").string() +
                " --output_path " + (dir_ / "o.json").string() +
                " --SelfCalibration.method foo");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("unknown method \"foo\""), std::string::npos) << r.output;

  // Bad orientation pairs.
  r = RunQuarch("calibrate_projective --input_path " + (dir_ / "P.json").string() +
                " --output_path " + (dir_ / "o.json").string() +
                " --SelfCalibration.orientation_pairs 0-9:under");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("orientation_pairs"), std::string::npos) << r.output;

  // Too few views: a failure status, exit 1, and the status in the JSON.
  ProjectiveReconstruction two = ProjectiveScene(2, 4);
  WriteProjectiveReconstructionJson((dir_ / "two.json").string(), two);
  r = RunQuarch("calibrate_projective --input_path " + (dir_ / "two.json").string() +
                " --output_path " + (dir_ / "two_out.json").string());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("ERROR: self-calibration failed"), std::string::npos) << r.output;
  const nlohmann::json j = ReadJsonFile((dir_ / "two_out.json").string());
  EXPECT_FALSE(j["success"].get<bool>());
}

TEST_F(CalibrateProjectiveTest, ViewGraphPriorFindsTheOrderOfShuffledViews) {
  // Points seen by 2 consecutive views of the capture only, then the views
  // written in a shuffled order: "consecutive" in the file pairs views up to
  // 7 x 60 degrees apart, the covisibility tree pairs neighbours.
  ProjectiveReconstruction rec = ProjectiveScene(8, 21);
  std::vector<ProjectiveObservation> kept;
  for (const auto& o : rec.observations) {
    const int first = o.point % 7;
    if (o.view == first || o.view == first + 1) kept.push_back(o);
  }
  rec.observations = kept;
  const std::vector<int> order = {5, 0, 7, 2, 4, 1, 6, 3};  // file index -> capture index
  std::vector<int> file_index(8);
  ProjectiveReconstruction shuffled = rec;
  for (int k = 0; k < 8; ++k) {
    shuffled.views[k] = rec.views[order[k]];
    file_index[order[k]] = k;
  }
  for (auto& o : shuffled.observations) o.view = file_index[o.view];
  const std::vector<std::pair<int, int>> tree = CovisibilitySpanningTree(shuffled);
  ASSERT_EQ(tree.size(), 7u);
  for (const auto& [i, j] : tree) EXPECT_EQ(std::abs(order[i] - order[j]), 1) << i << "-" << j;

  const fs::path in = dir_ / "shuffled.json";
  WriteProjectiveReconstructionJson(in.string(), shuffled);
  CalibrateProjectiveOptions options;
  options.input_path = in.string();
  options.output_path = (dir_ / "K.json").string();
  options.orientation_prior = "view_graph";
  options.method = "quarch_star_m";
  std::ostringstream log;
  const SelfCalibrationResult result = RunCalibrateProjectiveImpl(options, log);
  ASSERT_EQ(result.status, SelfCalibrationStatus::kSuccess) << log.str();
  EXPECT_NEAR(result.K(0, 0), 300.0, 1e-3);
  EXPECT_NEAR(result.K(1, 2), 128.0, 1e-3);
  const nlohmann::json j = ReadJsonFile(options.output_path);
  EXPECT_EQ(j["options"]["orientation_prior"], "view_graph");
  EXPECT_EQ(j["options"]["orientation_pairs"].size(), 7u);

  // Without observations the view graph is an input error.
  ProjectiveReconstruction cameras_only = shuffled;
  cameras_only.points.clear();
  cameras_only.observations.clear();
  WriteProjectiveReconstructionJson(in.string(), cameras_only);
  EXPECT_THROW(RunCalibrateProjectiveImpl(options, log), InputError);
}

TEST(ParseOrientationPairs, Syntax) {
  const auto pairs = ParseOrientationPairs("0-1:under,1-3:over", 4);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[1].i, 1);
  EXPECT_EQ(pairs[1].j, 3);
  EXPECT_TRUE(pairs[1].over_120);
  EXPECT_FALSE(pairs[0].over_120);
  EXPECT_TRUE(ParseOrientationPairs("", 4).empty());
  EXPECT_THROW(ParseOrientationPairs("0-1", 4), InputError);
  EXPECT_THROW(ParseOrientationPairs("0-1:sideways", 4), InputError);
  EXPECT_THROW(ParseOrientationPairs("2-2:under", 4), InputError);
}

}  // namespace
}  // namespace quarch

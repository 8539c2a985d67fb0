// quarch projective_reconstructor (and calibrate_projective after it), end to
// end: a synthetic scene written as a COLMAP database, read back through
// plugin/, reconstructed, written as JSON.
#include "plugin/exe/projective_reconstructor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "calib/util/check.h"
#include "tests/plugin/command_test_util.h"
#include "plugin/database.h"
#include "plugin/projective_input_from_database.h"
#include "plugin/projective_json.h"
#include "tests/synthetic/synthetic_database.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace {

namespace fs = std::filesystem;
using test::CommandResult;
using test::ErrorLine;
using test::FileBytes;
using test::RunQuarch;

class ProjectiveReconstructorCommandTest : public test::TestDirFixture {
 protected:
  SyntheticScene MakeScene(int num_views, double noise, uint64_t seed) {
    SyntheticSceneOptions options;
    options.num_views = num_views;
    options.num_points = 400;
    options.pixel_noise = noise;
    options.seed = seed;
    return GenerateSyntheticScene(options);
  }
};

TEST_F(ProjectiveReconstructorCommandTest, DatabaseToProjectiveToCalibrated) {
  const SyntheticScene scene = MakeScene(8, 0.0, 21);
  const fs::path db = dir_ / "database.db";
  WriteSyntheticDatabase(scene, db.string());
  const std::string db_bytes = FileBytes(db);

  const fs::path pjson = dir_ / "P.json";
  CommandResult r = RunQuarch("projective_reconstructor --database_path " + db.string() +
                              " --output_path " + pjson.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(FileBytes(db), db_bytes) << "the database was modified";

  nlohmann::json report;
  const ProjectiveReconstruction rec = ReadProjectiveReconstructionJson(pjson.string(), &report);
  EXPECT_EQ(rec.num_views(), 8);
  EXPECT_EQ(rec.width, scene.width);
  EXPECT_EQ(report["num_views_registered"], 8);
  // Keypoints are float32 in a COLMAP database: noise-free coordinates near
  // 256 px are rounded by up to 2^-16 px, an RMS of about 4e-6 px. The front
  // end must reach that floor (1e-6 px without the database, in
  // tests/projective/).
  EXPECT_LT(report["bundle_adjustment"]["final_rms_px"].get<double>(), 1e-5);
  for (const auto& v : rec.views) {
    EXPECT_GE(v.image_id, 1);
    EXPECT_FALSE(v.name.empty());
  }

  const fs::path kjson = dir_ / "K.json";
  r = RunQuarch("calibrate_projective --input_path " + pjson.string() + " --output_path " +
                kjson.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json k = ReadJsonFile(kjson.string());
  ASSERT_TRUE(k["success"].get<bool>()) << k.dump(1);
  EXPECT_NEAR(k["intrinsics"]["fx"].get<double>(), scene.K(0, 0), 1e-4 * scene.K(0, 0));
  EXPECT_NEAR(k["intrinsics"]["fy"].get<double>(), scene.K(1, 1), 1e-4 * scene.K(1, 1));
  EXPECT_NEAR(k["intrinsics"]["cx"].get<double>(), scene.K(0, 2), 1e-2);
  EXPECT_NEAR(k["intrinsics"]["cy"].get<double>(), scene.K(1, 2), 1e-2);
}

TEST_F(ProjectiveReconstructorCommandTest, NoisyDatabaseRegistersEveryView) {
  const SyntheticScene scene = MakeScene(10, 1.0, 22);
  const fs::path db = dir_ / "database.db";
  WriteSyntheticDatabase(scene, db.string());
  ProjectiveReconstructorCommandOptions options;
  options.database_path = db.string();
  options.output_path = (dir_ / "P.json").string();
  std::ostringstream log;
  const ProjectiveReconstructorReport report = RunProjectiveReconstructorImpl(options, log);
  EXPECT_EQ(report.num_views_registered, 10) << log.str();
  // The ML value of the RMS of the 2D residual norm with sigma = 1 px per
  // coordinate: sqrt(2 sigma^2 (1 - p / (2 N))), p = 11 V + 3 M - 15 the
  // projective parameters, N the observations.
  const double p = 11.0 * 10 + 3.0 * report.num_tracks_kept - 15;
  const double n = report.num_observations;
  const double ml_rms = std::sqrt(2.0 * (1.0 - p / (2.0 * n)));
  EXPECT_LT(report.bundle_adjustment.final_rms_px, 1.1 * ml_rms) << log.str();
  EXPECT_GT(report.bundle_adjustment.final_rms_px, 0.9 * ml_rms) << log.str();
}

TEST_F(ProjectiveReconstructorCommandTest, BadInputLeavesTheDatabaseUntouched) {
  // Missing database: error, and no file is created.
  const fs::path missing = dir_ / "missing.db";
  CommandResult r = RunQuarch("projective_reconstructor --database_path " + missing.string() +
                              " --output_path " + (dir_ / "P.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("ERROR: "), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(missing));
  EXPECT_FALSE(fs::exists(dir_ / "P.json"));

  // Two views only: too few views.
  const SyntheticScene two = MakeScene(2, 0.0, 23);
  const fs::path db = dir_ / "two.db";
  WriteSyntheticDatabase(two, db.string());
  const std::string bytes = FileBytes(db);
  r = RunQuarch("projective_reconstructor --database_path " + db.string() + " --output_path " +
                (dir_ / "P.json").string());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("ERROR: projective reconstruction failed"), std::string::npos)
      << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n') > 0, true);
  EXPECT_EQ(FileBytes(db), bytes);
  EXPECT_FALSE(fs::exists(dir_ / "P.json"));
}

TEST_F(ProjectiveReconstructorCommandTest, SeveralCamerasNeedACameraId) {
  const SyntheticScene scene = MakeScene(6, 0.0, 24);
  DatabaseNewContents contents = SyntheticSceneToDatabase(scene);
  DatabaseCamera second = contents.cameras[0];
  second.camera_id = 2;
  contents.cameras.push_back(second);
  contents.images.back().camera_id = 2;
  // Identical cameras (COLMAP's camera per image) are one camera.
  {
    const fs::path same = dir_ / "identical_cameras.db";
    WriteNewDatabase(same.string(), contents);
    ProjectiveInputFromDatabaseReport report;
    const ProjectiveInput input =
        ProjectiveInputFromDatabase(ReadDatabase(same.string()), {}, &report);
    EXPECT_EQ(input.images.size(), 6u);
    EXPECT_EQ(report.camera_id, 1);
    EXPECT_EQ(report.camera_ids, (std::vector<int64_t>{1, 2}));
  }
  contents.cameras.back().params[0] *= 1.5;  // now another camera
  const fs::path db = dir_ / "two_cameras.db";
  WriteNewDatabase(db.string(), contents);
  const DatabaseContents read = ReadDatabase(db.string());
  try {
    ProjectiveInputFromDatabase(read, {}, nullptr);
    ADD_FAILURE() << "accepted a database with two cameras";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("2 cameras"), std::string::npos) << e.what();
  }
  ProjectiveInputFromDatabaseOptions options;
  options.camera_id = 1;
  ProjectiveInputFromDatabaseReport report;
  const ProjectiveInput input = ProjectiveInputFromDatabase(read, options, &report);
  EXPECT_EQ(input.images.size(), 5u);
  EXPECT_EQ(report.num_images_of_camera, 5);
  options.camera_id = 7;
  EXPECT_THROW(ProjectiveInputFromDatabase(read, options, nullptr), InputError);
}

// A database before feature extraction or before matching: the error names
// the missing COLMAP step, and the database stays as it was.
TEST_F(ProjectiveReconstructorCommandTest, NoKeypointsOrNoMatchesNameTheMissingStep) {
  const SyntheticScene scene = MakeScene(5, 0.0, 25);
  DatabaseNewContents contents = SyntheticSceneToDatabase(scene);
  contents.matches.clear();
  contents.two_view_geometries.clear();
  const fs::path unmatched = dir_ / "unmatched.db";
  WriteNewDatabase(unmatched.string(), contents);
  contents.keypoints.clear();
  contents.descriptors.clear();
  const fs::path bare = dir_ / "bare.db";
  WriteNewDatabase(bare.string(), contents);
  for (const auto& [db, step] : {std::pair<fs::path, std::string>{unmatched, "matcher"},
                                 std::pair<fs::path, std::string>{bare, "feature_extractor"}}) {
    SCOPED_TRACE(db.string());
    const std::string bytes = FileBytes(db);
    for (const std::string command : {"projective_reconstructor", "self_calibrator"}) {
      const CommandResult r =
          RunQuarch(command + " --database_path " + db.string() + " --output_path " +
                    (dir_ / (command == "self_calibrator" ? "m" : "P.json")).string() +
                    (command == "self_calibrator" ? " --write_to_database 1" : ""));
      EXPECT_EQ(r.exit_code, 1) << r.output;
      EXPECT_NE(ErrorLine(r.output).find(step), std::string::npos) << r.output;
      EXPECT_EQ(FileBytes(db), bytes);
    }
  }
  EXPECT_FALSE(fs::exists(dir_ / "P.json"));
  EXPECT_FALSE(fs::exists(dir_ / "m" / "cameras.bin"));
}

TEST_F(ProjectiveReconstructorCommandTest, BundleAdjusterRefinesAPerturbedReconstruction) {
  const SyntheticScene scene = MakeScene(8, 0.5, 23);
  const fs::path db = dir_ / "database.db";
  WriteSyntheticDatabase(scene, db.string());
  const fs::path pjson = dir_ / "P.json";
  CommandResult r = RunQuarch("projective_reconstructor --database_path " + db.string() +
                              " --output_path " + pjson.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  nlohmann::json report;
  ProjectiveReconstruction rec = ReadProjectiveReconstructionJson(pjson.string(), &report);
  const double rms = report["bundle_adjustment"]["final_rms_px"].get<double>();
  // Views come by image_id, whatever the order of registration.
  for (int v = 1; v < rec.num_views(); ++v) EXPECT_LT(rec.views[v - 1].image_id, rec.views[v].image_id);

  // Perturb the points (a few px of reprojection error) and refine.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 1e-2);
  for (auto& X : rec.points) {
    X /= X.norm();
    for (int k = 0; k < 4; ++k) X(k) += noise(rng);
  }
  const fs::path perturbed = dir_ / "perturbed.json";
  WriteProjectiveReconstructionJson(perturbed.string(), rec);
  const fs::path refined = dir_ / "refined.json";
  r = RunQuarch("projective_bundle_adjuster --input_path " + perturbed.string() +
                " --output_path " + refined.string() +
                " --ProjectiveBundleAdjustment.num_threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  nlohmann::json refined_report;
  const ProjectiveReconstruction out = ReadProjectiveReconstructionJson(refined.string(), &refined_report);
  EXPECT_EQ(out.num_views(), rec.num_views());
  const auto& ba = refined_report["bundle_adjustment"];
  EXPECT_GT(ba["initial_rms_px"].get<double>(), 2 * rms) << ba.dump();
  EXPECT_LT(ba["final_rms_px"].get<double>(), 1.01 * rms) << ba.dump();
  EXPECT_EQ(refined_report["input_path"], perturbed.string());

  // Bad input: a missing file; cameras without points.
  r = RunQuarch("projective_bundle_adjuster --input_path " + (dir_ / "none.json").string() +
                " --output_path " + (dir_ / "o.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(ErrorLine(r.output).find("ERROR: "), std::string::npos) << r.output;
  ProjectiveReconstruction cameras_only = rec;
  cameras_only.points.clear();
  cameras_only.observations.clear();
  WriteProjectiveReconstructionJson((dir_ / "cams.json").string(), cameras_only);
  r = RunQuarch("projective_bundle_adjuster --input_path " + (dir_ / "cams.json").string() +
                " --output_path " + (dir_ / "o.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("no points or observations"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "o.json"));
}

TEST_F(ProjectiveReconstructorCommandTest, BothInitializations) {
  const SyntheticScene scene = MakeScene(8, 0.0, 24);
  const fs::path db = dir_ / "database.db";
  WriteSyntheticDatabase(scene, db.string());
  for (const std::string init : {"pair", "factorization"}) {
    const fs::path out = dir_ / (init + ".json");
    const CommandResult r = RunQuarch("projective_reconstructor --database_path " + db.string() +
                                      " --output_path " + out.string() +
                                      " --ProjectiveReconstruction.initialization " + init);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.out.find(init == "pair" ? "initial pair:" : "factorization:"), std::string::npos)
        << r.out;
    nlohmann::json report;
    const ProjectiveReconstruction rec = ReadProjectiveReconstructionJson(out.string(), &report);
    EXPECT_EQ(rec.num_views(), 8) << init;
    EXPECT_LT(report["bundle_adjustment"]["final_rms_px"].get<double>(), 1e-5) << init;
  }
  const CommandResult r = RunQuarch("projective_reconstructor --database_path " + db.string() +
                                    " --output_path " + (dir_ / "x.json").string() +
                                    " --ProjectiveReconstruction.initialization sideways");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(ErrorLine(r.output).find("initialization"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "x.json"));
}

}  // namespace
}  // namespace quarch

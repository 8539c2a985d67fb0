// quarch self_calibrator end to end: a synthetic scene written as a COLMAP
// database with COLMAP's default guess as its camera, calibrated through the
// executable; and every refusal, with the database byte-for-byte untouched.
#include "plugin/exe/self_calibrator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "calib/metric_bundle_adjustment.h"
#include "calib/util/check.h"
#include "tests/plugin/command_test_util.h"
#include "plugin/camera_models.h"
#include "plugin/database.h"
#include "plugin/model.h"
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

class SelfCalibratorTest : public test::TestDirFixture {
 protected:
  static SyntheticScene Scene(int num_views, double noise, uint64_t seed) {
    SyntheticSceneOptions options;
    options.num_views = num_views;
    options.num_points = 400;
    options.pixel_noise = noise;
    // A camera unlike COLMAP's guess: fx != fy, principal point off-centre.
    options.focal_length = 420.0;
    options.aspect_ratio = 1.02;
    options.principal_point_x = 140.0;
    options.principal_point_y = 118.0;
    options.seed = seed;
    return GenerateSyntheticScene(options);
  }

  // Runs self_calibrator on `db` with --write_to_database 1 and `flags`, and
  // expects a refusal: exit 1, an error line holding every one of `needles`,
  // the database byte-for-byte as it was, no backup and no model.
  void ExpectRefused(const fs::path& db, const std::string& flags,
                     const std::vector<std::string>& needles) {
    const std::string bytes = FileBytes(db);
    const fs::path out = dir_ / "refused";
    const CommandResult r =
        RunQuarch("self_calibrator --database_path " + db.string() + " --output_path " +
                  out.string() + " --write_to_database 1 " + flags);
    EXPECT_EQ(r.exit_code, 1) << r.output;
    const std::string error = ErrorLine(r.output);
    for (const std::string& n : needles) EXPECT_NE(error.find(n), std::string::npos) << r.output;
    EXPECT_EQ(FileBytes(db), bytes);
    EXPECT_FALSE(fs::exists(db.string() + ".bak"));
    EXPECT_FALSE(fs::exists(out / "cameras.bin"));
  }

  // A database whose camera is COLMAP's default guess (no EXIF).
  fs::path Database(const SyntheticScene& scene, const std::string& name,
                    SyntheticDatabaseOptions options = {}) {
    options.camera_from_truth = false;
    const fs::path db = dir_ / name;
    WriteSyntheticDatabase(scene, db.string(), options);
    return db;
  }
};

TEST_F(SelfCalibratorTest, CalibratesAndWritesModelReportAndDatabase) {
  const SyntheticScene scene = Scene(8, 0.5, 31);
  const fs::path db = Database(scene, "database.db");
  const std::string original = FileBytes(db);
  const fs::path out = dir_ / "model";
  const CommandResult r =
      RunQuarch("self_calibrator --database_path " + db.string() + " --output_path " +
                out.string() + " --write_to_database 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;

  // The model opens, with every view and the final camera.
  const SparseModel model = ReadSparseModel(out.string());
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_EQ(model.images.size(), 8u);
  EXPECT_GT(model.points3D.size(), 300u);
  const ModelCamera& camera = model.cameras.begin()->second;
  EXPECT_EQ(CameraModelIdToName(camera.model_id), "PINHOLE");
  const Eigen::Matrix3d& K = scene.K;
  EXPECT_NEAR(camera.params[0], K(0, 0), 0.01 * K(0, 0));
  EXPECT_NEAR(camera.params[1], K(1, 1), 0.01 * K(1, 1));
  EXPECT_NEAR(camera.params[2], K(0, 2), 0.01 * scene.width);
  EXPECT_NEAR(camera.params[3], K(1, 2), 0.01 * scene.width);

  // report.json.
  const nlohmann::json report = ReadJsonFile((out / "report.json").string());
  for (const char* key : {"K_self_calibrated", "K_final", "plane_at_infinity", "timings_s",
                          "projective", "self_calibration", "metric_bundle_adjustment",
                          "orientation_prior", "options", "model", "database_write"}) {
    EXPECT_TRUE(report.contains(key)) << key;
  }
  EXPECT_EQ(report["orientation_prior"]["pairs"].size(), 7u);  // a spanning tree of 8 views
  EXPECT_LT(report["metric_bundle_adjustment"]["final_rms_px"].get<double>(), 1.0);
  EXPECT_TRUE(report["metric_bundle_adjustment"]["views_without_observations"].empty());
  // No distortion in the data: the PINHOLE camera's check ran and found none.
  EXPECT_TRUE(report["distortion_check"]["ran"].get<bool>()) << report["distortion_check"];
  EXPECT_FALSE(report["distortion_check"]["distortion_found"].get<bool>());
  EXPECT_TRUE(report["warnings"].empty());
  EXPECT_EQ(r.output.find("WARNING"), std::string::npos) << r.output;

  // The database: the camera written with prior_focal_length, a backup equal
  // to the original.
  const DatabaseContents after = ReadDatabase(db.string());
  ASSERT_EQ(after.cameras.size(), 1u);
  EXPECT_EQ(CameraModelIdToName(after.cameras[0].model_id), "PINHOLE");
  EXPECT_TRUE(after.cameras[0].prior_focal_length);
  EXPECT_EQ(after.cameras[0].params, camera.params);
  const std::string backup = report["database_write"]["backup_path"].get<std::string>();
  EXPECT_EQ(FileBytes(backup), original);
}

// The output camera model: auto (the default) follows the database camera's
// model family, PINHOLE for a camera without distortion (above) and OPENCV
// (both focal lengths, distortion) for one with distortion such as COLMAP's
// default SIMPLE_RADIAL; an explicit model is kept.
TEST_F(SelfCalibratorTest, AutoCameraModelFollowsTheDatabaseCamera) {
  const SyntheticScene scene = Scene(8, 0.5, 31);
  SyntheticDatabaseOptions db_options;
  db_options.camera_model = "SIMPLE_RADIAL";
  const fs::path db = Database(scene, "database.db", db_options);
  auto resolve = [](const std::string& requested, const std::string& db_model) {
    return ResolveOutputCameraModel(requested, CameraModelNameToId(db_model));
  };
  EXPECT_EQ(resolve("auto", "SIMPLE_RADIAL").name, "OPENCV");
  EXPECT_EQ(resolve("auto", "SIMPLE_RADIAL").fixed_distortion_params, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(resolve("auto", "RADIAL").fixed_distortion_params, (std::vector<int>{2, 3}));
  EXPECT_TRUE(resolve("auto", "OPENCV").fixed_distortion_params.empty());
  EXPECT_EQ(resolve("auto", "SIMPLE_PINHOLE").name, "PINHOLE");
  EXPECT_EQ(resolve("RADIAL", "PINHOLE").name, "RADIAL");
  EXPECT_THROW(resolve("auto", "OPENCV_FISHEYE"), InputError);
  EXPECT_THROW(resolve("auto", "FOV"), InputError);
  EXPECT_THROW(resolve("auto", "SIMPLE_FISHEYE"), InputError);  // no distortion terms
  EXPECT_EQ(resolve("OPENCV", "OPENCV_FISHEYE").name, "OPENCV");
  EXPECT_TRUE(resolve("OPENCV", "SIMPLE_RADIAL").fixed_distortion_params.empty());

  const fs::path out = dir_ / "auto";
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("output camera model: OPENCV (auto"), std::string::npos) << r.output;
  const SparseModel model = ReadSparseModel(out.string());
  ASSERT_EQ(model.cameras.size(), 1u);
  const ModelCamera& camera = model.cameras.begin()->second;
  ASSERT_EQ(CameraModelIdToName(camera.model_id), "OPENCV");
  ASSERT_EQ(camera.params.size(), 8u);  // fx, fy, cx, cy, k1, k2, p1, p2
  const Eigen::Matrix3d& K = scene.K;
  EXPECT_NEAR(camera.params[0], K(0, 0), 0.01 * K(0, 0));
  EXPECT_NEAR(camera.params[1], K(1, 1), 0.01 * K(1, 1));
  EXPECT_NEAR(camera.params[2], K(0, 2), 0.01 * scene.width);
  EXPECT_NEAR(camera.params[3], K(1, 2), 0.01 * scene.width);
  // No distortion in the data: the fitted one moves no image corner by more
  // than a pixel.
  double max_shift = 0.0;
  for (const double x : {0.0, double(scene.width)}) {
    for (const double y : {0.0, double(scene.height)}) {
      const double u = (x - camera.params[2]) / camera.params[0];
      const double v = (y - camera.params[3]) / camera.params[1];
      double du = 0.0, dv = 0.0;
      OpenCVModel::Distortion(camera.params.data() + 4, u, v, &du, &dv);
      max_shift = std::max(max_shift, std::hypot(camera.params[0] * du, camera.params[1] * dv));
    }
  }
  EXPECT_LT(max_shift, 1.0);
  // SIMPLE_RADIAL has k1 only: k2, p1, p2 are held at 0.
  EXPECT_EQ(camera.params[5], 0.0);
  EXPECT_EQ(camera.params[6], 0.0);
  EXPECT_EQ(camera.params[7], 0.0);
  const nlohmann::json report = ReadJsonFile((out / "report.json").string());
  EXPECT_EQ(report["metric_bundle_adjustment"]["camera_model"], "OPENCV");
  EXPECT_EQ(report["options"]["camera_model"], "auto");

  const fs::path out2 = dir_ / "pinhole";
  const CommandResult r2 =
      RunQuarch("self_calibrator --database_path " + db.string() + " --output_path " +
                out2.string() + " --SelfCalibration.camera_model PINHOLE");
  ASSERT_EQ(r2.exit_code, 0) << r2.output;
  EXPECT_EQ(r2.output.find("output camera model:"), std::string::npos);
  EXPECT_EQ(CameraModelIdToName(ReadSparseModel(out2.string()).cameras.begin()->second.model_id),
            "PINHOLE");
}

// Lens distortion in the images of a PINHOLE database: the camera cannot
// model it, the model is written as asked with a warning naming what to do,
// and doing it (an OPENCV camera) removes the warning and the focal bias.
TEST_F(SelfCalibratorTest, LensDistortionInAPinholeDatabaseIsWarnedAbout) {
  SyntheticScene scene = Scene(8, 0.5, 31);
  const Eigen::Matrix3d& K = scene.K;
  const double k1 = -0.2;
  for (SyntheticObservation& o : scene.observations) {
    const double u = (o.xy(0) - K(0, 2)) / K(0, 0), v = (o.xy(1) - K(1, 2)) / K(1, 1);
    const double s = 1 + k1 * (u * u + v * v);
    o.xy = Eigen::Vector2d(K(0, 0) * u * s + K(0, 2), K(1, 1) * v * s + K(1, 2));
  }
  const fs::path db = Database(scene, "database.db");
  const fs::path out = dir_ / "pinhole";
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("WARNING: the images show lens distortion the PINHOLE camera cannot "
                          "model"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("--SelfCalibration.camera_model OPENCV"), std::string::npos);
  const nlohmann::json report = ReadJsonFile((out / "report.json").string());
  ASSERT_EQ(report["warnings"].size(), 1u) << report["distortion_check"];
  EXPECT_TRUE(report["distortion_check"]["distortion_found"].get<bool>());
  EXPECT_NEAR(report["distortion_check"]["k1"].get<double>(), k1, 0.05);
  const ModelCamera pinhole = ReadSparseModel(out.string()).cameras.begin()->second;
  EXPECT_EQ(CameraModelIdToName(pinhole.model_id), "PINHOLE");

  const fs::path out2 = dir_ / "opencv";
  const CommandResult r2 =
      RunQuarch("self_calibrator --database_path " + db.string() + " --output_path " +
                out2.string() + " --SelfCalibration.camera_model OPENCV");
  ASSERT_EQ(r2.exit_code, 0) << r2.output;
  EXPECT_EQ(r2.output.find("WARNING"), std::string::npos) << r2.output;
  const nlohmann::json report2 = ReadJsonFile((out2 / "report.json").string());
  EXPECT_FALSE(report2.contains("distortion_check"));
  EXPECT_TRUE(report2["warnings"].empty());
  const ModelCamera opencv = ReadSparseModel(out2.string()).cameras.begin()->second;
  const double f = K(0, 0) + K(1, 1);
  const double err_pinhole = std::abs(pinhole.params[0] + pinhole.params[1] - f) / f;
  const double err_opencv = std::abs(opencv.params[0] + opencv.params[1] - f) / f;
  EXPECT_LT(err_opencv, 0.005);
  EXPECT_LT(err_opencv, err_pinhole) << pinhole.params[0] << " " << opencv.params[0];
  EXPECT_NEAR(opencv.params[4], k1, 0.05);

  // --SelfCalibration.check_distortion 0: no check, no warning.
  const fs::path out3 = dir_ / "unchecked";
  const CommandResult r3 =
      RunQuarch("self_calibrator --database_path " + db.string() + " --output_path " +
                out3.string() + " --SelfCalibration.check_distortion 0");
  ASSERT_EQ(r3.exit_code, 0) << r3.output;
  EXPECT_EQ(r3.output.find("WARNING"), std::string::npos);
  EXPECT_FALSE(ReadJsonFile((out3 / "report.json").string()).contains("distortion_check"));
}

TEST(DistortionWarning, OnlyWhenFoundAndNamesTheOptions) {
  DistortionCheckResult c;
  EXPECT_EQ(DistortionWarning(c), "");
  c.ran = true;
  EXPECT_EQ(DistortionWarning(c), "");
  c.distortion_found = true;
  c.k1 = -0.15;
  c.max_displacement_px = 12.5;
  c.relative_focal_change = 0.045;
  const std::string w = DistortionWarning(c);
  for (const char* needle : {"-0.15", "12.5 px", "4.5 %", "--SelfCalibration.camera_model OPENCV",
                             "--ImageReader.camera_model SIMPLE_RADIAL"}) {
    EXPECT_NE(w.find(needle), std::string::npos) << needle << ": " << w;
  }
  EXPECT_EQ(w.find('\n'), std::string::npos);
}

// The retry on windows of the registration order runs when too few upgraded
// views agree with K (here: at most the reference view, whose upgraded camera
// is K [I | 0] up to rounding, the agreement tolerance being ~0), tries
// every window, and keeps the candidate of lowest agreement cost.
TEST_F(SelfCalibratorTest, RetryOnWindowsKeepsTheBestSupportedK) {
  const SyntheticScene scene = Scene(10, 0.5, 37);
  const fs::path db = Database(scene, "database.db");
  SelfCalibratorOptions options;
  options.database_path = db.string();
  options.output_path = (dir_ / "model").string();
  options.metric_registration.max_focal_deviation = 1e-12;
  options.metric_registration.max_principal_point_deviation = 1e-12;
  options.retry_calibration_views = 6;
  options.retry_other_method = false;
  std::ostringstream log;
  const SelfCalibratorResult result = RunSelfCalibratorImpl(options, log);
  const nlohmann::json& retry = result.report["self_calibration_retry"];
  ASSERT_TRUE(retry.is_object()) << log.str();
  EXPECT_EQ(retry["window"].get<int>(), 6);
  EXPECT_EQ(retry["other_method"], "");
  // Windows start at 0, 3 and (to end at the last view) 4.
  ASSERT_EQ(retry["attempts"].size(), 3u);
  // The kept candidate (the first calibration, used_attempt -1, or a
  // window) has the lowest agreement cost.
  ASSERT_TRUE(result.report["self_calibration_agreement_cost"].is_number()) << log.str();
  const double kept_cost = result.report["self_calibration_agreement_cost"].get<double>();
  EXPECT_GT(kept_cost, 8.0);  // at most one of 10 views agrees
  for (const auto& attempt : retry["attempts"]) {
    EXPECT_EQ(attempt["calibration_views"].size(), 6u);
    EXPECT_LE(attempt["agreeing_views"].get<int>(), 1);
    if (attempt["agreement_cost"].is_number()) {
      EXPECT_GE(attempt["agreement_cost"].get<double>(), kept_cost);
    }
  }
  const int used = retry["used_attempt"].get<int>();
  if (used >= 0) {
    EXPECT_EQ(retry["attempts"][used]["agreement_cost"].get<double>(), kept_cost);
  }
  EXPECT_LE(result.report["self_calibration_agreeing_views"].get<int>(), 1);
  const Eigen::Matrix3d& K = scene.K;
  EXPECT_NEAR(result.K_self_calibrated(0, 0), K(0, 0), 0.05 * K(0, 0));

  // retry_other_method (the default): still weakly supported after the
  // windows, so daq_branch_and_prune runs on every view and on the same
  // three windows; the kept candidate is still the one of lowest cost.
  options.retry_other_method = true;
  options.output_path = (dir_ / "model_other").string();
  std::ostringstream log_other;
  const SelfCalibratorResult other = RunSelfCalibratorImpl(options, log_other);
  const nlohmann::json& retry2 = other.report["self_calibration_retry"];
  EXPECT_EQ(retry2["other_method"], "daq_branch_and_prune") << log_other.str();
  ASSERT_EQ(retry2["attempts"].size(), 7u) << log_other.str();
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(retry2["attempts"][k]["method"],
              k < 3 ? "quarch_multistart" : "daq_branch_and_prune");
    EXPECT_EQ(retry2["attempts"][k]["calibration_views"].size(), k == 3 ? 10u : 6u);
  }
  const double kept_cost2 = other.report["self_calibration_agreement_cost"].get<double>();
  for (const auto& attempt : retry2["attempts"]) {
    if (attempt["agreement_cost"].is_number()) {
      EXPECT_GE(attempt["agreement_cost"].get<double>(), kept_cost2);
    }
  }
  EXPECT_NE(log_other.str().find("again with daq_branch_and_prune on every view and on the same "
                                 "windows"),
            std::string::npos)
      << log_other.str();

  // With the default tolerances every view agrees: no retry.
  options.metric_registration = MetricRegistrationOptions();
  options.output_path = (dir_ / "model2").string();
  const SelfCalibratorResult plain = RunSelfCalibratorImpl(options, log);
  EXPECT_FALSE(plain.report.contains("self_calibration_retry"));
  EXPECT_EQ(plain.report["self_calibration_agreeing_views"].get<int>(), 10);
}

// An image that shares only a few matches with the others: whether it is
// registered (projectively, or by PnP after the upgrade) or left out (12
// matches: below the front end's minimum of 15), the stage finishes, and the
// model and the report account for every image.
TEST_F(SelfCalibratorTest, WeaklyConnectedImageIsRegisteredOrNamed) {
  for (int kept : {12, 24}) {
    SyntheticScene scene = Scene(8, 0.5, 41);
    std::vector<SyntheticObservation> observations;
    int in_last = 0;
    for (const auto& o : scene.observations) {
      if (o.view == 7 && in_last++ >= kept) continue;
      observations.push_back(o);
    }
    scene.observations = observations;
    const fs::path db = Database(scene, "weak" + std::to_string(kept) + ".db");
    const fs::path out = dir_ / ("model" + std::to_string(kept));
    const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                      " --output_path " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const SparseModel model = ReadSparseModel(out.string());
    const nlohmann::json report = ReadJsonFile((out / "report.json").string());
    size_t not_registered = 0, left_out = 0;
    if (report.contains("metric_registration")) {
      not_registered = report["metric_registration"]["not_registered"].size();
    }
    left_out = report["projective"]["left_out_images"].size();
    EXPECT_EQ(model.images.size() + not_registered + left_out, 8u) << kept << "\n" << r.output;
    EXPECT_GE(model.images.size(), 7u);
  }
}

TEST_F(SelfCalibratorTest, TooFewViewsLeaveTheDatabaseUntouched) {
  const fs::path db = Database(Scene(2, 0.0, 32), "two.db");
  const std::string bytes = FileBytes(db);
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + (dir_ / "m").string() +
                                    " --write_to_database 1");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(ErrorLine(r.output).find("projective reconstruction failed"), std::string::npos)
      << r.output;
  EXPECT_EQ(FileBytes(db), bytes);
  EXPECT_FALSE(fs::exists(db.string() + ".bak"));
  EXPECT_FALSE(fs::exists(dir_ / "m" / "cameras.bin"));
}

TEST_F(SelfCalibratorTest, MissingOrCorruptDatabase) {
  const fs::path missing = dir_ / "missing.db";
  CommandResult r = RunQuarch("self_calibrator --database_path " + missing.string() +
                              " --output_path " + (dir_ / "m").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(ErrorLine(r.output).empty()) << r.output;
  EXPECT_FALSE(fs::exists(missing));

  const fs::path corrupt = dir_ / "corrupt.db";
  {
    std::ofstream f(corrupt, std::ios::binary);
    f << "this is not an SQLite database, only some bytes";
  }
  const std::string bytes = FileBytes(corrupt);
  r = RunQuarch("self_calibrator --database_path " + corrupt.string() + " --output_path " +
                (dir_ / "m").string() + " --write_to_database 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(ErrorLine(r.output).empty()) << r.output;
  EXPECT_EQ(FileBytes(corrupt), bytes);
}

TEST_F(SelfCalibratorTest, SecondCameraIsRefusedUnlessChosen) {
  const SyntheticScene scene = Scene(7, 0.0, 33);
  DatabaseNewContents contents = SyntheticSceneToDatabase(scene);
  DatabaseCamera second = contents.cameras[0];
  second.camera_id = 2;
  second.params[0] *= 1.5;  // another camera (e.g. EXIF of another zoom)
  contents.cameras.push_back(second);
  contents.images.back().camera_id = 2;
  const fs::path db = dir_ / "two_cameras.db";
  WriteNewDatabase(db.string(), contents);
  const std::string bytes = FileBytes(db);
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + (dir_ / "m").string() +
                                    " --write_to_database 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(ErrorLine(r.output).find("2 cameras"), std::string::npos) << r.output;
  EXPECT_NE(ErrorLine(r.output).find("--ImageReader.single_camera 1"), std::string::npos)
      << r.output;
  EXPECT_EQ(FileBytes(db), bytes);
}

// COLMAP's default feature extraction (--ImageReader.single_camera 0): a
// camera per image, all with the same guess. They are calibrated as one; the
// model keeps each image's camera, every one with the calibrated params, and
// the write-back sets every camera in one transaction with one backup.
TEST_F(SelfCalibratorTest, CameraPerImageIsCalibratedAsOne) {
  const SyntheticScene scene = Scene(8, 0.5, 41);
  SyntheticDatabaseOptions so;
  so.camera_from_truth = false;
  DatabaseNewContents contents = SyntheticSceneToDatabase(scene, so);
  const DatabaseCamera guess = contents.cameras[0];
  contents.cameras.clear();
  for (size_t k = 0; k < contents.images.size(); ++k) {
    DatabaseCamera c = guess;
    c.camera_id = static_cast<int64_t>(k) + 1;
    contents.cameras.push_back(c);
    contents.images[k].camera_id = c.camera_id;
  }
  const fs::path db = dir_ / "camera_per_image.db";
  WriteNewDatabase(db.string(), contents);
  const std::string original = FileBytes(db);
  const fs::path out = dir_ / "per_image";
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + out.string() + " --write_to_database 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("8 identical cameras as one"), std::string::npos) << r.output;
  const SparseModel model = ReadSparseModel(out.string());
  ASSERT_EQ(model.cameras.size(), 8u);
  ASSERT_EQ(model.images.size(), 8u);
  const std::vector<double>& params = model.cameras.begin()->second.params;
  EXPECT_NEAR(params[0], scene.K(0, 0), 0.01 * scene.K(0, 0));
  for (const auto& [id, camera] : model.cameras) EXPECT_EQ(camera.params, params) << id;
  for (const DatabaseImage& image : contents.images) {
    EXPECT_EQ(model.images.at(static_cast<uint32_t>(image.image_id)).camera_id,
              static_cast<uint32_t>(image.camera_id));
  }
  const DatabaseContents after = ReadDatabase(db.string());
  ASSERT_EQ(after.cameras.size(), 8u);
  for (const DatabaseCamera& c : after.cameras) {
    EXPECT_EQ(c.params, params) << c.camera_id;
    EXPECT_TRUE(c.prior_focal_length);
  }
  const nlohmann::json report = ReadJsonFile((out / "report.json").string());
  EXPECT_EQ(report["camera_ids"].size(), 8u);
  EXPECT_EQ(FileBytes(report["database_write"]["backup_path"].get<std::string>()), original);
  EXPECT_FALSE(fs::exists(db.string() + ".bak.1"));
}

// A self-calibrated K outside the plausibility bounds is refused before the
// metric BA, the database untouched. Here the bounds are set so that the
// scene's own camera (fy / fx 1.02) is outside them. Bounds that admit no
// camera are invalid options.
TEST_F(SelfCalibratorTest, ImplausibleCameraIsRefused) {
  const fs::path db = Database(Scene(6, 0.0, 37), "implausible.db");
  ExpectRefused(db, "--SelfCalibration.max_aspect_ratio 1.01 --SelfCalibration.max_relative_skew 0.05",
                {"no plausible camera", "--SelfCalibration.max_aspect_ratio"});
  ExpectRefused(db, "--SelfCalibration.max_aspect_ratio 0.9", {"invalid options"});
}

// The DAQ search's bounds exclude the camera (fx 420 px is 1.64 normalised):
// refused with the options that set them, the database untouched.
TEST_F(SelfCalibratorTest, DaqBoundsExcludingTheCameraAreNamed) {
  const fs::path db = Database(Scene(6, 0.0, 38), "daq_bounds.db");
  const std::string daq =
      "--SelfCalibration.method daq_branch_and_prune --DaqBranchAndPrune.focal_min 2 "
      "--DaqBranchAndPrune.focal_max 3";
  ExpectRefused(db, daq + " --SelfCalibration.retry_other_method 0",
                {"self-calibration failed", "--DaqBranchAndPrune.focal_min",
                 "or try --SelfCalibration.method quarch_multistart"});
  // By default the other method runs when the DAQ search finds nothing, and
  // calibrates (its K kept).
  const fs::path out = dir_ / "other_method";
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + out.string() + " " + daq);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("again with quarch_multistart on every view"), std::string::npos)
      << r.output;
  const nlohmann::json report = ReadJsonFile((out / "report.json").string());
  const nlohmann::json& retry = report["self_calibration_retry"];
  EXPECT_EQ(retry["other_method"], "quarch_multistart");
  const int used = retry["used_attempt"].get<int>();
  ASSERT_GE(used, 0);
  EXPECT_EQ(retry["attempts"][used]["method"], "quarch_multistart");
  const ModelCamera camera = ReadSparseModel(out.string()).cameras.begin()->second;
  const SyntheticScene scene = Scene(6, 0.0, 38);
  EXPECT_NEAR(camera.params[0], scene.K(0, 0), 1e-3 * scene.K(0, 0));
  EXPECT_NEAR(camera.params[1], scene.K(1, 1), 1e-3 * scene.K(1, 1));
}

// A metric BA that keeps too few of its observations is refused, the
// database untouched. Here an outlier threshold below the pixel noise makes
// it remove most of them; the same scene calibrates with the check off.
TEST_F(SelfCalibratorTest, MetricBundleAdjustmentKeepingFewObservationsIsRefused) {
  const fs::path db = Database(Scene(6, 0.5, 40), "few_kept.db");
  const std::string tight = "--MetricBundleAdjustment.outlier_threshold_px 0.5";
  ExpectRefused(db, tight,
                {"does not explain the images", "--SelfCalibration.min_kept_observation_fraction"});
  const CommandResult unchecked =
      RunQuarch("self_calibrator --database_path " + db.string() + " --output_path " +
                (dir_ / "unchecked").string() + " " + tight +
                " --SelfCalibration.min_kept_observation_fraction 0");
  ASSERT_EQ(unchecked.exit_code, 0) << unchecked.output;
  // Views the BA left without observations are not written.
  const nlohmann::json report = ReadJsonFile((dir_ / "unchecked" / "report.json").string());
  const nlohmann::json& ba = report["metric_bundle_adjustment"];
  ASSERT_TRUE(ba["views_without_observations"].is_array());
  const SparseModel model = ReadSparseModel((dir_ / "unchecked").string());
  EXPECT_GE(model.images.size(), 3u);
  for (const auto& [id, image] : model.images) {
    int observed = 0;
    for (const auto& p : image.points2D) observed += p.HasPoint3D();
    EXPECT_GT(observed, 0) << image.name;
  }
  ExpectRefused(db, "--SelfCalibration.min_kept_observation_fraction 1.5", {"invalid options"});
}

// A fisheye camera model in the database: refused in auto mode (the output
// would be a perspective model), the database untouched; an explicit output
// model runs anyway.
TEST_F(SelfCalibratorTest, FisheyeDatabaseCameraIsRefusedInAutoMode) {
  SyntheticDatabaseOptions options;
  options.camera_model = "OPENCV_FISHEYE";
  const fs::path db = Database(Scene(7, 0.0, 39), "fisheye.db", options);
  ExpectRefused(db, "", {"OPENCV_FISHEYE, a fisheye model", "--SelfCalibration.camera_model"});
  const CommandResult anyway = RunQuarch("self_calibrator --database_path " + db.string() +
                                         " --output_path " + (dir_ / "m2").string() +
                                         " --SelfCalibration.camera_model PINHOLE");
  EXPECT_EQ(anyway.exit_code, 0) << anyway.output;
}

TEST_F(SelfCalibratorTest, PanoramicPairsAreRefusedAsDegenerate) {
  SyntheticDatabaseOptions options;
  options.config = 5;  // PANORAMIC: what COLMAP reports for a pure rotation
  const fs::path db = Database(Scene(6, 0.0, 34), "pano.db", options);
  const std::string bytes = FileBytes(db);
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + (dir_ / "m").string() +
                                    " --write_to_database 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(ErrorLine(r.output).find("degenerate motion"), std::string::npos) << r.output;
  EXPECT_NE(ErrorLine(r.output).find("pure rotation"), std::string::npos) << r.output;
  EXPECT_EQ(FileBytes(db), bytes);
}

TEST_F(SelfCalibratorTest, PlanarPairsAreRefusedAsDegenerate) {
  SyntheticDatabaseOptions options;
  options.config = 4;  // PLANAR
  const fs::path db = Database(Scene(6, 0.0, 35), "planar.db", options);
  const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                    " --output_path " + (dir_ / "m").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(ErrorLine(r.output).find("planar scene"), std::string::npos) << r.output;
}

// A level orbit (every relative rotation about the vertical) is a critical
// motion: the camera's fy and cy are not determined even with zero skew. It
// is refused after the metric BA from the standard deviations of the camera
// (calib/intrinsics_covariance.h), the database untouched; the same orbit
// with 10 degrees of tilt and roll calibrates, its deviations in report.json.
TEST_F(SelfCalibratorTest, LevelOrbitIsRefusedAsCriticalMotion) {
  for (const double wobble : {0.0, 10.0}) {
    SCOPED_TRACE(::testing::Message() << "wobble " << wobble);
    SyntheticSceneOptions so;
    so.path = SyntheticSceneOptions::Path::kOrbit;
    so.orbit_wobble_deg = wobble;
    so.num_views = 8;
    so.num_points = 400;
    so.pixel_noise = 0.3;
    so.focal_length = 420.0;
    so.principal_point_x = 140.0;
    so.principal_point_y = 118.0;
    so.seed = 36;
    const SyntheticScene scene = GenerateSyntheticScene(so);
    const fs::path db = Database(scene, wobble == 0 ? "orbit.db" : "tilted.db");
    const std::string bytes = FileBytes(db);
    const fs::path out = dir_ / (wobble == 0 ? "orbit" : "tilted");
    const CommandResult r = RunQuarch("self_calibrator --database_path " + db.string() +
                                      " --output_path " + out.string() + " --write_to_database 1");
    if (wobble == 0) {
      EXPECT_EQ(r.exit_code, 1) << r.output;
      const std::string error = ErrorLine(r.output);
      EXPECT_NE(error.find("degenerate motion"), std::string::npos) << r.output;
      EXPECT_NE(error.find("critical"), std::string::npos) << r.output;
      EXPECT_EQ(FileBytes(db), bytes);
      EXPECT_FALSE(fs::exists(db.string() + ".bak"));
      EXPECT_FALSE(fs::exists(out / "cameras.bin"));
    } else {
      ASSERT_EQ(r.exit_code, 0) << r.output;
      const nlohmann::json report = ReadJsonFile((out / "report.json").string());
      const nlohmann::json& u = report["intrinsics_uncertainty"];
      EXPECT_TRUE(u["success"].get<bool>());
      EXPECT_LT(u["max_relative_stddev"].get<double>(), 0.02);
      EXPECT_GT(u["stddev"]["fy"].get<double>(), 0.0);
      const SparseModel model = ReadSparseModel(out.string());
      const ModelCamera& camera = model.cameras.begin()->second;
      EXPECT_NEAR(camera.params[1], scene.K(1, 1), 0.02 * scene.K(1, 1));
      EXPECT_NEAR(camera.params[3], scene.K(1, 2), 0.02 * scene.K(1, 1));
    }
  }
}

TEST(IntrinsicsUncertaintyRefusal, RefusesAnUndeterminedOrUnknownUncertainty) {
  const std::vector<std::string> names = {"fx", "fy", "cx", "cy"};
  IntrinsicsCovariance cov;
  cov.success = true;
  cov.max_relative_stddev = 0.001;
  cov.max_relative_stddev_param = 3;
  EXPECT_EQ(IntrinsicsUncertaintyRefusal(cov, names, 0.02), "");
  cov.max_relative_stddev = 0.05;
  std::string why = IntrinsicsUncertaintyRefusal(cov, names, 0.02);
  EXPECT_NE(why.find("degenerate motion"), std::string::npos) << why;
  EXPECT_NE(why.find("cy 5 %"), std::string::npos) << why;
  cov.max_relative_stddev = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(IntrinsicsUncertaintyRefusal(cov, names, 0.02), "");
  cov.max_relative_stddev = std::numeric_limits<double>::infinity();
  EXPECT_NE(IntrinsicsUncertaintyRefusal(cov, names, 0.02), "");
  // Not computed: refused, with the reason; the check off: accepted.
  cov.success = false;
  cov.message = "the reduced camera system could not be solved";
  why = IntrinsicsUncertaintyRefusal(cov, names, 0.02);
  EXPECT_NE(why.find("could not tell"), std::string::npos) << why;
  EXPECT_NE(why.find(cov.message), std::string::npos) << why;
  EXPECT_EQ(IntrinsicsUncertaintyRefusal(cov, names, 0.0), "");
}

TEST(KeptObservationsRefusal, RefusesBelowTheFraction) {
  MetricBundleAdjustmentSummary summary;
  summary.num_observations_input = 43306;
  summary.num_observations_kept = 43282;
  EXPECT_EQ(KeptObservationsRefusal(summary, 0.9), "");
  summary.num_observations_kept = 28675;
  const std::string why = KeptObservationsRefusal(summary, 0.9);
  EXPECT_NE(why.find("28675 of 43306"), std::string::npos) << why;
  EXPECT_NE(why.find("fewer than 90 %"), std::string::npos) << why;
  // The check off, or no observations to count.
  EXPECT_EQ(KeptObservationsRefusal(summary, 0.0), "");
  summary.num_observations_input = 0;
  EXPECT_EQ(KeptObservationsRefusal(summary, 0.9), "");
}

TEST(OtherSelfCalibrationMethod, TheTwoMainMethodsOnly) {
  SelfCalibrationMethod other;
  ASSERT_TRUE(OtherSelfCalibrationMethod(SelfCalibrationMethod::kQuarchMultistart, &other));
  EXPECT_EQ(other, SelfCalibrationMethod::kDaqBranchAndPrune);
  ASSERT_TRUE(OtherSelfCalibrationMethod(SelfCalibrationMethod::kDaqBranchAndPrune, &other));
  EXPECT_EQ(other, SelfCalibrationMethod::kQuarchMultistart);
  for (SelfCalibrationMethod m : {SelfCalibrationMethod::kQuarcM, SelfCalibrationMethod::kQuarchM,
                                  SelfCalibrationMethod::kQuarchStarM}) {
    EXPECT_FALSE(OtherSelfCalibrationMethod(m, &other));
  }
  // Once tried, the other method is named as tried, not suggested.
  const std::string hint = SelfCalibrationFailureHint(
      SelfCalibrationStatus::kNoFeasibleDaq, SelfCalibrationMethod::kDaqBranchAndPrune, true);
  EXPECT_NE(hint.find("--SelfCalibration.method quarch_multistart was tried too"),
            std::string::npos)
      << hint;
  EXPECT_EQ(hint.find("or try"), std::string::npos) << hint;
}

TEST(SelfCalibrationFailureHint, NamesTheOptionsAndTheOtherMethod) {
  const auto daq = SelfCalibrationMethod::kDaqBranchAndPrune;
  const auto multistart = SelfCalibrationMethod::kQuarchMultistart;
  EXPECT_NE(SelfCalibrationFailureHint(SelfCalibrationStatus::kNoFeasibleDaq, daq)
                .find("--DaqBranchAndPrune.focal_min"),
            std::string::npos);
  const std::string infeasible =
      SelfCalibrationFailureHint(SelfCalibrationStatus::kQuarchInfeasible, multistart);
  EXPECT_NE(infeasible.find("orientation_prior"), std::string::npos) << infeasible;
  EXPECT_NE(infeasible.find("--SelfCalibration.method daq_branch_and_prune"), std::string::npos);
  const std::string not_pd =
      SelfCalibrationFailureHint(SelfCalibrationStatus::kDiacNotPositiveDefinite, daq);
  EXPECT_NE(not_pd.find("--SelfCalibration.method quarch_multistart"), std::string::npos) << not_pd;
  EXPECT_EQ(SelfCalibrationFailureHint(SelfCalibrationStatus::kSuccess, multistart), "");
}

TEST(MaximumSpanningTree, KeepsTheHeaviestEdges) {
  // A 4-cycle 0-1-2-3-0 with one light edge, plus a light chord.
  const std::vector<std::pair<std::pair<int, int>, double>> edges = {
      {{0, 1}, 100}, {{1, 2}, 90}, {{2, 3}, 80}, {{3, 0}, 5}, {{0, 2}, 10}};
  const auto tree = MaximumSpanningTree(4, edges);
  const std::vector<std::pair<int, int>> expected = {{0, 1}, {1, 2}, {2, 3}};
  EXPECT_EQ(tree, expected);
  // A view with no edge stays out.
  EXPECT_EQ(MaximumSpanningTree(5, edges).size(), 3u);
}

}  // namespace
}  // namespace quarch

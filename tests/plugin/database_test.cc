// COLMAP database: camera models, round trips through the file format,
// every bad input (message, exit code of `quarch database_info`, file left
// byte-identical) and the safe write-back of intrinsics.
#include "plugin/database.h"
#include "tests/plugin/command_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "calib/util/check.h"
#include "plugin/camera_models.h"
#include "plugin/exe/database_info.h"
#include "tests/synthetic/synthetic_database.h"

namespace quarch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// ---------------------------------------------------------------------------
// Helpers.

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            StrCat("quarch_db_", info->test_suite_name(), "_", info->name(), "_", ::getpid());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

std::string ReadBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), bytes.size());
}

// Runs SQL on a database (a test's own copy).
void ExecSql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  const std::string msg = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(db);
  ASSERT_EQ(rc, SQLITE_OK) << sql << ": " << msg;
}

// Every row of every table, each value with its type, in rowid order:
// tables -> rows. Compares contents independently of the file layout.
std::map<std::string, std::vector<std::string>> DumpTables(const std::string& path) {
  std::map<std::string, std::vector<std::string>> dump;
  sqlite3* db = nullptr;
  // immutable: a plain read-only connection would leave -wal/-shm files.
  EXPECT_EQ(sqlite3_open_v2(("file:" + path + "?mode=ro&immutable=1").c_str(), &db,
                            SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr),
            SQLITE_OK);
  std::vector<std::string> tables;
  {
    sqlite3_stmt* s = nullptr;
    sqlite3_prepare_v2(db, "SELECT name, sql FROM sqlite_master ORDER BY name", -1, &s, nullptr);
    while (sqlite3_step(s) == SQLITE_ROW) {
      const std::string name = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
      const unsigned char* sql = sqlite3_column_text(s, 1);
      dump["sqlite_master"].push_back(name + ":" + (sql ? reinterpret_cast<const char*>(sql) : ""));
    }
    sqlite3_finalize(s);
    sqlite3_prepare_v2(db, "SELECT name FROM sqlite_master WHERE type='table'", -1, &s, nullptr);
    while (sqlite3_step(s) == SQLITE_ROW) {
      tables.push_back(reinterpret_cast<const char*>(sqlite3_column_text(s, 0)));
    }
    sqlite3_finalize(s);
  }
  for (const std::string& table : tables) {
    sqlite3_stmt* s = nullptr;
    const std::string sql = "SELECT * FROM " + table + " ORDER BY rowid";
    EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr), SQLITE_OK);
    auto& rows = dump[table];
    while (sqlite3_step(s) == SQLITE_ROW) {
      std::string row;
      for (int c = 0; c < sqlite3_column_count(s); ++c) {
        row += StrCat("|", sqlite3_column_name(s, c), ":", sqlite3_column_type(s, c), ":");
        const void* blob = sqlite3_column_blob(s, c);
        row.append(static_cast<const char*>(blob ? blob : ""), sqlite3_column_bytes(s, c));
      }
      rows.push_back(row);
    }
    sqlite3_finalize(s);
  }
  sqlite3_close(db);
  return dump;
}

using RunResult = test::CommandResult;

// The command line; stdout and stderr apart (dir: unused, kept for the call sites).
RunResult RunQuarch(const std::string& args, const TempDir&) { return test::RunQuarch(args); }

SyntheticScene SmallScene(uint64_t seed = 3) {
  SyntheticSceneOptions options;
  options.num_views = 5;
  options.num_points = 120;
  options.pixel_noise = 0.5;
  options.outlier_fraction = 0.1;
  options.missing_fraction = 0.2;
  options.aspect_ratio = 1.05;
  options.skew = 0.0;
  options.seed = seed;
  return GenerateSyntheticScene(options);
}

std::string MakeSyntheticDatabase(const TempDir& dir, const std::string& name = "scene.db",
                                  const SyntheticDatabaseOptions& options = {}) {
  const std::string path = dir.File(name);
  WriteSyntheticDatabase(SmallScene(), path, options);
  return path;
}

std::string InputErrorMessage(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no InputError>";
}

// ---------------------------------------------------------------------------
// Camera models and pair ids.

TEST(CameraModels, TableMatchesColmap) {
  // pycolmap 4.2.1: CameraModelId and len(Camera.create(...).params).
  const std::vector<std::pair<std::string, int>> expected = {
      {"SIMPLE_PINHOLE", 3}, {"PINHOLE", 4},
      {"SIMPLE_RADIAL", 4},  {"RADIAL", 5},
      {"OPENCV", 8},         {"OPENCV_FISHEYE", 8},
      {"FULL_OPENCV", 12},   {"FOV", 5},
      {"SIMPLE_RADIAL_FISHEYE", 4}, {"RADIAL_FISHEYE", 5},
      {"THIN_PRISM_FISHEYE", 12},   {"RAD_TAN_THIN_PRISM_FISHEYE", 16},
      {"SIMPLE_DIVISION", 4},       {"DIVISION", 5},
      {"SIMPLE_FISHEYE", 3},        {"FISHEYE", 4},
      {"EUCM", 6},                  {"EQUIRECTANGULAR", 2}};
  ASSERT_EQ(CameraModels().size(), expected.size());
  for (int id = 0; id < static_cast<int>(expected.size()); ++id) {
    EXPECT_EQ(CameraModelIdToName(id), expected[id].first);
    EXPECT_EQ(CameraModelNameToId(expected[id].first), id);
    EXPECT_EQ(CameraModelNumParams(id), expected[id].second);
    EXPECT_EQ(GetCameraModel(id).in_colmap_3_8, id <= 10);
    const auto& m = GetCameraModel(id);
    EXPECT_EQ(m.param_names.size(), size_t(m.num_params));
    EXPECT_EQ(m.focal_length_idxs.size() + m.principal_point_idxs.size() +
                  m.extra_params_idxs.size(),
              size_t(m.num_params));
  }
  EXPECT_EQ(CameraModelParamsInfo(2), "f, cx, cy, k");
  EXPECT_THAT(InputErrorMessage([] { GetCameraModel(18); }),
              HasSubstr("unknown camera model id 18"));
  EXPECT_THAT(InputErrorMessage([] { CameraModelNameToId("PINHOLEX"); }),
              HasSubstr("unknown camera model 'PINHOLEX'"));
  EXPECT_FALSE(ExistsCameraModel(-1));
}

TEST(CameraModels, ParamsFromK) {
  Eigen::Matrix3d K;
  K << 500, 0, 320, 0, 510, 240, 0, 0, 1;
  EXPECT_EQ(CameraModelParamsFromK(1, K), (std::vector<double>{500, 510, 320, 240}));
  EXPECT_EQ(CameraModelParamsFromK(4, K),
            (std::vector<double>{500, 510, 320, 240, 0, 0, 0, 0}));
  EXPECT_THAT(InputErrorMessage([&] { CameraModelParamsFromK(2, K); }),
              HasSubstr("one focal length"));
  EXPECT_EQ(CameraModelParamsFromK(3, K, 0.1), (std::vector<double>{505, 320, 240, 0, 0}));
  K(0, 1) = 2.0;
  EXPECT_THAT(InputErrorMessage([&] { CameraModelParamsFromK(1, K); }), HasSubstr("skew"));
  K(0, 1) = 0.0;
  EXPECT_TRUE(CameraModelK(1, {500, 510, 320, 240}).isApprox(K));
  EXPECT_TRUE(CameraModelK(0, {500, 320, 240}).isApprox(
      (Eigen::Matrix3d() << 500, 0, 320, 0, 500, 240, 0, 0, 1).finished()));
  EXPECT_THAT(InputErrorMessage([] { CameraModelParamsFromPinhole(17, 1, 1, 1, 1); }),
              HasSubstr("no pinhole"));
}

TEST(Database, PairId) {
  EXPECT_EQ(ImagePairToPairId(1, 2), 2147483647LL + 2);
  EXPECT_EQ(ImagePairToPairId(2, 1), 2147483647LL + 2);
  int64_t a, b;
  PairIdToImagePair(ImagePairToPairId(7, 3), &a, &b);
  EXPECT_EQ(a, 3);
  EXPECT_EQ(b, 7);
  PairIdToImagePair(ImagePairToPairId(2147483645, 2147483646), &a, &b);
  EXPECT_EQ(a, 2147483645);
  EXPECT_EQ(b, 2147483646);
  EXPECT_TRUE(SwapImagePair(5, 2));
  EXPECT_FALSE(SwapImagePair(2, 5));
  for (int c = 0; c < kNumTwoViewGeometryConfigs; ++c) {
    EXPECT_EQ(TwoViewGeometryConfigFromName(TwoViewGeometryConfigName(c)), c);
  }
  EXPECT_EQ(TwoViewGeometryConfigName(6), "PLANAR_OR_PANORAMIC");
}

// ---------------------------------------------------------------------------
// Round trip.

void ExpectSameContents(const DatabaseNewContents& a, const DatabaseContents& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t i = 0; i < a.cameras.size(); ++i) {
    EXPECT_EQ(a.cameras[i].camera_id, b.cameras[i].camera_id);
    EXPECT_EQ(a.cameras[i].model_id, b.cameras[i].model_id);
    EXPECT_EQ(a.cameras[i].width, b.cameras[i].width);
    EXPECT_EQ(a.cameras[i].height, b.cameras[i].height);
    EXPECT_EQ(a.cameras[i].params, b.cameras[i].params);
    EXPECT_EQ(a.cameras[i].prior_focal_length, b.cameras[i].prior_focal_length);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    EXPECT_EQ(a.images[i].image_id, b.images[i].image_id);
    EXPECT_EQ(a.images[i].name, b.images[i].name);
    EXPECT_EQ(a.images[i].camera_id, b.images[i].camera_id);
  }
  ASSERT_EQ(a.keypoints.size(), b.keypoints.size());
  for (const auto& [id, kp] : a.keypoints) {
    ASSERT_TRUE(b.keypoints.count(id));
    EXPECT_EQ(kp, b.keypoints.at(id)) << "image " << id;  // exact
  }
  ASSERT_EQ(a.matches.size(), b.matches.size());
  for (size_t i = 0; i < a.matches.size(); ++i) {
    EXPECT_EQ(a.matches[i].pair_id, b.matches[i].pair_id);
    EXPECT_EQ(a.matches[i].image_id1, b.matches[i].image_id1);
    EXPECT_EQ(a.matches[i].image_id2, b.matches[i].image_id2);
    EXPECT_EQ(a.matches[i].matches, b.matches[i].matches);
  }
  ASSERT_EQ(a.two_view_geometries.size(), b.two_view_geometries.size());
  for (size_t i = 0; i < a.two_view_geometries.size(); ++i) {
    const auto& ga = a.two_view_geometries[i];
    const auto& gb = b.two_view_geometries[i];
    EXPECT_EQ(ga.pair_id, gb.pair_id);
    EXPECT_EQ(ga.config, gb.config);
    EXPECT_EQ(ga.inlier_matches, gb.inlier_matches);
    ASSERT_EQ(ga.F.has_value(), gb.F.has_value());
    if (ga.F) {
      EXPECT_EQ(*ga.F, *gb.F);  // exact
    }
    ASSERT_EQ(ga.E.has_value(), gb.E.has_value());
    if (ga.E) {
      EXPECT_EQ(*ga.E, *gb.E);
    }
    EXPECT_EQ(ga.H.has_value(), gb.H.has_value());
  }
}

TEST(Database, SyntheticRoundTripIsExact) {
  TempDir dir;
  const SyntheticScene scene = SmallScene();
  for (const bool all_inliers : {false, true}) {
    SyntheticDatabaseOptions options;
    options.all_matches_are_inliers = all_inliers;
    options.write_descriptors = true;
    options.config = all_inliers ? 2 : 3;  // CALIBRATED writes E too
    SyntheticDatabaseCorrespondence corr;
    const DatabaseNewContents expected = SyntheticSceneToDatabase(scene, options, &corr);
    const std::string path = dir.File(StrCat("scene", all_inliers, ".db"));
    WriteSyntheticDatabase(scene, path, options);
    const DatabaseContents read = ReadDatabase(path);
    EXPECT_EQ(read.schema_version, DatabaseSchemaVersion::kColmap3);
    EXPECT_EQ(read.user_version, 3800);
    ExpectSameContents(expected, read);
    // The writer is deterministic: a second file has the same contents.
    const std::string path2 = dir.File(StrCat("scene", all_inliers, "_again.db"));
    WriteSyntheticDatabase(scene, path2, options);
    EXPECT_EQ(DumpTables(path), DumpTables(path2));

    // Keypoints are the observations; matches join observations of a point;
    // F is satisfied by the true projections.
    ASSERT_EQ(read.keypoints.size(), size_t(scene.num_views()));
    int num_outlier_matches = 0, num_inliers = 0;
    for (const auto& g : read.two_view_geometries) num_inliers += g.inlier_matches.rows();
    for (const auto& m : read.matches) {
      const int vi = m.image_id1 - 1, vj = m.image_id2 - 1;
      for (Eigen::Index r = 0; r < m.matches.rows(); ++r) {
        const auto& oi = scene.observations[corr.keypoint_observation[vi][m.matches(r, 0)]];
        const auto& oj = scene.observations[corr.keypoint_observation[vj][m.matches(r, 1)]];
        EXPECT_EQ(oi.point, oj.point);
        EXPECT_EQ(read.keypoints.at(m.image_id1)(m.matches(r, 0), 0), float(oi.xy.x()));
        if (oi.outlier || oj.outlier) ++num_outlier_matches;
      }
    }
    EXPECT_GT(num_outlier_matches, 0);
    int num_matches = 0;
    for (const auto& m : read.matches) num_matches += m.matches.rows();
    if (all_inliers) {
      EXPECT_EQ(num_inliers, num_matches);
    } else {
      EXPECT_EQ(num_inliers, num_matches - num_outlier_matches);
    }
    for (const auto& g : read.two_view_geometries) {
      ASSERT_TRUE(g.F.has_value());
      const int vi = g.image_id1 - 1, vj = g.image_id2 - 1;
      for (const auto& o : scene.observations) {
        if (o.view != vi) continue;
        for (const auto& p : scene.observations) {
          if (p.view != vj || p.point != o.point) continue;
          const double e = p.xy_true.homogeneous().dot(*g.F * o.xy_true.homogeneous());
          EXPECT_NEAR(e, 0.0, 1e-9);
        }
      }
    }
  }
}

TEST(Database, SyntheticCameraOptions) {
  SyntheticSceneOptions scene_options;
  scene_options.num_views = 3;
  scene_options.num_points = 50;
  scene_options.skew = 2.5;
  scene_options.aspect_ratio = 1.1;
  const SyntheticScene scene = GenerateSyntheticScene(scene_options);
  // PINHOLE: skew dropped.
  DatabaseNewContents c = SyntheticSceneToDatabase(scene);
  EXPECT_EQ(c.cameras[0].params, (std::vector<double>{scene.K(0, 0), scene.K(1, 1),
                                                      scene.K(0, 2), scene.K(1, 2)}));
  // One focal length: the mean.
  SyntheticDatabaseOptions options;
  options.camera_model = "SIMPLE_RADIAL";
  c = SyntheticSceneToDatabase(scene, options);
  EXPECT_EQ(c.cameras[0].model_id, 2);
  EXPECT_EQ(c.cameras[0].params, (std::vector<double>{0.5 * (scene.K(0, 0) + scene.K(1, 1)),
                                                      scene.K(0, 2), scene.K(1, 2), 0.0}));
  // COLMAP's default guess.
  options.camera_from_truth = false;
  c = SyntheticSceneToDatabase(scene, options);
  EXPECT_EQ(c.cameras[0].params, (std::vector<double>{1.2 * 256, 128, 128, 0.0}));
  EXPECT_EQ(c.images[2].name, "image_0002.png");
  EXPECT_EQ(c.images[2].image_id, 3);
  // F holds for the true (skewed) projections.
  for (const auto& g : c.two_view_geometries) {
    ASSERT_TRUE(g.F.has_value());
    for (const auto& o : scene.observations) {
      if (o.view != g.image_id1 - 1) continue;
      for (const auto& p : scene.observations) {
        if (p.view == g.image_id2 - 1 && p.point == o.point) {
          EXPECT_NEAR(p.xy_true.homogeneous().dot(*g.F * o.xy_true.homogeneous()), 0, 1e-9);
        }
      }
    }
  }
}

TEST(Database, DetectsColmap4Schema) {
  // A COLMAP 4.x database has rigs and frames tables; its models 11-17 and
  // config CALIBRATED_RIG (9) are valid there only.
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  EXPECT_EQ(ValidateDatabase(path).schema_version, DatabaseSchemaVersion::kColmap3);
  ExecSql(path,
          StrCat("CREATE TABLE rigs(rig_id INTEGER PRIMARY KEY, ref_sensor_id INTEGER, "
                 "ref_sensor_type INTEGER);"
                 "UPDATE cameras SET model = 12, params = zeroblob(32);"
                 "UPDATE two_view_geometries SET config = 9 WHERE pair_id = ",
                 ImagePairToPairId(1, 2)));
  const DatabaseSummary summary = ValidateDatabase(path);
  EXPECT_EQ(summary.schema_version, DatabaseSchemaVersion::kColmap4);
  EXPECT_EQ(summary.cameras[0].model_id, 12);
  EXPECT_EQ(summary.pairs_per_config.at(9), 1);
  // Writing a 4.x-only model is allowed here.
  EXPECT_NO_THROW(WriteCameraToDatabase(path, 1, 16, {1, 2, 3, 4, 0.5, 1.0}, false));
  EXPECT_EQ(ReadDatabase(path).cameras[0].model_id, 16);
}

TEST(Database, ReadOptionsAndImagesWithoutKeypoints) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  ExecSql(path,
          "INSERT INTO images(image_id, name, camera_id) VALUES(9, 'extra.png', 1);"
          "INSERT INTO keypoints VALUES(8, 0, 6, NULL);"
          "INSERT INTO images(image_id, name, camera_id) VALUES(8, 'empty.png', 1);");
  DatabaseReadOptions options;
  options.read_keypoints = false;
  options.read_matches = false;
  options.read_two_view_geometries = false;
  const DatabaseContents meta = ReadDatabase(path, options);
  EXPECT_EQ(meta.images.size(), 7u);
  EXPECT_TRUE(meta.keypoints.empty());
  EXPECT_TRUE(meta.matches.empty());
  const DatabaseContents all = ReadDatabase(path);
  EXPECT_EQ(all.NumKeypoints(9), 0);
  EXPECT_EQ(all.NumKeypoints(8), 0);
  EXPECT_EQ(all.FindImage(8)->name, "empty.png");
  EXPECT_EQ(all.FindImage(10), nullptr);
  EXPECT_EQ(all.FindCamera(1)->width, 256);
  const DatabaseSummary summary = ValidateDatabase(path);
  EXPECT_EQ(summary.min_keypoints, 0);
  EXPECT_EQ(summary.num_images_with_keypoints, 6);
  EXPECT_EQ(summary.connected_components.size(), 3u);
  // A match into an image without keypoints is out of range.
  ExecSql(path, StrCat("INSERT INTO matches VALUES(", ImagePairToPairId(1, 9),
                       ", 1, 2, X'0000000000000000')"));
  EXPECT_THAT(InputErrorMessage([&] { ReadDatabase(path); }),
              HasSubstr("keypoint index 0 >= the 0 keypoints of image 9"));
}

TEST(Database, WriterUsesColmap38Schema) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  const auto dump = DumpTables(path);
  std::vector<std::string> expected;
  // The file made by COLMAP 3.8 itself, when the binary is installed.
  if (std::system("colmap -h > /dev/null 2>&1") == 0) {
    const std::string colmap_db = dir.File("colmap.db");
    ASSERT_EQ(std::system(StrCat("QT_QPA_PLATFORM=offscreen colmap database_creator "
                                 "--database_path ",
                                 colmap_db, " > /dev/null 2>&1")
                              .c_str()),
              0);
    EXPECT_EQ(dump.at("sqlite_master"), DumpTables(colmap_db).at("sqlite_master"));
    // COLMAP 3.8 reads every table of our file (database_merger copies it
    // into a new database through COLMAP's own reader and writer).
    const std::string merged = dir.File("merged.db");
    ASSERT_EQ(std::system(StrCat("QT_QPA_PLATFORM=offscreen colmap database_merger "
                                 "--database_path1 ",
                                 path, " --database_path2 ", colmap_db,
                                 " --merged_database_path ", merged, " > /dev/null 2>&1")
                              .c_str()),
              0);
    const DatabaseContents ours = ReadDatabase(path);
    const DatabaseContents theirs = ReadDatabase(merged);
    ASSERT_EQ(theirs.images.size(), ours.images.size());
    for (const auto& image : ours.images) {
      const auto it = std::find_if(theirs.images.begin(), theirs.images.end(),
                                   [&](const DatabaseImage& i) { return i.name == image.name; });
      ASSERT_TRUE(it != theirs.images.end()) << image.name;
      EXPECT_EQ(theirs.keypoints.at(it->image_id), ours.keypoints.at(image.image_id));
    }
    EXPECT_EQ(theirs.cameras[0].params, ours.cameras[0].params);
    ASSERT_EQ(theirs.two_view_geometries.size(), ours.two_view_geometries.size());
    ASSERT_EQ(theirs.matches.size(), ours.matches.size());
    for (size_t i = 0; i < ours.two_view_geometries.size(); ++i) {
      EXPECT_EQ(theirs.matches[i].matches, ours.matches[i].matches);
      EXPECT_EQ(theirs.two_view_geometries[i].inlier_matches,
                ours.two_view_geometries[i].inlier_matches);
      EXPECT_EQ(theirs.two_view_geometries[i].config, ours.two_view_geometries[i].config);
      EXPECT_EQ(*theirs.two_view_geometries[i].F, *ours.two_view_geometries[i].F);
    }
  }
  int n = 0;
  for (const auto& sql : Colmap38SchemaStatements()) {
    for (const auto& entry : dump.at("sqlite_master")) n += entry.find(sql) != std::string::npos;
  }
  EXPECT_EQ(n, int(Colmap38SchemaStatements().size()));
  // Never overwrites.
  EXPECT_THAT(InputErrorMessage([&] { WriteSyntheticDatabase(SmallScene(), path); }),
              HasSubstr("the file exists"));
}

TEST(Database, WriterRejectsBadContentsAndLeavesNoFile) {
  TempDir dir;
  DatabaseNewContents contents = SyntheticSceneToDatabase(SmallScene());
  contents.matches[0].matches(0, 1) = 100000;
  const std::string path = dir.File("bad.db");
  EXPECT_THAT(InputErrorMessage([&] { WriteNewDatabase(path, contents); }),
              HasSubstr("keypoint index 100000"));
  EXPECT_FALSE(fs::exists(path));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.File("")), fs::directory_iterator()), 0);
}

TEST(Database, ValidateSummary) {
  TempDir dir;
  const SyntheticScene scene = SmallScene();
  const std::string path = MakeSyntheticDatabase(dir);
  const DatabaseContents read = ReadDatabase(path);
  const DatabaseSummary summary = ValidateDatabase(path);
  EXPECT_EQ(summary.num_images, scene.num_views());
  EXPECT_EQ(summary.cameras.size(), 1u);
  EXPECT_EQ(summary.num_images_per_camera.at(1), scene.num_views());
  EXPECT_EQ(summary.num_keypoints, int64_t(scene.observations.size()));
  std::vector<int64_t> counts;
  for (const auto& [id, kp] : read.keypoints) counts.push_back(kp.rows());
  std::sort(counts.begin(), counts.end());
  EXPECT_EQ(summary.min_keypoints, counts.front());
  EXPECT_EQ(summary.max_keypoints, counts.back());
  EXPECT_EQ(summary.median_keypoints, double(counts[2]));
  EXPECT_EQ(summary.num_matched_pairs, int64_t(read.matches.size()));
  EXPECT_EQ(summary.num_pairs_with_inliers, int64_t(read.two_view_geometries.size()));
  EXPECT_EQ(summary.pairs_per_config.at(3), int64_t(read.two_view_geometries.size()));
  ASSERT_EQ(summary.connected_components.size(), 1u);
  EXPECT_EQ(summary.connected_components[0].size(), size_t(scene.num_views()));
  EXPECT_TRUE(summary.warnings.empty());

  // Components and the many-cameras warning: drop the inliers of every pair
  // touching image 5 and add a second camera.
  ExecSql(path,
          "UPDATE two_view_geometries SET rows = 0, data = NULL WHERE pair_id % 2147483647 = 5;"
          "INSERT INTO cameras VALUES(2, 1, 256, 256, zeroblob(32), 0);"
          "UPDATE images SET camera_id = 2 WHERE image_id = 5;");
  const DatabaseSummary s2 = ValidateDatabase(path);
  ASSERT_EQ(s2.connected_components.size(), 2u);
  EXPECT_EQ(s2.connected_components[0], (std::vector<int64_t>{1, 2, 3, 4}));
  EXPECT_EQ(s2.connected_components[1], (std::vector<int64_t>{5}));
  ASSERT_EQ(s2.warnings.size(), 2u);
  EXPECT_THAT(s2.warnings[0], HasSubstr("2 cameras"));

  // The command prints the same and writes the JSON.
  const RunResult r =
      RunQuarch(StrCat("database_info --database_path ", path, " --output_json ",
                       dir.File("s.json")),
                dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("WARNING: the database has 2 cameras"));
  EXPECT_THAT(r.out, HasSubstr("2 connected component(s), sizes 4 1"));
  const nlohmann::json j = nlohmann::json::parse(ReadBytes(dir.File("s.json")));
  EXPECT_EQ(j["num_images"], 5);
  EXPECT_EQ(j["num_cameras"], 2);
  EXPECT_EQ(j["keypoints"]["total"], s2.num_keypoints);
  EXPECT_EQ(j["connected_component_sizes"], nlohmann::json::array({4, 1}));
  EXPECT_EQ(j["pairs_with_inliers_per_config"]["UNCALIBRATED"], s2.num_pairs_with_inliers);
}

TEST(Database, ReadingCreatesNoFiles) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  const std::string before = ReadBytes(path);
  ReadDatabase(path);
  ValidateDatabase(path);
  EXPECT_EQ(ReadBytes(path), before);
  EXPECT_FALSE(fs::exists(path + "-wal"));
  EXPECT_FALSE(fs::exists(path + "-shm"));
  const RunResult r = RunQuarch(StrCat("database_info --database_path ", path), dir);
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_FALSE(fs::exists(path + "-wal"));
}

// ---------------------------------------------------------------------------
// Bad inputs: each through the library (message) and the command (exit 1,
// one ERROR line with the message), the file byte-identical afterwards.

struct BadCase {
  std::string name;
  std::string sql;  // applied to a copy of the synthetic database
  std::string message;
};

void ExpectRejected(const std::string& path, const std::string& message, const TempDir& dir) {
  const bool existed = fs::exists(path);
  const std::string before = existed ? ReadBytes(path) : "";
  const std::string m1 = InputErrorMessage([&] { ReadDatabase(path); });
  EXPECT_THAT(m1, HasSubstr(message));
  const std::string m2 = InputErrorMessage([&] { ValidateDatabase(path); });
  EXPECT_THAT(m2, HasSubstr(message));
  const RunResult r = RunQuarch(StrCat("database_info --database_path ", path), dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr(message));
  EXPECT_EQ(r.err.rfind("ERROR: ", 0), 0u) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(fs::exists(path), existed);
  if (existed) {
    EXPECT_TRUE(ReadBytes(path) == before) << "the file changed";
  }
  EXPECT_FALSE(fs::exists(path + "-wal"));
}

TEST(Database, RejectsBadRows) {
  TempDir dir;
  const std::string good = MakeSyntheticDatabase(dir, "good.db");
  const int64_t M = kDatabaseMaxNumImages;
  const std::vector<BadCase> cases = {
      {"missing_table", "DROP TABLE two_view_geometries", "missing table 'two_view_geometries'"},
      {"unknown_model", "UPDATE cameras SET model = 99",
       "table 'cameras', row camera_id=1: unknown camera model id 99"},
      {"colmap4_model_in_3", "UPDATE cameras SET model = 12, params = zeroblob(32)",
       "COLMAP 4.x only"},
      {"params_size", "UPDATE cameras SET params = zeroblob(24)",
       "table 'cameras', row camera_id=1: params blob has 24 bytes, expected 8 * 4 = 32"},
      {"params_text", "UPDATE cameras SET params = 'abc'", "column params is TEXT"},
      {"params_nan", StrCat("UPDATE cameras SET params = X'000000000000F87F", std::string(48, '0'), "'"),
       "params[0] (fx) is not finite"},
      {"bad_size", "UPDATE cameras SET width = 0", "bad image size 0 x 256"},
      {"image_camera", "UPDATE images SET camera_id = 7 WHERE image_id = 2",
       "table 'images', row image_id=2: camera_id 7 is not in table 'cameras'"},
      {"image_id_range", "PRAGMA ignore_check_constraints = 1; UPDATE images SET image_id = -4 WHERE image_id = 5",
       "table 'images', row image_id=-4: image_id out of range"},
      {"keypoints_size", "UPDATE keypoints SET rows = rows + 1 WHERE image_id = 2",
       "table 'keypoints', row image_id=2: data blob has"},
      {"keypoints_cols", "UPDATE keypoints SET cols = 3 WHERE image_id = 2",
       "table 'keypoints', row image_id=2: cols = 3, expected 2, 4 or 6"},
      {"keypoints_negative", "UPDATE keypoints SET rows = -1 WHERE image_id = 3",
       "table 'keypoints', row image_id=3: negative size -1 x 2"},
      {"keypoints_overflow",
       "UPDATE keypoints SET rows = 4611686018427387904, cols = 6 WHERE image_id = 3",
       "expected rows * cols * 4 = 4611686018427387904 * 6 * 4 = more than 2^63"},
      {"keypoints_image", "UPDATE keypoints SET image_id = 77 WHERE image_id = 4",
       "table 'keypoints', row image_id=77: image_id 77 is not in table 'images'"},
      {"keypoints_nan",
       "UPDATE keypoints SET rows = 1, data = X'0000C07F00000000' WHERE image_id = 1; "
       "DELETE FROM matches; DELETE FROM two_view_geometries",
       "keypoint 0 has non-finite coordinates"},
      {"matches_size", StrCat("UPDATE matches SET rows = rows + 1 WHERE pair_id = ", M + 2),
       StrCat("table 'matches', row pair_id=", M + 2, " (images 1, 2): data blob has")},
      {"matches_cols", StrCat("UPDATE matches SET cols = 3 WHERE pair_id = ", M + 2),
       "cols = 3, expected 2"},
      {"match_index",
       StrCat("UPDATE matches SET rows = 1, data = X'0000000040420F00' WHERE pair_id = ", M + 3),
       StrCat("table 'matches', row pair_id=", M + 3,
              " (images 1, 3): match 0: keypoint index 1000000 >= the")},
      {"inlier_index",
       StrCat("UPDATE two_view_geometries SET rows = 1, data = X'40420F0000000000' WHERE pair_id = ",
              M + 3),
       StrCat("table 'two_view_geometries', row pair_id=", M + 3,
              " (images 1, 3): match 0: keypoint index 1000000 >= the")},
      {"pair_missing_image",
       StrCat("INSERT INTO matches VALUES(", M * 1 + 99, ", 0, 2, NULL)"),
       StrCat("row pair_id=", M + 99, " (images 1, 99): image_id 99 is not in table 'images'")},
      {"self_pair", StrCat("INSERT INTO matches VALUES(", M * 2 + 2, ", 0, 2, NULL)"),
       "self pair"},
      {"noncanonical_pair", StrCat("INSERT INTO two_view_geometries VALUES(", M * 3 + 1,
                                   ", 0, 2, NULL, 3, NULL, NULL, NULL, NULL, NULL)"),
       "pair_id does not encode (smaller id, larger id)"},
      {"negative_pair", "INSERT INTO matches VALUES(-5, 0, 2, NULL)", "negative pair_id"},
      {"F_size", StrCat("UPDATE two_view_geometries SET F = zeroblob(64) WHERE pair_id = ", M + 2),
       StrCat("table 'two_view_geometries', row pair_id=", M + 2,
              " (images 1, 2): F blob has 64 bytes, expected 72")},
      {"E_size", StrCat("UPDATE two_view_geometries SET E = zeroblob(80) WHERE pair_id = ", M + 2),
       "E blob has 80 bytes, expected 72"},
      {"H_text", StrCat("UPDATE two_view_geometries SET H = 'x' WHERE pair_id = ", M + 2),
       "column H is TEXT, expected BLOB"},
      {"config", StrCat("UPDATE two_view_geometries SET config = 42 WHERE pair_id = ", M + 2),
       "unknown two-view geometry config 42"},
      {"config_rig_in_3", StrCat("UPDATE two_view_geometries SET config = 9 WHERE pair_id = ", M + 2),
       "unknown two-view geometry config 9 (known: 0-8)"},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = dir.File(c.name + ".db");
    fs::copy_file(good, path);
    ExecSql(path, c.sql);
    ExpectRejected(path, c.message, dir);
  }
}

TEST(Database, RejectsDuplicateIds) {
  // A hand-made database without COLMAP's primary keys.
  TempDir dir;
  const std::string path = dir.File("dup.db");
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    sqlite3_close(db);
  }
  ExecSql(path,
          "CREATE TABLE cameras(camera_id INTEGER, model INTEGER, width INTEGER, height INTEGER, "
          "params BLOB, prior_focal_length INTEGER);"
          "CREATE TABLE images(image_id INTEGER, name TEXT, camera_id INTEGER);"
          "CREATE TABLE keypoints(image_id INTEGER, rows INTEGER, cols INTEGER, data BLOB);"
          "CREATE TABLE matches(pair_id INTEGER, rows INTEGER, cols INTEGER, data BLOB);"
          "CREATE TABLE two_view_geometries(pair_id INTEGER, rows INTEGER, cols INTEGER, "
          "data BLOB, config INTEGER, F BLOB, E BLOB, H BLOB);"
          "INSERT INTO cameras VALUES(1, 0, 10, 10, zeroblob(24), 0);"
          "INSERT INTO images VALUES(1, 'a.png', 1);"
          "INSERT INTO images VALUES(2, 'b.png', 1);");
  EXPECT_NO_THROW(ValidateDatabase(path));
  const std::string copy = dir.File("dup_camera.db");
  fs::copy_file(path, copy);
  ExecSql(copy, "INSERT INTO cameras VALUES(1, 0, 10, 10, zeroblob(24), 0)");
  ExpectRejected(copy, "table 'cameras', row camera_id=1: duplicate camera_id", dir);
  const std::string copy2 = dir.File("dup_image.db");
  fs::copy_file(path, copy2);
  ExecSql(copy2, "INSERT INTO images VALUES(2, 'c.png', 1)");
  ExpectRejected(copy2, "table 'images', row image_id=2: duplicate image_id", dir);
  const std::string copy3 = dir.File("dup_name.db");
  fs::copy_file(path, copy3);
  ExecSql(copy3, "INSERT INTO images VALUES(3, 'a.png', 1)");
  ExpectRejected(copy3, "duplicate name 'a.png'", dir);
  const std::string copy4 = dir.File("dup_pair.db");
  fs::copy_file(path, copy4);
  ExecSql(copy4, StrCat("INSERT INTO matches VALUES(", kDatabaseMaxNumImages + 2, ", 0, 2, NULL);",
                        "INSERT INTO matches VALUES(", kDatabaseMaxNumImages + 2, ", 0, 2, NULL);"));
  ExpectRejected(copy4, "duplicate pair_id", dir);
  const std::string copy5 = dir.File("dup_keypoints.db");
  fs::copy_file(path, copy5);
  ExecSql(copy5, "INSERT INTO keypoints VALUES(1, 0, 2, NULL); INSERT INTO keypoints VALUES(1, 0, 2, NULL)");
  ExpectRejected(copy5, "table 'keypoints', row image_id=1: duplicate image_id", dir);
}

TEST(Database, RejectsBadFiles) {
  TempDir dir;
  const std::string good = MakeSyntheticDatabase(dir, "good.db");
  const std::string bytes = ReadBytes(good);
  ASSERT_GT(bytes.size(), 8192u);

  // Missing: an error, and no file is created.
  ExpectRejected(dir.File("missing.db"), "database not found", dir);
  EXPECT_FALSE(fs::exists(dir.File("missing.db")));
  // A directory.
  fs::create_directories(dir.File("adir.db"));
  ExpectRejected(dir.File("adir.db"), "not a regular file", dir);
  // Empty.
  WriteBytes(dir.File("empty.db"), "");
  ExpectRejected(dir.File("empty.db"), "database file is empty", dir);
  // Not SQLite.
  WriteBytes(dir.File("text.db"), std::string(5000, 'x'));
  ExpectRejected(dir.File("text.db"), "not an SQLite database", dir);
  // Truncated: inside the header, and half the pages.
  WriteBytes(dir.File("trunc_header.db"), bytes.substr(0, 60));
  ExpectRejected(dir.File("trunc_header.db"), "truncated SQLite database (60 bytes", dir);
  WriteBytes(dir.File("trunc_half.db"), bytes.substr(0, (bytes.size() / 2 / 4096) * 4096));
  ExpectRejected(dir.File("trunc_half.db"), "truncated SQLite database (the header says", dir);
  WriteBytes(dir.File("trunc_odd.db"), bytes.substr(0, bytes.size() - 100));
  ExpectRejected(dir.File("trunc_odd.db"), "truncated", dir);
  // Corrupt pages: garbage over everything after the first two pages.
  std::string corrupt = bytes;
  for (size_t i = 8192; i < corrupt.size(); ++i) corrupt[i] = static_cast<char>((i * 131) & 0xff);
  WriteBytes(dir.File("corrupt.db"), corrupt);
  ExpectRejected(dir.File("corrupt.db"), "corrupt", dir);
}

TEST(Database, ReadsFourColumnAndSixColumnKeypoints) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  const DatabaseContents before = ReadDatabase(path);
  // Widen image 1's keypoints to 6 columns and image 2's to 4 (x, y kept).
  for (const auto& [image_id, cols] : std::vector<std::pair<int, int>>{{1, 6}, {2, 4}}) {
    const DatabaseKeypoints& kp = before.keypoints.at(image_id);
    std::string hex;
    char buf[9];
    for (Eigen::Index r = 0; r < kp.rows(); ++r) {
      float row[6] = {kp(r, 0), kp(r, 1), 1.5f, -2.f, 3.f, 4.f};
      const unsigned char* p = reinterpret_cast<const unsigned char*>(row);
      for (int b = 0; b < 4 * cols; ++b) {
        std::snprintf(buf, sizeof(buf), "%02X", p[b]);
        hex += buf;
      }
    }
    ExecSql(path, StrCat("UPDATE keypoints SET cols = ", cols, ", data = X'", hex,
                         "' WHERE image_id = ", image_id));
  }
  const DatabaseContents after = ReadDatabase(path);
  for (const auto& [id, kp] : before.keypoints) EXPECT_EQ(kp, after.keypoints.at(id));
}

// ---------------------------------------------------------------------------
// Writing intrinsics back.

TEST(DatabaseWriteCamera, WritesOnlyTheCameraWithBackup) {
  TempDir dir;
  SyntheticDatabaseOptions options;
  options.write_descriptors = true;
  const std::string path = MakeSyntheticDatabase(dir, "scene.db", options);
  const std::string original = ReadBytes(path);
  const auto tables_before = DumpTables(path);

  const std::vector<double> params = {301.25, 299.5, 127.0, 129.0};
  const DatabaseWriteCameraResult result =
      WriteCameraToDatabase(path, 1, CameraModelNameToId("PINHOLE"), params, true);
  EXPECT_EQ(result.backup_path, path + ".bak");
  EXPECT_TRUE(ReadBytes(path + ".bak") == original);
  EXPECT_FALSE(fs::exists(path + "-wal"));
  EXPECT_EQ(result.old_camera.params,
            ReadDatabase(path + ".bak").cameras[0].params);

  const DatabaseContents read = ReadDatabase(path);
  ASSERT_EQ(read.cameras.size(), 1u);
  EXPECT_EQ(read.cameras[0].model_id, 1);
  EXPECT_EQ(read.cameras[0].params, params);
  EXPECT_TRUE(read.cameras[0].prior_focal_length);
  EXPECT_EQ(read.cameras[0].width, 256);

  // Every other table (and the schema) is unchanged; in cameras only model,
  // params, prior_focal_length.
  auto tables_after = DumpTables(path);
  ASSERT_EQ(tables_after.size(), tables_before.size());
  for (const auto& [table, rows] : tables_before) {
    if (table == "cameras") continue;
    EXPECT_TRUE(tables_after.at(table) == rows) << table;
  }
  // Write the original camera back: the cameras table is as before too.
  const DatabaseCamera& old = result.old_camera;
  const DatabaseWriteCameraResult again =
      WriteCameraToDatabase(path, 1, old.model_id, old.params, old.prior_focal_length);
  EXPECT_TRUE(DumpTables(path) == tables_before);
  // .bak exists and differs from the database: .bak.1, .bak untouched.
  EXPECT_EQ(again.backup_path, path + ".bak.1");
  EXPECT_TRUE(ReadBytes(path + ".bak") == original);
  EXPECT_EQ(ReadDatabase(path + ".bak.1").cameras[0].params, params);

  // No backup when told so.
  const std::string path2 = MakeSyntheticDatabase(dir, "nobackup.db");
  DatabaseWriteCameraOptions no_backup;
  no_backup.backup = false;
  EXPECT_TRUE(WriteCameraToDatabase(path2, 1, 0, {300, 128, 128}, false, no_backup)
                  .backup_path.empty());
  EXPECT_FALSE(fs::exists(path2 + ".bak"));
  EXPECT_EQ(ReadDatabase(path2).cameras[0].params, (std::vector<double>{300, 128, 128}));
}

TEST(DatabaseWriteCamera, RejectsBeforeWriting) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  const std::string original = ReadBytes(path);
  auto expect_unchanged = [&](const std::string& message, const std::function<void()>& f) {
    SCOPED_TRACE(message);
    const bool had_wal = fs::exists(path + "-wal");
    EXPECT_THAT(InputErrorMessage(f), HasSubstr(message));
    EXPECT_TRUE(ReadBytes(path) == original);
    EXPECT_FALSE(fs::exists(path + ".bak"));
    EXPECT_EQ(fs::exists(path + "-wal"), had_wal);
  };
  expect_unchanged("camera_id 5 is not in table 'cameras'",
                   [&] { WriteCameraToDatabase(path, 5, 1, {1, 1, 1, 1}, false); });
  expect_unchanged("has 4 params (fx, fy, cx, cy), got 3",
                   [&] { WriteCameraToDatabase(path, 1, 1, {1, 1, 1}, false); });
  expect_unchanged("is not finite",
                   [&] { WriteCameraToDatabase(path, 1, 1, {1, NAN, 1, 1}, false); });
  expect_unchanged("COLMAP 4.x only", [&] {
    WriteCameraToDatabase(path, 1, CameraModelNameToId("SIMPLE_DIVISION"), {1, 1, 1, 0}, false);
  });
  expect_unchanged("unknown camera model id 40",
                   [&] { WriteCameraToDatabase(path, 1, 40, {1}, false); });
  expect_unchanged("database not found",
                   [&] { WriteCameraToDatabase(dir.File("none.db"), 1, 1, {1, 1, 1, 1}, false); });
  EXPECT_FALSE(fs::exists(dir.File("none.db")));

  // An invalid row anywhere: nothing is written.
  const std::string bad = dir.File("bad.db");
  fs::copy_file(path, bad);
  ExecSql(bad, "UPDATE keypoints SET rows = rows + 1 WHERE image_id = 4");
  const std::string bad_bytes = ReadBytes(bad);
  EXPECT_THAT(InputErrorMessage([&] { WriteCameraToDatabase(bad, 1, 1, {1, 1, 1, 1}, false); }),
              HasSubstr("table 'keypoints', row image_id=4"));
  EXPECT_TRUE(ReadBytes(bad) == bad_bytes);
  EXPECT_FALSE(fs::exists(bad + ".bak"));

  // Uncheckpointed WAL content beside the database: refused.
  WriteBytes(path + "-wal", "not empty");
  expect_unchanged("-wal holds uncheckpointed changes",
                   [&] { WriteCameraToDatabase(path, 1, 1, {1, 1, 1, 1}, false); });
  fs::remove(path + "-wal");
}

TEST(DatabaseWriteCamera, RollsBackOnFailure) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  // Inject a failure inside the transaction: a trigger that aborts the
  // update of the camera after SQLite has started writing it.
  ExecSql(path,
          "CREATE TRIGGER fail_camera_update AFTER UPDATE ON cameras "
          "BEGIN SELECT RAISE(ABORT, 'injected failure'); END;");
  const std::string original = ReadBytes(path);
  const auto tables = DumpTables(path);
  EXPECT_THAT(InputErrorMessage([&] { WriteCameraToDatabase(path, 1, 1, {1, 2, 3, 4}, false); }),
              HasSubstr("injected failure"));
  EXPECT_TRUE(ReadBytes(path) == original);
  EXPECT_TRUE(DumpTables(path) == tables);
  EXPECT_FALSE(fs::exists(path + ".bak"));  // the backup made by the call is removed
  EXPECT_FALSE(fs::exists(path + "-wal"));
}

// Several cameras (the identical cameras of COLMAP's camera per image): one
// backup, every row set, and all or nothing.
TEST(DatabaseWriteCamera, SeveralCamerasInOneTransaction) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  ExecSql(path,
          "INSERT INTO cameras (model, width, height, params, prior_focal_length) "
          "SELECT model, width, height, params, prior_focal_length FROM cameras "
          "WHERE camera_id = 1; UPDATE images SET camera_id = 2 WHERE image_id = 2");
  const std::string original = ReadBytes(path);
  const auto tables = DumpTables(path);
  // A missing id, or a failure on the second row: nothing written.
  EXPECT_THAT(
      InputErrorMessage([&] { WriteCamerasToDatabase(path, {1, 9}, 1, {1, 2, 3, 4}, false); }),
      HasSubstr("camera_id 9 is not in table 'cameras'"));
  EXPECT_TRUE(ReadBytes(path) == original);
  const std::string failing = dir.File("failing.db");
  fs::copy_file(path, failing);
  ExecSql(failing,
          "CREATE TRIGGER fail_second AFTER UPDATE ON cameras WHEN NEW.camera_id = 2 "
          "BEGIN SELECT RAISE(ABORT, 'injected failure'); END;");
  const auto failing_tables = DumpTables(failing);
  EXPECT_THAT(
      InputErrorMessage([&] { WriteCamerasToDatabase(failing, {1, 2}, 1, {1, 2, 3, 4}, false); }),
      HasSubstr("injected failure"));
  EXPECT_TRUE(DumpTables(failing) == failing_tables);
  EXPECT_FALSE(fs::exists(failing + ".bak"));
  // Both rows set, one backup.
  const std::vector<double> params = {301.25, 299.5, 127.0, 129.0};
  const DatabaseWriteCameraResult r =
      WriteCamerasToDatabase(path, {1, 2}, CameraModelNameToId("PINHOLE"), params, true);
  EXPECT_EQ(r.backup_path, path + ".bak");
  EXPECT_TRUE(ReadBytes(path + ".bak") == original);
  EXPECT_FALSE(fs::exists(path + ".bak.1"));
  ASSERT_EQ(r.new_cameras.size(), 2u);
  const DatabaseContents read = ReadDatabase(path);
  ASSERT_EQ(read.cameras.size(), 2u);
  for (const DatabaseCamera& c : read.cameras) {
    EXPECT_EQ(c.params, params) << c.camera_id;
    EXPECT_TRUE(c.prior_focal_length);
  }
  auto after = DumpTables(path);
  for (const auto& [table, rows] : tables) {
    if (table != "cameras") {
      EXPECT_TRUE(after.at(table) == rows) << table;
    }
  }
}

TEST(DatabaseWriteCamera, Command) {
  TempDir dir;
  const std::string path = MakeSyntheticDatabase(dir);
  const std::string original = ReadBytes(path);
  RunResult r = RunQuarch(StrCat("database_write_camera --database_path ", path,
                                 " --camera_id 1 --camera_model SIMPLE_RADIAL --params "
                                 "310.5,128,127.25,0.01"),
                          dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("Backup: " + path + ".bak"));
  EXPECT_TRUE(ReadBytes(path + ".bak") == original);
  const DatabaseContents read = ReadDatabase(path);
  EXPECT_EQ(read.cameras[0].model_id, 2);
  EXPECT_EQ(read.cameras[0].params, (std::vector<double>{310.5, 128, 127.25, 0.01}));

  const std::string after = ReadBytes(path);
  r = RunQuarch(StrCat("database_write_camera --database_path ", path,
                       " --camera_model PINHOLE --params 1,2,x,4"),
                dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("ERROR: --params: 'x' is not a number"));
  r = RunQuarch(StrCat("database_write_camera --database_path ", path,
                       " --camera_model NOPE --params 1,2,3,4"),
                dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("unknown camera model 'NOPE'"));
  EXPECT_TRUE(ReadBytes(path) == after);
}

}  // namespace
}  // namespace quarch

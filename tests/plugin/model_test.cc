// plugin/model: COLMAP sparse model round trips (values compared bit for bit),
// truncated / garbage / missing / inconsistent files, atomic writing, and the
// model_converter command.
//
// Text precision: COLMAP (and quarch) print doubles with precision 17 (%.17g),
// which identifies every finite double uniquely, and parse with strtold; so a
// text round trip is exact (bit for bit) for every double, which the tests
// check on random doubles across the whole exponent range, subnormals and -0.
#include "plugin/model.h"
#include "tests/plugin/command_test_util.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "calib/util/check.h"
#include "plugin/camera_models.h"
#include "plugin/exe/model_converter.h"
#include "tests/synthetic/synthetic_model.h"

namespace quarch {
namespace {

namespace fs = std::filesystem;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

::testing::AssertionResult ModelsEqual(const SparseModel& a, const SparseModel& b) {
  auto fail = [](const auto&... args) { return ::testing::AssertionFailure() << StrCat(args...); };
  if (a.cameras.size() != b.cameras.size()) return fail("camera count");
  for (const auto& [id, ca] : a.cameras) {
    const auto it = b.cameras.find(id);
    if (it == b.cameras.end()) return fail("missing camera ", id);
    const ModelCamera& cb = it->second;
    if (ca.camera_id != cb.camera_id || ca.model_id != cb.model_id || ca.width != cb.width ||
        ca.height != cb.height || ca.params.size() != cb.params.size()) {
      return fail("camera ", id, " differs");
    }
    for (size_t k = 0; k < ca.params.size(); ++k) {
      if (!SameBits(ca.params[k], cb.params[k])) {
        return fail("camera ", id, " param ", k, ": ", ca.params[k], " vs ", cb.params[k]);
      }
    }
  }
  if (a.images.size() != b.images.size()) return fail("image count");
  for (const auto& [id, ia] : a.images) {
    const auto it = b.images.find(id);
    if (it == b.images.end()) return fail("missing image ", id);
    const ModelImage& ib = it->second;
    if (ia.image_id != ib.image_id || ia.camera_id != ib.camera_id || ia.name != ib.name ||
        ia.points2D.size() != ib.points2D.size()) {
      return fail("image ", id, " differs");
    }
    for (int k = 0; k < 4; ++k) {
      if (!SameBits(ia.qvec(k), ib.qvec(k))) return fail("image ", id, " qvec ", k);
    }
    for (int k = 0; k < 3; ++k) {
      if (!SameBits(ia.tvec(k), ib.tvec(k))) return fail("image ", id, " tvec ", k);
    }
    for (size_t j = 0; j < ia.points2D.size(); ++j) {
      if (!SameBits(ia.points2D[j].xy.x(), ib.points2D[j].xy.x()) ||
          !SameBits(ia.points2D[j].xy.y(), ib.points2D[j].xy.y()) ||
          ia.points2D[j].point3D_id != ib.points2D[j].point3D_id) {
        return fail("image ", id, " point2D ", j);
      }
    }
  }
  if (a.points3D.size() != b.points3D.size()) return fail("point count");
  for (const auto& [id, pa] : a.points3D) {
    const auto it = b.points3D.find(id);
    if (it == b.points3D.end()) return fail("missing point3D ", id);
    const ModelPoint3D& pb = it->second;
    for (int k = 0; k < 3; ++k) {
      if (!SameBits(pa.xyz(k), pb.xyz(k))) return fail("point3D ", id, " xyz ", k);
    }
    if (pa.rgb != pb.rgb || !SameBits(pa.error, pb.error) || pa.track.size() != pb.track.size()) {
      return fail("point3D ", id, " differs");
    }
    for (size_t j = 0; j < pa.track.size(); ++j) {
      if (pa.track[j].image_id != pb.track[j].image_id ||
          pa.track[j].point2D_idx != pb.track[j].point2D_idx) {
        return fail("point3D ", id, " track element ", j);
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// A random double with a random exponent over the whole range, or a special value.
double RandomDouble(std::mt19937_64* rng) {
  std::uniform_int_distribution<int> kind(0, 19);
  switch (kind(*rng)) {
    case 0: return -0.0;
    case 1: return std::numeric_limits<double>::denorm_min() * (1 + (*rng)() % 1000);
    case 2: return std::numeric_limits<double>::max() / (1 + (*rng)() % 7);
    case 3: return 0.1;
    default: break;
  }
  const double mantissa = std::uniform_real_distribution<double>(-1, 1)(*rng);
  const int exponent = std::uniform_int_distribution<int>(-300, 300)(*rng);
  return std::ldexp(mantissa, exponent);
}

// The synthetic scene (noise, missing data, outliers, points2D without a
// point3D) plus cameras of other models with random params, an image
// without points2D, points with an empty track and unknown error.
SparseModel MakeModel(uint64_t seed = 3) {
  SyntheticSceneOptions options;
  options.num_views = 6;
  options.num_points = 80;
  options.pixel_noise = 0.7;
  options.missing_fraction = 0.3;
  options.outlier_fraction = 0.05;
  options.seed = seed;
  SparseModel model = SyntheticSceneToModel(GenerateSyntheticScene(options));
  std::mt19937_64 rng(seed);
  uint32_t camera_id = 2;
  for (const int model_id : {0, 2, 4, 6, 10}) {
    ModelCamera camera;
    camera.camera_id = camera_id++;
    camera.model_id = model_id;
    camera.width = 640 + camera.camera_id;
    camera.height = 480;
    for (int k = 0; k < CameraModelNumParams(model_id); ++k) {
      camera.params.push_back(RandomDouble(&rng));
    }
    model.cameras.emplace(camera.camera_id, camera);
  }
  ModelImage empty;
  empty.image_id = 100;
  empty.camera_id = 3;
  empty.qvec = NormalizeQuaternion(Eigen::Vector4d(0.5, -0.5, 0.5, 0.5));
  empty.tvec = Eigen::Vector3d(RandomDouble(&rng), RandomDouble(&rng), -0.0);
  empty.name = "dir/sub dir/empty image.jpg";
  model.images.emplace(empty.image_id, empty);
  // Random-precision coordinates on some points2D without a point3D.
  ModelImage& first = model.images.begin()->second;
  for (auto& p : first.points2D) {
    if (!p.HasPoint3D()) p.xy = Eigen::Vector2d(RandomDouble(&rng), RandomDouble(&rng));
  }
  for (uint64_t id = 1000; id < 1003; ++id) {
    ModelPoint3D point;
    point.point3D_id = id;
    point.xyz = Eigen::Vector3d(RandomDouble(&rng), RandomDouble(&rng), RandomDouble(&rng));
    point.rgb = {255, 0, static_cast<uint8_t>(id)};
    point.error = id == 1000 ? -1.0 : RandomDouble(&rng);
    model.points3D.emplace(id, point);
  }
  model.Validate("MakeModel");
  return model;
}

class ModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           StrCat("quarch_model_test_",
                  ::testing::UnitTest::GetInstance()->current_test_info()->name(), "_",
                  ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static std::string Slurp(const fs::path& path) {
    std::ifstream f(path, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
  }
  static void Spit(const fs::path& path, const std::string& data) {
    // Remove first: truncating in place makes ext4 flush on close (auto_da_alloc).
    fs::remove(path);
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << data;
  }
  // Entries of dir_ whose name contains "quarch-tmp" (left-over temporaries).
  std::vector<std::string> Leftovers(const fs::path& dir) const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().filename().string().find("quarch-tmp") != std::string::npos) {
        names.push_back(e.path().string());
      }
    }
    return names;
  }

  fs::path dir_;
};

TEST_F(ModelTest, SyntheticModelIsConsistent) {
  SyntheticSceneOptions options;
  options.num_views = 4;
  options.num_points = 30;
  options.missing_fraction = 0.4;
  options.seed = 1;
  const SyntheticScene scene = GenerateSyntheticScene(options);
  const SparseModel model = SyntheticSceneToModel(scene);
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_EQ(model.cameras.at(1).model_id, static_cast<int>(CameraModelId::kPinhole));
  EXPECT_EQ(model.images.size(), 4u);
  size_t num_points2D = 0;
  for (const auto& [id, image] : model.images) {
    num_points2D += image.points2D.size();
    EXPECT_EQ(NormalizeQuaternion(image.qvec), image.qvec);  // a fixed point
    EXPECT_LT((QuaternionToRotationMatrix(image.qvec) - scene.R[id - 1]).norm(), 1e-12);
  }
  EXPECT_EQ(num_points2D, scene.observations.size());
  for (const auto& [id, point] : model.points3D) {
    EXPECT_GE(point.track.size(), 2u);
    EXPECT_LT(point.error, 1e-9);  // no noise
  }
  // Every kept observation is in a track.
  size_t track_elements = 0;
  for (const auto& [id, point] : model.points3D) track_elements += point.track.size();
  EXPECT_EQ(track_elements, model.NumObservations());
}

TEST_F(ModelTest, Statistics) {
  const SparseModel model = MakeModel();
  size_t obs = 0, reg = 0;
  double err = 0;
  int n_err = 0;
  for (const auto& [id, point] : model.points3D) {
    obs += point.track.size();
    if (point.error != -1.0) {
      err += point.error;
      ++n_err;
    }
  }
  for (const auto& [id, image] : model.images) reg += image.NumPoints3D();
  EXPECT_EQ(model.NumObservations(), obs);
  EXPECT_EQ(reg, obs);
  EXPECT_EQ(model.MeanTrackLength(), obs / static_cast<double>(model.points3D.size()));
  EXPECT_EQ(model.MeanObservationsPerImage(), obs / static_cast<double>(model.images.size()));
  EXPECT_EQ(model.MeanReprojectionError(), err / n_err);
  EXPECT_EQ(SparseModel().MeanTrackLength(), 0.0);
  EXPECT_EQ(SparseModel().MeanReprojectionError(), 0.0);
}

TEST_F(ModelTest, BinaryRoundTripIsExact) {
  const SparseModel model = MakeModel();
  WriteSparseModel(model, (dir_ / "m").string(), ModelFormat::kBinary);
  const SparseModel read = ReadSparseModel((dir_ / "m").string());
  EXPECT_TRUE(ModelsEqual(model, read));
  WriteSparseModel(read, (dir_ / "m2").string(), ModelFormat::kBinary);
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(Slurp(dir_ / "m" / f), Slurp(dir_ / "m2" / f)) << f;
  }
  EXPECT_EQ(Slurp(dir_ / "m" / "cameras.bin"), CamerasBinary(model));
}

TEST_F(ModelTest, TextRoundTripIsExact) {
  const SparseModel model = MakeModel();
  WriteSparseModel(model, (dir_ / "m").string(), ModelFormat::kText);
  EXPECT_FALSE(ExistsSparseModel((dir_ / "m").string(), ModelFormat::kBinary));
  const SparseModel read = ReadSparseModel((dir_ / "m").string());
  EXPECT_TRUE(ModelsEqual(model, read));
  WriteSparseModel(read, (dir_ / "m2").string(), ModelFormat::kText);
  for (const char* f : {"cameras.txt", "images.txt", "points3D.txt"}) {
    EXPECT_EQ(Slurp(dir_ / "m" / f), Slurp(dir_ / "m2" / f)) << f;
  }
}

TEST_F(ModelTest, BinaryTextBinaryIsExact) {
  const SparseModel model = MakeModel(9);
  WriteSparseModel(model, (dir_ / "b").string(), ModelFormat::kBinary);
  WriteSparseModel(ReadSparseModel((dir_ / "b").string()), (dir_ / "t").string(),
                   ModelFormat::kText);
  WriteSparseModel(ReadSparseModel((dir_ / "t").string()), (dir_ / "b2").string(),
                   ModelFormat::kBinary);
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(Slurp(dir_ / "b" / f), Slurp(dir_ / "b2" / f)) << f;
  }
}

TEST_F(ModelTest, TextFormatIsColmaps) {
  SparseModel model;
  model.cameras[1] = {1, 1, 100, 80, {50, 51.5, 49.25, 40}};
  ModelImage image;
  image.image_id = 2;
  image.camera_id = 1;
  image.name = "a.png";
  image.points2D = {{Eigen::Vector2d(0.1, 2), 7}, {Eigen::Vector2d(3, 4), kInvalidPoint3DId}};
  model.images[2] = image;
  ModelImage bare = image;
  bare.image_id = 3;
  bare.name = "b.png";
  bare.points2D.clear();
  model.images[3] = bare;
  ModelPoint3D point;
  point.point3D_id = 7;
  point.xyz = Eigen::Vector3d(1, -2, 0.5);
  point.rgb = {1, 2, 3};
  point.error = 0.25;
  point.track = {{2, 0}};
  model.points3D[7] = point;
  ModelPoint3D lonely = point;
  lonely.point3D_id = 8;
  lonely.track.clear();
  lonely.error = -1;
  model.points3D[8] = lonely;
  EXPECT_EQ(CamerasText(model),
            "# Camera list with one line of data per camera:\n"
            "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
            "# Number of cameras: 1\n"
            "1 PINHOLE 100 80 50 51.5 49.25 40\n");
  EXPECT_EQ(ImagesText(model),
            "# Image list with two lines of data per image:\n"
            "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
            "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
            "# Number of images: 2, mean observations per image: 0.5\n"
            "2 1 0 0 0 0 0 0 1 a.png\n"
            "0.10000000000000001 2 7 3 4 -1\n"
            "3 1 0 0 0 0 0 0 1 b.png\n"
            "\n");
  EXPECT_EQ(Points3DText(model),
            "# 3D point list with one line of data per point:\n"
            "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
            "# Number of points: 2, mean track length: 0.5\n"
            "7 1 -2 0.5 1 2 3 0.25 2 0\n"
            "8 1 -2 0.5 1 2 3 -1 \n");
  // Binary sizes: 8 + (4 + 4 + 8 + 8 + 4 * 8).
  EXPECT_EQ(CamerasBinary(model).size(), 8u + 24 + 32);
  EXPECT_EQ(ImagesBinary(model).size(), 8u + 2 * (4 + 56 + 4 + 6 + 8) + 2 * 24);
  EXPECT_EQ(Points3DBinary(model).size(), 8u + 2 * (8 + 24 + 3 + 8 + 8) + 8);
}

TEST_F(ModelTest, QuaternionIsNormalisedLikeColmap) {
  SparseModel model = MakeModel();
  ModelImage& image = model.images.begin()->second;
  image.qvec = Eigen::Vector4d(2, 0, 0, 0);
  const std::string bin = ImagesBinary(model);
  double qw;
  std::memcpy(&qw, bin.data() + 8 + 4, sizeof(double));
  EXPECT_EQ(qw, 1.0);
  image.qvec = Eigen::Vector4d(0, 0, 0, 0);
  EXPECT_EQ(NormalizeQuaternion(image.qvec), Eigen::Vector4d(1, 0, 0, 0));
}

TEST_F(ModelTest, TextReaderAcceptsBlanksAndCrlf) {
  SparseModel out;
  ParseCamerasText("# c\r\n\r\n  3\tSIMPLE_PINHOLE  10 20   1.5 2 3  \r\n", "c.txt", &out);
  ASSERT_EQ(out.cameras.size(), 1u);
  EXPECT_EQ(out.cameras.at(3).params, std::vector<double>({1.5, 2, 3}));
  ParseImagesText("1 1 0 0 0 0 0 0 3 name with  spaces.png \r\n1 2 -1  3 4 7\r\n", "i.txt",
                  &out);
  ASSERT_EQ(out.images.size(), 1u);
  EXPECT_EQ(out.images.at(1).name, "name with  spaces.png");
  ASSERT_EQ(out.images.at(1).points2D.size(), 2u);
  EXPECT_FALSE(out.images.at(1).points2D[0].HasPoint3D());
  EXPECT_EQ(out.images.at(1).points2D[1].point3D_id, 7u);
}

// Every file cut at many points: an InputError naming the file, no crash, no hang.
TEST_F(ModelTest, TruncatedFilesAreErrors) {
  const SparseModel model = MakeModel();
  for (const ModelFormat format : {ModelFormat::kBinary, ModelFormat::kText}) {
    const fs::path good = dir_ / StrCat("good", ModelFormatName(format));
    WriteSparseModel(model, good.string(), format);
    const std::string ext = format == ModelFormat::kBinary ? ".bin" : ".txt";
    for (const std::string stem : {"cameras", "images", "points3D"}) {
      const std::string data = Slurp(good / (stem + ext));
      const fs::path bad = dir_ / "bad";
      fs::remove_all(bad);
      fs::copy(good, bad);
      // Every cut in small files, about 400 spread cuts (plus the ends) in big ones.
      const size_t step = std::max<size_t>(1, data.size() / 400);
      int cuts = 0;
      for (size_t cut = 0; cut < data.size(); cut += (cut < 64 || data.size() - cut < 64) ? 1 : step) {
        if (format == ModelFormat::kText && cut == 0) continue;  // an empty text file is valid
        Spit(bad / (stem + ext), data.substr(0, cut));
        ++cuts;
        try {
          ReadSparseModel(bad.string(), format);
          ADD_FAILURE() << stem << ext << " cut at " << cut << " of " << data.size()
                        << " was accepted";
        } catch (const InputError& e) {
          // The file is named, or (a file cut at a record boundary before a
          // header count) the model directory, whose validation fails.
          const std::string m = e.what();
          EXPECT_TRUE(m.find(stem + ext) != std::string::npos ||
                      m.find(StrCat("bad (", ModelFormatName(format), " model)")) !=
                          std::string::npos)
              << m;
        }
      }
      EXPECT_GT(cuts, 100);
    }
  }
}

TEST_F(ModelTest, TruncationMessagesSayWhat) {
  const SparseModel model = MakeModel();
  const std::string images = ImagesBinary(model);
  SparseModel out;
  try {
    ParseImagesBinary(images.substr(0, 100), "x/images.bin", &out);
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("x/images.bin: corrupt or truncated file"), std::string::npos) << m;
    EXPECT_NE(m.find("the number of images = 7"), std::string::npos) << m;
  }
  try {
    ParseImagesBinary(images.substr(0, images.size() - 5), "x/images.bin", &out);
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("x/images.bin: truncated file: end of file while reading image 7 of 7 "
                     "(id 100), the number of points2D"),
              std::string::npos)
        << m;
  }
  // A count that the file cannot hold: rejected before allocating.
  std::string huge = CamerasBinary(model);
  const uint64_t n = uint64_t{1} << 60;
  std::memcpy(huge.data(), &n, sizeof(n));
  try {
    ParseCamerasBinary(huge, "cameras.bin", &out);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot fit"), std::string::npos) << e.what();
  }
  std::string points = Points3DBinary(model);
  const uint64_t big_track = uint64_t{1} << 62;
  // The first point's track length is at 8 + 8 + 24 + 3 + 8.
  std::memcpy(points.data() + 8 + 8 + 24 + 3 + 8, &big_track, sizeof(big_track));
  EXPECT_THROW(ParsePoints3DBinary(points, "points3D.bin", &out), InputError);
  // Trailing bytes.
  EXPECT_THROW(ParseCamerasBinary(CamerasBinary(model) + "x", "cameras.bin", &out), InputError);
  // Text: the header count must agree with the records.
  std::string text = CamerasText(model);
  text = text.substr(0, text.rfind('\n', text.size() - 2) + 1);  // drop the last line
  try {
    ParseCamerasText(text, "cameras.txt", &out);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("the header says 6 cameras"), std::string::npos)
        << e.what();
  }
}

TEST_F(ModelTest, GarbageFilesAreErrors) {
  const SparseModel model = MakeModel();
  std::mt19937_64 rng(17);
  SparseModel out;
  int accepted = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string garbage(rng() % 512, '\0');
    for (char& c : garbage) c = static_cast<char>(rng());
    EXPECT_THROW(ParseImagesBinary(garbage + std::string(64, '\xff'), "images.bin", &out),
                 InputError);
    EXPECT_THROW(ParsePoints3DText("1 " + garbage + "\n", "points3D.txt", &out), InputError);
    // Flipped bytes in a valid file: either still a valid file or an InputError.
    for (const bool binary : {true, false}) {
      std::string data = binary ? Points3DBinary(model) : ImagesText(model);
      for (int k = 0; k < 3; ++k) data[rng() % data.size()] ^= static_cast<char>(1 + rng() % 255);
      try {
        if (binary) {
          ParsePoints3DBinary(data, "points3D.bin", &out);
        } else {
          ParseImagesText(data, "images.txt", &out);
        }
        ++accepted;
      } catch (const InputError&) {
      }
    }
  }
  EXPECT_LT(accepted, 600);
  // Specific bad values.
  EXPECT_THROW(ParseCamerasText("1 NO_SUCH_MODEL 1 1 1 1 1\n", "c.txt", &out), InputError);
  EXPECT_THROW(ParseCamerasText("1 PINHOLE 1 1 1 1 1\n", "c.txt", &out), InputError);
  EXPECT_THROW(ParseCamerasText("1 PINHOLE 1 1 1 1 1 x\n", "c.txt", &out), InputError);
  EXPECT_THROW(ParseCamerasText("-1 PINHOLE 1 1 1 1 1 1\n", "c.txt", &out), InputError);
  EXPECT_THROW(ParseCamerasText("4294967296 PINHOLE 1 1 1 1 1 1\n", "c.txt", &out), InputError);
  EXPECT_THROW(ParseCamerasText("1 PINHOLE 1 1 1 1 1 1\n1 PINHOLE 1 1 1 1 1 1\n", "c.txt", &out),
               InputError);
  EXPECT_THROW(ParsePoints3DText("1 0 0 0 256 0 0 1\n", "p.txt", &out), InputError);
  EXPECT_THROW(ParsePoints3DText("1 0 0 0 1 0 0 1 5\n", "p.txt", &out), InputError);
  EXPECT_THROW(ParseImagesText("1 1 0 0 0 0 0 0 1 a.png\n1 2\n", "i.txt", &out), InputError);
  EXPECT_THROW(ParseImagesText("1 1 0 0 0 0 0 0 1 a.png\n", "i.txt", &out), InputError);
  std::string cams = CamerasBinary(model);
  const int32_t bad_model = 99;
  std::memcpy(cams.data() + 8 + 4, &bad_model, sizeof(bad_model));
  try {
    ParseCamerasBinary(cams, "cameras.bin", &out);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown camera model id 99"), std::string::npos);
  }
  ParseCamerasText("", "c.txt", &out);  // empty: no cameras
  EXPECT_TRUE(out.cameras.empty());
}

TEST_F(ModelTest, InconsistentModelsAreErrors) {
  const SparseModel model = MakeModel();
  auto expect_invalid = [&](SparseModel m, const std::string& needle) {
    try {
      m.Validate("where");
      ADD_FAILURE() << "accepted; expected " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  SparseModel m = model;
  m.images.begin()->second.camera_id = 77;
  expect_invalid(m, "names camera 77, which does not exist");
  m = model;
  m.cameras.begin()->second.params.pop_back();
  expect_invalid(m, "has 4 params, the camera has 3");
  m = model;
  m.points3D.begin()->second.track.push_back(m.points3D.begin()->second.track.front());
  expect_invalid(m, "appears twice");
  m = model;
  m.points3D.begin()->second.track.pop_back();
  expect_invalid(m, "whose track does not contain it");
  m = model;
  m.points3D.begin()->second.track.push_back({1, 100000});
  expect_invalid(m, "out of range");
  m = model;
  m.points3D.erase(m.points3D.begin());
  expect_invalid(m, "which does not exist");
  // The reader validates, naming the model directory; the writer refuses.
  WriteSparseModel(model, (dir_ / "m").string(), ModelFormat::kText);
  std::string images = Slurp(dir_ / "m" / "images.txt");
  const size_t pos = images.find(" 1 image_0000.png");
  ASSERT_NE(pos, std::string::npos);
  images.replace(pos, 2, " 9");
  Spit(dir_ / "m" / "images.txt", images);
  EXPECT_THROW(ReadSparseModel((dir_ / "m").string()), InputError);
  m = model;
  m.images.begin()->second.camera_id = 77;
  EXPECT_THROW(WriteSparseModel(m, (dir_ / "n").string(), ModelFormat::kBinary), InputError);
  EXPECT_FALSE(fs::exists(dir_ / "n"));
  EXPECT_TRUE(Leftovers(dir_).empty());
}

TEST_F(ModelTest, MissingFilesAreErrors) {
  const SparseModel model = MakeModel();
  EXPECT_THROW(ReadSparseModel((dir_ / "nothing").string()), InputError);
  EXPECT_THROW(ReadSparseModel(dir_.string()), InputError);  // empty directory
  WriteSparseModel(model, (dir_ / "m").string(), ModelFormat::kBinary);
  fs::remove(dir_ / "m" / "images.bin");
  EXPECT_THROW(ReadSparseModel((dir_ / "m").string()), InputError);
  try {
    ReadSparseModel((dir_ / "m").string(), ModelFormat::kBinary);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("images.bin: file does not exist"), std::string::npos)
        << e.what();
  }
  // Binary is preferred when both exist (COLMAP's rule).
  WriteSparseModel(model, (dir_ / "both").string(), ModelFormat::kText);
  SparseModel other = model;
  other.points3D.begin()->second.error = 123.0;
  WriteSparseModel(other, (dir_ / "both").string(), ModelFormat::kBinary);
  EXPECT_EQ(ReadSparseModel((dir_ / "both").string()).points3D.begin()->second.error, 123.0);
  EXPECT_TRUE(ModelsEqual(ReadSparseModel((dir_ / "both").string(), ModelFormat::kText), model));
}

TEST_F(ModelTest, WriteReplacesExistingModelAtomically) {
  const SparseModel model = MakeModel();
  const fs::path target = dir_ / "sparse";
  fs::create_directories(target / "sub");
  Spit(target / "project.ini", "keep me");
  Spit(target / "sub" / "x", "keep me too");
  Spit(target / "points3D.bin", "old garbage");
  WriteSparseModel(model, target.string() + "/", ModelFormat::kBinary);
  EXPECT_EQ(Slurp(target / "project.ini"), "keep me");
  EXPECT_EQ(Slurp(target / "sub" / "x"), "keep me too");
  EXPECT_TRUE(ModelsEqual(ReadSparseModel(target.string()), model));
  EXPECT_TRUE(Leftovers(dir_).empty());
  // Through a symbolic link: the linked directory is replaced, the link stays.
  fs::create_directory_symlink(target, dir_ / "link");
  SparseModel changed = model;
  changed.points3D.begin()->second.error = 42.0;
  WriteSparseModel(changed, (dir_ / "link").string(), ModelFormat::kBinary);
  EXPECT_TRUE(fs::is_symlink(dir_ / "link"));
  EXPECT_TRUE(ModelsEqual(ReadSparseModel(target.string()), changed));
  EXPECT_EQ(Slurp(target / "project.ini"), "keep me");
  EXPECT_TRUE(Leftovers(dir_).empty());
  // Writing text beside keeps the binary files.
  WriteSparseModel(model, target.string(), ModelFormat::kText);
  EXPECT_TRUE(ExistsSparseModel(target.string(), ModelFormat::kBinary));
  EXPECT_TRUE(ExistsSparseModel(target.string(), ModelFormat::kText));
  EXPECT_TRUE(Leftovers(dir_).empty());
}

TEST_F(ModelTest, FailedWriteLeavesTargetUntouched) {
  const SparseModel model = MakeModel();
  const fs::path target = dir_ / "sparse";
  WriteSparseModel(model, target.string(), ModelFormat::kText);
  const std::string before = Slurp(target / "points3D.txt");
  SparseModel changed = model;
  for (auto& [id, p] : changed.points3D) p.error = 7.5;
  // A write that fails half-way (files are limited to 2000 bytes; we run as
  // root, so permissions would not stop us).
  struct rlimit old_limit;
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  const auto old_handler = ::signal(SIGXFSZ, SIG_IGN);
  struct rlimit limit = old_limit;
  limit.rlim_cur = 2000;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limit), 0);
  bool threw = false;
  try {
    WriteSparseModel(changed, target.string(), ModelFormat::kText);
  } catch (const InputError& e) {
    threw = true;
    EXPECT_NE(std::string(e.what()).find("cannot write"), std::string::npos) << e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  ::signal(SIGXFSZ, old_handler);
  EXPECT_TRUE(threw);
  EXPECT_EQ(Slurp(target / "points3D.txt"), before);
  EXPECT_TRUE(ModelsEqual(ReadSparseModel(target.string()), model));
  EXPECT_TRUE(Leftovers(dir_).empty());
  // Also a new target: nothing is created.
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limit), 0);
  ::signal(SIGXFSZ, SIG_IGN);
  EXPECT_THROW(WriteSparseModel(changed, (dir_ / "new").string(), ModelFormat::kBinary),
               InputError);
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  ::signal(SIGXFSZ, old_handler);
  EXPECT_FALSE(fs::exists(dir_ / "new"));
  EXPECT_TRUE(Leftovers(dir_).empty());
  // A parent that does not exist, a target that is a file.
  EXPECT_THROW(WriteSparseModel(model, (dir_ / "no" / "such").string(), ModelFormat::kBinary),
               InputError);
  Spit(dir_ / "file", "a file");
  EXPECT_THROW(WriteSparseModel(model, (dir_ / "file").string(), ModelFormat::kBinary),
               InputError);
  EXPECT_EQ(Slurp(dir_ / "file"), "a file");
  EXPECT_TRUE(Leftovers(dir_).empty());
}

TEST_F(ModelTest, ModelConverterImpl) {
  const SparseModel model = MakeModel();
  WriteSparseModel(model, (dir_ / "in").string(), ModelFormat::kBinary);
  ModelConverterOptions options;
  options.input_path = (dir_ / "in").string();
  options.output_path = (dir_ / "out").string();
  options.output_type = "txt";
  const ModelConverterSummary s = RunModelConverterImpl(options);
  EXPECT_EQ(s.input_format, "BIN");
  EXPECT_EQ(s.num_points3D, model.points3D.size());
  EXPECT_EQ(s.num_observations, model.NumObservations());
  EXPECT_TRUE(ModelsEqual(ReadSparseModel((dir_ / "out").string()), model));
  options.output_type = "NVM";
  EXPECT_THROW(RunModelConverterImpl(options), InputError);
  options.output_type = "BIN";
  options.input_path = (dir_ / "missing").string();
  EXPECT_THROW(RunModelConverterImpl(options), InputError);
}

int RunQuarch(const std::string& args, std::string* err) {
  const test::CommandResult r = test::RunQuarch(args);
  *err = r.err;
  return r.exit_code;
}

TEST_F(ModelTest, ModelConverterCommand) {
  const SparseModel model = MakeModel();
  WriteSparseModel(model, (dir_ / "in").string(), ModelFormat::kText);
  std::string err;
  ASSERT_EQ(RunQuarch(StrCat("model_converter --input_path ", dir_ / "in", " --output_path ",
                             dir_ / "out", " --output_type BIN"),
                      &err),
            0)
      << err;
  EXPECT_TRUE(ModelsEqual(ReadSparseModel((dir_ / "out").string(), ModelFormat::kBinary), model));
  // Errors: one "ERROR: ..." line, exit 1.
  std::string images = Slurp(dir_ / "in" / "images.txt");
  Spit(dir_ / "in" / "images.txt", images.substr(0, images.size() / 2));
  EXPECT_EQ(RunQuarch(StrCat("model_converter --input_path ", dir_ / "in", " --output_path ",
                             dir_ / "out2", " --output_type BIN"),
                      &err),
            1);
  EXPECT_EQ(err.rfind("ERROR: ", 0), 0u) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find("images.txt"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "out2"));
  EXPECT_EQ(RunQuarch(StrCat("model_converter --input_path ", dir_ / "out", " --output_path ",
                             dir_ / "out2", " --output_type PLY"),
                      &err),
            1);
  EXPECT_EQ(err.rfind("ERROR: ", 0), 0u) << err;
  EXPECT_EQ(RunQuarch(StrCat("model_converter --input_path ", dir_ / "out"), &err), 1);
  EXPECT_EQ(err.rfind("ERROR: ", 0), 0u) << err;
}

}  // namespace
}  // namespace quarch

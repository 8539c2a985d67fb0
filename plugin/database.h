// Reading, validating and writing COLMAP databases (SQLite), for databases
// written by COLMAP 3.8 (Debian's colmap) and COLMAP 4.x (pycolmap 4.2.1).
//
// The format (as COLMAP writes it; checked against both):
//  - cameras(camera_id, model, width, height, params BLOB of num_params
//    doubles, prior_focal_length).
//  - images(image_id, name, camera_id, ...): 3.x adds prior_q*/prior_t*
//    columns; 4.x has rigs, rig_sensors, frames, frame_data, pose_priors
//    tables instead.
//  - keypoints(image_id, rows, cols, data): rows x cols float32, row-major,
//    cols 2 (x, y), 4 (x, y, scale, orientation) or 6 (x, y, a11, a12, a21,
//    a22); only x, y are kept. COLMAP's pixel convention: the centre of the
//    top-left pixel is (0.5, 0.5).
//  - matches(pair_id, rows, cols, data) and two_view_geometries(pair_id, rows,
//    cols, data, config, F, E, H, qvec, tvec[, camera1, camera2]): rows x 2
//    uint32 keypoint indices. pair_id = 2147483647 * min(id1, id2) +
//    max(id1, id2); COLMAP swaps the columns when it is given the larger id
//    first, so column 0 always indexes the keypoints of the smaller image id
//    (image_id1 below). F, E, H are 3x3 doubles, row-major, of the pair
//    (image_id1, image_id2): x2^T F x1 = 0. COLMAP 3.8 always writes all
//    three (zeros when unknown); COLMAP 4.x writes NULL for the absent ones.
//    qvec/tvec/camera1/camera2 are not read.
//
// Reading opens the file read-only and never creates it. Everything read is
// validated; a problem throws quarch::InputError naming the table, the row
// and the problem. The file is not modified by reading: when no -wal, -shm or
// -journal file exists beside it, it is opened with SQLite's immutable=1 so
// that not even empty -wal/-shm files appear (do not read a database that
// another program is writing at the same time).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace quarch {

// COLMAP's kMaxNumImages: image ids are in [0, kMaxNumImages).
constexpr int64_t kDatabaseMaxNumImages = 2147483647;

// pair_id = kMaxNumImages * min(id1, id2) + max(id1, id2).
int64_t ImagePairToPairId(int64_t image_id1, int64_t image_id2);
// Decodes pair_id into (smaller id, larger id). No validation.
void PairIdToImagePair(int64_t pair_id, int64_t* image_id1, int64_t* image_id2);
// True if COLMAP stores the pair (image_id1, image_id2) swapped, i.e. the
// matches of (image_id1, image_id2) are stored with their columns swapped.
inline bool SwapImagePair(int64_t image_id1, int64_t image_id2) {
  return image_id1 > image_id2;
}

// COLMAP's TwoViewGeometry::ConfigurationType (CALIBRATED_RIG = 9 exists in
// COLMAP 4.x only).
enum class TwoViewGeometryConfig : int {
  kUndefined = 0,
  kDegenerate = 1,
  kCalibrated = 2,
  kUncalibrated = 3,
  kPlanar = 4,
  kPanoramic = 5,
  kPlanarOrPanoramic = 6,
  kWatermark = 7,
  kMultiple = 8,
  kCalibratedRig = 9,
};
constexpr int kNumTwoViewGeometryConfigs = 10;
// "UNDEFINED", ..., "MULTIPLE", "CALIBRATED_RIG"; throws InputError if unknown.
std::string TwoViewGeometryConfigName(int config);
// The inverse; throws InputError if unknown.
int TwoViewGeometryConfigFromName(const std::string& name);

enum class DatabaseSchemaVersion {
  // COLMAP 3.x (3.8): no rigs/frames tables, images with prior_* columns.
  kColmap3,
  // COLMAP 4.x: rigs and frames tables.
  kColmap4,
};
std::string DatabaseSchemaVersionName(DatabaseSchemaVersion version);

struct DatabaseCamera {
  int64_t camera_id = -1;
  int model_id = -1;
  int64_t width = 0;
  int64_t height = 0;
  std::vector<double> params;
  bool prior_focal_length = false;
};

// The same camera as far as COLMAP's guess goes: the same model, image size
// and parameters (prior_focal_length aside).
inline bool SameModelSizeAndParams(const DatabaseCamera& a, const DatabaseCamera& b) {
  return a.model_id == b.model_id && a.width == b.width && a.height == b.height &&
         a.params == b.params;
}

// Every camera the same as the first by SameModelSizeAndParams (true when
// there are none): cameras quarch calibrates as one.
inline bool AllSameModelSizeAndParams(const std::vector<DatabaseCamera>& cameras) {
  for (const DatabaseCamera& c : cameras) {
    if (!SameModelSizeAndParams(c, cameras.front())) return false;
  }
  return true;
}

struct DatabaseImage {
  int64_t image_id = -1;
  std::string name;
  int64_t camera_id = -1;
};

// x, y of each keypoint (the first two columns of the blob).
using DatabaseKeypoints = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;
// Keypoint indices: column 0 in image_id1, column 1 in image_id2.
using DatabaseMatchIndices = Eigen::Matrix<uint32_t, Eigen::Dynamic, 2, Eigen::RowMajor>;

struct DatabaseMatches {
  int64_t pair_id = -1;
  int64_t image_id1 = -1;  // the smaller id
  int64_t image_id2 = -1;  // the larger id
  DatabaseMatchIndices matches;
};

struct DatabaseTwoViewGeometry {
  int64_t pair_id = -1;
  int64_t image_id1 = -1;  // the smaller id
  int64_t image_id2 = -1;  // the larger id
  int config = 0;          // TwoViewGeometryConfig
  DatabaseMatchIndices inlier_matches;
  // Absent when the blob is NULL or empty. x2^T F x1 = 0.
  std::optional<Eigen::Matrix3d> F, E, H;
};

struct DatabaseReadOptions {
  // Read (and validate) the keypoint coordinates. Without it the keypoint
  // counts are still read and validated against the blob sizes.
  bool read_keypoints = true;
  // Read (and validate) the raw matches.
  bool read_matches = true;
  // Read (and validate) the two-view geometries.
  bool read_two_view_geometries = true;
  // Run SQLite's PRAGMA quick_check (reads every page) first.
  bool check_integrity = false;
};

struct DatabaseContents {
  std::string path;
  DatabaseSchemaVersion schema_version = DatabaseSchemaVersion::kColmap3;
  int64_t user_version = 0;  // PRAGMA user_version (3800 for 3.8, 4020100 for 4.2.1)
  std::vector<DatabaseCamera> cameras;  // sorted by camera_id
  std::vector<DatabaseImage> images;    // sorted by image_id
  // By image_id; an image without a keypoints row has no entry.
  std::map<int64_t, DatabaseKeypoints> keypoints;
  std::vector<DatabaseMatches> matches;                          // sorted by pair_id
  std::vector<DatabaseTwoViewGeometry> two_view_geometries;      // sorted by pair_id

  const DatabaseCamera* FindCamera(int64_t camera_id) const;
  const DatabaseImage* FindImage(int64_t image_id) const;
  // 0 if the image has no keypoints row.
  int64_t NumKeypoints(int64_t image_id) const;
};

// Reads and validates a database. Throws InputError.
DatabaseContents ReadDatabase(const std::string& path, const DatabaseReadOptions& options = {});

struct DatabaseSummary {
  std::string path;
  DatabaseSchemaVersion schema_version = DatabaseSchemaVersion::kColmap3;
  int64_t user_version = 0;
  std::vector<DatabaseCamera> cameras;
  int64_t num_images = 0;
  // Number of images using each camera.
  std::map<int64_t, int64_t> num_images_per_camera;
  int64_t num_images_with_keypoints = 0;
  int64_t num_keypoints = 0;  // total
  // Per image over all images (0 for an image without keypoints).
  int64_t min_keypoints = 0;
  double median_keypoints = 0;
  int64_t max_keypoints = 0;
  int64_t num_descriptor_rows = 0;  // rows of the descriptors table (not validated)
  int64_t num_matched_pairs = 0;    // rows of matches
  int64_t num_matches = 0;          // total raw matches
  // Rows of two_view_geometries (COLMAP's and pycolmap's "number of
  // verified image pairs", which counts rows without inliers too).
  int64_t num_two_view_geometries = 0;
  int64_t num_pairs_with_inliers = 0;  // of those, with at least one inlier
  int64_t num_inlier_matches = 0;       // total
  // Per config (TwoViewGeometryConfig): number of rows, and number of rows
  // with at least one inlier.
  std::map<int, int64_t> pairs_per_config;
  std::map<int, int64_t> pairs_with_inliers_per_config;
  // Connected components of the view graph whose edges are the
  // two_view_geometries with at least one inlier match; every image is in
  // exactly one component (isolated images are singletons). Sorted by size,
  // largest first, ties by smallest image id; each sorted by image id.
  std::vector<std::vector<int64_t>> connected_components;
  // Human-readable warnings (e.g. more than one camera).
  std::vector<std::string> warnings;
};

struct DatabaseValidateOptions {
  // Run SQLite's PRAGMA quick_check (reads every page) first.
  bool check_integrity = true;
};

// Validates every row of every table that quarch reads (cameras, images,
// keypoints, matches, two_view_geometries) without keeping the blobs in
// memory, and summarises the database. Throws InputError.
DatabaseSummary ValidateDatabase(const std::string& path,
                                 const DatabaseValidateOptions& options = {});

// ---------------------------------------------------------------------------
// Writing a new database (COLMAP 3.8 schema).

// Everything a new database holds. Keypoints are written with cols = 2
// (x, y). Descriptors are optional (rows x 128 uint8 each).
struct DatabaseNewContents {
  std::vector<DatabaseCamera> cameras;
  std::vector<DatabaseImage> images;
  std::map<int64_t, DatabaseKeypoints> keypoints;
  std::map<int64_t, Eigen::Matrix<uint8_t, Eigen::Dynamic, 128, Eigen::RowMajor>> descriptors;
  std::vector<DatabaseMatches> matches;
  std::vector<DatabaseTwoViewGeometry> two_view_geometries;
};

// The CREATE statements of COLMAP 3.8's database, exactly as COLMAP 3.8
// writes them (as `colmap database_creator` leaves them in sqlite_master).
const std::vector<std::string>& Colmap38SchemaStatements();

// Creates a NEW database at path (which must not exist) with COLMAP 3.8's
// schema (PRAGMA user_version = 3800, WAL journal as COLMAP sets it) and
// writes the contents in one transaction. The contents are validated first
// (the same rules as reading: known models, params sizes, keypoints of
// existing images, pair ids of existing images with image_id1 < image_id2,
// match indices in range, ...): the file is written under a temporary name,
// validated with ValidateDatabase and only then linked into place. An absent
// F/E/H is written as NULL (COLMAP 3.8 reads NULL as a zero matrix; 4.x
// writes NULL itself); qvec/tvec get zero blobs as COLMAP 3.8 writes for
// uncalibrated pairs. Throws InputError; on error no file is left behind.
void WriteNewDatabase(const std::string& path, const DatabaseNewContents& contents);

// ---------------------------------------------------------------------------
// Writing intrinsics back into an existing database (3.x or 4.x).

struct DatabaseWriteCameraOptions {
  // Copy the database byte-for-byte to a backup before writing. The backup
  // is <db>.bak; if that exists and differs from the database, <db>.bak.1,
  // <db>.bak.2, ... (the first that does not exist or already holds an
  // identical copy). An existing backup is never overwritten.
  bool backup = true;
  // Run SQLite's PRAGMA quick_check as part of the validation.
  bool check_integrity = true;

  bool Check() const { return true; }
};

struct DatabaseWriteCameraResult {
  std::string backup_path;  // empty without a backup
  DatabaseCamera old_camera;  // the first camera written
  DatabaseCamera new_camera;
  std::vector<DatabaseCamera> old_cameras;  // every camera written, in order
  std::vector<DatabaseCamera> new_cameras;
};

// Sets cameras.model, cameras.params and cameras.prior_focal_length of one
// camera (width and height stay). Order: refuse if a -wal (non-empty) or
// -journal file exists beside the database (uncheckpointed data from another
// program); validate the whole database (ValidateDatabase); check the new
// model is known to the database's COLMAP version (ids 0-10 for 3.x) and
// params has its size and is finite; back up; then one IMMEDIATE transaction
// that updates exactly one row, reads it back and commits, rolled back on any
// error (a backup made by this call is then removed, the database is
// unchanged). Throws InputError.
DatabaseWriteCameraResult WriteCameraToDatabase(const std::string& path, int64_t camera_id,
                                                int model_id, const std::vector<double>& params,
                                                bool prior_focal_length,
                                                const DatabaseWriteCameraOptions& options = {});

// The same for several cameras set to the same model and params (the
// identical cameras of a camera per image): one validation, one backup, and
// one transaction that updates exactly one row per camera id (distinct,
// non-empty), all rolled back on any error.
DatabaseWriteCameraResult WriteCamerasToDatabase(const std::string& path,
                                                 const std::vector<int64_t>& camera_ids,
                                                 int model_id, const std::vector<double>& params,
                                                 bool prior_focal_length,
                                                 const DatabaseWriteCameraOptions& options = {});

// The backup path WriteCameraToDatabase would use now (see
// DatabaseWriteCameraOptions::backup), and whether a file identical to the
// database is already there.
std::string ChooseDatabaseBackupPath(const std::string& path, bool* already_identical);

}  // namespace quarch

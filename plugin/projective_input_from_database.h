// What the projective front end needs from a COLMAP database, as plain arrays
// (projective/projective_input.h): the images of one camera, their keypoints
// and the verified matches between them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "plugin/database.h"
#include "projective/projective_input.h"

namespace quarch {

struct ProjectiveInputFromDatabaseOptions {
  // The camera whose images are used. -1: the database's only camera; or,
  // when the database has several cameras that all have the same model,
  // image size and parameters, all of them as one camera (what
  // colmap feature_extractor writes by default, --ImageReader.single_camera
  // 0: a camera per image, each with the same guess). Cameras that differ
  // are then an InputError naming them.
  int64_t camera_id = -1;
};

struct ProjectiveInputFromDatabaseReport {
  // The camera used (the smallest id when several identical ones are used
  // as one), and every camera whose images are used.
  int64_t camera_id = -1;
  std::vector<int64_t> camera_ids;
  int num_images_of_camera = 0;
  int num_images_without_keypoints = 0;  // skipped
  int num_pairs = 0;                     // handed over
  int num_pairs_with_F = 0;              // of those, with a usable F
  int num_pairs_skipped = 0;             // no inliers, other camera, or a rejected config
  // True when the database has no two-view geometries and raw matches were
  // used (the front end then estimates F itself).
  bool used_raw_matches = false;
};

// Pairs: the two_view_geometries with inlier matches whose config is not
// DEGENERATE, WATERMARK or MULTIPLE, between two images of the camera. F is
// handed over for CALIBRATED and UNCALIBRATED pairs (COLMAP's F, x2' F x1 = 0
// with image 1 the smaller id); for the others (planar or panoramic) the front
// end estimates F from the inliers. A database without two-view geometries
// falls back to the raw matches. Throws InputError (several cameras and no
// camera_id, an unknown camera_id, no image of the camera with keypoints, no
// pair of them with matches).
ProjectiveInput ProjectiveInputFromDatabase(const DatabaseContents& database,
                                            const ProjectiveInputFromDatabaseOptions& options,
                                            ProjectiveInputFromDatabaseReport* report);

}  // namespace quarch

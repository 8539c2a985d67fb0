// A metric reconstruction (calib/metric_bundle_adjustment.h) as a COLMAP
// sparse model (plugin/model.h): one camera, the registered images with every
// keypoint of the database as a point2D (those of the reconstruction linked to
// their point3D), the points with their tracks and mean reprojection errors.
#pragma once

#include <map>
#include <string>

#include "calib/metric_bundle_adjustment.h"
#include "plugin/database.h"
#include "plugin/model.h"

namespace quarch {

struct MetricModelOptions {
  uint32_t camera_id = 1;
  // When not empty: each image's camera id by image_id (the database's, for
  // identical cameras calibrated as one); every id used gets a camera record
  // with the same parameters, and images not listed get camera_id.
  std::map<int64_t, uint32_t> camera_id_of_image;
  // Folder of the images, to colour the points (mean colour over the track);
  // empty: points are grey (128).
  std::string image_path;
};

// keypoints: by image_id, every keypoint of each registered image (so that
// point2D_idx keeps COLMAP's keypoint index). Observations without a
// point2D_idx are appended to the image's points2D.
SparseModel MetricReconstructionToSparseModel(const MetricReconstruction& reconstruction,
                                              const MetricCamera& camera,
                                              const std::map<int64_t, DatabaseKeypoints>& keypoints,
                                              const MetricModelOptions& options,
                                              std::string* warnings = nullptr);

}  // namespace quarch

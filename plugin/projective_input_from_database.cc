#include "plugin/projective_input_from_database.h"

#include <algorithm>
#include <map>
#include <set>
#include <sstream>

#include "calib/util/check.h"

namespace quarch {
namespace {

bool UsableConfig(int config) {
  const auto c = static_cast<TwoViewGeometryConfig>(config);
  return c != TwoViewGeometryConfig::kUndefined && c != TwoViewGeometryConfig::kDegenerate &&
         c != TwoViewGeometryConfig::kWatermark && c != TwoViewGeometryConfig::kMultiple;
}

bool HasUsableF(const DatabaseTwoViewGeometry& g) {
  const auto c = static_cast<TwoViewGeometryConfig>(g.config);
  return (c == TwoViewGeometryConfig::kCalibrated || c == TwoViewGeometryConfig::kUncalibrated) &&
         g.F.has_value() && g.F->norm() > 0 && g.F->allFinite();
}

}  // namespace

ProjectiveInput ProjectiveInputFromDatabase(const DatabaseContents& db,
                                            const ProjectiveInputFromDatabaseOptions& options,
                                            ProjectiveInputFromDatabaseReport* report) {
  ProjectiveInputFromDatabaseReport local;
  ProjectiveInputFromDatabaseReport& r = report ? *report : local;
  r = ProjectiveInputFromDatabaseReport();

  if (db.cameras.empty()) throw InputError(StrCat(db.path, ": the database has no camera"));
  const DatabaseCamera* camera = nullptr;
  if (options.camera_id >= 0) {
    camera = db.FindCamera(options.camera_id);
    if (!camera) {
      throw InputError(StrCat(db.path, ": camera_id ", options.camera_id,
                              " is not in the database"));
    }
  } else if (db.cameras.size() == 1) {
    camera = &db.cameras[0];
  } else {
    // Several cameras: one camera if they are all the same (model, size,
    // parameters), e.g. COLMAP's camera per image with the same guess.
    const DatabaseCamera* first = &db.cameras[0];
    for (const DatabaseCamera& c : db.cameras) {
      if (c.camera_id < first->camera_id) first = &c;
    }
    if (!AllSameModelSizeAndParams(db.cameras)) {
      std::ostringstream ids;
      for (size_t k = 0; k < db.cameras.size(); ++k) {
        ids << (k ? ", " : "") << db.cameras[k].camera_id;
      }
      throw InputError(StrCat(
          db.path, ": the database has ", db.cameras.size(), " cameras (ids ", ids.str(),
          ") that differ in model, image size or parameters; quarch calibrates one camera: "
          "choose one with camera_id, or, if one camera took every image, extract the "
          "features again as one camera (colmap feature_extractor --ImageReader.single_camera 1)"));
    }
    camera = first;
    for (const DatabaseCamera& c : db.cameras) r.camera_ids.push_back(c.camera_id);
    std::sort(r.camera_ids.begin(), r.camera_ids.end());
  }
  r.camera_id = camera->camera_id;
  if (r.camera_ids.empty()) r.camera_ids.push_back(camera->camera_id);
  const std::set<int64_t> used_cameras(r.camera_ids.begin(), r.camera_ids.end());

  ProjectiveInput input;
  input.width = static_cast<int>(camera->width);
  input.height = static_cast<int>(camera->height);
  std::map<int64_t, int> index_of_image;
  for (const DatabaseImage& image : db.images) {
    if (!used_cameras.count(image.camera_id)) continue;
    ++r.num_images_of_camera;
    auto kp = db.keypoints.find(image.image_id);
    if (kp == db.keypoints.end() || kp->second.rows() == 0) {
      ++r.num_images_without_keypoints;
      continue;
    }
    ProjectiveImage pi;
    pi.image_id = image.image_id;
    pi.name = image.name;
    pi.keypoints = kp->second.cast<double>();
    index_of_image[image.image_id] = static_cast<int>(input.images.size());
    input.images.push_back(std::move(pi));
  }

  auto add_pair = [&](int64_t id1, int64_t id2, const DatabaseMatchIndices& matches,
                      const std::optional<Eigen::Matrix3d>& F) {
    auto a = index_of_image.find(id1);
    auto b = index_of_image.find(id2);
    if (a == index_of_image.end() || b == index_of_image.end() || matches.rows() == 0) {
      ++r.num_pairs_skipped;
      return;
    }
    ProjectiveImagePair pair;
    pair.image1 = a->second;
    pair.image2 = b->second;
    pair.matches = matches.cast<int>();
    if (F) {
      pair.has_F = true;
      pair.F = *F;
      ++r.num_pairs_with_F;
    }
    input.pairs.push_back(std::move(pair));
    ++r.num_pairs;
  };

  if (!db.two_view_geometries.empty()) {
    for (const DatabaseTwoViewGeometry& g : db.two_view_geometries) {
      if (!UsableConfig(g.config) || g.inlier_matches.rows() == 0) {
        ++r.num_pairs_skipped;
        continue;
      }
      add_pair(g.image_id1, g.image_id2, g.inlier_matches,
               HasUsableF(g) ? g.F : std::optional<Eigen::Matrix3d>());
    }
  } else {
    r.used_raw_matches = true;
    for (const DatabaseMatches& m : db.matches) {
      add_pair(m.image_id1, m.image_id2, m.matches, std::nullopt);
    }
  }
  // Nothing to reconstruct from: say which COLMAP step is missing.
  if (input.images.empty()) {
    throw InputError(StrCat(db.path, ": none of the ", r.num_images_of_camera, " images of camera ",
                            camera->camera_id, " has keypoints: run colmap feature_extractor "
                            "first"));
  }
  if (input.pairs.empty()) {
    throw InputError(StrCat(
        db.path, ": no image pairs of camera ", camera->camera_id, " with matches",
        db.two_view_geometries.empty() && db.matches.empty()
            ? ": run a COLMAP matcher first (e.g. colmap exhaustive_matcher)"
            : StrCat(" (", r.num_pairs_skipped, " pairs skipped: no inliers, degenerate, or "
                     "images of another camera)")));
  }
  std::string message;
  THROW_CHECK(input.Check(&message)) << message;
  return input;
}

}  // namespace quarch

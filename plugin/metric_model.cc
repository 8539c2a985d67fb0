#include "plugin/metric_model.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "calib/util/check.h"

namespace quarch {

SparseModel MetricReconstructionToSparseModel(const MetricReconstruction& rec,
                                              const MetricCamera& camera,
                                              const std::map<int64_t, DatabaseKeypoints>& keypoints,
                                              const MetricModelOptions& options,
                                              std::string* warnings) {
  SparseModel model;
  ModelCamera cam;
  int model_id = -1;
  MetricCameraToColmap(camera, &model_id, &cam.params);
  cam.model_id = model_id;
  cam.width = static_cast<uint64_t>(camera.width);
  cam.height = static_cast<uint64_t>(camera.height);
  if (options.camera_id_of_image.empty()) {
    model.cameras[options.camera_id] = cam;
    model.cameras[options.camera_id].camera_id = options.camera_id;
  }
  auto camera_of = [&](int64_t image_id) {
    auto it = options.camera_id_of_image.find(image_id);
    return it == options.camera_id_of_image.end() ? options.camera_id : it->second;
  };

  std::vector<uint32_t> image_ids(rec.views.size());
  for (size_t v = 0; v < rec.views.size(); ++v) {
    const MetricView& view = rec.views[v];
    THROW_CHECK_GE(view.image_id, 0) << "a view without image_id";
    ModelImage image;
    image.image_id = static_cast<uint32_t>(view.image_id);
    image.camera_id = camera_of(view.image_id);
    if (!model.cameras.count(image.camera_id)) {
      ModelCamera& c = model.cameras[image.camera_id];
      c = cam;
      c.camera_id = image.camera_id;
    }
    image.name = view.name;
    image.qvec = RotationMatrixToQuaternion(view.R);
    image.tvec = view.t;
    auto kp = keypoints.find(view.image_id);
    if (kp != keypoints.end()) {
      image.points2D.resize(kp->second.rows());
      for (int k = 0; k < kp->second.rows(); ++k) {
        image.points2D[k].xy = kp->second.row(k).transpose().cast<double>();
      }
    }
    image_ids[v] = image.image_id;
    model.images[image.image_id] = std::move(image);
  }

  std::vector<std::vector<double>> errors(rec.points.size());
  const std::vector<double> reprojection = MetricReprojectionErrors(rec, camera);
  for (size_t o = 0; o < rec.observations.size(); ++o) {
    const ProjectiveObservation& ob = rec.observations[o];
    ModelImage& image = model.images.at(image_ids[ob.view]);
    uint32_t idx;
    if (ob.point2D_idx >= 0 && ob.point2D_idx < static_cast<int64_t>(image.points2D.size())) {
      idx = static_cast<uint32_t>(ob.point2D_idx);
    } else {
      idx = static_cast<uint32_t>(image.points2D.size());
      image.points2D.emplace_back();
      image.points2D.back().xy = ob.xy;
    }
    image.points2D[idx].point3D_id = static_cast<uint64_t>(ob.point) + 1;
    ModelPoint3D& point = model.points3D[static_cast<uint64_t>(ob.point) + 1];
    point.point3D_id = static_cast<uint64_t>(ob.point) + 1;
    point.xyz = rec.points[ob.point];
    point.track.push_back({image.image_id, idx});
    if (o < reprojection.size()) errors[ob.point].push_back(reprojection[o]);
  }
  for (auto& [id, point] : model.points3D) {
    const auto& e = errors[id - 1];
    double sum = 0;
    for (double x : e) sum += x;
    point.error = e.empty() ? -1.0 : sum / e.size();
    point.rgb = {128, 128, 128};
  }

  if (!options.image_path.empty()) {
    // Mean colour over the track, from the images (sampled at the keypoint).
    std::map<uint64_t, Eigen::Vector3d> colour_sum;
    std::map<uint64_t, int> colour_count;
    int missing = 0;
    for (const auto& [image_id, image] : model.images) {
      const std::filesystem::path path = std::filesystem::path(options.image_path) / image.name;
      const cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
      if (bgr.empty()) {
        ++missing;
        continue;
      }
      for (const ModelPoint2D& p : image.points2D) {
        if (!p.HasPoint3D()) continue;
        // COLMAP's convention: the centre of pixel (0, 0) is at (0.5, 0.5).
        const int c = static_cast<int>(std::floor(p.xy.x()));
        const int r = static_cast<int>(std::floor(p.xy.y()));
        if (r < 0 || c < 0 || r >= bgr.rows || c >= bgr.cols) continue;
        const cv::Vec3b px = bgr.at<cv::Vec3b>(r, c);
        colour_sum[p.point3D_id] += Eigen::Vector3d(px[2], px[1], px[0]);
        ++colour_count[p.point3D_id];
      }
    }
    for (auto& [id, point] : model.points3D) {
      auto it = colour_count.find(id);
      if (it == colour_count.end()) continue;
      const Eigen::Vector3d mean = colour_sum[id] / it->second;
      for (int k = 0; k < 3; ++k) {
        point.rgb[k] = static_cast<uint8_t>(std::lround(std::clamp(mean(k), 0.0, 255.0)));
      }
    }
    if (missing > 0 && warnings) {
      *warnings += StrCat(missing, " image(s) not found or unreadable under ", options.image_path,
                          ": their points keep the default colour\n");
    }
  }
  model.Validate("metric model");
  return model;
}

}  // namespace quarch

#include "plugin/exe/database_info.h"

#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>

#include "calib/util/check.h"
#include "plugin/camera_models.h"
#include "plugin/exe/commands.h"
#include "plugin/util/option_manager.h"

namespace quarch {

bool DatabaseInfoOptions::Check() const {
  if (database_path.empty()) throw InputError("--database_path is empty");
  return true;
}

nlohmann::json DatabaseSummaryToJson(const DatabaseSummary& summary) {
  nlohmann::json j;
  j["database_path"] = summary.path;
  j["schema_version"] = DatabaseSchemaVersionName(summary.schema_version);
  j["user_version"] = summary.user_version;
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& c : summary.cameras) {
    nlohmann::json cj;
    cj["camera_id"] = c.camera_id;
    cj["model_id"] = c.model_id;
    cj["model"] = CameraModelIdToName(c.model_id);
    cj["width"] = c.width;
    cj["height"] = c.height;
    cj["params"] = c.params;
    cj["prior_focal_length"] = c.prior_focal_length;
    cj["num_images"] = summary.num_images_per_camera.at(c.camera_id);
    cameras.push_back(cj);
  }
  j["cameras"] = cameras;
  j["num_cameras"] = summary.cameras.size();
  j["num_images"] = summary.num_images;
  j["num_images_with_keypoints"] = summary.num_images_with_keypoints;
  j["keypoints"] = {{"total", summary.num_keypoints},
                    {"min", summary.min_keypoints},
                    {"median", summary.median_keypoints},
                    {"max", summary.max_keypoints}};
  j["num_descriptor_rows"] = summary.num_descriptor_rows;
  j["num_matched_pairs"] = summary.num_matched_pairs;
  j["num_matches"] = summary.num_matches;
  j["num_two_view_geometries"] = summary.num_two_view_geometries;
  j["num_pairs_with_inliers"] = summary.num_pairs_with_inliers;
  j["num_inlier_matches"] = summary.num_inlier_matches;
  nlohmann::json per_config = nlohmann::json::object();
  nlohmann::json with_inliers_per_config = nlohmann::json::object();
  for (const auto& [config, n] : summary.pairs_per_config) {
    per_config[TwoViewGeometryConfigName(config)] = n;
  }
  for (const auto& [config, n] : summary.pairs_with_inliers_per_config) {
    with_inliers_per_config[TwoViewGeometryConfigName(config)] = n;
  }
  j["pairs_per_config"] = per_config;
  j["pairs_with_inliers_per_config"] = with_inliers_per_config;
  j["connected_components"] = summary.connected_components;
  nlohmann::json sizes = nlohmann::json::array();
  for (const auto& c : summary.connected_components) sizes.push_back(c.size());
  j["connected_component_sizes"] = sizes;
  j["warnings"] = summary.warnings;
  return j;
}

void PrintDatabaseSummary(const DatabaseSummary& summary, std::ostream& out) {
  out << "Database: " << summary.path << " (" << DatabaseSchemaVersionName(summary.schema_version)
      << " schema, user_version " << summary.user_version << "): every row is valid\n";
  out << "Cameras: " << summary.cameras.size() << "\n";
  const auto old_precision = out.precision();
  out << std::setprecision(10);
  for (const auto& c : summary.cameras) {
    const CameraModelInfo& m = GetCameraModel(c.model_id);
    out << "  camera " << c.camera_id << ": " << m.name << " " << c.width << " x " << c.height
        << ", " << summary.num_images_per_camera.at(c.camera_id) << " images, params";
    for (size_t i = 0; i < c.params.size(); ++i) {
      out << " " << m.param_names[i] << "=" << c.params[i];
    }
    out << (c.prior_focal_length ? " (prior focal length)" : "") << "\n";
  }
  out << std::setprecision(old_precision);
  out << "Images: " << summary.num_images << " (" << summary.num_images_with_keypoints
      << " with keypoints)\n";
  out << "Keypoints per image: min " << summary.min_keypoints << ", median "
      << summary.median_keypoints << ", max " << summary.max_keypoints << " (total "
      << summary.num_keypoints << ")\n";
  out << "Matched pairs: " << summary.num_matched_pairs << " (" << summary.num_matches
      << " matches)\n";
  out << "Two-view geometries: " << summary.num_two_view_geometries << " (verified pairs), with inliers: "
      << summary.num_pairs_with_inliers << " (" << summary.num_inlier_matches << " inlier matches)\n";
  for (const auto& [config, n] : summary.pairs_per_config) {
    const auto it = summary.pairs_with_inliers_per_config.find(config);
    out << "  " << std::left << std::setw(20) << TwoViewGeometryConfigName(config) << std::right
        << " " << n << " pairs, "
        << (it == summary.pairs_with_inliers_per_config.end() ? 0 : it->second) << " with inliers\n";
  }
  out << "View graph (pairs with inliers): " << summary.connected_components.size()
      << " connected component(s), sizes";
  for (const auto& c : summary.connected_components) out << " " << c.size();
  out << "\n";
  for (const auto& w : summary.warnings) out << "WARNING: " << w << "\n";
}

DatabaseSummary RunDatabaseInfoImpl(const DatabaseInfoOptions& options, std::ostream& out) {
  options.Check();
  DatabaseValidateOptions validate;
  validate.check_integrity = options.check_integrity;
  const DatabaseSummary summary = ValidateDatabase(options.database_path, validate);
  PrintDatabaseSummary(summary, out);
  if (!options.output_json.empty()) {
    const std::string tmp = options.output_json + ".tmp";
    {
      std::ofstream file(tmp);
      if (!file) throw InputError(StrCat("cannot write ", options.output_json));
      file << DatabaseSummaryToJson(summary).dump(2) << "\n";
      if (!file) throw InputError(StrCat("cannot write ", options.output_json));
    }
    if (std::rename(tmp.c_str(), options.output_json.c_str()) != 0) {
      std::remove(tmp.c_str());
      throw InputError(StrCat("cannot write ", options.output_json));
    }
  }
  return summary;
}

int RunDatabaseInfo(int argc, char** argv) {
  DatabaseInfoOptions options;
  OptionManager manager("database_info",
                        "Validates a COLMAP database (3.x or 4.x; every row of cameras, images, "
                        "keypoints, matches, two_view_geometries) and prints its summary.");
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddDefaultOption("output_json", &options.output_json,
                           "also write the summary as JSON to this file");
  manager.AddDefaultOption("check_integrity", &options.check_integrity,
                           "run SQLite's quick_check over every page (1/0)");
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    RunDatabaseInfoImpl(options, std::cout);
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

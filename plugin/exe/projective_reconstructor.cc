#include "plugin/exe/projective_reconstructor.h"

#include <cstdlib>
#include <iostream>

#include "calib/util/check.h"
#include "calib/util/timer.h"
#include "plugin/database.h"
#include "plugin/exe/projective_bundle_adjuster.h"
#include "plugin/projective_input_from_database.h"
#include "plugin/projective_json.h"
#include "plugin/util/option_manager.h"

namespace quarch {

bool ProjectiveReconstructorCommandOptions::Check() const {
  // initialization is checked by RunProjectiveReconstructorImpl (a message
  // naming the option).
  return !database_path.empty() && !output_path.empty() && reconstructor.Check();
}

nlohmann::json ProjectiveReconstructorReportToJson(const ProjectiveReconstructorReport& r,
                                                   const ProjectiveInput& input) {
  auto image_ids = [&](const std::vector<int>& indices) {
    nlohmann::json ids = nlohmann::json::array();
    for (int k : indices) {
      if (k >= 0 && k < static_cast<int>(input.images.size())) {
        ids.push_back({{"image_id", input.images[k].image_id}, {"name", input.images[k].name}});
      }
    }
    return ids;
  };
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& s : r.stages) {
    stages.push_back({{"name", s.name},
                      {"seconds", s.seconds},
                      {"rms_before_px", s.rms_before_px},
                      {"rms_after_px", s.rms_after_px},
                      {"num_views", s.num_views},
                      {"num_points", s.num_points},
                      {"num_observations", s.num_observations},
                      {"peak_rss_mb", s.peak_rss_mb}});
  }
  const auto& ba = r.bundle_adjustment;
  return {
      {"status", ToString(r.status)},
      {"message", r.message},
      {"num_input_images", r.num_input_images},
      {"num_input_pairs", r.num_input_pairs},
      {"num_pairs_estimated", r.num_pairs_estimated},
      {"num_pairs_rejected", r.num_pairs_rejected},
      {"num_verified_pairs", r.num_verified_pairs},
      {"left_out_images", image_ids(r.left_out_images)},
      {"unregistered_images", image_ids(r.unregistered_images)},
      {"tracks",
       {{"num_tracks", r.tracks.num_tracks},
        {"num_inconsistent_tracks", r.tracks.num_inconsistent_tracks},
        {"num_short_tracks", r.tracks.num_short_tracks},
        {"num_observations", r.tracks.num_observations}}},
      {"factorization",
       {{"images", image_ids(r.factorization_images)},
        {"num_tracks", r.factorization_tracks},
        {"iterations", r.factorization.iterations},
        {"initial_objective", r.factorization.initial_objective},
        {"final_objective", r.factorization.final_objective}}},
      {"num_resections", r.num_resections},
      {"num_failed_resections", r.num_failed_resections},
      {"bundle_adjustment",
       {{"initial_rms_px", ba.initial_rms_px},
        {"final_rms_px", ba.final_rms_px},
        {"outlier_threshold_px", ba.outlier_threshold_px},
        {"num_observations_removed", ba.num_observations_removed},
        {"num_points_removed", ba.num_points_removed},
        {"num_iterations", ba.num_iterations},
        {"message", ba.message}}},
      {"num_views_registered", r.num_views_registered},
      {"num_tracks_kept", r.num_tracks_kept},
      {"num_observations", r.num_observations},
      {"num_negative_depths", r.num_negative_depths},
      {"stages", stages},
      {"total_seconds", r.total_seconds},
  };
}

ProjectiveReconstructorReport RunProjectiveReconstructorImpl(
    const ProjectiveReconstructorCommandOptions& options, std::ostream& out) {
  THROW_CHECK(options.reconstructor.Check()) << "invalid reconstructor options";
  Timer timer;
  DatabaseReadOptions read;
  read.read_matches = true;
  const DatabaseContents db = ReadDatabase(options.database_path, read);
  ProjectiveInputFromDatabaseOptions from_db;
  from_db.camera_id = options.camera_id;
  ProjectiveInputFromDatabaseReport db_report;
  const ProjectiveInput input = ProjectiveInputFromDatabase(db, from_db, &db_report);
  const double read_seconds = timer.ElapsedSeconds();
  out << "Database: " << db.images.size() << " images, camera " << db_report.camera_id << " ("
      << input.width << " x " << input.height << "): " << input.images.size()
      << " images with keypoints, " << db_report.num_pairs << " verified pairs ("
      << db_report.num_pairs_with_F << " with F)" << (db_report.used_raw_matches ? ", raw matches" : "")
      << ", read in " << read_seconds << " s\n";

  ProjectiveReconstructorOptions reconstructor = options.reconstructor;
  if (options.initialization == "factorization") {
    reconstructor.initialization = ProjectiveReconstructorOptions::Initialization::kFactorization;
  } else if (options.initialization == "pair") {
    reconstructor.initialization = ProjectiveReconstructorOptions::Initialization::kPair;
  } else {
    throw InputError(StrCat("--ProjectiveReconstruction.initialization: unknown \"",
                            options.initialization, "\" (pair or factorization)"));
  }
  ProjectiveReconstruction reconstruction;
  ProjectiveReconstructorReport report;
  const ProjectiveReconstructorStatus status =
      ReconstructProjective(input, reconstructor, &reconstruction, &report);
  out << report.Summary() << "\n";
  if (status != ProjectiveReconstructorStatus::kSuccess) {
    throw InputError(StrCat("projective reconstruction failed (", ToString(status),
                            "): ", report.message));
  }
  nlohmann::json json_report = ProjectiveReconstructorReportToJson(report, input);
  json_report["database_path"] = options.database_path;
  json_report["camera_id"] = db_report.camera_id;
  json_report["read_seconds"] = read_seconds;
  WriteProjectiveReconstructionJson(options.output_path, reconstruction, json_report);
  out << "Wrote " << options.output_path << " (" << reconstruction.num_views() << " views, "
      << reconstruction.num_points() << " points)\n";
  return report;
}

int RunProjectiveReconstructor(int argc, char** argv) {
  ProjectiveReconstructorCommandOptions options;
  auto& ro = options.reconstructor;
  auto& ba = ro.bundle_adjustment;
  OptionManager manager(
      "projective_reconstructor",
      "Builds a projective reconstruction (no intrinsics assumed) from a COLMAP database's "
      "keypoints and verified matches: tracks, factorization, resection and triangulation, "
      "robust projective bundle adjustment. Writes the projective reconstruction JSON that "
      "calibrate_projective reads.");
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddRequiredOption("output_path", &options.output_path,
                            "projective reconstruction JSON to write");
  manager.AddDefaultOption("camera_id", &options.camera_id,
                           "camera whose images are used (-1: the database's only camera)");
  manager.AddDefaultOption("ProjectiveReconstruction.min_num_matches", &ro.min_num_matches,
                           "pairs with fewer verified matches are ignored");
  manager.AddDefaultOption("ProjectiveReconstruction.min_num_tracks", &ro.min_num_tracks,
                           "fewer tracks than this is a failure");
  manager.AddDefaultOption("ProjectiveReconstruction.initialization", &options.initialization,
                           "pair (the pair with most parallax, default) or factorization (a "
                           "complete block of views by Sturm-Triggs)");
  manager.AddDefaultOption("ProjectiveReconstruction.max_factorization_views",
                           &ro.max_factorization_views,
                           "views in the initial complete block factorized (initialization "
                           "factorization)");
  AddProjectiveBundleAdjustmentOptions(&manager, &ba);
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    if (!options.Check()) throw InputError("invalid options (see quarch projective_reconstructor -h)");
    RunProjectiveReconstructorImpl(options, std::cout);
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

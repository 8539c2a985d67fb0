#include "plugin/exe/projective_bundle_adjuster.h"

#include <cstdlib>
#include <iostream>

#include "calib/util/check.h"
#include "plugin/projective_json.h"

namespace quarch {

bool ProjectiveBundleAdjusterCommandOptions::Check() const {
  return !input_path.empty() && !output_path.empty() && bundle_adjustment.Check();
}

ProjectiveBundleAdjustmentSummary RunProjectiveBundleAdjusterImpl(
    const ProjectiveBundleAdjusterCommandOptions& options, std::ostream& out) {
  THROW_CHECK(options.bundle_adjustment.Check()) << "invalid bundle adjustment options";
  nlohmann::json input_report;
  ProjectiveReconstruction rec = ReadProjectiveReconstructionJson(options.input_path, &input_report);
  if (rec.observations.empty() || rec.points.empty()) {
    throw InputError(StrCat(options.input_path, ": no points or observations to adjust"));
  }
  out << "Input: " << rec.num_views() << " views, " << rec.num_points() << " points, "
      << rec.observations.size() << " observations\n";
  ProjectiveBundleAdjustmentSummary summary;
  if (!ProjectiveBundleAdjust(options.bundle_adjustment, &rec, &summary)) {
    throw InputError(StrCat("projective bundle adjustment failed: ", summary.message));
  }
  out << summary.Summary() << "\n";
  nlohmann::json report = {
      {"input_path", options.input_path},
      {"bundle_adjustment",
       {{"initial_rms_px", summary.initial_rms_px},
        {"first_pass_rms_px", summary.first_pass_rms_px},
        {"final_rms_px", summary.final_rms_px},
        {"outlier_threshold_px", summary.outlier_threshold_px},
        {"num_observations_removed", summary.num_observations_removed},
        {"num_points_removed", summary.num_points_removed},
        {"num_iterations", summary.num_iterations},
        {"num_negative_depths", summary.num_negative_depths},
        {"seconds", summary.seconds},
        {"message", summary.message}}},
  };
  if (!input_report.is_null()) report["input_report"] = input_report;
  WriteProjectiveReconstructionJson(options.output_path, rec, report);
  out << "Wrote " << options.output_path << " (" << rec.num_views() << " views, "
      << rec.num_points() << " points)\n";
  return summary;
}

void AddProjectiveBundleAdjustmentOptions(OptionManager* manager,
                                          ProjectiveBundleAdjustmentOptions* ba) {
  manager->AddDefaultOption("ProjectiveBundleAdjustment.loss_scale_px", &ba->loss_scale_px,
                            "scale of the robust (Huber) loss, pixels");
  manager->AddDefaultOption("ProjectiveBundleAdjustment.outlier_threshold_px",
                            &ba->outlier_threshold_px,
                            "observations above this reprojection error are removed, pixels "
                            "(<= 0: no removal, one pass)");
  manager->AddDefaultOption("ProjectiveBundleAdjustment.max_num_iterations",
                            &ba->max_num_iterations, "Ceres iterations per pass");
  manager->AddDefaultOption("ProjectiveBundleAdjustment.slow_progress_tolerance",
                            &ba->slow_progress_tolerance,
                            "a pass also stops when its cost fell by less than this (relative) "
                            "over the last slow_progress_iterations accepted steps (<= 0: off)");
  manager->AddDefaultOption("ProjectiveBundleAdjustment.slow_progress_iterations",
                            &ba->slow_progress_iterations,
                            "the window of the slow-progress stop, accepted steps (>= 1)");
  manager->AddDefaultOption("ProjectiveBundleAdjustment.num_threads", &ba->num_threads,
                            "threads (-1: all cores)");
  manager->AddDefaultOption("ProjectiveBundleAdjustment.verbose", &ba->verbose,
                            "print Ceres' progress");
}

int RunProjectiveBundleAdjuster(int argc, char** argv) {
  ProjectiveBundleAdjusterCommandOptions options;
  auto& ba = options.bundle_adjustment;
  OptionManager manager(
      "projective_bundle_adjuster",
      "Refines a projective reconstruction JSON (cameras, points, observations) by robust "
      "projective bundle adjustment: a Huber pass, removal of the observations above the "
      "threshold, a final pass.");
  manager.AddRequiredOption("input_path", &options.input_path,
                            "projective reconstruction JSON with points and observations");
  manager.AddRequiredOption("output_path", &options.output_path, "refined JSON to write");
  AddProjectiveBundleAdjustmentOptions(&manager, &ba);
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    if (!options.Check()) throw InputError("invalid options (see quarch projective_bundle_adjuster -h)");
    RunProjectiveBundleAdjusterImpl(options, std::cout);
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

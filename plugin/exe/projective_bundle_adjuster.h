// quarch projective_bundle_adjuster: refines a projective reconstruction JSON
// (cameras, points and observations; the format of plugin/projective_json.h)
// by the robust projective bundle adjustment of projective/bundle_adjustment.h,
// like `colmap bundle_adjuster` does for a metric model. For users with their
// own projective front end, and to refine a reconstruction before
// calibrate_projective.
#pragma once

#include <ostream>
#include <string>

#include "plugin/util/option_manager.h"
#include "projective/bundle_adjustment.h"

namespace quarch {

struct ProjectiveBundleAdjusterCommandOptions {
  std::string input_path;   // required: projective reconstruction JSON with observations
  std::string output_path;  // required: refined JSON (may equal input_path)
  ProjectiveBundleAdjustmentOptions bundle_adjustment;

  bool Check() const;
};

// Reads, refines, writes. Throws InputError on bad input (no observations, an
// observation behind a camera that no sign choice fixes is kept) and when
// Ceres returns an unusable solution (then nothing is written).
ProjectiveBundleAdjustmentSummary RunProjectiveBundleAdjusterImpl(
    const ProjectiveBundleAdjusterCommandOptions& options, std::ostream& out);

// The --ProjectiveBundleAdjustment.* options (loss_scale_px,
// outlier_threshold_px, max_num_iterations, num_threads, verbose) of every
// command that runs a projective BA.
void AddProjectiveBundleAdjustmentOptions(OptionManager* manager,
                                          ProjectiveBundleAdjustmentOptions* options);

int RunProjectiveBundleAdjuster(int argc, char** argv);

}  // namespace quarch

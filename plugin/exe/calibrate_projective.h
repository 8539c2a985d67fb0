// quarch calibrate_projective: self-calibration of a projective reconstruction
// read from the JSON format of plugin/projective_json.h.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "calib/self_calibration.h"

namespace quarch {

struct CalibrateProjectiveOptions {
  std::string input_path;   // projective reconstruction JSON (required)
  std::string output_path;  // result JSON (required)
  // quarch_multistart (the library's default), quarch_star_m, quarch_m,
  // quarc_m or daq_branch_and_prune.
  std::string method = "quarch_multistart";
  // QUARCH plane SDP: log_det (19, default) or max_margin (17).
  std::string quarch_sdp = "log_det";
  // Orientation prior: "" for consecutive views under 120 degrees (the
  // default), or a comma-separated list "i-j:under,k-l:over" of view indices.
  std::string orientation_pairs;
  // When orientation_pairs is empty: "consecutive" (views i, i + 1 in the
  // file's order; projective_reconstructor writes them by image_id) or
  // "view_graph" (a maximum spanning tree of the views weighted by the points
  // they share; needs observations).
  std::string orientation_prior = "consecutive";
  // Views that give the plane at infinity and the DIAC, comma-separated view
  // indices ("" = all); every view is upgraded.
  std::string calibration_views;
  // Normalise image coordinates by the image size before self-calibration.
  bool normalize_image_coordinates = true;
  // Whiten the input frame first when its stacked cameras' condition number
  // exceeds this (SelfCalibrationOptions::max_frame_condition; 0: never).
  double max_frame_condition = 1e6;
  // The daq_branch_and_prune method's search (--DaqBranchAndPrune.*), and
  // the focal_max of its second search (SelfCalibrationOptions::
  // daq_retry_focal_max).
  DaqBranchAndPruneOptions daq_branch_and_prune;
  double daq_retry_focal_max = 10.0;

  bool Check() const;
};

// Parses "0-1:under,2-5:over" into pairs; throws InputError on bad syntax or
// indices outside [0, num_views).
std::vector<OrientedPair> ParseOrientationPairs(const std::string& text, int num_views);

// Pairs of a maximum spanning tree of the views, weighted by the number of
// points two views both observe (views that share many points are rarely
// 120 degrees apart). Empty without observations.
std::vector<std::pair<int, int>> CovisibilitySpanningTree(const ProjectiveReconstruction& rec);

// The result as JSON (the output format of the command, documented in README).
nlohmann::json SelfCalibrationResultToJson(const SelfCalibrationResult& result,
                                           const ProjectiveReconstruction& reconstruction);

// One line per stage: name, seconds, message.
void PrintSelfCalibrationStages(const SelfCalibrationResult& result, std::ostream& out);

// Runs the command; writes the JSON (also on a self-calibration failure, with
// its status) and returns the result. Throws InputError on bad input.
SelfCalibrationResult RunCalibrateProjectiveImpl(const CalibrateProjectiveOptions& options,
                                                 std::ostream& out);

int RunCalibrateProjective(int argc, char** argv);

}  // namespace quarch

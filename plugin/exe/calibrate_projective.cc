#include "plugin/exe/calibrate_projective.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "calib/util/check.h"
#include "calib/util/timer.h"
#include "plugin/exe/self_calibrator.h"
#include "plugin/projective_json.h"
#include "plugin/util/option_manager.h"

namespace quarch {

bool CalibrateProjectiveOptions::Check() const {
  SelfCalibrationMethod m;
  return !input_path.empty() && !output_path.empty() &&
         SelfCalibrationMethodFromString(method, &m) &&
         (quarch_sdp == "log_det" || quarch_sdp == "max_margin") &&
         (orientation_prior == "consecutive" || orientation_prior == "view_graph") &&
         max_frame_condition >= 0 && daq_branch_and_prune.Check() &&
         !std::isnan(daq_retry_focal_max);
}

std::vector<OrientedPair> ParseOrientationPairs(const std::string& text, int num_views) {
  std::vector<OrientedPair> pairs;
  std::stringstream all(text);
  std::string item;
  while (std::getline(all, item, ',')) {
    if (item.empty()) continue;
    OrientedPair p;
    char dash = 0, colon = 0;
    std::string kind;
    std::stringstream s(item);
    if (!(s >> p.i >> dash >> p.j >> colon >> kind) || dash != '-' || colon != ':' ||
        (kind != "under" && kind != "over")) {
      throw InputError(StrCat("--SelfCalibration.orientation_pairs: cannot parse \"", item,
                              "\" (expected i-j:under or i-j:over)"));
    }
    if (p.i < 0 || p.j < 0 || p.i >= num_views || p.j >= num_views || p.i == p.j) {
      throw InputError(StrCat("--SelfCalibration.orientation_pairs: \"", item,
                              "\" names views outside 0..", num_views - 1, " or a self pair"));
    }
    p.over_120 = kind == "over";
    pairs.push_back(p);
  }
  return pairs;
}

std::vector<std::pair<int, int>> CovisibilitySpanningTree(const ProjectiveReconstruction& rec) {
  std::vector<std::vector<int>> views_of_point(rec.num_points());
  for (const auto& o : rec.observations) views_of_point[o.point].push_back(o.view);
  std::map<std::pair<int, int>, int> shared;
  for (auto& views : views_of_point) {
    std::sort(views.begin(), views.end());
    views.erase(std::unique(views.begin(), views.end()), views.end());
    for (size_t a = 0; a < views.size(); ++a)
      for (size_t b = a + 1; b < views.size(); ++b) ++shared[{views[a], views[b]}];
  }
  std::vector<std::pair<std::pair<int, int>, double>> edges;
  for (const auto& [pair, count] : shared) edges.push_back({pair, static_cast<double>(count)});
  return MaximumSpanningTree(rec.num_views(), edges);
}

namespace {

template <typename Derived>
nlohmann::json Rows(const Eigen::MatrixBase<Derived>& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

}  // namespace

nlohmann::json SelfCalibrationResultToJson(const SelfCalibrationResult& result,
                                           const ProjectiveReconstruction& rec) {
  nlohmann::json j;
  j["format"] = "quarch.self_calibration";
  j["version"] = 1;
  j["status"] = SelfCalibrationStatusToString(result.status);
  j["message"] = result.message;
  j["success"] = result.success();
  j["image_size"] = {{"width", rec.width}, {"height", rec.height}};
  if (result.success()) {
    const Eigen::Matrix3d& K = result.K;
    j["K"] = Rows(K);
    j["intrinsics"] = {{"fx", K(0, 0)}, {"fy", K(1, 1)}, {"cx", K(0, 2)},
                       {"cy", K(1, 2)}, {"skew", K(0, 1)}, {"aspect_ratio", K(1, 1) / K(0, 0)}};
    j["plane_at_infinity"] = Rows(result.plane_at_infinity.transpose())[0];
    j["initial_plane"] = Rows(result.initial_plane.transpose())[0];
    j["upgrade_H"] = Rows(result.H);
    j["camera_signs"] = result.camera_signs;
    nlohmann::json cameras = nlohmann::json::array();
    for (size_t i = 0; i < result.metric_cameras.size(); ++i) {
      nlohmann::json cam;
      if (i < rec.views.size()) {
        cam["image_id"] = rec.views[i].image_id;
        cam["name"] = rec.views[i].name;
      }
      cam["P"] = Rows(result.metric_cameras[i]);
      if (i < result.metric_decompositions.size()) {
        const CameraDecomposition& d = result.metric_decompositions[i];
        cam["K"] = Rows(d.K);
        cam["R"] = Rows(d.R);
        cam["t"] = Rows(d.t.transpose())[0];
      }
      cameras.push_back(cam);
    }
    j["metric_cameras"] = cameras;
    nlohmann::json points = nlohmann::json::array();
    for (const auto& X : result.metric_points) points.push_back({X(0), X(1), X(2)});
    j["metric_points"] = points;
  }
  j["diagnostics"] = {
      {"initial_cost", result.initial_cost},
      {"final_cost", result.final_cost},
      {"iterations", result.iterations},
      {"termination", TerminationTypeToString(result.termination_type)},
      {"min_lmi_eigenvalue_initial", result.min_lmi_eigenvalue_initial},
      {"min_lmi_eigenvalue_final", result.min_lmi_eigenvalue_final},
      {"min_lmi_eigenvalue_iterates", result.min_lmi_eigenvalue_iterates},
      {"diac_relative_residual", result.diac_relative_residual},
      {"diac_null_space_ratio", result.diac_null_space_ratio},
  };
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& s : result.stages) {
    stages.push_back({{"name", s.name}, {"seconds", s.seconds}, {"message", s.message}});
  }
  j["stages"] = stages;
  j["total_seconds"] = result.total_seconds;
  return j;
}

void PrintSelfCalibrationStages(const SelfCalibrationResult& result, std::ostream& out) {
  const std::ios::fmtflags flags = out.flags();
  const std::streamsize precision = out.precision();
  for (const auto& s : result.stages) {
    out << "  " << std::left << std::setw(24) << s.name << std::right << std::fixed
        << std::setprecision(4) << s.seconds << " s" << (s.message.empty() ? "" : "  ")
        << s.message << "\n";
  }
  out.flags(flags);
  out.precision(precision);
}

SelfCalibrationResult RunCalibrateProjectiveImpl(const CalibrateProjectiveOptions& options,
                                                 std::ostream& out) {
  SelfCalibrationOptions sc;
  if (!SelfCalibrationMethodFromString(options.method, &sc.method)) {
    throw InputError(StrCat("--SelfCalibration.method: unknown method \"", options.method,
                            "\" (quarch_multistart, quarch_star_m, quarch_m, quarc_m or "
                            "daq_branch_and_prune)"));
  }
  if (!options.daq_branch_and_prune.Check()) {
    throw InputError("--DaqBranchAndPrune.*: invalid bounds or tolerances (focal_min > 0, "
                     "focal_max > focal_min, skew_max >= 0, principal_point_max >= 0, "
                     "min_box_width > 0, max_boxes >= 1, max_boxes_without_improvement >= 0)");
  }
  sc.daq_branch_and_prune = options.daq_branch_and_prune;
  sc.daq_retry_focal_max = options.daq_retry_focal_max;
  if (options.quarch_sdp == "log_det") {
    sc.quarch_sdp = QuarchPlaneSdp::kLogDet;
  } else if (options.quarch_sdp == "max_margin") {
    sc.quarch_sdp = QuarchPlaneSdp::kMaxMargin;
  } else {
    throw InputError(StrCat("--SelfCalibration.quarch_sdp: unknown \"", options.quarch_sdp,
                            "\" (log_det or max_margin)"));
  }
  sc.normalize_image_coordinates = options.normalize_image_coordinates;
  if (!(options.max_frame_condition >= 0)) {
    throw InputError("--SelfCalibration.max_frame_condition: must be >= 0 (0: never)");
  }
  sc.max_frame_condition = options.max_frame_condition;

  Timer timer;
  const ProjectiveReconstruction rec = ReadProjectiveReconstructionJson(options.input_path);
  const double read_seconds = timer.ElapsedSeconds();
  sc.orientation_pairs = ParseOrientationPairs(options.orientation_pairs, rec.num_views());
  {
    std::stringstream all(options.calibration_views);
    std::string item;
    while (std::getline(all, item, ',')) {
      if (item.empty()) continue;
      size_t used = 0;
      int v = -1;
      try {
        v = std::stoi(item, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != item.size() || v < 0 || v >= rec.num_views()) {
        throw InputError(StrCat("--SelfCalibration.calibration_views: \"", item,
                                "\" is not a view index in 0..", rec.num_views() - 1));
      }
      sc.calibration_views.push_back(v);
    }
  }
  std::string prior = options.orientation_pairs.empty() ? options.orientation_prior : "given";
  if (prior == "view_graph") {
    if (rec.observations.empty()) {
      throw InputError(StrCat(options.input_path, ": --SelfCalibration.orientation_prior "
                              "view_graph needs observations"));
    }
    sc.orientation_pairs = PairsUnder120(CovisibilitySpanningTree(rec));
  }

  out << "Projective reconstruction: " << rec.num_views() << " views, " << rec.num_points()
      << " points, " << rec.observations.size() << " observations, image "
      << rec.width << " x " << rec.height << "\n";
  out << "Method: " << SelfCalibrationMethodToString(sc.method) << ", orientation prior "
      << prior
      << (prior == "consecutive" ? "" : StrCat(" (", sc.orientation_pairs.size(), " pairs)"))
      << "\n";
  const SelfCalibrationResult result = SelfCalibrate(rec, sc);

  nlohmann::json j = SelfCalibrationResultToJson(result, rec);
  j["input_path"] = options.input_path;
  j["options"] = {{"method", SelfCalibrationMethodToString(sc.method)},
                  {"quarch_sdp", options.quarch_sdp},
                  {"orientation_prior", prior},
                  {"orientation_pairs", [&] {
                     nlohmann::json pairs = nlohmann::json::array();
                     for (const auto& p : sc.orientation_pairs)
                       pairs.push_back({{"i", p.i}, {"j", p.j}, {"over_120_degrees", p.over_120}});
                     return pairs;
                   }()},
                  {"calibration_views", sc.calibration_views},
                  {"normalize_image_coordinates", options.normalize_image_coordinates},
                  {"max_frame_condition", options.max_frame_condition},
                  {"daq_retry_focal_max", options.daq_retry_focal_max}};
  j["read_seconds"] = read_seconds;
  WriteJsonFileAtomically(options.output_path, j);

  PrintSelfCalibrationStages(result, out);
  if (result.success()) {
    const Eigen::Matrix3d& K = result.K;
    out << "K: fx " << K(0, 0) << "  fy " << K(1, 1) << "  cx " << K(0, 2) << "  cy "
        << K(1, 2) << "  skew " << K(0, 1) << "\n";
  }
  out << "Status: " << SelfCalibrationStatusToString(result.status)
      << (result.message.empty() ? "" : ": ") << result.message << "\n";
  out << "Wrote " << options.output_path << "\n";
  return result;
}

int RunCalibrateProjective(int argc, char** argv) {
  CalibrateProjectiveOptions options;
  OptionManager manager(
      "calibrate_projective",
      "Self-calibrates one camera with constant intrinsics from a projective reconstruction "
      "(JSON, see README): K, skew, plane at infinity, the 4x4 metric upgrade and the metric "
      "cameras K [R | t], written as JSON.");
  manager.AddRequiredOption("input_path", &options.input_path,
                            "projective reconstruction JSON");
  manager.AddRequiredOption("output_path", &options.output_path, "result JSON");
  manager.AddDefaultOption("SelfCalibration.method", &options.method,
                           "quarch_multistart (several starts in the QUARCH set, default), "
                           "quarch_star_m (QUARCH*M), quarch_m (QUARCH-M), quarc_m (QUARC-M) or "
                           "daq_branch_and_prune (the second paper's global DAQ search)");
  manager.AddDefaultOption("SelfCalibration.quarch_sdp", &options.quarch_sdp,
                           "QUARCH plane: log_det (SDP (19)) or max_margin (SDP (17))");
  manager.AddDefaultOption("SelfCalibration.orientation_pairs", &options.orientation_pairs,
                           "empty: consecutive views under 120 degrees; or \"i-j:under,k-l:over\" "
                           "(view indices from 0)");
  manager.AddDefaultOption("SelfCalibration.orientation_prior", &options.orientation_prior,
                           "without orientation_pairs: consecutive (views i, i+1 under 120 "
                           "degrees) or view_graph (maximum spanning tree on shared points)");
  manager.AddDefaultOption("SelfCalibration.calibration_views", &options.calibration_views,
                           "empty: all; or \"0,3,4\": the views whose infinite homographies "
                           "give the plane at infinity and K (every view is upgraded)");
  manager.AddDefaultOption("SelfCalibration.normalize_image_coordinates",
                           &options.normalize_image_coordinates,
                           "normalise image coordinates by the image size first (1/0)");
  manager.AddDefaultOption("SelfCalibration.max_frame_condition", &options.max_frame_condition,
                           "whiten the input frame first when its stacked cameras' condition "
                           "number exceeds this (0: never)");
  AddDaqBranchAndPruneOptions(&manager, &options.daq_branch_and_prune,
                              &options.daq_retry_focal_max);
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    const SelfCalibrationResult result = RunCalibrateProjectiveImpl(options, std::cout);
    if (!result.success()) {
      std::cerr << "ERROR: self-calibration failed: "
                << SelfCalibrationStatusToString(result.status) << ": " << result.message
                << std::endl;
      return EXIT_FAILURE;
    }
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

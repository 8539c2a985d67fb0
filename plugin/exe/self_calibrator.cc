#include "plugin/exe/self_calibrator.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <numeric>
#include <set>

#include "calib/intrinsics_covariance.h"
#include "calib/util/check.h"
#include "calib/util/timer.h"
#include "plugin/camera_models.h"
#include "plugin/database.h"
#include "plugin/exe/calibrate_projective.h"
#include "plugin/exe/projective_bundle_adjuster.h"
#include "plugin/exe/projective_reconstructor.h"
#include "plugin/metric_model.h"
#include "plugin/model.h"
#include "plugin/projective_input_from_database.h"
#include "plugin/projective_json.h"
#include "plugin/util/option_manager.h"

namespace quarch {
namespace {

constexpr double kPi = 3.14159265358979323846;

void PrintHeading(std::ostream& log, const std::string& title) {
  log << "\n" << std::string(80, '=') << "\n" << title << "\n" << std::string(80, '=') << "\n";
}

double RotationAngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / kPi;
}

// JSON has no infinity: a non-finite number (e.g. an undetermined
// parameter's deviation) is null.
nlohmann::json JsonNumber(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

nlohmann::json KToJson(const Eigen::Matrix3d& K) {
  return {{"fx", K(0, 0)}, {"fy", K(1, 1)}, {"cx", K(0, 2)}, {"cy", K(1, 2)}, {"skew", K(0, 1)}};
}

// Refuses two-view geometries that are mostly planar or panoramic.
void CheckTwoViewDegeneracy(const DatabaseContents& db, const std::vector<int64_t>& camera_ids,
                            double max_fraction, nlohmann::json* report) {
  const std::set<int64_t> cameras(camera_ids.begin(), camera_ids.end());
  std::map<int64_t, bool> of_camera;
  for (const auto& image : db.images) {
    of_camera[image.image_id] = cameras.count(image.camera_id) > 0;
  }
  int with_inliers = 0, planar = 0, panoramic = 0, either = 0;
  for (const auto& g : db.two_view_geometries) {
    if (g.inlier_matches.rows() == 0) continue;
    if (!of_camera[g.image_id1] || !of_camera[g.image_id2]) continue;
    ++with_inliers;
    switch (static_cast<TwoViewGeometryConfig>(g.config)) {
      case TwoViewGeometryConfig::kPlanar: ++planar; break;
      case TwoViewGeometryConfig::kPanoramic: ++panoramic; break;
      case TwoViewGeometryConfig::kPlanarOrPanoramic: ++either; break;
      default: break;
    }
  }
  (*report)["two_view_configs"] = {{"pairs_with_inliers", with_inliers},
                                   {"planar", planar},
                                   {"panoramic", panoramic},
                                   {"planar_or_panoramic", either}};
  if (with_inliers == 0) return;
  const int degenerate = planar + panoramic + either;
  if (degenerate > max_fraction * with_inliers) {
    std::string what = "a planar scene or a pure rotation";
    if (panoramic > planar + either) what = "a pure rotation (the camera centre does not move)";
    if (planar > panoramic + either) what = "a planar scene";
    throw InputError(StrCat("degenerate motion: ", degenerate, " of ", with_inliers,
                            " image pairs are planar or panoramic (COLMAP's two-view "
                            "configurations), i.e. ", what,
                            "; self-calibration needs a 3D scene seen from moving centres"));
  }
}

// Removes `views` (indices, any order) from `metric`, with their
// observations; the others keep their order.
void DropViews(const std::vector<int>& views, MetricReconstruction* metric) {
  if (views.empty()) return;
  std::vector<int> new_index(metric->num_views(), -1);
  std::vector<MetricView> kept;
  for (int v = 0; v < metric->num_views(); ++v) {
    if (std::find(views.begin(), views.end(), v) != views.end()) continue;
    new_index[v] = static_cast<int>(kept.size());
    kept.push_back(metric->views[v]);
  }
  std::vector<ProjectiveObservation> observations;
  for (auto o : metric->observations) {
    if (new_index[o.view] < 0) continue;
    o.view = new_index[o.view];
    observations.push_back(o);
  }
  metric->views = std::move(kept);
  metric->observations = std::move(observations);
}

}  // namespace

OutputCameraModel ResolveOutputCameraModel(const std::string& requested, int database_model_id) {
  if (requested != "auto") return {requested, {}};
  const CameraModelInfo* info = FindCameraModel(database_model_id);
  if (info != nullptr && (info->name.find("FISHEYE") != std::string::npos || info->name == "FOV")) {
    // The projective front end and the self-calibration need perspective
    // images (a pinhole camera with mild distortion, refined in the metric
    // BA); a fisheye lens's images are not, and no output model here is one.
    throw InputError(StrCat(
        "the database camera is ", info->name,
        ", a fisheye model: quarch self-calibrates perspective cameras (pinhole with mild "
        "distortion); pass --SelfCalibration.camera_model OPENCV to try anyway"));
  }
  if (info == nullptr || info->extra_params_idxs.empty()) return {"PINHOLE", {}};
  // OPENCV's extra parameters: k1, k2, p1, p2. (All free for OPENCV and the
  // others: tangential terms correlate with the principal point, so they are
  // freed only where the database model has them or more.)
  if (info->name == "SIMPLE_RADIAL") return {"OPENCV", {1, 2, 3}};
  if (info->name == "RADIAL") return {"OPENCV", {2, 3}};
  return {"OPENCV", {}};
}

bool SelfCalibratorOptions::Check() const {
  MetricCameraModel m;
  return !database_path.empty() && !output_path.empty() &&
         (output_type == "BIN" || output_type == "TXT") &&
         (camera_model == "auto" || MetricCameraModelFromName(camera_model, &m)) &&
         (orientation_prior == "view_graph" || orientation_prior == "consecutive") &&
         max_degenerate_pair_fraction >= 0 && min_rotation_deg >= 0 && retry_calibration_views >= 0 &&
         retry_min_agreeing_fraction >= 0 && retry_min_agreeing_fraction <= 1 &&
         max_aspect_ratio >= 1 && max_relative_skew >= 0 && min_kept_observation_fraction <= 1 &&
         projective.Check() &&
         metric_ba.Check() && metric_registration.Check() && daq_branch_and_prune.Check() &&
         !std::isnan(daq_retry_focal_max);
}

void AddDaqBranchAndPruneOptions(OptionManager* manager, DaqBranchAndPruneOptions* options,
                                 double* retry_focal_max) {
  manager->AddDefaultOption("DaqBranchAndPrune.use_chirality", &options->use_chirality,
                            "add Omega >= 0 and the chirality LMIs (13) (consecutive views under "
                            "90 degrees apart; the paper's variant B) (1/0)");
  manager->AddDefaultOption("DaqBranchAndPrune.focal_min", &options->bounds.focal_min,
                            "smallest fx, fy searched (normalised image coordinates: pixels / "
                            "((width + height) / 2))");
  manager->AddDefaultOption("DaqBranchAndPrune.focal_max", &options->bounds.focal_max,
                            "largest fx, fy searched (normalised)");
  manager->AddDefaultOption("DaqBranchAndPrune.retry_focal_max", retry_focal_max,
                            "when no DAQ is found within the bounds or the one found is at them, "
                            "search again with focal_max raised to this (telephoto lenses; <= "
                            "focal_max: no second search)");
  manager->AddDefaultOption("DaqBranchAndPrune.skew_max", &options->bounds.skew_max,
                            "largest |skew| searched (normalised)");
  manager->AddDefaultOption("DaqBranchAndPrune.principal_point_max",
                            &options->bounds.principal_point_max,
                            "largest |cx|, |cy| from the image centre searched (normalised)");
  manager->AddDefaultOption("DaqBranchAndPrune.min_box_width", &options->min_box_width,
                            "the search's resolution in the entries of the DIAC");
  manager->AddDefaultOption("DaqBranchAndPrune.max_boxes", &options->max_boxes,
                            "the budget of boxes evaluated");
  manager->AddDefaultOption("DaqBranchAndPrune.max_boxes_without_improvement",
                            &options->max_boxes_without_improvement,
                            "stop when this many boxes were evaluated since the result last "
                            "improved (0: never; not with exhaustive)");
  manager->AddDefaultOption("DaqBranchAndPrune.exhaustive", &options->exhaustive,
                            "go on until every box is discarded or at min_box_width (1/0; "
                            "default: stop when the lowest-cost box reaches it)");
  manager->AddDefaultOption("DaqBranchAndPrune.refine_every_witness",
                            &options->refine_every_witness,
                            "refine the witness of every box kept alive, not only each new best "
                            "(1/0)");
}

std::vector<std::pair<int, int>> MaximumSpanningTree(
    int num_views, const std::vector<std::pair<std::pair<int, int>, double>>& edges) {
  std::vector<size_t> order(edges.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (edges[a].second != edges[b].second) return edges[a].second > edges[b].second;
    return edges[a].first < edges[b].first;
  });
  std::vector<int> parent(num_views);
  std::iota(parent.begin(), parent.end(), 0);
  std::function<int(int)> find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<std::pair<int, int>> tree;
  for (size_t k : order) {
    int i = edges[k].first.first, j = edges[k].first.second;
    if (i == j || i < 0 || j < 0 || i >= num_views || j >= num_views) continue;
    const int ri = find(i), rj = find(j);
    if (ri == rj) continue;
    parent[ri] = rj;
    tree.emplace_back(std::min(i, j), std::max(i, j));
  }
  std::sort(tree.begin(), tree.end());
  return tree;
}

std::string IntrinsicsUncertaintyRefusal(const IntrinsicsCovariance& cov,
                                         const std::vector<std::string>& param_names,
                                         double max_relative_stddev) {
  if (!(max_relative_stddev > 0)) return "";
  if (!cov.success) {
    return StrCat("could not tell how well the images determine the camera (", cov.message,
                  "); --SelfCalibration.max_intrinsics_relative_stddev 0 accepts the camera "
                  "unchecked");
  }
  if (cov.max_relative_stddev <= max_relative_stddev) return "";
  const int p = cov.max_relative_stddev_param;
  return StrCat(
      "degenerate motion: the images do not determine the camera (standard deviation of ",
      p >= 0 && p < static_cast<int>(param_names.size()) ? param_names[p] : std::string("a parameter"),
      " ", 100.0 * cov.max_relative_stddev, " % of the focal length, more than ",
      100.0 * max_relative_stddev,
      " %; --SelfCalibration.max_intrinsics_relative_stddev): the motion is close to critical "
      "for self-calibration, e.g. a level orbit or rotations about one axis; add views from "
      "other heights or tilts");
}

bool OtherSelfCalibrationMethod(SelfCalibrationMethod method, SelfCalibrationMethod* other) {
  if (method == SelfCalibrationMethod::kQuarchMultistart) {
    *other = SelfCalibrationMethod::kDaqBranchAndPrune;
    return true;
  }
  if (method == SelfCalibrationMethod::kDaqBranchAndPrune) {
    *other = SelfCalibrationMethod::kQuarchMultistart;
    return true;
  }
  return false;
}

std::string SelfCalibrationFailureHint(SelfCalibrationStatus status,
                                       SelfCalibrationMethod method, bool other_method_tried) {
  const std::string other_name = method == SelfCalibrationMethod::kDaqBranchAndPrune
                                     ? "--SelfCalibration.method quarch_multistart"
                                     : "--SelfCalibration.method daq_branch_and_prune";
  // "<sep> or try X", or once tried "; X was tried too and did no better".
  auto or_other = [&](const char* sep) {
    return other_method_tried ? StrCat("; ", other_name, " was tried too and did no better")
                              : StrCat(sep, " or try ", other_name);
  };
  switch (status) {
    case SelfCalibrationStatus::kNoFeasibleDaq:
    case SelfCalibrationStatus::kDaqAtBounds:
      return StrCat("; --DaqBranchAndPrune.focal_min, focal_max, skew_max, principal_point_max "
                    "and retry_focal_max set the bounds", or_other(";"));
    case SelfCalibrationStatus::kQuarcInfeasible:
    case SelfCalibrationStatus::kQuarchInfeasible:
      return StrCat("; no plane at infinity agrees with the orientation prior (the pairs of "
                    "report.json's orientation_prior less than 120 degrees apart): the images "
                    "determine the camera poorly (too few views, a narrow field of view or "
                    "little rotation); add views from other positions", or_other(","));
    case SelfCalibrationStatus::kDiacNotPositiveDefinite:
      return StrCat("; the plane at infinity found gives no real camera: the images determine "
                    "the camera poorly (too few views, a narrow field of view or little "
                    "rotation); add views from other positions", or_other(","));
    default:
      return "";
  }
}

std::string KeptObservationsRefusal(const MetricBundleAdjustmentSummary& summary,
                                    double min_kept_fraction) {
  if (!(min_kept_fraction > 0) || summary.num_observations_input <= 0) return "";
  const double kept =
      static_cast<double>(summary.num_observations_kept) / summary.num_observations_input;
  if (kept >= min_kept_fraction) return "";
  return StrCat("the self-calibrated camera does not explain the images: the metric bundle "
                "adjustment kept only ", summary.num_observations_kept, " of ",
                summary.num_observations_input, " observations (", 100.0 * kept,
                " %, fewer than ", 100.0 * min_kept_fraction,
                " %; --SelfCalibration.min_kept_observation_fraction), the rest too far from "
                "their points or behind their camera; the images do not determine the camera, "
                "e.g. too narrow a field of view, or the self-calibration found a wrong one "
                "(try another --SelfCalibration.method)");
}

std::string DistortionWarning(const DistortionCheckResult& check) {
  if (!check.ran || !check.distortion_found) return "";
  return StrCat("the images show lens distortion the PINHOLE camera cannot model (k1 ", check.k1,
                " moves the farthest points by ", check.max_displacement_px,
                " px; the focal length moves by ", 100.0 * check.relative_focal_change,
                " % when it is modelled): the model written is likely biased; calibrate with "
                "--SelfCalibration.camera_model OPENCV, or extract features with "
                "--ImageReader.camera_model SIMPLE_RADIAL (COLMAP's default)");
}

SelfCalibratorResult RunSelfCalibratorImpl(const SelfCalibratorOptions& options,
                                           std::ostream& log) {
  if (!options.Check()) {
    throw InputError("invalid options (see quarch self_calibrator -h)");
  }
  Timer total;
  SelfCalibratorResult result;
  nlohmann::json& report = result.report;
  nlohmann::json timings;
  report["format"] = "quarch.self_calibrator_report";
  report["version"] = 1;
  report["database_path"] = options.database_path;

  // 1. Database.
  PrintHeading(log, "Reading the database");
  Timer timer;
  const DatabaseContents db = ReadDatabase(options.database_path);
  ProjectiveInputFromDatabaseOptions from_db;
  from_db.camera_id = options.camera_id;
  ProjectiveInputFromDatabaseReport db_report;
  const ProjectiveInput input = ProjectiveInputFromDatabase(db, from_db, &db_report);
  const DatabaseCamera& db_camera = *db.FindCamera(db_report.camera_id);
  const bool merged_cameras = db_report.camera_ids.size() > 1;
  log << db.images.size() << " images, " << db.cameras.size() << " camera(s); "
      << (merged_cameras ? StrCat(db_report.camera_ids.size(), " identical cameras as one (the "
                                  "same model, size and parameters: COLMAP's camera per image)")
                         : StrCat("camera ", db_report.camera_id))
      << " (" << CameraModelIdToName(db_camera.model_id) << ", "
      << input.width << " x " << input.height << "): " << input.images.size()
      << " images with keypoints, " << db_report.num_pairs << " verified pairs\n";
  report["camera_id"] = db_report.camera_id;
  report["camera_ids"] = db_report.camera_ids;
  report["image_size"] = {{"width", input.width}, {"height", input.height}};
  report["num_database_images"] = db.images.size();
  const OutputCameraModel output_camera =
      ResolveOutputCameraModel(options.camera_model, db_camera.model_id);
  const std::string& camera_model = output_camera.name;
  if (options.camera_model == "auto") {
    const CameraModelInfo& out_info = GetCameraModel(CameraModelNameToId(camera_model));
    std::string held;
    for (int k : output_camera.fixed_distortion_params) {
      held += StrCat(held.empty() ? "" : ", ", out_info.param_names[out_info.extra_params_idxs[k]]);
    }
    log << "output camera model: " << camera_model << " (auto: the database camera "
        << CameraModelIdToName(db_camera.model_id)
        << (camera_model == "PINHOLE" ? " has no distortion" : " models distortion")
        << (held.empty() ? "" : StrCat("; ", held, " held at 0")) << ")\n";
  }
  CheckTwoViewDegeneracy(db, db_report.camera_ids, options.max_degenerate_pair_fraction, &report);
  timings["read_database"] = timer.ElapsedSeconds();

  // 2. Projective reconstruction.
  PrintHeading(log, "Projective reconstruction");
  timer.Restart();
  ProjectiveReconstruction projective;
  ProjectiveReconstructorReport projective_report;
  const ProjectiveReconstructorStatus pstatus =
      ReconstructProjective(input, options.projective, &projective, &projective_report);
  log << projective_report.Summary() << "\n";
  report["projective"] = ProjectiveReconstructorReportToJson(projective_report, input);
  timings["projective_reconstruction"] = timer.ElapsedSeconds();
  if (pstatus != ProjectiveReconstructorStatus::kSuccess) {
    throw InputError(StrCat("projective reconstruction failed (", ToString(pstatus),
                            "): ", projective_report.message));
  }

  // 3. Orientation prior.
  SelfCalibrationOptions sc;
  if (!options.method.empty() && !SelfCalibrationMethodFromString(options.method, &sc.method)) {
    throw InputError(StrCat("--SelfCalibration.method: unknown method \"", options.method, "\""));
  }
  sc.daq_branch_and_prune = options.daq_branch_and_prune;
  sc.daq_retry_focal_max = options.daq_retry_focal_max;
  sc.multistart_max_aspect_ratio = options.max_aspect_ratio;
  sc.multistart_max_relative_skew = options.max_relative_skew;
  std::map<int64_t, int> view_of_image;
  for (int v = 0; v < projective.num_views(); ++v) view_of_image[projective.views[v].image_id] = v;
  // The view graph: verified inlier counts between registered views.
  std::vector<std::pair<std::pair<int, int>, double>> view_graph;
  for (const auto& pair : input.pairs) {
    auto a = view_of_image.find(input.images[pair.image1].image_id);
    auto b = view_of_image.find(input.images[pair.image2].image_id);
    if (a == view_of_image.end() || b == view_of_image.end()) continue;
    view_graph.push_back({{a->second, b->second}, static_cast<double>(pair.matches.rows())});
  }
  std::vector<std::pair<int, int>> prior_pairs;
  if (options.orientation_prior == "view_graph") {
    prior_pairs = MaximumSpanningTree(projective.num_views(), view_graph);
  } else {
    for (int v = 0; v + 1 < projective.num_views(); ++v) prior_pairs.emplace_back(v, v + 1);
  }
  sc.orientation_pairs = PairsUnder120(prior_pairs);
  nlohmann::json prior_json = nlohmann::json::array();
  for (const auto& [i, j] : prior_pairs) {
    prior_json.push_back({{"image_id1", projective.views[i].image_id},
                          {"image_id2", projective.views[j].image_id},
                          {"under_120_degrees", true}});
  }
  report["orientation_prior"] = {{"source", options.orientation_prior}, {"pairs", prior_json}};

  // 4. Self-calibration.
  PrintHeading(log, "Self-calibration");
  timer.Restart();
  log << "Method " << SelfCalibrationMethodToString(sc.method) << ", "
      << sc.orientation_pairs.size() << " pairs under 120 degrees ("
      << options.orientation_prior << ")\n";
  // The report holds the calibration without its (large) metric cameras and points.
  auto calibration_json = [&](const SelfCalibrationResult& c) {
    nlohmann::json j = SelfCalibrationResultToJson(c, projective);
    j.erase("metric_points");
    j.erase("metric_cameras");
    return j;
  };
  // The views in the order the projective front end registered them.
  const int num_views = projective.num_views();
  std::vector<int> order;
  {
    std::map<int, int> view_of_input;  // input image index -> view
    for (size_t k = 0; k < input.images.size(); ++k) {
      auto it = view_of_image.find(input.images[k].image_id);
      if (it != view_of_image.end()) view_of_input[static_cast<int>(k)] = it->second;
    }
    std::vector<char> seen(num_views, 0);
    for (int image : projective_report.registration_order) {
      auto it = view_of_input.find(image);
      if (it != view_of_input.end() && !seen[it->second]) {
        order.push_back(it->second);
        seen[it->second] = 1;
      }
    }
    for (int v = 0; v < num_views; ++v) {
      if (!seen[v]) order.push_back(v);
    }
  }
  // Every view calibrates, in that order: the first registered view (of the
  // initial pair, the best determined) is the reference of the infinite
  // homographies and the anchor of the upgrade, rather than the database's
  // first image (e.g. the end of a chain of sequentially matched images).
  sc.calibration_views = order;
  // How well a calibration's K is supported by the upgraded views: the
  // number whose K_i agrees with K (-1: no K or an implausible one) and the
  // truncated quadratic cost of their discrepancies (ViewAgreementCost; +inf
  // without a plausible K), which compares candidates: lower is better.
  struct Calibrated {
    SelfCalibrationResult result;
    int agreeing = -1;
    double cost = std::numeric_limits<double>::infinity();
    bool anchored_at_calibration_view = false;
  };
  auto score = [&](const SelfCalibrationOptions& o, Calibrated* c) {
    c->agreeing = -1;
    c->cost = std::numeric_limits<double>::infinity();
    if (!c->result.success() || !IsPlausibleK(c->result.K, o)) return;
    std::vector<Eigen::Matrix3d> view_K;
    for (const auto& d : c->result.metric_decompositions) view_K.push_back(d.K);
    c->agreeing = NumViewsAgreeingWithK(c->result.K, view_K, options.metric_registration);
    c->cost = ViewAgreementCost(c->result.K, view_K, options.metric_registration);
  };
  // Self-calibrates with the upgrade anchored at view 0 (the paper's frame)
  // and, unless every view agrees, at the first calibration view: on a
  // reconstruction that drifts along a chain of views (e.g. COLMAP's
  // sequential_matcher) only the views near the anchor upgrade to K. Keeps
  // the one of lower agreement cost (view 0 on a tie).
  auto calibrate = [&](SelfCalibrationOptions o) {
    Calibrated c;
    o.anchor_upgrade_at_calibration_view = false;
    c.result = SelfCalibrate(projective, o);
    score(o, &c);
    if (c.result.success() && c.agreeing < num_views && o.calibration_views.size() > 0 &&
        o.calibration_views[0] != 0) {
      o.anchor_upgrade_at_calibration_view = true;
      Calibrated anchored;
      anchored.result = SelfCalibrate(projective, o);
      score(o, &anchored);
      if (anchored.cost < c.cost) {
        anchored.anchored_at_calibration_view = true;
        c = std::move(anchored);
      }
    }
    return c;
  };
  Calibrated first = calibrate(sc);
  SelfCalibrationResult calibration = std::move(first.result);
  PrintSelfCalibrationStages(calibration, log);
  if (first.anchored_at_calibration_view) {
    log << "upgrade anchored at the first registered view (" << first.agreeing << " of "
        << num_views << " views agree with K)\n";
  }
  report["self_calibration"] = calibration_json(calibration);
  report["self_calibration_upgrade_anchored_at_first_registered_view"] =
      first.anchored_at_calibration_view;
  // Retry on windows of the registration order (see SelfCalibratorOptions):
  // each window's plane and DIAC upgrade every view, and the candidate of
  // lowest agreement cost is kept. Then, if K is still weakly supported, the
  // other of the two main methods on every view and on the same windows
  // (retry_other_method).
  const int window = std::min(options.retry_calibration_views, num_views);
  int best_agreeing = first.agreeing;
  double best_cost = first.cost;
  const int min_agreeing =
      static_cast<int>(std::ceil(options.retry_min_agreeing_fraction * num_views));
  SelfCalibrationMethod other_method;
  const bool windows = window >= 3 && window < num_views;
  const bool other =
      options.retry_other_method && OtherSelfCalibrationMethod(sc.method, &other_method);
  bool other_method_tried = false;
  if ((windows || other) && best_agreeing < min_agreeing) {
    const std::string reason =
        !calibration.success() ? calibration.message
        : best_agreeing < 0    ? "implausible K"
                               : StrCat("only ", best_agreeing, " of ", num_views,
                                        " upgraded views agree with K");
    auto status_word = [&]() {
      return !calibration.success() ? "not found" : best_agreeing < 0 ? "implausible"
                                                                       : "weakly supported";
    };
    // Windows starting at 0, window / 2, ..., and one ending at the last view.
    std::vector<std::vector<int>> subsets;
    std::vector<std::string> labels;
    std::set<std::vector<int>> tried;
    auto add_window = [&](const std::vector<int>& along, const char* what, int start, int size) {
      std::vector<int> views(along.begin() + start, along.begin() + start + size);
      std::vector<int> key = views;
      std::sort(key.begin(), key.end());
      if (!tried.insert(key).second) return;
      subsets.push_back(views);
      labels.push_back(StrCat(what, " ", start + 1, "-", start + size));
    };
    nlohmann::json attempts = nlohmann::json::array();
    int used = -1;  // index into attempts
    // The most views agreeing with a plausible K of the method being tried
    // (-1: none plausible yet), which decides the smaller windows.
    int method_agreeing = first.agreeing;
    // One candidate: `o` on `views` (every view when empty), logged as
    // `label`, kept when its agreement cost is lower.
    auto try_candidate = [&](SelfCalibrationOptions o, const std::vector<int>& views,
                             const std::string& label) {
      if (!views.empty()) {
        o.calibration_views = views;
        std::vector<char> in_subset(num_views, 0);
        for (int v : views) in_subset[v] = 1;
        std::vector<std::pair<std::pair<int, int>, double>> edges;
        for (const auto& e : view_graph) {
          if (in_subset[e.first.first] && in_subset[e.first.second]) edges.push_back(e);
        }
        o.orientation_pairs = PairsUnder120(MaximumSpanningTree(num_views, edges));
      }
      Calibrated calibrated = calibrate(o);
      SelfCalibrationResult& candidate = calibrated.result;
      const int agreeing = calibrated.agreeing;
      const double cost = calibrated.cost;
      const bool anchored_at_window = calibrated.anchored_at_calibration_view;
      log << label << ": " << SelfCalibrationStatusToString(candidate.status);
      if (candidate.success()) {
        log << ", fx " << candidate.K(0, 0) << ", fy " << candidate.K(1, 1) << ", cx "
            << candidate.K(0, 2) << ", cy " << candidate.K(1, 2) << ", skew " << candidate.K(0, 1)
            << "; "
            << (agreeing < 0 ? std::string("implausible")
                             : StrCat(agreeing, " of ", num_views, " views agree, cost ", cost))
            << (anchored_at_window ? " (upgrade anchored at the window)" : "");
      }
      log << "\n";
      nlohmann::json names = nlohmann::json::array();
      for (int v : o.calibration_views) names.push_back(projective.views[v].name);
      nlohmann::json attempt = {{"method", SelfCalibrationMethodToString(o.method)},
                                {"calibration_views", names},
                                {"status", SelfCalibrationStatusToString(candidate.status)},
                                {"message", candidate.message},
                                {"plausible", agreeing >= 0},
                                {"agreeing_views", std::max(agreeing, 0)},
                                {"agreement_cost", JsonNumber(cost)},
                                {"upgrade_anchored_at_window", anchored_at_window}};
      if (candidate.success()) attempt["K"] = KToJson(candidate.K);
      attempts.push_back(attempt);
      method_agreeing = std::max(method_agreeing, agreeing);
      if (cost < best_cost) {
        best_agreeing = agreeing;
        best_cost = cost;
        used = static_cast<int>(attempts.size()) - 1;
        calibration = candidate;
      }
    };
    auto try_subsets = [&](const SelfCalibrationOptions& o, size_t first, const char* suffix) {
      for (size_t k = first; k < subsets.size() && best_agreeing < num_views; ++k) {
        try_candidate(o, subsets[k], StrCat("window ", k + 1, " (", labels[k], ")", suffix));
      }
    };
    // The windows of one method, and if it has no plausible K yet, smaller windows
    // (down to 4 views), every start, along the registration order and along
    // the views' image_id order (often the capture order).
    size_t num_large_windows = 0;
    auto try_windows = [&](const SelfCalibrationOptions& o, const char* suffix) {
      if (!windows) return;
      if (subsets.empty()) {
        const int step = std::max(1, window / 2);
        int start = 0;
        for (; start + window <= num_views; start += step) {
          add_window(order, "registered", start, window);
        }
        if (start - step + window < num_views) {
          add_window(order, "registered", num_views - window, window);
        }
        num_large_windows = subsets.size();
      }
      try_subsets(o, 0, suffix);
      if (method_agreeing < 0) {
        if (subsets.size() == num_large_windows) {
          std::vector<int> by_id(num_views);
          std::iota(by_id.begin(), by_id.end(), 0);
          for (int size = window; size >= std::min(window, 4); --size) {
            for (int start = 0; start + size <= num_views; ++start) {
              add_window(order, "registered", start, size);
              add_window(by_id, "image order", start, size);
            }
          }
        }
        log << "no plausible K: " << subsets.size() - num_large_windows << " more windows of "
            << std::min(window, 4) << "-" << window << " views\n";
        try_subsets(o, num_large_windows, suffix);
      }
    };
    if (windows) {
      log << "K " << status_word() << " (" << reason << "): again with the plane at infinity "
          << "from windows of " << window << " views along the order of registration\n";
      try_windows(sc, "");
    }
    if (other && best_agreeing < min_agreeing) {
      SelfCalibrationOptions o = sc;
      o.method = other_method;
      const std::string name = SelfCalibrationMethodToString(other_method);
      log << "K " << status_word() << " (" << std::max(best_agreeing, 0) << " of " << num_views
          << " upgraded views agree): again with " << name
          << (windows ? " on every view and on the same windows" : " on every view") << "\n";
      other_method_tried = true;
      method_agreeing = -1;
      try_candidate(o, {}, StrCat(name, ", every view"));
      try_windows(o, StrCat(", ", name).c_str());
    }
    const std::string other_method_name =
        other_method_tried ? SelfCalibrationMethodToString(other_method) : "";
    report["self_calibration_retry"] = {{"reason", reason},
                                        {"window", windows ? window : 0},
                                        {"other_method", other_method_name},
                                        {"attempts", attempts},
                                        {"used_attempt", used}};
    if (used >= 0) {
      log << "kept attempt " << used + 1 << " (" << attempts[used]["method"].get<std::string>()
          << "): " << best_agreeing << " of " << num_views
          << " upgraded views agree with its K (lowest agreement cost, " << best_cost << ")\n";
      PrintSelfCalibrationStages(calibration, log);
      report["self_calibration"] = calibration_json(calibration);
    } else {
      log << "no retry did better than the first calibration\n";
    }
  }
  report["self_calibration_agreeing_views"] = std::max(best_agreeing, 0);
  report["self_calibration_agreement_cost"] = JsonNumber(best_cost);
  timings["self_calibration"] = timer.ElapsedSeconds();
  if (!calibration.success()) {
    throw InputError(StrCat("self-calibration failed (",
                            SelfCalibrationStatusToString(calibration.status),
                            "): ", calibration.message,
                            SelfCalibrationFailureHint(calibration.status, sc.method,
                                                       other_method_tried)));
  }
  result.K_self_calibrated = calibration.K;
  log << "K: fx " << calibration.K(0, 0) << ", fy " << calibration.K(1, 1) << ", cx "
      << calibration.K(0, 2) << ", cy " << calibration.K(1, 2) << ", skew "
      << calibration.K(0, 1) << "\n";

  // Pure translation: the metric views must rotate.
  double max_rotation = 0;
  for (size_t i = 0; i < calibration.metric_decompositions.size(); ++i) {
    for (size_t j = i + 1; j < calibration.metric_decompositions.size(); ++j) {
      max_rotation = std::max(max_rotation, RotationAngleDeg(
          calibration.metric_decompositions[j].R * calibration.metric_decompositions[i].R.transpose()));
    }
  }
  report["max_relative_rotation_deg"] = max_rotation;
  if (max_rotation < options.min_rotation_deg) {
    throw InputError(StrCat("degenerate motion: the views rotate by at most ", max_rotation,
                            " degrees (a pure translation); self-calibration needs rotation "
                            "about at least two axes"));
  }
  if (!IsPlausibleK(calibration.K, sc)) {
    // Not a camera: a metric BA started from it ends at a wrong model, or
    // fails for a reason that hides this one.
    const Eigen::Matrix3d& K = calibration.K;
    throw InputError(StrCat(
        "self-calibration found no plausible camera (fx ", K(0, 0), ", fy ", K(1, 1), ", skew ",
        K(0, 1), ": fy / fx ", K(0, 0) > 0 ? K(1, 1) / K(0, 0) : 0.0, " and |skew| / fx ",
        K(0, 0) > 0 ? std::abs(K(0, 1)) / K(0, 0) : 0.0, ", plausible within ",
        1.0 / options.max_aspect_ratio, "-", options.max_aspect_ratio, " and ",
        options.max_relative_skew, "; --SelfCalibration.max_aspect_ratio, "
        "--SelfCalibration.max_relative_skew): the images do not determine the camera, e.g. "
        "too few views or too narrow a field of view; add views from other positions"));
  }

  // 5. Metric bundle adjustment.
  PrintHeading(log, "Metric bundle adjustment");
  timer.Restart();
  MetricBundleAdjustmentOptions ba = options.metric_ba;
  THROW_CHECK(MetricCameraModelFromName(camera_model, &ba.camera_model));
  ba.fixed_distortion_params = output_camera.fixed_distortion_params;
  MetricReconstruction metric = MetricReconstructionFromSelfCalibration(projective, calibration);
  Eigen::Matrix3d K_ba_start = calibration.K;
  {
    std::vector<Eigen::Matrix3d> view_K;
    for (const auto& d : calibration.metric_decompositions) view_K.push_back(d.K);
    // The images the projective front end could not register (a projective
    // resection from nearly coplanar points fails where a calibrated one does
    // not) join as views to resect, with their keypoints on the points.
    const int num_projective_views = metric.num_views();
    {
      std::map<int, int> new_view;
      for (const auto& u : projective_report.unregistered_observations) {
        auto it = new_view.find(u.image);
        if (it == new_view.end()) {
          MetricView v;
          v.image_id = input.images[u.image].image_id;
          v.name = input.images[u.image].name;
          it = new_view.emplace(u.image, metric.num_views()).first;
          metric.views.push_back(v);
          view_K.push_back(Eigen::Matrix3d::Zero());
        }
        ProjectiveObservation o;
        o.view = it->second;
        o.point = u.point;
        o.xy = u.xy;
        o.point2D_idx = u.point2D_idx;
        metric.observations.push_back(o);
      }
    }
    MetricRegistrationOptions reg_options = options.metric_registration;
    reg_options.seed_bundle_adjustment.num_threads = options.metric_ba.num_threads;
    const MetricRegistrationSummary reg = RegisterInconsistentViews(
        calibration.K, view_K, reg_options, input.width, input.height, &metric, &K_ba_start);
    if (!reg.seed_bundle_adjustment.empty()) log << "seed views: " << reg.seed_bundle_adjustment << "\n";
    log << "registration: " << reg.message << "\n";
    // The report names the views by their indices before any is dropped.
    auto names = [&](const std::vector<int>& views) {
      nlohmann::json j = nlohmann::json::array();
      for (int v : views) j.push_back(metric.views[v].name);
      return j;
    };
    // New views that could not be resected have no pose: drop them.
    std::vector<int> dropped;
    for (int v : reg.failed_views) {
      if (v >= num_projective_views) dropped.push_back(v);
    }
    report["metric_registration"] = {{"num_seed_views", reg.num_seed_views},
                                     {"resected_views", names(reg.resected_views)},
                                     {"kept_as_decomposed", names(reg.failed_views)},
                                     {"num_points_triangulated", reg.num_points_triangulated},
                                     {"num_observations_removed", reg.num_observations_removed},
                                     {"num_untriangulated_observations_removed",
                                      reg.num_untriangulated_observations_removed},
                                     {"num_projective_views", num_projective_views},
                                     {"not_registered", names(dropped)},
                                     {"message", reg.message}};
    if (!dropped.empty()) {
      DropViews(dropped, &metric);
      log << "registration: " << dropped.size()
          << " image(s) the projective front end left out could not be resected either\n";
    }
  }
  MetricBundleAdjustmentSummary ba_summary;
  const bool ba_ok = MetricBundleAdjust(ba, K_ba_start, input.width, input.height, &metric,
                                        &result.camera, &ba_summary);
  log << ba_summary.Summary() << "\n";
  timings["metric_bundle_adjustment"] = timer.ElapsedSeconds();
  if (!ba_ok) throw InputError(StrCat("metric bundle adjustment failed: ", ba_summary.message));
  {
    const std::string refusal =
        KeptObservationsRefusal(ba_summary, options.min_kept_observation_fraction);
    if (!refusal.empty()) throw InputError(refusal);
  }
  // A view whose every observation the BA removed has a pose nothing
  // supports: it is not written.
  nlohmann::json views_without_observations = nlohmann::json::array();
  {
    std::vector<int> count(metric.num_views(), 0);
    for (const auto& o : metric.observations) ++count[o.view];
    std::vector<int> empty;
    for (int v = 0; v < metric.num_views(); ++v) {
      if (count[v] == 0) {
        empty.push_back(v);
        views_without_observations.push_back(metric.views[v].name);
      }
    }
    if (!empty.empty()) {
      log << "metric BA: " << empty.size()
          << " view(s) lost every observation and are not written: "
          << views_without_observations.dump() << "\n";
      DropViews(empty, &metric);
    }
  }

  // How well the images determine the camera (calib/intrinsics_covariance.h):
  // a (nearly) critical motion, e.g. a level orbit, leaves a direction of
  // the intrinsics undetermined, and the K found along it is arbitrary.
  timer.Restart();
  const IntrinsicsCovariance cov = EstimateIntrinsicsCovariance(
      metric, result.camera, MetricBundleAdjustmentHeldParams(ba, result.camera.model));
  timings["intrinsics_covariance"] = timer.ElapsedSeconds();
  log << "camera uncertainty: " << cov.message << "\n";
  const std::vector<std::string>& param_names =
      GetCameraModel(static_cast<int>(result.camera.model)).param_names;
  {
    nlohmann::json stddev = nlohmann::json::object();
    for (size_t i = 0; i < cov.stddev.size(); ++i) {
      stddev[param_names[i]] = JsonNumber(cov.stddev[i]);
    }
    report["intrinsics_uncertainty"] = {
        {"success", cov.success},
        {"message", cov.message},
        {"stddev", stddev},
        {"sigma_px", cov.sigma_px},
        {"max_relative_stddev", JsonNumber(cov.max_relative_stddev)},
        {"views_left_out", cov.views_left_out.size()},
        {"max_relative_stddev_param",
         cov.max_relative_stddev_param >= 0 ? param_names[cov.max_relative_stddev_param] : ""},
        {"max_allowed_relative_stddev", options.max_intrinsics_relative_stddev}};
    log << "standard deviations:";
    for (size_t i = 0; i < cov.stddev.size(); ++i) log << " " << param_names[i] << " " << cov.stddev[i];
    log << "\n";
  }
  const std::string refusal =
      IntrinsicsUncertaintyRefusal(cov, param_names, options.max_intrinsics_relative_stddev);
  if (!refusal.empty()) throw InputError(refusal);
  if (options.check_distortion && result.camera.model == MetricCameraModel::kPinhole) {
    timer.Restart();
    DistortionCheckOptions dc;
    dc.num_threads = options.metric_ba.num_threads;
    const DistortionCheckResult check = CheckUnmodelledDistortion(metric, result.camera, dc);
    timings["distortion_check"] = timer.ElapsedSeconds();
    log << "distortion check: " << check.message << "\n";
    report["distortion_check"] = {
        {"ran", check.ran},
        {"distortion_found", check.distortion_found},
        {"message", check.message},
        {"num_points", check.num_points},
        {"k1", check.k1},
        {"max_observed_radius", check.max_observed_radius},
        {"max_displacement_px", check.max_displacement_px},
        {"rms_px", check.rms_px},
        {"rms_k1_px", check.rms_k1_px},
        {"explained_rms_px", check.explained_rms_px},
        {"relative_focal_change", check.relative_focal_change},
        {"params_k1", check.camera_k1.params}};
    const std::string warning = DistortionWarning(check);
    if (!warning.empty()) result.warnings.push_back(warning);
  }
  int model_id = -1;
  std::vector<double> params;
  MetricCameraToColmap(result.camera, &model_id, &params);
  report["metric_bundle_adjustment"] = {
      {"camera_model", camera_model},
      {"params", params},
      {"dropped_skew", ba_summary.dropped_skew},
      {"input_rms_px", ba_summary.input_rms_px},
      {"initial_rms_px", ba_summary.initial_rms_px},
      {"final_rms_px", ba_summary.final_rms_px},
      {"final_median_px", ba_summary.final_median_px},
      {"num_views", ba_summary.num_views},
      {"num_points_kept", ba_summary.num_points_kept},
      {"num_observations_kept", ba_summary.num_observations_kept},
      {"num_observations_removed", ba_summary.num_observations_removed},
      {"iterations", ba_summary.num_iterations},
      {"warmup_iterations", ba_summary.num_iterations_warmup},
      {"warmup_num_points", ba_summary.num_points_warmup},
      {"termination", ba_summary.termination_type},
      {"views_without_observations", views_without_observations},
  };
  report["K_self_calibrated"] = KToJson(calibration.K);
  report["K_final"] = KToJson(result.camera.K());
  report["plane_at_infinity"] = report["self_calibration"]["plane_at_infinity"];

  // 6. Output.
  PrintHeading(log, "Writing the model");
  timer.Restart();
  MetricModelOptions model_options;
  model_options.camera_id = static_cast<uint32_t>(db_report.camera_id);
  if (merged_cameras) {
    // Each image keeps its database camera, all with the same parameters.
    for (const DatabaseImage& image : db.images) {
      model_options.camera_id_of_image[image.image_id] = static_cast<uint32_t>(image.camera_id);
    }
  }
  model_options.image_path = options.image_path;
  std::string warnings;
  const SparseModel model =
      MetricReconstructionToSparseModel(metric, result.camera, db.keypoints, model_options, &warnings);
  log << warnings;
  std::filesystem::create_directories(options.output_path);
  WriteSparseModel(model, options.output_path, ModelFormatFromName(options.output_type));
  log << "Wrote " << model.images.size() << " images, " << model.points3D.size()
      << " points (" << options.output_type << ") to " << options.output_path << "\n";
  report["model"] = {{"path", options.output_path},
                     {"type", options.output_type},
                     {"num_images", model.images.size()},
                     {"num_points3D", model.points3D.size()},
                     {"num_observations", model.NumObservations()},
                     {"mean_reprojection_error_px", model.MeanReprojectionError()}};
  if (options.write_to_database) {
    DatabaseWriteCameraOptions write;
    write.backup = options.backup;
    const DatabaseWriteCameraResult written = WriteCamerasToDatabase(
        options.database_path, db_report.camera_ids, model_id, params, true, write);
    log << "Wrote "
        << (merged_cameras ? StrCat(db_report.camera_ids.size(), " cameras")
                           : StrCat("camera ", db_report.camera_id))
        << " (" << camera_model << ") into the database"
        << (written.backup_path.empty() ? "" : ", backup ") << written.backup_path << "\n";
    report["database_write"] = {{"camera_id", db_report.camera_id},
                                {"camera_ids", db_report.camera_ids},
                                {"model", camera_model},
                                {"params", params},
                                {"prior_focal_length", true},
                                {"backup_path", written.backup_path}};
  }
  timings["write"] = timer.ElapsedSeconds();
  timings["total"] = total.ElapsedSeconds();
  report["timings_s"] = timings;
  report["warnings"] = result.warnings;
  report["options"] = {{"method", SelfCalibrationMethodToString(sc.method)},
                       {"camera_model", options.camera_model},
                       {"orientation_prior", options.orientation_prior},
                       {"output_type", options.output_type},
                       {"image_path", options.image_path},
                       {"camera_id", options.camera_id},
                       {"write_to_database", options.write_to_database},
                       {"backup", options.backup},
                       {"max_degenerate_pair_fraction", options.max_degenerate_pair_fraction},
                       {"min_rotation_deg", options.min_rotation_deg},
                       {"max_intrinsics_relative_stddev", options.max_intrinsics_relative_stddev},
                       {"min_kept_observation_fraction", options.min_kept_observation_fraction},
                       {"check_distortion", options.check_distortion},
                       {"retry_other_method", options.retry_other_method},
                       {"daq_retry_focal_max", options.daq_retry_focal_max}};
  WriteJsonFileAtomically((std::filesystem::path(options.output_path) / "report.json").string(),
                          report);

  // Summary.
  PrintHeading(log, "Summary");
  const Eigen::Matrix3d& K0 = calibration.K;
  const Eigen::Matrix3d K1 = result.camera.K();
  log << std::fixed << std::setprecision(2);
  log << "                       fx        fy        cx        cy      skew\n";
  log << "self-calibrated  " << std::setw(9) << K0(0, 0) << " " << std::setw(9) << K0(1, 1) << " "
      << std::setw(9) << K0(0, 2) << " " << std::setw(9) << K0(1, 2) << " " << std::setw(9)
      << K0(0, 1) << "\n";
  log << "after metric BA  " << std::setw(9) << K1(0, 0) << " " << std::setw(9) << K1(1, 1) << " "
      << std::setw(9) << K1(0, 2) << " " << std::setw(9) << K1(1, 2) << "         -\n";
  if (cov.success) {
    // One standard deviation of the final camera (first order, from the BA).
    const MetricCameraModel mm = result.camera.model;
    const std::vector<int> f = MetricCameraModelFocalIdxs(mm);
    const std::vector<int> pp = MetricCameraModelPrincipalPointIdxs(mm);
    const double sfx = cov.stddev[f[0]], sfy = cov.stddev[f.size() > 1 ? f[1] : f[0]];
    log << "standard dev.    " << std::setw(9) << sfx << " " << std::setw(9) << sfy << " "
        << std::setw(9) << cov.stddev[pp[0]] << " " << std::setw(9) << cov.stddev[pp[1]]
        << "         -\n";
  }
  log << "views " << model.images.size() << " of " << input.images.size() << ", points "
      << model.points3D.size() << ", reprojection RMS " << std::setprecision(3)
      << ba_summary.final_rms_px << " px, " << std::setprecision(1) << total.ElapsedSeconds()
      << " s\n";
  log.unsetf(std::ios::fixed);
  for (const std::string& w : result.warnings) log << "WARNING: " << w << "\n";
  return result;
}

int RunSelfCalibrator(int argc, char** argv) {
  SelfCalibratorOptions options;
  OptionManager manager(
      "self_calibrator",
      "Calibrates the one unknown camera of a COLMAP database from the images alone "
      "(projective reconstruction, QUARCH self-calibration, metric bundle adjustment) and "
      "writes the metric model.");
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddRequiredOption("output_path", &options.output_path,
                            "folder of the sparse model and report.json");
  manager.AddDefaultOption("image_path", &options.image_path, "images, to colour the points");
  manager.AddDefaultOption("output_type", &options.output_type, "BIN or TXT");
  manager.AddDefaultOption("write_to_database", &options.write_to_database,
                           "write the final camera into the database (1/0)");
  manager.AddDefaultOption("backup", &options.backup,
                           "with write_to_database: copy the database to <db>.bak first (1/0)");
  manager.AddDefaultOption("SelfCalibration.camera_id", &options.camera_id,
                           "camera to calibrate (-1: the database's only camera)");
  manager.AddDefaultOption("SelfCalibration.method", &options.method,
                           "quarch_multistart, quarch_star_m, quarch_m, quarc_m or "
                           "daq_branch_and_prune (empty: the default, quarch_multistart)");
  manager.AddDefaultOption("SelfCalibration.camera_model", &options.camera_model,
                           "auto (PINHOLE if the database camera has no distortion, else "
                           "OPENCV with the database model's distortion terms), PINHOLE, "
                           "SIMPLE_RADIAL, RADIAL or OPENCV");
  manager.AddDefaultOption("SelfCalibration.orientation_prior", &options.orientation_prior,
                           "pairs under 120 degrees: view_graph (maximum spanning tree on "
                           "inlier counts) or consecutive (image order)");
  manager.AddDefaultOption("SelfCalibration.max_degenerate_pair_fraction",
                           &options.max_degenerate_pair_fraction,
                           "refuse when more pairs than this are planar or panoramic");
  manager.AddDefaultOption("SelfCalibration.min_rotation_deg", &options.min_rotation_deg,
                           "refuse a motion rotating less than this (pure translation)");
  manager.AddDefaultOption("SelfCalibration.max_intrinsics_relative_stddev",
                           &options.max_intrinsics_relative_stddev,
                           "refuse when a focal length's or the principal point's standard "
                           "deviation after the metric BA exceeds this fraction of the focal "
                           "length (critical motion, e.g. a level orbit; <= 0: no check)");
  manager.AddDefaultOption("SelfCalibration.min_kept_observation_fraction",
                           &options.min_kept_observation_fraction,
                           "refuse when the metric BA keeps fewer than this fraction of its "
                           "observations (the camera does not explain the images; <= 0: no "
                           "check)");
  manager.AddDefaultOption("SelfCalibration.check_distortion", &options.check_distortion,
                           "with a PINHOLE camera, warn when the images show lens distortion "
                           "it cannot model (the focal length is then biased)");
  manager.AddDefaultOption("SelfCalibration.retry_calibration_views",
                           &options.retry_calibration_views,
                           "retry on windows of this many views of the registration order when "
                           "K is not found, implausible or weakly supported (0: no retry)");
  manager.AddDefaultOption("SelfCalibration.retry_other_method", &options.retry_other_method,
                           "when K is still not found or weakly supported, self-calibrate again "
                           "with the other method (quarch_multistart <-> daq_branch_and_prune) "
                           "and keep the better supported K");
  manager.AddDefaultOption("SelfCalibration.retry_min_agreeing_fraction",
                           &options.retry_min_agreeing_fraction,
                           "retry when fewer than this fraction of the upgraded views agree with K");
  manager.AddDefaultOption("SelfCalibration.max_aspect_ratio", &options.max_aspect_ratio,
                           "refuse a self-calibrated K whose fy / fx is beyond this or its "
                           "inverse (>= 1)");
  manager.AddDefaultOption("SelfCalibration.max_relative_skew", &options.max_relative_skew,
                           "refuse a self-calibrated K whose |skew| exceeds this fraction of fx");
  manager.AddDefaultOption("MetricBundleAdjustment.outlier_threshold_px",
                           &options.metric_ba.outlier_threshold_px,
                           "observations above this error are removed, pixels");
  manager.AddDefaultOption("MetricBundleAdjustment.refine_principal_point",
                           &options.metric_ba.refine_principal_point,
                           "refine cx, cy in the metric BA (1/0)");
  manager.AddDefaultOption("MetricBundleAdjustment.num_threads", &options.metric_ba.num_threads,
                           "threads (-1: all cores; 1 with ProjectiveBundleAdjustment.num_threads 1: "
                           "the same result on every run)");
  manager.AddDefaultOption("MetricBundleAdjustment.max_num_iterations",
                           &options.metric_ba.max_num_iterations,
                           "Ceres iterations per pass of the metric BA");
  manager.AddDefaultOption("MetricBundleAdjustment.function_tolerance",
                           &options.metric_ba.function_tolerance,
                           "relative cost change that ends the final pass");
  manager.AddDefaultOption("MetricBundleAdjustment.first_pass_function_tolerance",
                           &options.metric_ba.first_pass_function_tolerance,
                           "relative cost change that ends the robust first pass");
  manager.AddDefaultOption("MetricBundleAdjustment.warmup_num_points",
                           &options.metric_ba.warmup_num_points,
                           "with more than twice this many points (and an initial RMS above "
                           "warmup_min_rms_px), the robust pass runs on this many longest-track "
                           "points only, the others re-estimated from its poses (0: no warm-up)");
  manager.AddDefaultOption("MetricBundleAdjustment.warmup_min_rms_px",
                           &options.metric_ba.warmup_min_rms_px,
                           "the initial RMS reprojection error above which the warm-up runs, px");
  AddProjectiveBundleAdjustmentOptions(&manager, &options.projective.bundle_adjustment);
  AddDaqBranchAndPruneOptions(&manager, &options.daq_branch_and_prune,
                              &options.daq_retry_focal_max);
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    RunSelfCalibratorImpl(options, std::cerr);
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

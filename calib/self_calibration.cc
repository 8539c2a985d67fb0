#include "calib/self_calibration.h"

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "calib/diac.h"
#include "calib/linear_daq.h"
#include "calib/quarc.h"
#include "calib/util/check.h"
#include "calib/util/timer.h"

namespace quarch {
namespace {

Eigen::Vector4d NormalizedPlane(const Eigen::Vector4d& plane, const Matrix34d& P_corrected0) {
  Eigen::Vector4d p = plane.normalized();
  if (p.dot(AlgebraicNullSpace(P_corrected0)) < 0) p = -p;
  return p;
}

}  // namespace

const char* SelfCalibrationMethodToString(SelfCalibrationMethod method) {
  switch (method) {
    case SelfCalibrationMethod::kQuarcM:
      return "quarc_m";
    case SelfCalibrationMethod::kQuarchM:
      return "quarch_m";
    case SelfCalibrationMethod::kQuarchStarM:
      return "quarch_star_m";
    case SelfCalibrationMethod::kQuarchMultistart:
      return "quarch_multistart";
    case SelfCalibrationMethod::kDaqBranchAndPrune:
      return "daq_branch_and_prune";
  }
  return "unknown";
}

bool SelfCalibrationMethodFromString(const std::string& name, SelfCalibrationMethod* method) {
  if (name == "quarc_m" || name == "QUARC-M") {
    *method = SelfCalibrationMethod::kQuarcM;
  } else if (name == "quarch_m" || name == "QUARCH-M") {
    *method = SelfCalibrationMethod::kQuarchM;
  } else if (name == "quarch_star_m" || name == "QUARCH*M") {
    *method = SelfCalibrationMethod::kQuarchStarM;
  } else if (name == "quarch_multistart") {
    *method = SelfCalibrationMethod::kQuarchMultistart;
  } else if (name == "daq_branch_and_prune") {
    *method = SelfCalibrationMethod::kDaqBranchAndPrune;
  } else {
    return false;
  }
  return true;
}

const char* SelfCalibrationStatusToString(SelfCalibrationStatus status) {
  switch (status) {
    case SelfCalibrationStatus::kSuccess:
      return "SUCCESS";
    case SelfCalibrationStatus::kTooFewViews:
      return "TOO_FEW_VIEWS";
    case SelfCalibrationStatus::kInvalidInput:
      return "INVALID_INPUT";
    case SelfCalibrationStatus::kSignCorrectionFailed:
      return "SIGN_CORRECTION_FAILED";
    case SelfCalibrationStatus::kQuarcInfeasible:
      return "QUARC_INFEASIBLE";
    case SelfCalibrationStatus::kQuarchInfeasible:
      return "QUARCH_INFEASIBLE";
    case SelfCalibrationStatus::kNoFeasibleDaq:
      return "NO_FEASIBLE_DAQ";
    case SelfCalibrationStatus::kDaqAtBounds:
      return "DAQ_AT_BOUNDS";
    case SelfCalibrationStatus::kSolverFailure:
      return "SOLVER_FAILURE";
    case SelfCalibrationStatus::kOptimizationFailed:
      return "OPTIMIZATION_FAILED";
    case SelfCalibrationStatus::kDiacNotPositiveDefinite:
      return "DIAC_NOT_POSITIVE_DEFINITE";
    case SelfCalibrationStatus::kDegenerate:
      return "DEGENERATE";
  }
  return "UNKNOWN";
}

bool IsPlausibleK(const Eigen::Matrix3d& K, const SelfCalibrationOptions& options) {
  const double fx = K(0, 0), fy = K(1, 1);
  if (!(fx > 0 && fy > 0)) return false;
  const double aspect = fy / fx;
  return std::abs(K(0, 1)) <= options.multistart_max_relative_skew * fx &&
         aspect <= options.multistart_max_aspect_ratio &&
         aspect >= 1.0 / options.multistart_max_aspect_ratio;
}

bool SelfCalibrationOptions::Check() const {
  return multistart_max_relative_skew >= 0 && multistart_max_aspect_ratio >= 1 &&
         max_frame_condition >= 0 && !std::isnan(daq_retry_focal_max) &&
         multistart_chirality_slack >= 0 &&
         sign_correction.Check() && quarch_plane.Check() && lm.Check() && constrained_lm.Check() &&
         daq_branch_and_prune.Check();
}

namespace {

SelfCalibrationResult SelfCalibrateInFrame(const ProjectiveReconstruction& rec,
                                           const SelfCalibrationOptions& options);

// The whitening frame of a badly conditioned reconstruction (see
// SelfCalibrationOptions::max_frame_condition): false (keep the frame) when
// the stacked normalised cameras' condition number is at most `max_condition`
// or cannot be computed (non-finite or zero cameras: the self-calibration
// reports those). Else Hc with det(Hc) > 0 and A Hc^-1 = U, A = U S V' the
// stacked cameras: Hc = S V'.
bool WhiteningFrame(const ProjectiveReconstruction& rec, bool normalize, double max_condition,
                    Eigen::Matrix4d* Hc, double* condition) {
  const int n = rec.num_views();
  if (max_condition <= 0 || n == 0) return false;
  const Eigen::Matrix3d T = normalize && rec.width > 0 && rec.height > 0
                                ? ImageSizeNormalization(rec.width, rec.height)
                                : Eigen::Matrix3d::Identity();
  Eigen::MatrixXd A(3 * n, 4);
  for (int i = 0; i < n; ++i) {
    const Matrix34d P = T * rec.views[i].P;
    const double s = P.norm();
    if (!(s > 0) || !P.allFinite()) return false;
    A.middleRows<3>(3 * i) = P / s;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeFullV);
  const Eigen::Vector4d sv = svd.singularValues();
  *condition = sv(3) > 0 ? sv(0) / sv(3) : std::numeric_limits<double>::infinity();
  if (!(*condition > max_condition) || !(sv(3) > 0)) return false;
  Eigen::Matrix4d V = svd.matrixV();
  if (V.determinant() < 0) V.col(3) = -V.col(3);
  *Hc = sv.asDiagonal() * V.transpose();
  return true;
}

}  // namespace

SelfCalibrationResult SelfCalibrate(const ProjectiveReconstruction& rec,
                                    const SelfCalibrationOptions& options) {
  THROW_CHECK(options.Check()) << "invalid SelfCalibrationOptions";
  const Timer timer;
  Eigen::Matrix4d Hc;
  double condition = 0.0;
  if (!WhiteningFrame(rec, options.normalize_image_coordinates, options.max_frame_condition, &Hc,
                      &condition)) {
    return SelfCalibrateInFrame(rec, options);
  }
  // Cameras P Hc^-1 (each of unit norm) and points Hc X (unit norm): the same
  // images, and with det(Hc) > 0 the same signs of the centres and points
  // relative to any plane (pi' X = (Hc^-T pi)' (Hc X)).
  const Eigen::Matrix4d Hc_inv = Hc.inverse();
  ProjectiveReconstruction w = rec;
  for (ProjectiveView& v : w.views) {
    v.P = v.P * Hc_inv;
    v.P /= v.P.norm();
  }
  for (Eigen::Vector4d& X : w.points) {
    X = Hc * X;
    const double s = X.norm();
    if (s > 0) X /= s;
  }
  SelfCalibrationOptions o = options;
  if (o.start_plane.squaredNorm() > 0) o.start_plane = Hc_inv.transpose() * o.start_plane;
  SelfCalibrationResult r = SelfCalibrateInFrame(w, o);
  // Back to the input frame.
  auto plane_back = [&](Eigen::Vector4d* p) {
    if (p->squaredNorm() > 0) *p = (Hc.transpose() * *p).normalized();
  };
  plane_back(&r.plane_at_infinity);
  plane_back(&r.initial_plane);
  for (MultistartCandidate& c : r.multistart_candidates) plane_back(&c.plane);
  if (r.success()) r.H = r.H * Hc;  // (only a success's H is an upgrade)
  r.stages.insert(r.stages.begin(),
                  {"frame_conditioning", timer.ElapsedSeconds() - r.total_seconds,
                   StrCat("the input frame's stacked cameras have condition number ", condition,
                          " > ", options.max_frame_condition,
                          ": calibrated in a whitened frame, the planes and the upgrade mapped "
                          "back")});
  r.total_seconds = timer.ElapsedSeconds();
  return r;
}

namespace {

SelfCalibrationResult SelfCalibrateInFrame(const ProjectiveReconstruction& rec,
                                           const SelfCalibrationOptions& options) {
  const Timer total;
  // The sub-solvers' options, with options.sdp_solver (if set) in both.
  QuarchPlaneOptions quarch_plane_options = options.quarch_plane;
  ConstrainedLmOptions constrained_lm_options = options.constrained_lm;
  if (options.sdp_solver) {
    quarch_plane_options.sdp_solver = options.sdp_solver;
    constrained_lm_options.sdp_solver = options.sdp_solver;
  }
  SelfCalibrationResult result;
  auto finish = [&](SelfCalibrationStatus status, const std::string& message) {
    result.status = status;
    result.message = message;
    result.total_seconds = total.ElapsedSeconds();
    return result;
  };
  const int n = rec.num_views();
  if (n < 3) {
    return finish(SelfCalibrationStatus::kTooFewViews,
                  StrCat("self-calibration needs at least 3 views, got ", n));
  }
  const std::vector<OrientedPair> pairs =
      options.orientation_pairs.empty() ? ConsecutivePairsUnder120(n) : options.orientation_pairs;
  for (const auto& p : pairs) {
    if (p.i < 0 || p.j < 0 || p.i >= n || p.j >= n || p.i == p.j) {
      return finish(SelfCalibrationStatus::kInvalidInput,
                    StrCat("bad orientation pair (", p.i, ", ", p.j, ") for ", n, " views"));
    }
  }
  for (int i : options.calibration_views) {
    if (i < 0 || i >= n) {
      return finish(SelfCalibrationStatus::kInvalidInput,
                    StrCat("calibration view ", i, " out of range for ", n, " views"));
    }
  }
  if (!options.calibration_views.empty() && options.calibration_views.size() < 3) {
    return finish(SelfCalibrationStatus::kTooFewViews,
                  StrCat("self-calibration needs at least 3 calibration views, got ",
                         options.calibration_views.size()));
  }
  // The views whose infinite homographies give the plane and the DIAC (all by
  // default); the upgrade applies to every view.
  std::vector<int> cal_views = options.calibration_views;
  if (cal_views.empty()) {
    cal_views.resize(n);
    for (int i = 0; i < n; ++i) cal_views[i] = i;
  }
  std::vector<std::pair<int, int>> cost_pairs = options.cost_pairs;
  if (cost_pairs.empty() && !options.calibration_views.empty()) {
    for (size_t a = 0; a < cal_views.size(); ++a)
      for (size_t b = a + 1; b < cal_views.size(); ++b) cost_pairs.emplace_back(cal_views[a], cal_views[b]);
  }
  auto subset = [&](const std::vector<Matrix34d>& cams) {
    std::vector<Matrix34d> out;
    for (int i : cal_views) out.push_back(cams[i]);
    return out;
  };
  for (const auto& [i, j] : options.cost_pairs) {
    if (i < 0 || j < 0 || i >= n || j >= n || i == j) {
      return finish(SelfCalibrationStatus::kInvalidInput,
                    StrCat("bad cost pair (", i, ", ", j, ") for ", n, " views"));
    }
  }

  // Stage 1: normalisation and sign correction.
  Timer timer;
  const bool normalize = options.normalize_image_coordinates && rec.width > 0 && rec.height > 0;
  const Eigen::Matrix3d T =
      normalize ? ImageSizeNormalization(rec.width, rec.height) : Eigen::Matrix3d::Identity();
  std::vector<Matrix34d> P(n);
  for (int i = 0; i < n; ++i) {
    P[i] = T * rec.views[i].P;
    const double scale = std::pow(P[i].norm(), 3);
    if (!(AlgebraicNullSpace(P[i]).norm() > 1e-12 * scale) || !P[i].allFinite()) {
      return finish(SelfCalibrationStatus::kInvalidInput,
                    StrCat("camera ", i, " has rank < 3"));
    }
  }
  const bool have_points = !rec.points.empty() && !rec.observations.empty();
  result.camera_signs.assign(n, 1);
  std::vector<int> point_signs(rec.points.size(), 1);
  std::string sign_message = "no points: the cameras are taken as sign-corrected";
  if (have_points) {
    const SignCorrectionResult signs =
        CorrectSigns(P, rec.points, rec.observations, options.sign_correction);
    if (!signs.success) {
      return finish(SelfCalibrationStatus::kSignCorrectionFailed,
                    StrCat("sign correction failed: ", signs.message));
    }
    result.camera_signs = signs.camera_signs;
    point_signs = signs.point_signs;
    sign_message = signs.message;
  }
  std::vector<Matrix34d> Pc(n);
  for (int i = 0; i < n; ++i) Pc[i] = result.camera_signs[i] * P[i];
  std::vector<Eigen::Vector4d> Xc;
  Xc.reserve(rec.points.size());
  for (size_t p = 0; p < rec.points.size(); ++p) {
    if (point_signs[p] != 0) Xc.push_back(point_signs[p] * rec.points[p]);
  }
  result.stages.push_back({"sign_correction", timer.ElapsedSeconds(),
                           StrCat(normalize ? "normalised image coordinates; " : "", sign_message)});

  // Stage 2: the initial plane (daq_branch_and_prune: the plane at infinity
  // of the DAQ found by the search, and its K).
  timer.Restart();
  Eigen::Vector4d plane0;
  std::string plane_message;
  const bool daq_method = options.method == SelfCalibrationMethod::kDaqBranchAndPrune;
  DaqBranchAndPruneResult daq;
  if (daq_method && options.start_plane.squaredNorm() > 0) {
    // Benchmarks' reference: no search, the DAQ refinement from start_plane
    // and the linear DIAC of its infinite homographies.
    const DiacResult d0 = EstimateDiac(InfiniteHomographies(subset(Pc), options.start_plane));
    if (!d0.success()) {
      return finish(SelfCalibrationStatus::kDiacNotPositiveDefinite,
                    StrCat("start_plane: ", d0.message));
    }
    daq = RefineDaqFrom(subset(Pc), options.start_plane, d0.K * d0.K.transpose());
    plane_message = StrCat("DAQ refinement from start_plane: ", daq.message, ", cost (14) ",
                           daq.search_cost, " -> ", daq.cost);
    result.stages.push_back({"daq_branch_and_prune", timer.ElapsedSeconds(), plane_message});
    if (!daq.usable() || !daq.has_K) {
      return finish(SelfCalibrationStatus::kOptimizationFailed, plane_message);
    }
    plane0 = daq.plane_at_infinity;
  } else if (daq_method) {
    daq = BranchAndPruneDaq(subset(Pc), options.daq_branch_and_prune);
    std::string widened;
    const double focal_max = options.daq_branch_and_prune.bounds.focal_max;
    if ((daq.status == DaqBranchAndPruneStatus::kNoFeasibleBox || (daq.has_K && daq.at_bounds)) &&
        options.daq_retry_focal_max > focal_max) {
      // Once more with room for a narrower field of view (see
      // daq_retry_focal_max); the second search's result stands.
      DaqBranchAndPruneOptions wider = options.daq_branch_and_prune;
      wider.bounds.focal_max = options.daq_retry_focal_max;
      widened = StrCat("within focal_max ", focal_max, ": ",
                       DaqBranchAndPruneStatusToString(daq.status),
                       daq.at_bounds ? " at the bounds" : "", "; searched again to focal_max ",
                       wider.bounds.focal_max, " (daq_retry_focal_max): ");
      daq = BranchAndPruneDaq(subset(Pc), wider);
    }
    plane_message = StrCat("branch-and-prune DAQ search: ", widened,
                           DaqBranchAndPruneStatusToString(daq.status), ": ", daq.message, "; ",
                           daq.boxes_evaluated, " boxes (", daq.boxes_discarded, " discarded; the "
                           "result's found by box ", daq.boxes_at_result, "), ",
                           daq.gev_problems, " GEV (", daq.gev_reused, " more taken from the "
                           "parent box) and ", daq.feasibility_problems,
                           " feasibility problems (", daq.feasibility_not_feasible,
                           " not strictly feasible, ", daq.feasibility_undetermined,
                           " undetermined, ", daq.feasibility_iteration_limit,
                           " at the SDP iteration limit; ", daq.sdp_iterations, " SDP iterations; ",
                           daq.gev_seconds, " s GEV, ", daq.feasibility_seconds, " s feasibility, ",
                           daq.refine_seconds, " s refinement), cost (14) ", daq.search_cost,
                           " -> ", daq.cost);
    result.stages.push_back({"daq_branch_and_prune", timer.ElapsedSeconds(), plane_message});
    if (!daq.usable()) {
      return finish(daq.status == DaqBranchAndPruneStatus::kNoFeasibleBox
                        ? SelfCalibrationStatus::kNoFeasibleDaq
                        : SelfCalibrationStatus::kInvalidInput,
                    plane_message);
    }
    if (!daq.has_K) {
      return finish(SelfCalibrationStatus::kDiacNotPositiveDefinite,
                    StrCat(plane_message, "; its DIAC is not positive definite"));
    }
    if (daq.at_bounds) {
      // The search's answer is only the best within the bounds, and an
      // unconstrained optimum lies beyond them (or the bounds cut the search
      // short): not a K to report (on noisy synthetic scenes such DIACs were
      // the search's wrong answers, focal lengths at focal_min).
      return finish(SelfCalibrationStatus::kDaqAtBounds, plane_message);
    }
    plane0 = daq.plane_at_infinity;
  } else if (options.method == SelfCalibrationMethod::kQuarcM) {
    const QuarcResult quarc =
        SolveQuarcLp(Pc, options.quarc_use_points ? Xc : std::vector<Eigen::Vector4d>{});
    if (!quarc.success()) {
      return finish(quarc.status == QuarcStatus::kInfeasible
                        ? SelfCalibrationStatus::kQuarcInfeasible
                        : SelfCalibrationStatus::kSolverFailure,
                    quarc.message);
    }
    plane0 = quarc.plane;
    plane_message = quarc.message;
  } else {
    const QuarchPlaneResult quarch =
        options.quarch_sdp == QuarchPlaneSdp::kLogDet
            ? SolveQuarchLogDetSdp(Pc, pairs, quarch_plane_options)
            : SolveQuarchMaxMarginSdp(Pc, pairs, quarch_plane_options);
    if (!quarch.success()) {
      return finish(quarch.status == QuarchPlaneStatus::kInfeasible
                        ? SelfCalibrationStatus::kQuarchInfeasible
                        : SelfCalibrationStatus::kSolverFailure,
                    quarch.message);
    }
    plane0 = quarch.plane;
    plane_message = quarch.message;
  }
  result.initial_plane = NormalizedPlane(plane0, Pc[0]);
  if (!daq_method) {
    result.stages.push_back({options.method == SelfCalibrationMethod::kQuarcM ? "quarc_plane"
                                                                              : "quarch_plane",
                             timer.ElapsedSeconds(), plane_message});
  }

  // The QUARCH (or QUARC) frame: H_Q = [P~_1; Pi_Q'], so that Pi_Q -> e4. The
  // cameras are multiplied by sgn(det H_Q) so that the centres stay on the
  // positive side of e4 (N(P H^-1) = H N(P) / det H).
  // Built from the unit-Frobenius first camera and the unit plane, so that the
  // chart x (and with it J and the damping of the constrained LM with the
  // paper's absolute mu_0 = mu ||F||) does not depend on the arbitrary scales
  // of the input cameras (e.g. a bundle adjustment's unit-norm cameras in
  // pixels vs K [R | t] H^-1).
  const Eigen::Matrix4d HQ = QuarchTransform(Pc[0] / Pc[0].norm(), plane0.normalized());
  const double detHQ = HQ.determinant();
  if (!(std::abs(detHQ) > 1e-14 * std::pow(HQ.norm(), 4))) {
    return finish(SelfCalibrationStatus::kDegenerate,
                  "the initial plane passes through the first camera centre");
  }
  const double sQ = detHQ > 0 ? 1.0 : -1.0;
  std::vector<Matrix34d> PQ = TransformCameras(Pc, HQ);
  for (auto& Pi : PQ) Pi *= sQ;

  // Stage 3: the plane at infinity, minimising (18) from x = 0.
  timer.Restart();
  const ModulusCost cost(PQ, cost_pairs);
  const std::vector<Lmi2> lmis = QuarchLmis(PQ, pairs);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  if (options.start_plane.squaredNorm() > 0 && !daq_method) {
    const Eigen::Vector4d q = sQ * HQ.inverse().transpose() * options.start_plane;
    if (!(std::abs(q(3)) > 1e-12 * q.norm())) {
      return finish(SelfCalibrationStatus::kInvalidInput,
                    "start_plane is at infinity in the QUARCH frame");
    }
    x = q.head<3>() / q(3);
  }
  result.initial_cost = cost.Cost(x);
  result.min_lmi_eigenvalue_initial = MinLmiEigenvalue(lmis, Eigen::Vector4d::UnitW());
  std::string opt_message;
  if (daq_method) {
    // The plane is the DAQ's (x = 0 in its frame): no modulus minimisation.
    result.termination_type = TerminationType::kConvergence;
    result.iterations = daq.boxes_evaluated;
    result.final_cost = cost.Cost(x);
    result.min_lmi_eigenvalue_iterates = result.min_lmi_eigenvalue_initial;
    opt_message = plane_message;
  } else if (options.method == SelfCalibrationMethod::kQuarchMultistart) {
    // Beyond the paper: the modulus cost has other minima inside the (convex)
    // QUARCH set at 4-5 views. Starts spread inside it: the (19) plane (x = 0),
    // the (17) plane, the QUARC plane (when inside), and the points half-way
    // from x = 0 to the boundary along +-e1, +-e2, +-e3 (the boundary by
    // bisection on the smallest LMI eigenvalue; no SDP), without duplicates.
    // The constrained LM (22) runs from each (from all but x = 0 only when
    // the unconstrained LM leaves the set, multistart_unconstrained_first);
    // kept: see "The choice among the minima" below.
    std::vector<Eigen::Vector3d> starts = {Eigen::Vector3d::Zero()};
    const Eigen::Matrix4d HQinvT = HQ.inverse().transpose();
    auto inside = [&](const Eigen::Vector3d& v) {
      return MinLmiEigenvalue(lmis, Eigen::Vector4d(v(0), v(1), v(2), 1.0)) > 0 &&
             cost.Cost(v) == cost.Cost(v);
    };
    // How far from x = 0 the set extends along dir (the largest t with
    // x = t dir inside, to bisection accuracy; 0 if none, at most 1e6).
    auto distance_to_boundary = [&](const Eigen::Vector3d& dir) {
      double lo = 0.0, hi = 1e-6;
      while (hi < 1e6 && inside(hi * dir)) {
        lo = hi;
        hi *= 4.0;
      }
      if (!(hi < 1e6)) hi = 1e6;
      for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        (inside(mid * dir) ? lo : hi) = mid;
      }
      return lo;
    };
    std::vector<Eigen::Vector3d> axis_starts;
    double set_size = 0.0;  // the largest distance to the boundary along an axis
    for (int axis = 0; axis < 3; ++axis) {
      for (int sgn = -1; sgn <= 1; sgn += 2) {
        Eigen::Vector3d dir = Eigen::Vector3d::Zero();
        dir(axis) = sgn;
        const double lo = distance_to_boundary(dir);
        set_size = std::max(set_size, lo);
        if (lo > 0) axis_starts.push_back(0.5 * lo * dir);
      }
    }
    // A constrained start within 1e-6 of the set's size of an earlier one is
    // skipped (the (17) and QUARC planes often coincide with each other or
    // with the (19) plane: the same run twice).
    const double duplicate_tolerance = 1e-6 * std::max(set_size, 1e-12);
    auto add_start = [&](const Eigen::Vector3d& xs) {
      for (const auto& s0 : starts) {
        if ((xs - s0).norm() <= duplicate_tolerance) return;
      }
      starts.push_back(xs);
    };
    auto add_plane = [&](const Eigen::Vector4d& pi) {
      const Eigen::Vector4d q = sQ * HQinvT * pi;
      if (!(std::abs(q(3)) > 1e-12 * q.norm())) return;
      const Eigen::Vector3d xs = q.head<3>() / q(3);
      if (xs.allFinite() && MinLmiEigenvalue(lmis, Eigen::Vector4d(xs(0), xs(1), xs(2), 1.0)) >=
                                -options.constrained_lm.initial_lmi_tolerance)
        add_start(xs);
    };
    const QuarchPlaneResult mm = SolveQuarchMaxMarginSdp(Pc, pairs, quarch_plane_options);
    if (mm.success()) add_plane(mm.plane);
    const QuarcResult qc = SolveQuarcLp(Pc, {});
    if (qc.success()) add_plane(qc.plane);
    for (const auto& xs : axis_starts) add_start(xs);
    // Cheap extra starts (multistart_diagonal_starts): half-way to the
    // boundary along the 8 diagonals (+-1, +-1, +-1), run by the unconstrained
    // LM (~1/7 of a constrained run); a result is a candidate only if it is a
    // converged minimum inside the QUARCH set (where the constrained LM would
    // stop too).
    const int num_constrained_starts = static_cast<int>(starts.size());
    // The DIAC of the calibration views at the plane (x, 1) of the QUARCH frame.
    auto diac_at = [&](const Eigen::Vector3d& v) {
      return EstimateDiac(InfiniteHomographies(
          subset(TransformCameras(PQ, AffineTransform(Eigen::Vector4d(v(0), v(1), v(2), 1.0)))),
          Eigen::Vector4d::UnitW()));
    };
    if (options.multistart_diagonal_starts) {
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d dir((c & 1) ? 1.0 : -1.0, (c & 2) ? 1.0 : -1.0,
                                  (c & 4) ? 1.0 : -1.0);
        const double lo = distance_to_boundary(dir);
        if (lo > 0) starts.push_back(0.5 * lo * dir);
      }
    }
    double best = std::numeric_limits<double>::infinity();
    bool best_pd = false;
    int best_rank = -1;
    int total_sdps = 0, runs = 0;
    ConstrainedLmSummary best_s;
    std::vector<Eigen::Vector3d> candidate_x;
    std::vector<ConstrainedLmSummary> candidate_s;
    // The fraction of the sign-corrected points on the minority side of the
    // plane (x, 1) of the QUARCH frame: the points behind the cameras in the
    // metric reconstruction from that plane, once the mirror ambiguity is
    // resolved by the majority (as below). The true plane at infinity leaves
    // every sign-corrected point on one side (which side, relative to the
    // algebraic null spaces N(P_i), depends on the sign of the determinant of
    // the unknown projective frame, so only the split counts). 0 without
    // points.
    auto behind_fraction = [&](const Eigen::Vector3d& v) {
      if (Xc.empty()) return 0.0;
      const Eigen::Vector4d pi = HQ.transpose() * Eigen::Vector4d(v(0), v(1), v(2), 1.0);
      size_t negative = 0, positive = 0;
      for (const auto& X : Xc) {
        const double side = pi.dot(X);
        negative += side < 0;
        positive += side > 0;
      }
      return static_cast<double>(std::min(negative, positive)) / Xc.size();
    };
    // The unconstrained LM from xs: true (and *s filled, *xs moved) if it
    // converges inside the QUARCH set. Such a point is an interior stationary
    // point, i.e. a KKT point of the constrained problem too.
    auto unconstrained_inside = [&](Eigen::Vector3d* xs, ConstrainedLmSummary* s) {
      Eigen::VectorXd xv = *xs;
      const LevenbergMarquardtSummary u = MinimizeLevenbergMarquardt(
          [&cost](const Eigen::VectorXd& v, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
            return cost.Evaluate(v, r, J);
          },
          &xv, options.lm);
      const Eigen::Vector3d xu = xv;
      const double eig = MinLmiEigenvalue(lmis, Eigen::Vector4d(xu(0), xu(1), xu(2), 1.0));
      if (!u.converged() || !(eig >= 0)) return false;
      *xs = xu;
      s->min_lmi_eigenvalue = eig;
      s->termination_type = u.termination_type;
      s->iterations = 0;
      s->initial_cost = u.initial_cost;
      s->final_cost = u.final_cost;
      s->message = u.message;
      return true;
    };
    for (int k = 0; k < static_cast<int>(starts.size()); ++k) {
      Eigen::Vector3d xs = starts[k];
      ConstrainedLmSummary s;
      if (k < num_constrained_starts) {
        // multistart_unconstrained_first: the starts other than x = 0 try the
        // (~7x cheaper) unconstrained LM first and run the constrained LM
        // only if it leaves the set or does not converge.
        if (k == 0 || !options.multistart_unconstrained_first ||
            !unconstrained_inside(&xs, &s)) {
          xs = starts[k];
          s = MinimizeConstrainedLm(cost, lmis, &xs, constrained_lm_options);
          total_sdps += s.iterations;
        }
      } else if (!unconstrained_inside(&xs, &s)) {
        continue;
      }
      ++runs;
      if (s.termination_type == TerminationType::kFailure && s.iterations == 0) continue;
      if (s.termination_type == TerminationType::kNoConvergence) continue;
      const DiacResult dr = diac_at(xs);
      MultistartCandidate c;
      c.start = k;
      c.plane = NormalizedPlane(HQ.transpose() * Eigen::Vector4d(xs(0), xs(1), xs(2), 1.0), Pc[0]);
      c.cost = s.final_cost;
      c.diac_positive_definite = dr.success();
      if (dr.success()) {
        c.K = T.inverse() * dr.K;
        c.K /= c.K(2, 2);
      }
      // |skew| / fx and the aspect ratio within the multistart_* bounds
      // (normalised coordinates).
      c.plausible = dr.success() && IsPlausibleK(dr.K, options);
      c.behind_fraction = behind_fraction(xs);
      result.multistart_candidates.push_back(c);
      candidate_x.push_back(xs);
      candidate_s.push_back(s);
    }
    // The choice among the minima. With noise a wrong minimum of (18) can
    // have the lower cost (and a K that looks fine), so the cost alone does
    // not choose. In order:
    //  1. the DIAC is positive definite (else there is no K);
    //  2. chirality: the fewest points behind the cameras in the metric
    //     reconstruction (the sign-corrected points on the far side of the
    //     plane from the centres), up to multistart_chirality_slack of the
    //     points (outliers, points near infinity). Real points are in front
    //     of the cameras that see them; the true plane at infinity leaves
    //     them all on the centres' side, a wrong plane that cuts through the
    //     scene puts some behind. (A physical constraint, so before the prior
    //     on K.) Without points this criterion is void.
    //  3. K plausible (|skew| and aspect, a loose prior);
    //  4. the lowest cost.
    double min_behind = std::numeric_limits<double>::infinity();
    for (const auto& c : result.multistart_candidates)
      if (c.diac_positive_definite) min_behind = std::min(min_behind, c.behind_fraction);
    const double chirality_limit = min_behind + options.multistart_chirality_slack;
    // Rank: 0 = no K, 1 = K, but more points behind than chirality_limit,
    // 2 = chiral, K implausible, 3 = chiral and plausible.
    auto rank_of = [&](const MultistartCandidate& c) {
      if (!c.diac_positive_definite) return 0;
      if (!(c.behind_fraction <= chirality_limit)) return 1;
      return c.plausible ? 3 : 2;
    };
    for (size_t c = 0; c < candidate_x.size(); ++c) {
      const int rank = rank_of(result.multistart_candidates[c]);
      if (rank > best_rank || (rank == best_rank && candidate_s[c].final_cost < best)) {
        best = candidate_s[c].final_cost;
        best_rank = rank;
        best_pd = rank >= 1;
        best_s = candidate_s[c];
        x = candidate_x[c];
        result.multistart_chosen = static_cast<int>(c);
      }
    }
    // Fallback (beyond the paper, see linear_daq.h): the chosen minimum of
    // (18) has no plausible K. Near-degenerate projective reconstructions
    // (scenes of walls) put the modulus minima off; the plane of the linear
    // DAQ with weak priors (f ~ image size, principal point ~ centre, skew ~
    // 0, aspect ~ 1) is kept instead if its K is plausible and it is chiral
    // (no more points behind than chirality_limit). The metric bundle
    // adjustment then refines every intrinsic freely.
    std::string fallback_message;
    bool used_fallback = false;
    if (std::isfinite(best) && best_rank < 3 && options.multistart_linear_daq_fallback) {
      const LinearDaqResult daq = EstimateLinearDaqWithPriors(subset(Pc));
      if (daq.success) {
        const Eigen::Vector4d q = sQ * HQinvT * daq.plane_at_infinity;
        if (std::abs(q(3)) > 1e-12 * q.norm()) {
          const Eigen::Vector3d xd = q.head<3>() / q(3);
          const DiacResult dr = diac_at(xd);
          if (dr.success() && IsPlausibleK(dr.K, options) &&
              behind_fraction(xd) <= std::max(chirality_limit, 0.0)) {
            x = xd;
            best_rank = 3;
            result.multistart_chosen = -1;
            used_fallback = true;
            best_s.final_cost = cost.Cost(xd);
            best_s.min_lmi_eigenvalue =
                MinLmiEigenvalue(lmis, Eigen::Vector4d(xd(0), xd(1), xd(2), 1.0));
            fallback_message = StrCat("; no modulus minimum gave a plausible K: kept the plane "
                                      "of the linear DAQ with priors (cost ", best_s.final_cost,
                                      ")");
          } else {
            fallback_message = "; no modulus minimum gave a plausible K, nor did the linear DAQ";
          }
        }
      }
    }
    if (!std::isfinite(best)) {
      result.termination_type = TerminationType::kNoConvergence;
      result.iterations = total_sdps;
      opt_message = StrCat("multistart: no start converged (", runs, " starts, ", total_sdps,
                           " SDPs)");
    } else {
      result.termination_type = best_s.termination_type;
      result.iterations = total_sdps;
      result.final_cost = best_s.final_cost;
      result.min_lmi_eigenvalue_iterates = best_s.min_lmi_eigenvalue;
      opt_message = StrCat("multistart constrained LM (22): ", runs, " starts, ", total_sdps,
                           " SDPs; kept cost ", best_s.final_cost,
                           best_rank == 3 && fallback_message.empty()
                               ? " (DIAC positive definite, K plausible)"
                           : best_pd ? " (DIAC positive definite)"
                                     : " (no DIAC positive definite)",
                           StrCat("; ", 100.0 * (std::isfinite(min_behind) ? min_behind : 0.0),
                                  "% of the points behind the cameras at best"),
                           fallback_message);
      result.used_linear_daq_fallback = used_fallback;
    }
  } else if (options.method == SelfCalibrationMethod::kQuarchStarM) {
    const ConstrainedLmSummary s = MinimizeConstrainedLm(cost, lmis, &x, constrained_lm_options);
    result.termination_type = s.termination_type;
    result.iterations = s.iterations;
    result.final_cost = s.final_cost;
    result.min_lmi_eigenvalue_iterates = s.min_lmi_eigenvalue;
    opt_message = StrCat("constrained LM (22): ", TerminationTypeToString(s.termination_type),
                         ": ", s.message, "; ", s.iterations, " SDPs, ", s.accepted_steps,
                         " accepted, cost ", s.initial_cost, " -> ", s.final_cost);
  } else {
    Eigen::VectorXd xv = x;
    const LevenbergMarquardtSummary s = MinimizeLevenbergMarquardt(
        [&cost](const Eigen::VectorXd& v, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
          return cost.Evaluate(v, r, J);
        },
        &xv, options.lm);
    x = xv;
    result.termination_type = s.termination_type;
    result.iterations = s.iterations;
    result.final_cost = s.final_cost;
    opt_message = StrCat("LM: ", TerminationTypeToString(s.termination_type), ": ", s.message,
                         "; ", s.iterations, " iterations, cost ", s.initial_cost, " -> ",
                         s.final_cost);
  }
  if (!daq_method) result.stages.push_back({"affine", timer.ElapsedSeconds(), opt_message});
  if (result.termination_type == TerminationType::kFailure && result.iterations == 0) {
    return finish(SelfCalibrationStatus::kOptimizationFailed, opt_message);
  }
  // The iteration limit was reached before any stopping rule fired: the plane
  // is not a minimum of (18) (the DIAC from it gives a wrong K), so this is a
  // failure, not a K. (A run that stops on consecutive rejections has reached
  // the cost's numerical floor and is kept.)
  if (result.termination_type == TerminationType::kNoConvergence) {
    return finish(SelfCalibrationStatus::kOptimizationFailed,
                  StrCat("the minimisation of (18) did not converge (", opt_message,
                         "); no K is returned"));
  }
  const Eigen::Vector4d plane_q(x(0), x(1), x(2), 1.0);
  result.min_lmi_eigenvalue_final = MinLmiEigenvalue(lmis, plane_q);
  // The plane found, in the input frame (H' e4 = H_Q' H_A' e4 = H_Q' (x, 1));
  // also reported when the DIAC fails below.
  result.plane_at_infinity = NormalizedPlane(HQ.transpose() * plane_q, Pc[0]);

  // Stage 4: DIAC, K, metric upgrade.
  timer.Restart();
  const Eigen::Matrix4d HA = AffineTransform(plane_q);
  const std::vector<Matrix34d> PA = TransformCameras(PQ, HA);
  DiacResult diac = EstimateDiac(InfiniteHomographies(subset(PA), Eigen::Vector4d::UnitW()));
  result.diac_relative_residual = diac.relative_residual;
  result.diac_null_space_ratio = diac.null_space_ratio;
  if (daq_method) {
    // K from the DAQ's DIAC (the paper's Cholesky of omega), not from the
    // linear DIAC of the plane (its residuals are still reported above).
    diac.status = DiacStatus::kSuccess;
    diac.omega = daq.omega;
    diac.K = daq.K;
    diac.message = "K from the DIAC of the branch-and-prune DAQ";
  }
  if (!diac.success()) {
    result.stages.push_back({"metric", timer.ElapsedSeconds(), diac.message});
    return finish(diac.status == DiacStatus::kNotPositiveDefinite
                      ? SelfCalibrationStatus::kDiacNotPositiveDefinite
                      : SelfCalibrationStatus::kDegenerate,
                  diac.message);
  }
  // The metric upgrade H_M = diag(L^-1, 1) with L L' the absolute dual conic
  // on the plane at infinity in the affine frame: from the DIAC of view s,
  // L = M_s^-1 K (M_s its affine camera, det 1), so that P_s^A H_M^-1 =
  // [K | m_s]. s = 0 (M_0 = I in this frame: diag(K^-1, 1), Sec. 3.4 of the
  // paper) unless anchor_upgrade_at_calibration_view (s =
  // calibration_views[0]). Both are the same for an affinely consistent
  // reconstruction; for a drifting one each makes the views near s metric.
  const int anchor = options.anchor_upgrade_at_calibration_view ? cal_views[0] : 0;
  Eigen::Matrix3d Ms = PA[anchor].leftCols<3>();
  const double det_s = Ms.determinant();
  if (!(std::abs(det_s) > 0) || !std::isfinite(det_s)) {
    result.stages.push_back({"metric", timer.ElapsedSeconds(), diac.message});
    return finish(SelfCalibrationStatus::kDegenerate,
                  StrCat("the affine camera of view ", anchor, " is singular"));
  }
  Ms /= std::cbrt(det_s);  // det(Ms) = 1 (the real cube root keeps the sign)
  Eigen::Matrix4d HM = Eigen::Matrix4d::Identity();
  HM.topLeftCorner<3, 3>() = anchor == 0 ? diac.K.inverse() : Eigen::Matrix3d(diac.K.inverse() * Ms);
  Eigen::Matrix4d H = HM * HA * HQ;
  // The mirror ambiguity: with every camera scaled to det(M) > 0, the points
  // must be in front (sgn(w X_4) > 0); flip X_4 (a point reflection) if most
  // are behind.
  if (have_points) {
    const Eigen::Matrix4d Hinv = H.inverse();
    long long front = 0, back = 0;
    std::vector<Matrix34d> PM(n);
    for (int i = 0; i < n; ++i) {
      PM[i] = Pc[i] * Hinv;
      if (PM[i].leftCols<3>().determinant() < 0) PM[i] = -PM[i];
    }
    for (const auto& obs : rec.observations) {
      const Eigen::Vector4d X = H * rec.points[obs.point];
      const double depth = (PM[obs.view] * X)(2) * X(3);
      if (depth > 0) ++front;
      if (depth < 0) ++back;
    }
    if (back > front) {
      Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
      F(3, 3) = -1.0;
      H = F * H;
    }
  }
  result.H = H;
  Eigen::Matrix3d K = T.inverse() * diac.K;
  K /= K(2, 2);
  result.K = K;
  result.skew = K(0, 1);
  result.plane_at_infinity = NormalizedPlane(H.transpose() * Eigen::Vector4d::UnitW(), Pc[0]);
  const Eigen::Matrix4d Hinv = H.inverse();
  const Eigen::Matrix3d Tinv = T.inverse();
  for (int i = 0; i < n; ++i) {
    CameraDecomposition d;
    if (!DecomposeCamera(Tinv * Pc[i] * Hinv, &d)) {
      return finish(SelfCalibrationStatus::kDegenerate,
                    StrCat("metric camera ", i, " is singular"));
    }
    Matrix34d Pm;
    Pm.leftCols<3>() = d.K * d.R;
    Pm.col(3) = d.K * d.t;
    result.metric_cameras.push_back(Pm);
    result.metric_decompositions.push_back(d);
  }
  for (const auto& X : rec.points) {
    const Eigen::Vector4d Y = H * X;
    result.metric_points.push_back(Y.head<3>() / Y(3));
  }
  result.stages.push_back({"metric", timer.ElapsedSeconds(), diac.message});
  return finish(SelfCalibrationStatus::kSuccess,
                StrCat(SelfCalibrationMethodToString(options.method), ": K found; ",
                       opt_message));
}

}  // namespace

}  // namespace quarch

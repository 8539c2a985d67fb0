// Self-calibration of one camera with constant intrinsics from a projective
// reconstruction, after the QUARCH paper (Adlakha et al., ICCV 2021):
//
//   0. image-coordinate normalisation (T P_i, see ImageSizeNormalization);
//      and, only for a badly conditioned input frame (max_frame_condition),
//      the reconstruction moved to a whitened frame first, every output
//      mapped back to the input frame;
//   1. sign correction (Nister's Alg. 2) from the points' chirality, if points
//      and observations are given (otherwise the cameras are taken as already
//      sign-corrected);
//   2. an initial plane: QUARC (LP of Sec. 2.2) or QUARCH (log-det SDP (19),
//      or the max-margin SDP (17)), with the orientation prior (default:
//      consecutive views under 120 degrees), and the QUARCH frame
//      H_Q = [P~_1; Pi_Q'];
//   3. the plane at infinity by minimising the modulus cost (18) from x = 0 in
//      the QUARCH frame: unconstrained LM (QUARC-M, QUARCH-M) or the
//      constrained LM of Sec. 4 (QUARCH*M); or (default, beyond the paper,
//      quarch_multistart) the constrained LM from several starts inside the
//      QUARCH set, keeping among the minima with a positive-definite DIAC
//      those with the fewest points behind the cameras (chirality), then a
//      plausible K, then the lowest cost;
//   4. the DIAC from the infinite homographies (HZ 19.5.2), K by Cholesky, the
//      metric upgrade H = H_M H_A H_Q, and each metric camera as K [R | t];
//      the mirror ambiguity is resolved by the points' chirality (majority in
//      front) when points are given.
//
// Nister's cost (the -N variants of the paper) is not implemented: its exact
// form could not be found (see the report); no substitute is invented.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/constrained_lm.h"
#include "calib/daq_branch_and_prune.h"
#include "calib/levenberg_marquardt.h"
#include "calib/metric_upgrade.h"
#include "calib/quarch_lmi.h"
#include "calib/quarch_plane.h"
#include "calib/sign_correction.h"
#include "projective/projective_reconstruction.h"

namespace quarch {

enum class SelfCalibrationMethod {
  kQuarcM,       // QUARC LP plane, then unconstrained LM on (18)
  kQuarchM,      // QUARCH SDP plane, then unconstrained LM on (18)
  kQuarchStarM,  // QUARCH SDP plane, then constrained LM (22) on (18)
  // Beyond the paper: constrained LM (22) from several starts spread inside
  // the QUARCH set ((19), (17), QUARC planes, half-way to the boundary along
  // the axes; the unconstrained LM first where its minimum stays inside);
  // kept: a positive-definite DIAC, the fewest points behind the cameras, a
  // plausible K, the lowest cost, in that order.
  kQuarchMultistart,
  // The second paper (Habed et al., CVPR 2014; calib/daq_branch_and_prune.h):
  // the globally optimal branch-and-prune search for the rank-3 DAQ within
  // bounds on the intrinsics (options.daq_branch_and_prune), with the
  // chirality LMIs (13) by default; K from its DIAC, the plane at infinity
  // from its null vector. No modulus cost, no QUARCH plane.
  kDaqBranchAndPrune,
};

const char* SelfCalibrationMethodToString(SelfCalibrationMethod method);
// "quarc_m", "quarch_m", "quarch_star_m", "quarch_multistart",
// "daq_branch_and_prune" (also "QUARC-M", "QUARCH-M", "QUARCH*M").
bool SelfCalibrationMethodFromString(const std::string& name, SelfCalibrationMethod* method);

enum class QuarchPlaneSdp {
  kLogDet,     // SDP (19) (the paper's choice)
  kMaxMargin,  // SDP (17)
};

struct SelfCalibrationOptions {
  // Default: quarch_multistart (beyond the paper; same minimum as LM from the
  // true plane in 97-100% of 100 synthetic trials per cell at 4-5 views,
  // 0-2 px (97% at 4 views 2 px, 98% at 1.5 px; the misses are references
  // with an implausible K, replaced by the linear DAQ's plausible one, or
  // outside the QUARCH set), at a median ~2-4x the time of one QUARCH*M
  // run; see quarch_benchmark).
  SelfCalibrationMethod method = SelfCalibrationMethod::kQuarchMultistart;
  // Orientation prior for the QUARCH LMIs: pairs (i, j, under|over 120 deg).
  // Empty: consecutive views under 120 degrees (the paper's default).
  std::vector<OrientedPair> orientation_pairs;
  QuarchPlaneSdp quarch_sdp = QuarchPlaneSdp::kLogDet;  // default (19)
  // QUARC LP: also require the scene points on the centres' side.
  bool quarc_use_points = false;  // default false (cameras only, as [17])
  // Views whose infinite homographies give the plane at infinity (the modulus
  // cost's default pairs, the DIAC, the linear DAQ fallback); empty: all. The
  // sign correction and the upgrade apply to every view. For reconstructions
  // where some views are poorly determined projectively (e.g. the views far
  // from the initial pair of a plane-dominated scene). At least 3 if given.
  // The orientation pairs should be among these views.
  std::vector<int> calibration_views;
  // The metric upgrade makes view 0 exactly K [R | t] (false, the paper's
  // frame) or the first calibration view (true). The same for an affinely
  // consistent reconstruction; for one that drifts along a chain of views,
  // the views near the anchor are the metric ones (e.g. a window of
  // calibration_views far from view 0).
  bool anchor_upgrade_at_calibration_view = false;  // default false
  // Pairs of the modulus cost (18); empty: all pairs i < j (of the
  // calibration views).
  std::vector<std::pair<int, int>> cost_pairs;
  // If nonzero: the LM starts at this plane (input frame, in pixel
  // coordinates) instead of the initial plane (benchmarks: the "same minimum"
  // reference starts at the true plane at infinity). daq_branch_and_prune:
  // no search; the DAQ refinement starts at this plane and the linear DIAC of
  // its infinite homographies.
  Eigen::Vector4d start_plane = Eigen::Vector4d::Zero();  // default: unused
  // quarch_multistart: among the converged starts whose DIAC is positive
  // definite and that pass the chirality test below, those with |skew| <=
  // this * fx and fy / fx within [1 / max_aspect, max_aspect] are preferred
  // (then the lowest cost). A loose prior used only to choose between minima
  // of (18).
  double multistart_max_relative_skew = 0.1;  // default 0.1
  double multistart_max_aspect_ratio = 1.5;   // default 1.5
  // quarch_multistart: chirality. Among the minima with a positive-definite
  // DIAC, those with the fewest sign-corrected points behind the cameras (on
  // the minority side of the plane), up to this fraction of the points more,
  // are preferred before the K prior and the cost (see SelfCalibrate). Used
  // only when points are given.
  double multistart_chirality_slack = 0.002;  // default 0.002 (0.2% of the points)
  // quarch_multistart: also 8 diagonal starts run by the unconstrained LM
  // (kept only if they converge inside the QUARCH set).
  bool multistart_diagonal_starts = true;  // default true
  // quarch_multistart: the constrained starts other than the initial plane
  // first run the unconstrained LM; its result is kept if it converges inside
  // the QUARCH set (an interior minimum is a minimum of the constrained
  // problem), else the constrained LM runs from the start. false: the
  // constrained LM from every such start.
  bool multistart_unconstrained_first = true;  // default true
  // quarch_multistart: when no minimum gives a plausible K, fall back to the
  // plane of the linear DAQ with weak priors if its K is plausible
  // (linear_daq.h; reported in the result).
  bool multistart_linear_daq_fallback = true;  // default true
  // Normalise image coordinates with the image size (when known).
  bool normalize_image_coordinates = true;  // default true
  // When the condition number of the stacked cameras (normalised images,
  // each camera of unit Frobenius norm) exceeds this, the input frame is
  // first whitened (a 4x4 H_c with det > 0 that makes the stacked cameras'
  // columns orthonormal; the points moved with it) and every output mapped
  // back (planes H_c' pi, the upgrade H H_c; K, the metric cameras and
  // points are frame-independent). Below it nothing changes: the paper's
  // methods are frame-dependent (the QUARC LP's box, the QUARCH SDPs'
  // scale), and conditioning every input could change their results. A
  // frame with condition ~1e8 or more otherwise fails with a misleading
  // status (rank-deficient camera, degenerate plane); our front end writes
  // frames of condition ~3. 0: never.
  double max_frame_condition = 1e6;  // default 1e6
  // The SDP solver for every SDP of the method (the QUARCH plane (17)/(19),
  // the multistart's (17) plane, the constrained LM's steps (22)); see
  // SdpSolverFunction (quarch_plane.h). Empty (default): the bundled SolveSdp,
  // or whatever quarch_plane.sdp_solver / constrained_lm.sdp_solver say; if
  // set, it overrides both. For benchmarks and tests (quarch_stage_benchmark
  // swaps SDPA in).
  SdpSolverFunction sdp_solver;  // default empty
  SignCorrectionOptions sign_correction;
  QuarchPlaneOptions quarch_plane;
  LevenbergMarquardtOptions lm;
  ConstrainedLmOptions constrained_lm;
  // daq_branch_and_prune: the search's bounds (normalised image coordinates
  // when normalize_image_coordinates, as the default bounds assume), the
  // chirality LMIs, its tolerances and budget.
  DaqBranchAndPruneOptions daq_branch_and_prune;
  // daq_branch_and_prune (beyond the paper, which assumes bounds are given):
  // when the search finds no DAQ within the bounds (NO_FEASIBLE_BOX) or its
  // DIAC is at them, it is run once more with bounds.focal_max raised to
  // this, for a camera of narrower field of view than the bounds admit (a
  // telephoto lens: the default focal_max 3 is a horizontal field of view of
  // ~22 degrees at 4:3). The stage's message says so. <= bounds.focal_max:
  // no second search.
  double daq_retry_focal_max = 10.0;  // default 10
  bool Check() const;
};

enum class SelfCalibrationStatus {
  kSuccess,
  kTooFewViews,           // fewer than 3 views
  kInvalidInput,          // a camera of rank < 3, a bad pair, ...
  kSignCorrectionFailed,  // the views are not connected by shared points
  kQuarcInfeasible,       // no QUARC plane (the LP margin is <= 0)
  kQuarchInfeasible,      // the QUARCH SDP is infeasible
  kNoFeasibleDaq,         // daq_branch_and_prune: no rank-3 DAQ within the bounds
  kDaqAtBounds,           // daq_branch_and_prune: the DIAC found is at the search's
                          // bounds (the optimum may lie outside them: widen them)
  kSolverFailure,         // the SDP solver failed
  kOptimizationFailed,    // the cost is undefined at the start / LM failure
  kDiacNotPositiveDefinite,
  kDegenerate,            // singular infinite homography, plane through the origin, ...
};

const char* SelfCalibrationStatusToString(SelfCalibrationStatus status);

// The multistart's loose plausibility test of a K (K(2,2) = 1): |skew| <=
// multistart_max_relative_skew * fx and fy / fx within
// [1 / multistart_max_aspect_ratio, multistart_max_aspect_ratio].
bool IsPlausibleK(const Eigen::Matrix3d& K, const SelfCalibrationOptions& options);

struct StageReport {
  std::string name;
  double seconds = 0.0;
  std::string message;
};

// quarch_multistart: one converged start's minimum (diagnostics).
struct MultistartCandidate {
  int start = 0;  // index of the start
  // The minimum's plane in the input frame (unit norm, positive on the
  // sign-corrected centres), its cost (18), its K in pixels (identity if the
  // DIAC is not positive definite) and whether K passes IsPlausibleK.
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();
  double cost = 0.0;
  bool diac_positive_definite = false;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  bool plausible = false;
  // The fraction of the sign-corrected points on the minority side of the
  // plane (behind the cameras in its metric reconstruction, the mirror
  // ambiguity resolved by the majority; 0 without points).
  double behind_fraction = 0.0;
};

struct SelfCalibrationResult {
  SelfCalibrationStatus status = SelfCalibrationStatus::kInvalidInput;
  std::string message;

  // Intrinsics in pixels: K = [fx skew cx; 0 fy cy; 0 0 1].
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  double skew = 0.0;
  // Planes in the input frame (unit norm, positive on the sign-corrected
  // centres): the plane at infinity found (also set when the DIAC from it is
  // not positive definite), and the initial QUARC/QUARCH plane.
  Eigen::Vector4d plane_at_infinity = Eigen::Vector4d::Zero();
  Eigen::Vector4d initial_plane = Eigen::Vector4d::Zero();
  // The upgrade: metric camera i ~ zeta_i P_i H^-1, metric point ~ H X.
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
  std::vector<int> camera_signs;  // zeta_i
  // Metric cameras in pixels, scaled to K [R | t], and their decompositions.
  std::vector<Matrix34d> metric_cameras;
  std::vector<CameraDecomposition> metric_decompositions;
  // Metric points (Euclidean) for the input points; empty without points.
  std::vector<Eigen::Vector3d> metric_points;

  // Diagnostics.
  // quarch_multistart only: the plane is the linear DAQ fallback's.
  bool used_linear_daq_fallback = false;
  // quarch_multistart only: every converged start's minimum, in start order.
  std::vector<MultistartCandidate> multistart_candidates;
  // The index of the kept one in multistart_candidates (-1: the linear DAQ
  // fallback or no candidate).
  int multistart_chosen = -1;
  double initial_cost = 0.0;  // (18) at the initial plane
  double final_cost = 0.0;
  int iterations = 0;
  TerminationType termination_type = TerminationType::kFailure;
  double min_lmi_eigenvalue_initial = 0.0;  // QUARCH LMIs at the initial plane
  double min_lmi_eigenvalue_final = 0.0;    // and at the plane at infinity
  // QUARCH*M: the smallest over every accepted iterate (>= 0: all in the set).
  double min_lmi_eigenvalue_iterates = 0.0;
  double diac_relative_residual = 0.0;
  // DiacResult::null_space_ratio of the final DIAC (near 1: critical motion).
  double diac_null_space_ratio = 0.0;
  std::vector<StageReport> stages;
  double total_seconds = 0.0;

  bool success() const { return status == SelfCalibrationStatus::kSuccess; }
};

SelfCalibrationResult SelfCalibrate(const ProjectiveReconstruction& reconstruction,
                                    const SelfCalibrationOptions& options = {});

}  // namespace quarch

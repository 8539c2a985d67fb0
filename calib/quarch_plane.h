// QUARCH planes (Section 3.3 of the QUARCH paper) from the bundled SDP solver
// (calib/sdp/sdp.h), for sign-corrected cameras P~_i and an orientation prior
// (pairs under / over 120 degrees):
//
//  - SDP (17): max delta s.t. Pi'C~_l / ||C~_l|| >= delta (l = 1..n),
//    -1 <= Pi_k <= 1, and the LMIs (11) (pairs under 120 degrees) or (15)
//    (over), in the forms of (11)/(15) (the text of (17) garbles the second LMI
//    of each set). A QUARCH plane exists iff delta > 0.
//  - SDP (19): max log det Z s.t. Z >= 0, -1 <= Pi_k <= 1, L(Pi) >= Z for both
//    LMIs of every pair (Z 2x2, shared). Its optimum depends on the scale of the
//    cameras: every camera is first normalised to unit Frobenius norm (the sign
//    is kept), and the LMIs use the raw entries Pi'C~, Pi'T~ of those cameras
//    (all divided by one common factor, which leaves the optimal plane
//    unchanged: it scales Z and shifts log det Z by a constant).
//    We also add Pi'C~_l >= 0 for centres that no pair covers (so that the
//    plane stays a QUARC plane with a user pair list); with the default prior
//    (consecutive pairs) they are implied by the LMIs, as the paper notes.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "calib/quarch_lmi.h"
#include "calib/sdp/sdp.h"

namespace quarch {

// An SDP solver with the signature of SolveSdp (calib/sdp/sdp.h). Every SDP
// of the self-calibration (the QUARCH planes (17)/(19) here, the steps (22) of
// the constrained LM) goes through one; empty = the bundled SolveSdp. The hook
// lets benchmarks and tests swap another solver in (e.g. the SDPA reference of
// tests/bench/sdpa_sdp_solver.h) without calib/ depending on it.
// Contract: the model may have a log-det objective (SDP (19)); a solver
// without one must solve LinearizeLogDet(model) (the exactly equivalent linear
// SDP the bundled solver solves internally) and return x with the model's
// num_vars() entries and objective = model.EvaluateObjective(x). The callers
// use status, x, objective, iterations and message only (not the duals).
using SdpSolverFunction = std::function<SdpResult(const SdpModel&, const SdpOptions&)>;

// solver(model, options), or SolveSdp(model, options) when solver is empty.
SdpResult SolveSdpWith(const SdpSolverFunction& solver, const SdpModel& model,
                       const SdpOptions& options);

struct QuarchPlaneOptions {
  QuarchPlaneOptions() { sdp.relative_gap_tolerance = 1e-7; }
  // Solver options; the relative gap tolerance defaults to 1e-7 here (the
  // plane is an initialisation). If the solver stalls (numerical error or
  // iteration limit), its last iterate is used when it is strictly a QUARCH
  // plane (reported in the message).
  SdpOptions sdp;
  // The SDP solver; empty (default): the bundled SolveSdp. (The strict
  // feasibility check that tells "no QUARCH plane" from a solver failure of
  // (19) always uses the bundled IsStrictlyFeasible.)
  SdpSolverFunction sdp_solver;  // default empty
  // A plane is a QUARCH plane when its LMIs' smallest normalised eigenvalue
  // (MinLmiEigenvalue) is >= -lmi_tolerance and its centre margin > 0.
  double lmi_tolerance = 1e-9;  // default 1e-9
  // SDP (19) only: how each camera is scaled before the LMIs are built
  // ((19) is not invariant to the cameras' scales).
  enum class CameraScale {
    kFrobenius,  // unit Frobenius norm (default)
    kCentre,     // unit ||N(P_i)|| (the centre's algebraic null vector)
    kNone,       // as given
  };
  CameraScale log_det_camera_scale = CameraScale::kFrobenius;  // default kFrobenius
  // SDP (19) only: each LMI scaled by its own largest entry vector norm (as
  // QuarchLmis(normalize = true)) instead of one common factor.
  bool log_det_per_lmi_scale = false;  // default false
  bool Check() const;
};

enum class QuarchPlaneStatus {
  kSuccess,
  kInfeasible,     // no QUARCH plane (no strictly feasible plane for the LMIs)
  kSolverFailure,  // the SDP solver did not converge
};

const char* QuarchPlaneStatusToString(QuarchPlaneStatus status);

struct QuarchPlaneResult {
  QuarchPlaneStatus status = QuarchPlaneStatus::kSolverFailure;
  std::string message;
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();
  double objective = 0.0;  // delta for (17), log det Z for (19)
  double min_lmi_eigenvalue = 0.0;
  double min_centre_margin = 0.0;
  int sdp_iterations = 0;
  bool success() const { return status == QuarchPlaneStatus::kSuccess; }
};

QuarchPlaneResult SolveQuarchMaxMarginSdp(const std::vector<Matrix34d>& P_corrected,
                                          const std::vector<OrientedPair>& pairs,
                                          const QuarchPlaneOptions& options = {});

// A QUARCH plane next to `plane` (in the closure of the LMIs, e.g. an
// optimum of (19) with a camera centre on it): plane + t W, W a strictly
// feasible witness of the LMIs and every camera's centre inequality
// C_i'Pi > 0 (IsStrictlyFeasible), for the smallest t of 1e-3, 1e-2, 0.1,
// 1, 1e3 (the plane is unit-norm, W too) that is strictly inside both.
// kInfeasible when the LMIs and the centres are not strictly feasible.
QuarchPlaneResult MoveIntoQuarchSet(const std::vector<Matrix34d>& P_corrected,
                                    const std::vector<OrientedPair>& pairs,
                                    const Eigen::Vector4d& plane,
                                    const QuarchPlaneOptions& options = {});

QuarchPlaneResult SolveQuarchLogDetSdp(const std::vector<Matrix34d>& P_corrected,
                                       const std::vector<OrientedPair>& pairs,
                                       const QuarchPlaneOptions& options = {});

// Cameras scaled to unit Frobenius norm (signs kept).
std::vector<Matrix34d> NormalizeCamerasFrobenius(const std::vector<Matrix34d>& P);

}  // namespace quarch

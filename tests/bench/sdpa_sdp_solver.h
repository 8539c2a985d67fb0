// Benchmark/test-only: SDPA 7 (tests/sdp/sdpa_reference.h, the reference
// solver of the SDP issue) as an SdpSolverFunction (calib/quarch_plane.h), so
// that the whole self-calibration can run on it (quarch_stage_benchmark).
// Header-only; a target including it must link SDPA (tests/CMakeLists.txt).
//
// A log-det model (QUARCH SDP (19)) is given to SDPA as LinearizeLogDet(model),
// as sdp_benchmark and sdp_crosscheck_test do: the exactly equivalent linear
// SDP that the bundled solver itself solves (calib/sdp/sdp.h); x is cut back
// to the model's variables and the objective re-evaluated on the model
// (log det Z for (19), c'x + constant otherwise).
//
// SDPA runs single-threaded with its default accuracy (epsilonStar =
// epsilonDash = 1e-7, as in sdp_benchmark) and the caller's max_iterations;
// the other SdpOptions have no SDPA counterpart and are ignored. Statuses map
// as in sdpa_reference.h (pdOPT -> kSolved, infeasible / unbounded phases ->
// kPrimalInfeasible / kDualInfeasible, anything else -> kNumericalError with
// SDPA's last iterate, which the callers treat like a stalled bundled solve).
// Duals and residuals are not filled (the calib callers do not use them).
#pragma once

#include "calib/quarch_plane.h"
#include "calib/sdp/sdp.h"
#include "calib/util/check.h"
#include "tests/sdp/sdpa_reference.h"

namespace quarch {
namespace sdp_test {

inline SdpResult SolveSdpWithSdpaAdapter(const SdpModel& model, const SdpOptions& options) {
  ReferenceOptions ro;
  ro.max_iterations = options.max_iterations;
  return ReferenceToSdpResult(model, SolveWithSdpa(LinearizeLogDet(model), ro), "SDPA");
}

inline SdpSolverFunction SdpaSdpSolver() { return &SolveSdpWithSdpaAdapter; }

}  // namespace sdp_test
}  // namespace quarch

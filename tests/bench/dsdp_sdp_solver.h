// Benchmark/test-only: DSDP 5.8 (tests/sdp/dsdp_reference.h, the second,
// single-threaded reference solver) as an SdpSolverFunction
// (calib/quarch_plane.h), so that the whole self-calibration can run on it
// (quarch_stage_benchmark --reference dsdp). Header-only; a target including
// it must link DSDP and define QUARCH_HAVE_DSDP (tests/CMakeLists.txt).
//
// As the SDPA adapter (sdpa_sdp_solver.h): a log-det model (QUARCH SDP (19))
// is given to DSDP as LinearizeLogDet(model), the exactly equivalent linear
// SDP that the bundled solver itself solves; x is cut back to the model's
// variables and the objective re-evaluated on the model (log det Z for (19),
// c'x + constant otherwise). DSDP runs with its own defaults
// (DsdpDefaultOptions(): relative gap tolerance 1e-7, as in sdp_benchmark and
// comparable to SDPA's default, see dsdp_reference.h; 500 iterations, NOT the
// caller's max_iterations, which is set for our IPM: at 100, DSDP stops on
// MAX_IT on most LM steps of half the 64-view stages and those stages fail);
// the other SdpOptions have no DSDP counterpart and are ignored. Statuses map as in dsdp_reference.h
// (converged and feasible -> kSolved, (D) infeasible / unbounded ->
// kPrimalInfeasible / kDualInfeasible, iteration limit -> kIterationLimit,
// anything else -> kNumericalError with DSDP's last y, which the callers
// treat like a stalled bundled solve). Duals and residuals are not filled
// (the calib callers do not use them).
#pragma once

#include "calib/quarch_plane.h"
#include "calib/sdp/sdp.h"
#include "calib/util/check.h"
#include "tests/sdp/dsdp_reference.h"

namespace quarch {
namespace sdp_test {

inline SdpResult SolveSdpWithDsdpAdapter(const SdpModel& model, const SdpOptions& /*options*/) {
  return ReferenceToSdpResult(model, SolveWithDsdp(LinearizeLogDet(model), DsdpDefaultOptions()), "DSDP");
}

inline SdpSolverFunction DsdpSdpSolver() { return &SolveSdpWithDsdpAdapter; }

}  // namespace sdp_test
}  // namespace quarch

// Test/benchmark-only: what the reference SDP solvers (SDPA 7, sdpa_reference.h;
// DSDP 5.8, dsdp_reference.h) return, their options, and the process CPU
// clock both time with. Header-only, no solver dependency.
#pragma once

#include <ctime>
#include <streambuf>
#include <string>

#include <Eigen/Core>

#include "calib/sdp/sdp.h"

namespace quarch {
namespace sdp_test {

struct ReferenceResult {
  // Our status vocabulary; `confident` is false when the reference's own
  // verdict is not one of optimal, infeasible (kPrimalInfeasible) or
  // unbounded (kDualInfeasible); see each reference for its mapping.
  SdpStatus status = SdpStatus::kNumericalError;
  bool confident = false;
  // The reference's own verdict as text (SDPA: its phase string, e.g.
  // "pdOPT"; DSDP: "<termination reason>/<solution type>").
  std::string phase;
  // c'x of the (linear) model as given, without its objective constant, at
  // the reference's x (we minimise), and the reference's dual bound of it,
  // both in our sign convention.
  double objective = 0.0;
  double dual_objective = 0.0;
  int iterations = 0;
  Eigen::VectorXd x;
  // Wall-clock time (ms) of the data entry (the model conversion into the
  // reference's data structures) and of the reference's own work (see each
  // reference for the span); solve_cpu_ms is the CPU time of the process
  // (all threads: SDPA 7 runs its Schur complement in pthreads and waits for
  // them, so its wall time includes scheduling latency, which a loaded
  // machine inflates) over the same span.
  double input_ms = 0.0;
  double solve_ms = 0.0;
  double solve_cpu_ms = 0.0;
};

// CPU time of the process (all threads), in ms.
inline double ProcessCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

struct ReferenceOptions {
  // SDPA: epsilonStar and epsilonDash (SDPA's defaults). DSDP: its relative
  // gap tolerance (DSDP's own default for fewer than 100 variables); see
  // dsdp_reference.h for how the two compare.
  double epsilon = 1e-7;
  // SDPA's default; DSDP is given its own default, 500 (DsdpDefaultOptions()
  // in dsdp_reference.h).
  int max_iterations = 100;
  // SDPA 7 prints warnings ("Strange behavior : primal < dual", ...) to
  // std::cout with endl inside solve(); they are discarded (no I/O in the
  // timed span, no clutter in the benchmark table). DSDP prints nothing
  // unless asked (no monitor is set); quiet also keeps it that way.
  bool quiet = true;
};

// A stream buffer that drops everything (for ReferenceOptions::quiet).
class NullStreamBuf : public std::streambuf {
 protected:
  int overflow(int c) override { return traits_type::not_eof(c); }
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};

// A reference solver's answer to `model` (given to it as LinearizeLogDet(model))
// as an SdpResult, for the SdpSolverFunction adapters of tests/bench/: x cut
// back to the model's variables and the objective re-evaluated on the model
// (log det Z for (19), c'x + constant otherwise); duals and residuals are not
// filled (the calib callers do not use them).
inline SdpResult ReferenceToSdpResult(const SdpModel& model, const ReferenceResult& ref,
                                      const std::string& solver_name) {
  SdpResult r;
  r.status = ref.status;
  r.iterations = ref.iterations;
  r.message = solver_name + ": " + ref.phase;
  if (ref.x.size() >= model.num_vars()) {
    r.x = ref.x.head(model.num_vars());
    r.objective = model.EvaluateObjective(r.x);
  }
  r.dual_objective = ref.dual_objective;
  return r;
}

}  // namespace sdp_test
}  // namespace quarch

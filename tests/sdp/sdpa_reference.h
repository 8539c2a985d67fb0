// Test/benchmark-only reference: solves a (linear-objective) SdpModel with
// SDPA 7 (Debian libsdpa-dev). Header-only so that quarch_sdp never depends
// on SDPA; only targets that include this header link SDPA (see the block at
// the end of tests/CMakeLists.txt).
//
// SDPA's primal is "minimize c'x s.t. X = sum_i F_i x_i - F_0 >= 0", i.e.
// ours with F_0 -> -F_0; equalities become two LP rows each.
// ReferenceResult / ReferenceOptions / ProcessCpuMs: tests/sdp/reference_result.h
// (shared with the DSDP reference). The timed span (solve_ms, solve_cpu_ms)
// is initializeUpperTriangle, initializeSolve and solve; input_ms the SDPA
// object, block structure and inputElement calls. `confident` is false when
// SDPA's phase is not one of pdOPT, pINF_dFEAS / dUNBD (infeasible),
// pFEAS_dINF / pUNBD (unbounded).
#pragma once

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include <sdpa_call.h>

#include "calib/sdp/sdp.h"
#include "calib/util/check.h"
#include "tests/sdp/reference_result.h"

namespace quarch {
namespace sdp_test {

inline ReferenceResult SolveWithSdpa(const SdpModel& model,
                                     const ReferenceOptions& options = ReferenceOptions()) {
  THROW_CHECK(!model.has_log_det()) << "pass LinearizeLogDet(model)";
  const int m = model.num_vars();
  THROW_CHECK_GE(m, 1);
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t_start = Clock::now();
  SDPA sdpa;
  sdpa.setDisplay(nullptr);
  sdpa.setResultFile(nullptr);
  sdpa.setParameterType(SDPA::PARAMETER_DEFAULT);
  sdpa.setParameterEpsilonStar(options.epsilon);
  sdpa.setParameterEpsilonDash(options.epsilon);
  sdpa.setParameterMaxIteration(options.max_iterations);
  sdpa.setNumThreads(1);
  // Blocks: one SDP block per LMI of size >= 2, one LP block with 1x1 LMIs,
  // inequalities and both sides of each equality.
  std::vector<int> sdp_lmis;
  int num_lp = 0;
  for (int k = 0; k < model.num_lmis(); ++k) {
    if (model.lmi(k).rows() >= 2) {
      sdp_lmis.push_back(k);
    } else {
      ++num_lp;
    }
  }
  num_lp += model.num_inequalities() + 2 * model.num_equalities();
  const int num_blocks = static_cast<int>(sdp_lmis.size()) + (num_lp > 0 ? 1 : 0);
  sdpa.inputConstraintNumber(m);
  sdpa.inputBlockNumber(num_blocks);
  for (size_t b = 0; b < sdp_lmis.size(); ++b) {
    sdpa.inputBlockSize(static_cast<int>(b) + 1, model.lmi(sdp_lmis[b]).rows());
    sdpa.inputBlockType(static_cast<int>(b) + 1, SDPA::SDP);
  }
  const int lp_block = static_cast<int>(sdp_lmis.size()) + 1;
  if (num_lp > 0) {
    sdpa.inputBlockSize(lp_block, num_lp);
    sdpa.inputBlockType(lp_block, SDPA::LP);
  }
  sdpa.initializeUpperTriangleSpace();
  const Eigen::VectorXd c = model.objective_coeffs();
  for (int i = 0; i < m; ++i) sdpa.inputCVec(i + 1, c(i));
  auto input_expr = [&](int block, int row, int col, const AffineExpr& e, double sign) {
    if (e.constant() != 0.0) sdpa.inputElement(0, block, row, col, -sign * e.constant());
    for (int i = 0; i < e.num_vars() && i < m; ++i) {
      if (e.coeff(i) != 0.0) sdpa.inputElement(i + 1, block, row, col, sign * e.coeff(i));
    }
  };
  for (size_t b = 0; b < sdp_lmis.size(); ++b) {
    const AffineMatrix& F = model.lmi(sdp_lmis[b]);
    for (int i = 0; i < F.rows(); ++i) {
      for (int j = i; j < F.rows(); ++j) input_expr(static_cast<int>(b) + 1, i + 1, j + 1, F(i, j), 1.0);
    }
  }
  int row = 0;
  for (int k = 0; k < model.num_lmis(); ++k) {
    if (model.lmi(k).rows() == 1) {
      ++row;
      input_expr(lp_block, row, row, model.lmi(k)(0, 0), 1.0);
    }
  }
  for (int l = 0; l < model.num_inequalities(); ++l) {
    ++row;
    input_expr(lp_block, row, row, model.inequality(l), 1.0);
  }
  for (int j = 0; j < model.num_equalities(); ++j) {
    ++row;
    input_expr(lp_block, row, row, model.equality(j), 1.0);
    ++row;
    input_expr(lp_block, row, row, model.equality(j), -1.0);
  }
  NullStreamBuf null_buf;
  std::streambuf* const cout_buf = options.quiet ? std::cout.rdbuf(&null_buf) : nullptr;
  const Clock::time_point t_input = Clock::now();
  const double cpu_input = ProcessCpuMs();
  sdpa.initializeUpperTriangle();
  sdpa.initializeSolve();
  sdpa.solve();
  const double cpu_solve = ProcessCpuMs();
  const Clock::time_point t_solve = Clock::now();
  if (cout_buf != nullptr) std::cout.rdbuf(cout_buf);

  ReferenceResult r;
  r.input_ms = 1e3 * std::chrono::duration<double>(t_input - t_start).count();
  r.solve_ms = 1e3 * std::chrono::duration<double>(t_solve - t_input).count();
  r.solve_cpu_ms = cpu_solve - cpu_input;
  char phase[64];
  sdpa.getPhaseString(phase);
  r.phase = phase;
  r.iterations = sdpa.getIteration();
  r.objective = sdpa.getPrimalObj();
  r.dual_objective = sdpa.getDualObj();
  r.x = Eigen::Map<const Eigen::VectorXd>(sdpa.getResultXVec(), m);
  // Map by the phase string: with the callable library of SDPA 7 the enum
  // returned by getPhaseValue() has primal and dual swapped relative to the
  // string (observed: an infeasible problem reports dUNBD, value pUNBD). The
  // string refers to the problem as input: "pUNBD" = min c'x unbounded.
  const std::string ph = r.phase.substr(0, r.phase.find(' '));
  r.confident = true;
  if (ph == "pdOPT") {
    r.status = SdpStatus::kSolved;
  } else if (ph == "pINF_dFEAS" || ph == "dUNBD") {
    r.status = SdpStatus::kPrimalInfeasible;
  } else if (ph == "pFEAS_dINF" || ph == "pUNBD") {
    r.status = SdpStatus::kDualInfeasible;
  } else {
    r.status = SdpStatus::kNumericalError;
    r.confident = false;
  }
  sdpa.terminate();
  return r;
}

}  // namespace sdp_test
}  // namespace quarch

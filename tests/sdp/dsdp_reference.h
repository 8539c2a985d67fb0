// Test/benchmark-only reference: solves a (linear-objective) SdpModel with
// DSDP 5.8 (Benson, Ye, Zhang; Debian libdsdp-dev), the second reference
// solver beside SDPA (sdpa_reference.h). DSDP runs in the calling thread
// (no worker threads; its dense linear algebra is LAPACK/BLAS, single-
// threaded with OPENBLAS_NUM_THREADS=1), so its wall and CPU times are not
// inflated by scheduling latency the way SDPA 7's are. Header-only so that
// quarch_sdp never depends on DSDP; only targets that include this header
// link DSDP (see the blocks at the end of tests/CMakeLists.txt).
//
// Forms. DSDP solves (D): maximize b'y s.t. C - sum_i y_i A_i >= 0 (SDP
// blocks and an LP cone c - A'y >= 0), with (P): minimize <C, X> s.t.
// <A_i, X> = b_i, X >= 0. Our problem (calib/sdp/sdp.h) is "minimize c'x
// s.t. F_k0 + sum_i x_i F_ki >= 0", so DSDP's (D) is OUR PRIMAL: y = x,
// b = -c, C = F_k0, A_i = -F_ki, and DSDP's (P) is our dual (X = Z). Hence
// the reversed naming below: DSDP's "(D) infeasible" is our
// kPrimalInfeasible and its "(D) unbounded" our kDualInfeasible.
//  - LMIs of size >= 2: one SDP block each, in DSDP's packed symmetric
//    format ('P', the default): entry (i, j), i >= j, at index i(i+1)/2 + j
//    (the lower triangle by rows = the upper triangle by columns, LAPACK's
//    'U' packed order), the value is the matrix entry (off-diagonals are not
//    doubled).
//  - 1x1 LMIs and linear inequalities: rows of the LP cone.
//  - Equalities E x + f = 0: eliminated before DSDP sees the problem,
//    x = x0 + N w with N an orthonormal null-space basis of E (SVD) and DSDP
//    solving for w (two opposite LP rows, as given to SDPA, leave DSDP's (D)
//    without interior and DSDP then reports a wrong "feasible" optimum; see
//    the code). Part of the (untimed) data entry; none of the benchmark
//    instances has equalities.
//  - Bounds on y: DSDP always bounds y (a box cone); its default box is
//    |y_i| <= 1e7, which is set explicitly here (kDsdpYBound). The
//    variables of the benchmark / test instances are below 1e3 in magnitude
//    at DSDP's answers (dsdp_reference_test prints the largest), so the box
//    does not bind; a "solved" answer with some |y_i| > kDsdpYBound / 10
//    (the box may be active) is reported as not confident. DSDP's
//    unboundedness verdict comes with y at the box (|y_i| = 1e7).
//  - Penalty parameter (1e8) and r0 (DSDP's heuristic) are DSDP's defaults,
//    as are its feasibility tolerances (r <= 1e-6 for (D), 1e-4 for (P)).
//
// Tolerance: DSDP stops when (pp - dd) / (1 + |pp|/2 + |dd|/2) <= gaptol and
// r <= 1e-6; SDPA when |p - d| / max(1, (|p| + |d|)/2) <= epsilonStar (and
// its relative feasibility <= epsilonDash). Both are relative gaps with an
// absolute floor of 1 (within a factor 2 of each other), so gaptol =
// ReferenceOptions::epsilon (1e-7 by default, also DSDP's own default for
// fewer than 100 variables) is the comparable setting. The iteration limit
// is ReferenceOptions::max_iterations; DsdpDefaultOptions() (the default
// argument) sets it to DSDP's own default, 500: DSDP's dual-scaling steps
// are cheaper and more numerous than an IPM's, and the 100 of SDPA / ours
// stops it early (observed: MAX_IT on about 40 of the ~50 LM steps of half
// the 64-view QUARCH*M stages, which then fail; with 500 all succeed).
//
// Timing (ReferenceResult): input_ms = DSDPCreate, the cones, the objective,
// the parameters and the data entry (our conversion into DSDP's arrays);
// solve_ms / solve_cpu_ms = DSDPSetup (DSDP's own data analysis and scaling,
// Schur matrix structure), DSDPSolve and DSDPComputeX (the X of (P), from
// which DSDP decides the solution type: its "(D) infeasible" verdict is made
// there; SDPA's solve() likewise returns both X and y). DSDPDestroy is not
// timed.
//
// Status (`phase` = "<termination reason>/<solution type>"):
//   CONVERGED and PDFEASIBLE            -> kSolved           (confident)
//   CONVERGED and INFEASIBLE ((D) inf.) -> kPrimalInfeasible (confident)
//   CONVERGED and UNBOUNDED  ((D) unb.) -> kDualInfeasible  (confident)
//   MAX_IT                              -> kIterationLimit  (not confident)
//   anything else (SMALL_STEPS, NUMERICAL_ERROR, INDEFINITE_SCHUR_MATRIX,
//   INFEASIBLE_START, PDUNKNOWN, box active) -> kNumericalError (not confident)
// The result's objective is c'x at DSDP's y (without the model's constant),
// dual_objective = -<C, X> (DSDP's (P) objective, our dual bound).
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <dsdp/dsdp5.h>

#include "calib/sdp/sdp.h"
#include "calib/util/check.h"
#include "tests/sdp/reference_result.h"

namespace quarch {
namespace sdp_test {

// DSDP's default bound on |y_i| (DSDPSetDefaultParameters), made explicit.
constexpr double kDsdpYBound = 1e7;
// DSDP's default iteration limit (DSDPSetDefaultParameters).
constexpr int kDsdpMaxIterations = 500;

// ReferenceOptions with DSDP's own defaults: gap tolerance 1e-7, 500
// iterations.
inline ReferenceOptions DsdpDefaultOptions() {
  ReferenceOptions o;
  o.epsilon = 1e-7;
  o.max_iterations = kDsdpMaxIterations;
  return o;
}

inline const char* DsdpReasonString(DSDPTerminationReason reason) {
  switch (reason) {
    case DSDP_CONVERGED: return "CONVERGED";
    case DSDP_INFEASIBLE_START: return "INFEASIBLE_START";
    case DSDP_SMALL_STEPS: return "SMALL_STEPS";
    case DSDP_INDEFINITE_SCHUR_MATRIX: return "INDEFINITE_SCHUR_MATRIX";
    case DSDP_MAX_IT: return "MAX_IT";
    case DSDP_NUMERICAL_ERROR: return "NUMERICAL_ERROR";
    case DSDP_UPPERBOUND: return "UPPERBOUND";
    case DSDP_USER_TERMINATION: return "USER_TERMINATION";
    case CONTINUE_ITERATING: return "CONTINUE_ITERATING";
  }
  return "UNKNOWN_REASON";
}

inline const char* DsdpSolutionTypeString(DSDPSolutionType type) {
  switch (type) {
    case DSDP_PDUNKNOWN: return "PDUNKNOWN";
    case DSDP_PDFEASIBLE: return "PDFEASIBLE";
    case DSDP_UNBOUNDED: return "UNBOUNDED";
    case DSDP_INFEASIBLE: return "INFEASIBLE";
  }
  return "UNKNOWN_TYPE";
}

inline ReferenceResult SolveWithDsdp(const SdpModel& model,
                                     const ReferenceOptions& options = DsdpDefaultOptions()) {
  THROW_CHECK(!model.has_log_det()) << "pass LinearizeLogDet(model)";
  THROW_CHECK_GE(model.num_vars(), 1);
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t_start = Clock::now();

  // Equalities E x + f = 0 are eliminated: x = x0 + N w, N an orthonormal
  // basis of null(E) (SVD), x0 the least-norm solution; DSDP solves for w.
  // (Two opposite LP rows per equality, as given to SDPA, leave DSDP's (D)
  // without interior and it then "converges" to a wrong point: observed on
  // min x0 + x1 s.t. x0 - x1 = 1, x1 >= 0, answer 182 instead of 1.)
  const int num_model_vars = model.num_vars();
  const bool eliminate = model.num_equalities() > 0;
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(num_model_vars);
  Eigen::MatrixXd N;
  if (eliminate) {
    const int p = model.num_equalities();
    Eigen::MatrixXd E(p, num_model_vars);
    Eigen::VectorXd f(p);
    for (int j = 0; j < p; ++j) {
      f(j) = model.equality(j).constant();
      for (int i = 0; i < num_model_vars; ++i) E(j, i) = model.equality(j).coeff(i);
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
    svd.setThreshold(1e-12);
    const int rank = static_cast<int>(svd.rank());
    x0 = -svd.solve(f);
    N = svd.matrixV().rightCols(num_model_vars - rank);
    const double residual = (E * x0 + f).norm();
    if (N.cols() == 0 || residual > 1e-9 * std::max({1.0, f.norm(), E.norm()})) {
      ReferenceResult r;
      r.phase = N.cols() == 0 ? "not run (the equalities fix every variable)"
                              : "not run (inconsistent equalities)";
      r.x = x0;
      r.objective = model.objective_coeffs().dot(x0);
      return r;
    }
  }
  const int m = eliminate ? static_cast<int>(N.cols()) : num_model_vars;
  // An expression of x as constant + a'w (a of size m).
  Eigen::VectorXd expr_x(num_model_vars);
  auto in_w = [&](const AffineExpr& e, double* constant, Eigen::VectorXd* a) {
    a->resize(m);
    if (!eliminate) {
      *constant = e.constant();
      for (int i = 0; i < m; ++i) (*a)(i) = e.coeff(i);
      return;
    }
    for (int i = 0; i < num_model_vars; ++i) expr_x(i) = e.coeff(i);
    *constant = e.constant() + expr_x.dot(x0);
    a->noalias() = N.transpose() * expr_x;
  };

  // Our data in DSDP's arrays. DSDP keeps pointers to them (it does not copy
  // the data), so they live until DSDPDestroy.
  std::vector<int> sdp_lmis;
  for (int k = 0; k < model.num_lmis(); ++k) {
    if (model.lmi(k).rows() >= 2) sdp_lmis.push_back(k);
  }
  const int num_blocks = static_cast<int>(sdp_lmis.size());
  // SDP blocks: per block, per DSDP variable (0 = C, i + 1 = A_i), the
  // packed indices and values.
  std::vector<std::vector<std::vector<int>>> sdp_index(num_blocks,
                                                       std::vector<std::vector<int>>(m + 1));
  std::vector<std::vector<std::vector<double>>> sdp_value(
      num_blocks, std::vector<std::vector<double>>(m + 1));
  double constant = 0.0;
  Eigen::VectorXd a;
  for (int b = 0; b < num_blocks; ++b) {
    const AffineMatrix& F = model.lmi(sdp_lmis[b]);
    for (int i = 0; i < F.rows(); ++i) {
      for (int j = 0; j <= i; ++j) {
        in_w(F(i, j), &constant, &a);
        const int index = i * (i + 1) / 2 + j;
        if (constant != 0.0) {
          sdp_index[b][0].push_back(index);
          sdp_value[b][0].push_back(constant);  // C = F_0
        }
        for (int v = 0; v < m; ++v) {
          if (a(v) != 0.0) {
            sdp_index[b][v + 1].push_back(index);
            sdp_value[b][v + 1].push_back(-a(v));  // A_i = -F_i
          }
        }
      }
    }
  }
  // LP cone (1x1 LMIs and inequalities), column-compressed by DSDP variable:
  // column 0 = c (the constants), column i + 1 = the rows' coefficients a_i
  // of y_i in c - sum_i y_i a_i >= 0, i.e. minus ours.
  std::vector<const AffineExpr*> lp_exprs;
  for (int k = 0; k < model.num_lmis(); ++k) {
    if (model.lmi(k).rows() == 1) lp_exprs.push_back(&model.lmi(k)(0, 0));
  }
  for (int l = 0; l < model.num_inequalities(); ++l) lp_exprs.push_back(&model.inequality(l));
  const int num_lp = static_cast<int>(lp_exprs.size());
  Eigen::MatrixXd lp_data(num_lp, m + 1);  // column 0 constants, then ours
  for (int r = 0; r < num_lp; ++r) {
    in_w(*lp_exprs[r], &constant, &a);
    lp_data(r, 0) = constant;
    lp_data.row(r).tail(m) = a.transpose();
  }
  std::vector<int> lp_begin(m + 2, 0), lp_row;
  std::vector<double> lp_value;
  for (int col = 0; col <= m; ++col) {
    lp_begin[col] = static_cast<int>(lp_row.size());
    for (int r = 0; r < num_lp; ++r) {
      const double v = col == 0 ? lp_data(r, 0) : -lp_data(r, col);
      if (v != 0.0) {
        lp_row.push_back(r);
        lp_value.push_back(v);
      }
    }
  }
  lp_begin[m + 1] = static_cast<int>(lp_row.size());

  DSDP dsdp = nullptr;
  THROW_CHECK_EQ(DSDPCreate(m, &dsdp), 0);
  const Eigen::VectorXd c = model.objective_coeffs();
  const Eigen::VectorXd c_w = eliminate ? Eigen::VectorXd(N.transpose() * c) : c;
  for (int i = 0; i < m; ++i) THROW_CHECK_EQ(DSDPSetDualObjective(dsdp, i + 1, -c_w(i)), 0);
  if (num_blocks > 0) {
    SDPCone sdpcone = nullptr;
    THROW_CHECK_EQ(DSDPCreateSDPCone(dsdp, num_blocks, &sdpcone), 0);
    for (int b = 0; b < num_blocks; ++b) {
      const int n = model.lmi(sdp_lmis[b]).rows();
      THROW_CHECK_EQ(SDPConeSetBlockSize(sdpcone, b, n), 0);
      int nnz_mats = 0;
      for (int v = 0; v <= m; ++v) nnz_mats += !sdp_index[b][v].empty();
      THROW_CHECK_EQ(SDPConeSetSparsity(sdpcone, b, nnz_mats), 0);
      for (int v = 0; v <= m; ++v) {
        if (sdp_index[b][v].empty()) continue;
        THROW_CHECK_EQ(SDPConeSetASparseVecMat(sdpcone, b, v, n, 1.0, 0, sdp_index[b][v].data(),
                                               sdp_value[b][v].data(),
                                               static_cast<int>(sdp_index[b][v].size())),
                       0);
      }
    }
  }
  if (num_lp > 0) {
    LPCone lpcone = nullptr;
    THROW_CHECK_EQ(DSDPCreateLPCone(dsdp, &lpcone), 0);
    THROW_CHECK_EQ(LPConeSetData(lpcone, num_lp, lp_begin.data(), lp_row.data(), lp_value.data()), 0);
  }
  THROW_CHECK_EQ(DSDPSetYBounds(dsdp, -kDsdpYBound, kDsdpYBound), 0);
  THROW_CHECK_EQ(DSDPSetGapTolerance(dsdp, options.epsilon), 0);
  THROW_CHECK_EQ(DSDPSetMaxIts(dsdp, options.max_iterations), 0);
  // No monitor is set, so DSDP prints nothing (DSDPSetStandardMonitor would
  // print a line per iteration); ReferenceOptions::quiet has nothing to do.

  const Clock::time_point t_input = Clock::now();
  const double cpu_input = ProcessCpuMs();
  int info = DSDPSetup(dsdp);
  if (info == 0) info = DSDPSolve(dsdp);
  if (info == 0) info = DSDPComputeX(dsdp);
  const double cpu_solve = ProcessCpuMs();
  const Clock::time_point t_solve = Clock::now();

  ReferenceResult r;
  r.input_ms = 1e3 * std::chrono::duration<double>(t_input - t_start).count();
  r.solve_ms = 1e3 * std::chrono::duration<double>(t_solve - t_input).count();
  r.solve_cpu_ms = cpu_solve - cpu_input;
  r.confident = false;
  r.status = SdpStatus::kNumericalError;
  if (info != 0) {
    r.phase = StrCat("DSDP error ", info);
    DSDPDestroy(dsdp);
    return r;
  }
  DSDPTerminationReason reason = CONTINUE_ITERATING;
  DSDPSolutionType type = DSDP_PDUNKNOWN;
  DSDPStopReason(dsdp, &reason);
  DSDPGetSolutionType(dsdp, &type);
  DSDPGetIts(dsdp, &r.iterations);
  Eigen::VectorXd y(m);
  DSDPGetY(dsdp, y.data(), m);
  r.x = eliminate ? Eigen::VectorXd(x0 + N * y) : y;
  double pobj = 0.0;
  DSDPGetPObjective(dsdp, &pobj);
  r.objective = c.dot(r.x);
  r.dual_objective = -pobj + (eliminate ? c.dot(x0) : 0.0);
  r.phase = StrCat(DsdpReasonString(reason), "/", DsdpSolutionTypeString(type));
  const double y_max = y.cwiseAbs().maxCoeff();
  if (reason == DSDP_CONVERGED) {
    if (type == DSDP_PDFEASIBLE) {
      if (y_max <= 0.1 * kDsdpYBound) {
        r.status = SdpStatus::kSolved;
        r.confident = true;
      } else {
        r.phase += "/y_bound";
      }
    } else if (type == DSDP_INFEASIBLE) {
      r.status = SdpStatus::kPrimalInfeasible;
      r.confident = true;
    } else if (type == DSDP_UNBOUNDED) {
      r.status = SdpStatus::kDualInfeasible;
      r.confident = true;
    }
  } else if (reason == DSDP_MAX_IT) {
    r.status = SdpStatus::kIterationLimit;
  }
  DSDPDestroy(dsdp);
  return r;
}

}  // namespace sdp_test
}  // namespace quarch

// The bundled SDP solver of quarch: small dense LMI problems in Eigen.
//
// Problem (in the variables x of the calling code, "the primal" below):
//
//   minimize    c'x
//   subject to  F_k(x) = F_k0 + sum_i x_i F_ki  >= 0   (LMIs, symmetric blocks)
//               a_l'x + b_l >= 0                       (linear inequalities)
//               e_j'x + f_j  = 0                       (linear equalities)
//
// or, instead of a linear objective, maximize log det G(x) for one affine
// symmetric matrix G(x) (QUARCH (19)). Its Lagrange dual is
//
//   maximize    -sum_k tr(F_k0 Z_k) - b'w - f'y
//   subject to  sum_k tr(F_ki Z_k) + (A'w)_i + (E'y)_i = c_i,  Z_k >= 0, w >= 0.
//
// Method: a primal-dual interior-point method on the homogeneous self-dual
// embedding of this pair (CVXOPT "conelp" style), Nesterov-Todd scaling,
// Mehrotra predictor-corrector; equalities are eliminated exactly by a null-
// space parametrisation x = x0 + N w; blocks and variables are equilibrated
// internally (Ruiz scaling) and the scaling is undone in the result. The Schur
// complement matrix is num_vars x num_vars, assembled block by block, so the
// cost per iteration is linear in the number of blocks; 1x1 blocks (linear
// inequalities) are handled as a vector (LP) part.
//
// Log-det objective (what is done exactly): maximize log det G(x), G n x n,
// is replaced by the exactly equivalent linear SDP "maximize t subject to
// t <= (det G(x))^(1/n), G(x) >= 0". Since log det G = n log((det G)^(1/n))
// and log is increasing, both have the same argmax x. For n = 1 we maximize
// G(x) directly; for n = 2, G = [a b; b c], t <= sqrt(det G), i.e.
// c >= 0, a c >= b^2 + t^2, by two 2x2 LMIs with an auxiliary u,
//   [a t; t u] >= 0,  [a b; b c - u] >= 0
// (the same set as the 3x3 LMI [a b t; b c 0; t 0 c] >= 0; 2x2 blocks are
// batched); for n >= 3 the standard det-root construction of
// Ben-Tal & Nemirovski: [G D; D' Diag(D)] >= 0 with D lower triangular, and
// t <= geometric mean of diag(D) by a tree of 2x2 LMIs. The auxiliary
// variables and LMIs are internal: x, duals and residuals in the result refer
// to the caller's model only; `objective` is then log det G(x*).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace quarch {

// An affine scalar expression constant + sum_i coeffs(i) x_i. `coeffs` may be
// shorter than the number of variables (missing coefficients are zero).
class AffineExpr {
 public:
  AffineExpr() = default;
  AffineExpr(double constant);  // NOLINT: implicit on purpose (2.0 * x + 1.0)
  AffineExpr(double constant, Eigen::VectorXd coeffs);

  // The variable x_i.
  static AffineExpr Var(int i);
  // a'x(first .. first + a.size() - 1) + constant, e.g. Pi'C for the plane
  // variables x(0..3): AffineExpr::Dot(C, 0).
  static AffineExpr Dot(const Eigen::VectorXd& a, int first = 0, double constant = 0.0);

  double constant() const { return constant_; }
  const Eigen::VectorXd& coeffs() const { return coeffs_; }
  double coeff(int i) const { return i < coeffs_.size() ? coeffs_(i) : 0.0; }
  // Largest variable index with a stored coefficient, plus one.
  int num_vars() const { return static_cast<int>(coeffs_.size()); }
  double Evaluate(const Eigen::VectorXd& x) const;

  AffineExpr& operator+=(const AffineExpr& other);
  AffineExpr& operator-=(const AffineExpr& other);
  AffineExpr& operator*=(double s);

  // Sets the expression to constant + coeffs'x(0 .. coeffs.size() - 1) in
  // place: no allocation when coeffs has the size of the stored coefficients
  // (a model's data updated between solves, e.g. the LM step SDPs (22)).
  template <typename Derived>
  void Assign(double constant, const Eigen::MatrixBase<Derived>& coeffs) {
    constant_ = constant;
    coeffs_ = coeffs;
  }

 private:
  double constant_ = 0.0;
  Eigen::VectorXd coeffs_;
};

AffineExpr operator+(AffineExpr a, const AffineExpr& b);
AffineExpr operator-(AffineExpr a, const AffineExpr& b);
AffineExpr operator-(AffineExpr a);
AffineExpr operator*(double s, AffineExpr a);
AffineExpr operator*(AffineExpr a, double s);

// A symmetric n x n matrix of affine expressions. Setting (i, j) also sets
// (j, i).
class AffineMatrix {
 public:
  AffineMatrix() = default;
  explicit AffineMatrix(int n);  // all zero
  // F0 + sum_i x_i F[i], F0 and every F[i] symmetric n x n.
  static AffineMatrix FromCoefficients(const Eigen::MatrixXd& F0,
                                       const std::vector<Eigen::MatrixXd>& F);
  // A constant matrix (symmetric).
  static AffineMatrix Constant(const Eigen::MatrixXd& M);

  int rows() const { return n_; }
  const AffineExpr& operator()(int i, int j) const;
  void Set(int i, int j, AffineExpr e);
  // Entry (i, j) (and (j, i)) set in place (AffineExpr::Assign).
  template <typename Derived>
  void Assign(int i, int j, double constant, const Eigen::MatrixBase<Derived>& coeffs) {
    Entry(i, j).Assign(constant, coeffs);
  }

  // Largest variable index used, plus one.
  int num_vars() const;
  Eigen::MatrixXd Evaluate(const Eigen::VectorXd& x) const;
  // Coefficient matrix of x_i (i = -1: the constant term F0).
  Eigen::MatrixXd Coefficient(int i) const;

  AffineMatrix& operator+=(const AffineMatrix& other);
  AffineMatrix& operator-=(const AffineMatrix& other);
  AffineMatrix& operator*=(double s);

 private:
  int n_ = 0;
  // The upper triangle, row by row ((i, j), i <= j, at Index(i, j)): the
  // matrix is symmetric, so (j, i) is the same entry.
  size_t Index(int i, int j) const;
  AffineExpr& Entry(int i, int j);  // checked
  std::vector<AffineExpr> entries_;
};

AffineMatrix operator+(AffineMatrix a, const AffineMatrix& b);
AffineMatrix operator-(AffineMatrix a, const AffineMatrix& b);
AffineMatrix operator*(double s, AffineMatrix a);

// The optimisation problem. Variables are x_0 .. x_{num_vars-1}; more can be
// added (AddVariable, AddSymmetricMatrixVariable), e.g. the Z of (19).
class SdpModel {
 public:
  explicit SdpModel(int num_vars = 0);

  int num_vars() const { return num_vars_; }
  // Adds a free variable and returns its index.
  int AddVariable();
  // Adds n(n+1)/2 free variables and returns the symmetric matrix of them.
  AffineMatrix AddSymmetricMatrixVariable(int n);

  // F(x) >= 0 (positive semidefinite). Returns the index of the LMI (dual
  // Z_k in SdpResult::lmi_duals[k]). A 1x1 LMI is allowed (it is then solved
  // as a linear inequality internally but keeps its LMI index).
  int AddLmi(const AffineMatrix& F);
  int AddLmi(AffineMatrix&& F);  // takes F over
  // Raw form F0 + sum_i x_i F[i] >= 0.
  int AddLmi(const Eigen::MatrixXd& F0, const std::vector<Eigen::MatrixXd>& F);
  // Sets entry (i, j) (and (j, i)) of LMI k to constant + coeffs'x in place:
  // for a model solved repeatedly with new data and the same structure (no
  // allocation when the entry had coefficients of this size).
  template <typename Derived>
  void AssignLmiEntry(int k, int i, int j, double constant,
                      const Eigen::MatrixBase<Derived>& coeffs) {
    LmiToAssign(k).Assign(i, j, constant, coeffs);
    Touch(static_cast<int>(coeffs.size()));
  }
  // e(x) >= 0. Returns the index in SdpResult::inequality_duals.
  int AddLinearInequality(const AffineExpr& e);
  // a'x + b >= 0.
  int AddLinearInequality(const Eigen::VectorXd& a, double b);
  // lower <= x_i <= upper as two linear inequalities (infinite bounds are
  // skipped).
  void AddBounds(int i, double lower, double upper);
  // e(x) == 0. Returns the index in SdpResult::equality_duals.
  int AddEquality(const AffineExpr& e);
  // a'x + b == 0.
  int AddEquality(const Eigen::VectorXd& a, double b);

  // minimize c'x (+ constant). Clears a log-det objective.
  void SetObjective(const Eigen::VectorXd& c, double constant = 0.0);
  void SetObjective(const AffineExpr& objective);
  // maximize log det G(x) (QUARCH (19)); G must be n x n, n >= 1. Replaces a
  // linear objective (the two cannot be combined: the reformulation described
  // at the top of this file is exact only for log det alone).
  void MaximizeLogDet(const AffineMatrix& G);

  // Accessors.
  int num_lmis() const { return static_cast<int>(lmis_.size()); }
  int num_inequalities() const { return static_cast<int>(inequalities_.size()); }
  int num_equalities() const { return static_cast<int>(equalities_.size()); }
  const AffineMatrix& lmi(int k) const { return lmis_[k]; }
  const AffineExpr& inequality(int l) const { return inequalities_[l]; }
  const AffineExpr& equality(int j) const { return equalities_[j]; }
  // The linear objective c (size num_vars) and its constant.
  Eigen::VectorXd objective_coeffs() const;
  double objective_constant() const { return objective_.constant(); }
  bool has_log_det() const { return has_log_det_; }
  const AffineMatrix& log_det_matrix() const { return log_det_; }

  // Evaluations at x, for checking a solution.
  Eigen::MatrixXd EvaluateLmi(int k, const Eigen::VectorXd& x) const;
  double EvaluateInequality(int l, const Eigen::VectorXd& x) const;
  double EvaluateEquality(int j, const Eigen::VectorXd& x) const;
  // c'x + constant, or log det G(x) (-inf if G(x) is not positive definite).
  double EvaluateObjective(const Eigen::VectorXd& x) const;

 private:
  void Touch(int vars_used);
  AffineMatrix& LmiToAssign(int k);  // LMI k, checked

  int num_vars_ = 0;
  std::vector<AffineMatrix> lmis_;
  std::vector<AffineExpr> inequalities_;
  std::vector<AffineExpr> equalities_;
  AffineExpr objective_;
  bool has_log_det_ = false;
  AffineMatrix log_det_;
};

struct SdpOptions {
  // Maximum number of interior-point iterations.
  int max_iterations = 100;
  // Converged when the relative primal and dual residuals are below
  // feasibility_tolerance and the duality gap s'z is below
  // absolute_gap_tolerance or below relative_gap_tolerance * |objective|
  // (all measured on the internally scaled problem).
  double feasibility_tolerance = 1e-8;
  double relative_gap_tolerance = 1e-8;
  double absolute_gap_tolerance = 1e-16;
  // An infeasibility (unboundedness) certificate is accepted when its
  // normalised residual is below this.
  double infeasibility_tolerance = 1e-8;
  // When the method stalls (numerical trouble or iteration limit) at an
  // iterate (the best one seen) whose relative residuals and relative gap
  // are below this (scaled problem), the status is kSolvedInaccurate instead.
  // Otherwise, if the best infeasibility (unboundedness) certificate seen
  // while the embedding pointed to infeasibility (kappa > tau) has a
  // normalised residual below this, the status is kPrimalInfeasible
  // (kDualInfeasible) with that certificate and a message saying "to reduced
  // accuracy"; five iterations in a row that improve neither such a
  // certificate nor the best optimality measure by 10 % count as a stall.
  double reduced_tolerance = 1e-6;
  // Fraction of the step to the boundary of the cone taken when the step is
  // not blocked (max step >= 1); a blocked step goes down to 0.9 of the way
  // (0.9 + (step_fraction - 0.9) min(1, max step), after SDPT3).
  double step_fraction = 0.99;
  // Equilibrate blocks and variables (Ruiz scaling) before solving.
  bool scale = true;
  // Ruiz passes. One pass (each block row and variable column scaled by the
  // square root of its largest entry once) is the default: on 300 seeded
  // instances per class, 10 passes gave the same statuses and objectives
  // (within 3e-8) with 1.2x the time, and on the raw LM step (22) 123 of 300
  // solves ended kSolvedInaccurate (1 pass: 36; 0 passes: 10, but QUARCH
  // (19) loses accuracy and the random classes need more iterations).
  int scaling_passes = 1;
  // Solve the 2x2 blocks (the QUARCH LMIs (11) / (15), the geometric-mean
  // tree of the log-det reformulation) as one batch: their state stored
  // side by side as svec 3-vectors (a, sqrt2 b, c), the scaled constraint
  // rows of all of them one dense matrix, so that the Schur complement's
  // share, the residuals and the Newton system's right-hand sides are a few
  // matrix products over the batch instead of a loop of small per-block
  // kernels. The same method (the same NT scaling and iterates up to
  // rounding); false runs each 2x2 block through the generic block code
  // (tests compare the two), as do problems with more than 40 variables
  // (the batch's rows are dense over all variables).
  bool batch_2x2_blocks = true;
  // Rank tolerance for eliminating the equalities (relative to ||E||).
  double equality_rank_tolerance = 1e-12;
  // Print one line per iteration to stdout.
  bool verbose = false;

  bool Check() const;
};

enum class SdpStatus {
  kSolved,             // optimal within tolerances: x, duals, gap valid
  kPrimalInfeasible,   // no x satisfies the constraints; certificate in
                       // lmi_duals / inequality_duals / equality_duals
  kDualInfeasible,     // unbounded below (if feasible); certificate: direction
  kIterationLimit,     // max_iterations reached; x is the last iterate
  kNumericalError,     // stalled / factorisation failed; x is the last iterate
  kSolvedInaccurate,   // stalled, but the last iterate meets reduced_tolerance
                       // (x, duals usable with care; see the residuals)
};

const char* SdpStatusToString(SdpStatus status);

struct SdpResult {
  SdpStatus status = SdpStatus::kNumericalError;
  std::string message;
  int iterations = 0;

  // The solution (size model.num_vars()). For kSolved: the optimum.
  Eigen::VectorXd x;
  // c'x + constant (or log det G(x) for a log-det model), and the dual
  // objective -sum tr(F_k0 Z_k) - b'w - f'y + constant (for a log-det model:
  // the dual bound of the internal det-root problem, mapped by n log(.)).
  double objective = 0.0;
  double dual_objective = 0.0;

  // Dual variables (multipliers) of the caller's constraints, in the order
  // they were added: Z_k >= 0 per LMI (1x1 LMIs too), w_l >= 0 per linear
  // inequality, y_j per equality, with the Lagrangian
  //   L = c'x - sum tr(F_k(x) Z_k) - sum w_l (a_l'x + b_l) - sum y_j (e_j'x + f_j).
  // kSolved: optimal multipliers, c_i = sum_k tr(F_ki Z_k) + (A'w)_i + (E'y)_i.
  // kPrimalInfeasible: a Farkas certificate, normalised so that
  //   sum_k tr(F_ki Z_k) + (A'w)_i + (E'y)_i = 0 for every i and
  //   sum_k tr(F_k0 Z_k) + b'w + f'y = -1,
  // which no x can satisfy since it would give 0 <= sum tr(F_k(x) Z_k) +
  // w'(Ax + b) + y'(Ex + f) = -1.
  std::vector<Eigen::MatrixXd> lmi_duals;
  Eigen::VectorXd inequality_duals;
  Eigen::VectorXd equality_duals;
  // kDualInfeasible: a direction d with sum_i d_i F_ki >= 0 for every k,
  // A d >= 0, E d = 0 and c'd = -1 (an improving ray; the problem is
  // unbounded below if it is feasible).
  Eigen::VectorXd direction;

  // Measured on the caller's (unscaled) problem at x and the duals, for
  // kSolved: primal residual = max violation max(0, -lambda_min(F_k(x)),
  // -(a'x + b)), |e'x + f|; dual residual = ||c - sum tr(F_i Z) - A'w - E'y||_inf;
  // gap = sum tr(F_k(x) Z_k) + w'(Ax + b) (complementarity, >= 0).
  double primal_residual = 0.0;
  double dual_residual = 0.0;
  double gap = 0.0;

  // A usable solution: kSolved or kSolvedInaccurate (check `status` for the
  // accuracy; kSolvedInaccurate was added after the first API commit, so ok()
  // accepts it to keep callers written against kSolved working).
  bool ok() const { return status == SdpStatus::kSolved || status == SdpStatus::kSolvedInaccurate; }
  bool usable() const { return ok(); }
};

// Solves the model. Throws CheckError on invalid options.
SdpResult SolveSdp(const SdpModel& model, const SdpOptions& options = SdpOptions());

// The exactly equivalent linear SDP solved for a log-det model (see the top
// of this file): the model's variables first, then the auxiliary ones (t is
// the last variable, the objective is "minimize -t"; for n = 1 "minimize
// -G(x)"); the model's constraints first, in order, then the auxiliary LMIs /
// inequalities. A linear model is returned unchanged.
SdpModel LinearizeLogDet(const SdpModel& model);

// ---------------------------------------------------------------------------
// Strict feasibility: is there x with F_k(x) > 0, a_l'x + b_l > 0 (and the
// equalities)? Solved as
//   maximize t  s.t.  F_k(x) / s_k >= t I,  (a_l'x + b_l) / s_l >= t,  t <= 1,
// with s_k the largest absolute coefficient of the block (so the margin t is
// invariant to a positive scaling of each constraint). The model's objective
// is ignored.
struct FeasibilityOptions {
  SdpOptions sdp;
  // kStrictlyFeasible when the witness x has (recomputed, by eigenvalues)
  // normalised margin min_k lambda_min(F_k(x)) / s_k > margin_tolerance;
  // kNotStrictlyFeasible when the margin problem is solved to optimality with
  // t* <= margin_tolerance (its duals are then the certificate); otherwise
  // kUndetermined. A homogeneous model (no constant terms, no equalities)
  // whose margin problem is undetermined is asked again on the slice
  // sum_k tr F_k(x) / s_k + sum_l (a_l'x + b_l) / s_l = 1 (the margin problem
  // is degenerate at x = 0 when no x is strictly feasible; see
  // IsStrictlyFeasible).
  double margin_tolerance = 1e-7;
  // Normalise each constraint by its largest absolute coefficient.
  bool normalize = true;
  // If > 0, also |x_i| <= box for every variable (a bounded search).
  double box = 0.0;

  bool Check() const;
};

enum class FeasibilityStatus {
  kStrictlyFeasible,     // witness x with F_k(x) > 0 (margin > 0)
  kNotStrictlyFeasible,  // sup margin <= margin_tolerance. Certificate (the
                         // margin problem's optimal duals): Z_k >= 0, w >= 0,
                         // sum tr Z_k + sum w_l + w_cap = 1,
                         // sum_k tr(F_ki Z_k)/s_k + (A'w)_i/s + (E'y)_i = 0,
                         // sum_k tr(F_k0 Z_k)/s_k + ... = t* (<= tolerance)
  kUndetermined,         // margin ~ 0 within tolerances or solver failure
};

const char* FeasibilityStatusToString(FeasibilityStatus status);

struct FeasibilityResult {
  FeasibilityStatus status = FeasibilityStatus::kUndetermined;
  std::string message;
  // Optimal margin t* (capped at 1): > 0 strictly feasible, < 0 infeasible
  // even non-strictly.
  double margin = 0.0;
  // The witness (the maximiser x of the margin problem).
  Eigen::VectorXd x;
  // The margin problem's result (its lmi_duals / inequality_duals are the
  // certificate for kNotStrictlyFeasible, for the normalised constraints).
  SdpResult sdp;
};

FeasibilityResult IsStrictlyFeasible(const SdpModel& model,
                                     const FeasibilityOptions& options = FeasibilityOptions());

// The margin problem solved by IsStrictlyFeasible: variables x then t (last),
// the model's LMIs / inequalities in order (as F_k / s_k - t I), its
// equalities, then t <= 1 and the box rows; objective minimize -t.
SdpModel MarginModel(const SdpModel& model, const FeasibilityOptions& options = FeasibilityOptions());

// ---------------------------------------------------------------------------
// Generalized-eigenvalue problem (DAQ paper (5), (7), (10)):
//   maximize lambda  s.t.  A(x) - lambda B(x) >= 0,  B(x) >= 0,  model constraints,
// i.e. maximise the smallest generalized eigenvalue of (A(x), B(x)) over the
// feasible set of `model` (objective ignored). Quasi-convex; solved by
// bisection on lambda, each step a margin problem
//   maximize t  s.t.  A(x) - lambda B(x) >= t I / s, model constraints, t <= 1,
// lambda feasible iff t* >= -margin_tolerance; the lower end is the
// generalized eigenvalue the witness attains when B(x) > 0 (recomputed, so
// that x attains lambda exactly, not only within the margin tolerance).
// Cross-checked against DSDP on 500 instances (dsdp_reference_test).
struct GevOptions {
  SdpOptions sdp;
  // Initial bracket [lambda_lower, lambda_upper]; the upper end is doubled
  // (away from zero) until infeasible, the lower end halved until feasible.
  double lambda_lower = 0.0;
  double lambda_upper = 1.0;
  // Stop when lambda_upper - lambda_lower <= tolerance * max(1, |lambda|).
  double tolerance = 1e-7;
  int max_bisections = 100;
  int max_bracket_expansions = 60;
  // Feasibility at a given lambda: margin >= -margin_tolerance.
  double margin_tolerance = 1e-9;
  // lambda_upper is already known infeasible (e.g. proven so on a superset
  // of the model's feasible set, as a parent box's bound in a
  // branch-and-prune search): it is not probed and not expanded.
  bool upper_known_infeasible = false;  // default false
  // Optional: a point of the model's feasible set (checked) with B(x) > 0;
  // its generalized eigenvalue, when in [lambda_lower, lambda_upper), is the
  // lower end, so that no margin problem is solved at lambda_lower.
  Eigen::VectorXd start;

  bool Check() const;
};

enum class GevStatus {
  kSolved,         // lambda within tolerance, x attains >= lambda_lower
  kInfeasible,     // the model constraints with B >= 0 are infeasible at any
                   // lambda in the explored bracket
  kUnbounded,      // lambda_upper could not be bracketed
  kNumericalError,
};

const char* GevStatusToString(GevStatus status);

struct GevResult {
  GevStatus status = GevStatus::kNumericalError;
  std::string message;
  // Largest lambda proven feasible (attained by x: lambda_min(A(x), B(x)) >=
  // lambda when B(x) > 0) and smallest found infeasible (up to the margin
  // tolerance).
  double lambda = 0.0;
  double lambda_upper = 0.0;
  Eigen::VectorXd x;
  int bisections = 0;
  int sdp_iterations = 0;
};

GevResult MaximizeMinGeneralizedEigenvalue(const SdpModel& model, const AffineMatrix& A,
                                           const AffineMatrix& B,
                                           const GevOptions& options = GevOptions());

}  // namespace quarch

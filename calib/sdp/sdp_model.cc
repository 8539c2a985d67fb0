// The modelling layer of the SDP solver: affine expressions, affine matrices,
// SdpModel.
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Cholesky>

#include "calib/sdp/sdp.h"
#include "calib/util/check.h"

namespace quarch {

// ----------------------------------------------------------------- AffineExpr

AffineExpr::AffineExpr(double constant) : constant_(constant) {}

AffineExpr::AffineExpr(double constant, Eigen::VectorXd coeffs)
    : constant_(constant), coeffs_(std::move(coeffs)) {}

AffineExpr AffineExpr::Var(int i) {
  THROW_CHECK_GE(i, 0);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(i + 1);
  c(i) = 1.0;
  return AffineExpr(0.0, std::move(c));
}

AffineExpr AffineExpr::Dot(const Eigen::VectorXd& a, int first, double constant) {
  THROW_CHECK_GE(first, 0);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(first + a.size());
  c.tail(a.size()) = a;
  return AffineExpr(constant, std::move(c));
}

double AffineExpr::Evaluate(const Eigen::VectorXd& x) const {
  THROW_CHECK_LE(coeffs_.size(), x.size());
  return constant_ + coeffs_.dot(x.head(coeffs_.size()));
}

namespace {
// Extends *v with zeros to at least n entries.
void GrowWithZeros(Eigen::VectorXd* v, Eigen::Index n) {
  if (n <= v->size()) return;
  const Eigen::Index old = v->size();
  v->conservativeResize(n);
  v->tail(n - old).setZero();
}
}  // namespace

AffineExpr& AffineExpr::operator+=(const AffineExpr& other) {
  constant_ += other.constant_;
  GrowWithZeros(&coeffs_, other.coeffs_.size());
  coeffs_.head(other.coeffs_.size()) += other.coeffs_;
  return *this;
}

AffineExpr& AffineExpr::operator-=(const AffineExpr& other) {
  // As += of -other (x - y = x + (-y) exactly), without the negated copy.
  constant_ -= other.constant_;
  GrowWithZeros(&coeffs_, other.coeffs_.size());
  coeffs_.head(other.coeffs_.size()) -= other.coeffs_;
  return *this;
}

AffineExpr& AffineExpr::operator*=(double s) {
  constant_ *= s;
  coeffs_ *= s;
  return *this;
}

AffineExpr operator+(AffineExpr a, const AffineExpr& b) { return a += b; }
AffineExpr operator-(AffineExpr a, const AffineExpr& b) { return a -= b; }
AffineExpr operator-(AffineExpr a) { return a *= -1.0; }
AffineExpr operator*(double s, AffineExpr a) { return a *= s; }
AffineExpr operator*(AffineExpr a, double s) { return a *= s; }

// --------------------------------------------------------------- AffineMatrix

AffineMatrix::AffineMatrix(int n) : n_(n) {
  THROW_CHECK_GE(n, 0);
  entries_.resize(static_cast<size_t>(n) * (n + 1) / 2);
}

size_t AffineMatrix::Index(int i, int j) const {
  if (i > j) std::swap(i, j);
  // Rows 0 .. i-1 of the upper triangle hold n + (n - 1) + ... + (n - i + 1)
  // entries.
  return static_cast<size_t>(i) * (2 * n_ - i + 1) / 2 + (j - i);
}

AffineMatrix AffineMatrix::FromCoefficients(const Eigen::MatrixXd& F0,
                                            const std::vector<Eigen::MatrixXd>& F) {
  THROW_CHECK_EQ(F0.rows(), F0.cols());
  const int n = static_cast<int>(F0.rows());
  AffineMatrix M(n);
  const int m = static_cast<int>(F.size());
  for (const Eigen::MatrixXd& Fi : F) {
    THROW_CHECK(Fi.rows() == n && Fi.cols() == n) << "coefficient matrices must be " << n << "x" << n;
  }
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j) {
      Eigen::VectorXd c(m);
      for (int v = 0; v < m; ++v) c(v) = 0.5 * (F[v](i, j) + F[v](j, i));
      M.Set(i, j, AffineExpr(0.5 * (F0(i, j) + F0(j, i)), c));
    }
  }
  return M;
}

AffineMatrix AffineMatrix::Constant(const Eigen::MatrixXd& M) {
  return FromCoefficients(M, {});
}

const AffineExpr& AffineMatrix::operator()(int i, int j) const {
  THROW_CHECK(i >= 0 && i < n_ && j >= 0 && j < n_) << "index (" << i << ", " << j << ")";
  return entries_[Index(i, j)];
}

void AffineMatrix::Set(int i, int j, AffineExpr e) { Entry(i, j) = std::move(e); }

AffineExpr& AffineMatrix::Entry(int i, int j) {
  THROW_CHECK(i >= 0 && i < n_ && j >= 0 && j < n_) << "index (" << i << ", " << j << ")";
  return entries_[Index(i, j)];
}

int AffineMatrix::num_vars() const {
  int m = 0;
  for (const AffineExpr& e : entries_) m = std::max(m, e.num_vars());
  return m;
}

Eigen::MatrixXd AffineMatrix::Evaluate(const Eigen::VectorXd& x) const {
  Eigen::MatrixXd M(n_, n_);
  for (int i = 0; i < n_; ++i) {
    for (int j = 0; j < n_; ++j) M(i, j) = (*this)(i, j).Evaluate(x);
  }
  return M;
}

Eigen::MatrixXd AffineMatrix::Coefficient(int v) const {
  Eigen::MatrixXd M(n_, n_);
  for (int i = 0; i < n_; ++i) {
    for (int j = 0; j < n_; ++j) {
      const AffineExpr& e = (*this)(i, j);
      M(i, j) = v < 0 ? e.constant() : e.coeff(v);
    }
  }
  return M;
}

AffineMatrix& AffineMatrix::operator+=(const AffineMatrix& other) {
  THROW_CHECK_EQ(n_, other.n_);
  for (size_t k = 0; k < entries_.size(); ++k) entries_[k] += other.entries_[k];
  return *this;
}

AffineMatrix& AffineMatrix::operator-=(const AffineMatrix& other) {
  THROW_CHECK_EQ(n_, other.n_);
  for (size_t k = 0; k < entries_.size(); ++k) entries_[k] -= other.entries_[k];
  return *this;
}

AffineMatrix& AffineMatrix::operator*=(double s) {
  for (AffineExpr& e : entries_) e *= s;
  return *this;
}

AffineMatrix operator+(AffineMatrix a, const AffineMatrix& b) { return a += b; }
AffineMatrix operator-(AffineMatrix a, const AffineMatrix& b) { return a -= b; }
AffineMatrix operator*(double s, AffineMatrix a) { return a *= s; }

// ------------------------------------------------------------------- SdpModel

SdpModel::SdpModel(int num_vars) : num_vars_(num_vars) { THROW_CHECK_GE(num_vars, 0); }

void SdpModel::Touch(int vars_used) { num_vars_ = std::max(num_vars_, vars_used); }

int SdpModel::AddVariable() { return num_vars_++; }

AffineMatrix SdpModel::AddSymmetricMatrixVariable(int n) {
  THROW_CHECK_GE(n, 1);
  AffineMatrix Z(n);
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j) Z.Set(i, j, AffineExpr::Var(AddVariable()));
  }
  return Z;
}

int SdpModel::AddLmi(const AffineMatrix& F) { return AddLmi(AffineMatrix(F)); }

int SdpModel::AddLmi(AffineMatrix&& F) {
  THROW_CHECK_GE(F.rows(), 1);
  Touch(F.num_vars());
  lmis_.push_back(std::move(F));
  return static_cast<int>(lmis_.size()) - 1;
}

int SdpModel::AddLmi(const Eigen::MatrixXd& F0, const std::vector<Eigen::MatrixXd>& F) {
  return AddLmi(AffineMatrix::FromCoefficients(F0, F));
}

AffineMatrix& SdpModel::LmiToAssign(int k) {
  THROW_CHECK(k >= 0 && k < num_lmis()) << "LMI " << k << " of " << num_lmis();
  return lmis_[k];
}

int SdpModel::AddLinearInequality(const AffineExpr& e) {
  Touch(e.num_vars());
  inequalities_.push_back(e);
  return static_cast<int>(inequalities_.size()) - 1;
}

int SdpModel::AddLinearInequality(const Eigen::VectorXd& a, double b) {
  return AddLinearInequality(AffineExpr(b, a));
}

void SdpModel::AddBounds(int i, double lower, double upper) {
  THROW_CHECK_LE(lower, upper);
  if (std::isfinite(lower)) AddLinearInequality(AffineExpr::Var(i) - lower);
  if (std::isfinite(upper)) AddLinearInequality(upper - AffineExpr::Var(i));
  Touch(i + 1);
}

int SdpModel::AddEquality(const AffineExpr& e) {
  Touch(e.num_vars());
  equalities_.push_back(e);
  return static_cast<int>(equalities_.size()) - 1;
}

int SdpModel::AddEquality(const Eigen::VectorXd& a, double b) {
  return AddEquality(AffineExpr(b, a));
}

void SdpModel::SetObjective(const Eigen::VectorXd& c, double constant) {
  SetObjective(AffineExpr(constant, c));
}

void SdpModel::SetObjective(const AffineExpr& objective) {
  Touch(objective.num_vars());
  objective_ = objective;
  has_log_det_ = false;
  log_det_ = AffineMatrix();
}

void SdpModel::MaximizeLogDet(const AffineMatrix& G) {
  THROW_CHECK_GE(G.rows(), 1);
  Touch(G.num_vars());
  objective_ = AffineExpr();
  has_log_det_ = true;
  log_det_ = G;
}

Eigen::VectorXd SdpModel::objective_coeffs() const {
  Eigen::VectorXd c = Eigen::VectorXd::Zero(num_vars_);
  c.head(objective_.num_vars()) = objective_.coeffs();
  return c;
}

Eigen::MatrixXd SdpModel::EvaluateLmi(int k, const Eigen::VectorXd& x) const {
  THROW_CHECK(k >= 0 && k < num_lmis());
  return lmis_[k].Evaluate(x);
}

double SdpModel::EvaluateInequality(int l, const Eigen::VectorXd& x) const {
  THROW_CHECK(l >= 0 && l < num_inequalities());
  return inequalities_[l].Evaluate(x);
}

double SdpModel::EvaluateEquality(int j, const Eigen::VectorXd& x) const {
  THROW_CHECK(j >= 0 && j < num_equalities());
  return equalities_[j].Evaluate(x);
}

double SdpModel::EvaluateObjective(const Eigen::VectorXd& x) const {
  if (!has_log_det_) return objective_.Evaluate(x);
  const Eigen::MatrixXd G = log_det_.Evaluate(x);
  Eigen::LLT<Eigen::MatrixXd> llt(G);
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  double logdet = 0.0;
  for (int i = 0; i < G.rows(); ++i) logdet += 2.0 * std::log(llt.matrixL()(i, i));
  return std::isfinite(logdet) ? logdet : -std::numeric_limits<double>::infinity();
}

// -------------------------------------------------------------------- options

bool SdpOptions::Check() const {
  return max_iterations > 0 && feasibility_tolerance > 0 && relative_gap_tolerance > 0 &&
         absolute_gap_tolerance >= 0 && infeasibility_tolerance > 0 && step_fraction > 0 &&
         step_fraction < 1 && scaling_passes >= 0 && equality_rank_tolerance > 0 &&
         reduced_tolerance >= feasibility_tolerance;
}

bool FeasibilityOptions::Check() const {
  return sdp.Check() && margin_tolerance >= 0 && box >= 0;
}

bool GevOptions::Check() const {
  return sdp.Check() && lambda_lower < lambda_upper && tolerance > 0 && max_bisections > 0 &&
         max_bracket_expansions >= 0 && margin_tolerance >= 0;
}

const char* SdpStatusToString(SdpStatus status) {
  switch (status) {
    case SdpStatus::kSolved: return "solved";
    case SdpStatus::kPrimalInfeasible: return "primal infeasible";
    case SdpStatus::kDualInfeasible: return "dual infeasible (unbounded)";
    case SdpStatus::kIterationLimit: return "iteration limit";
    case SdpStatus::kNumericalError: return "numerical error";
    case SdpStatus::kSolvedInaccurate: return "solved (reduced accuracy)";
  }
  return "unknown";
}

const char* FeasibilityStatusToString(FeasibilityStatus status) {
  switch (status) {
    case FeasibilityStatus::kStrictlyFeasible: return "strictly feasible";
    case FeasibilityStatus::kNotStrictlyFeasible: return "not strictly feasible";
    case FeasibilityStatus::kUndetermined: return "undetermined";
  }
  return "unknown";
}

const char* GevStatusToString(GevStatus status) {
  switch (status) {
    case GevStatus::kSolved: return "solved";
    case GevStatus::kInfeasible: return "infeasible";
    case GevStatus::kUnbounded: return "unbounded";
    case GevStatus::kNumericalError: return "numerical error";
  }
  return "unknown";
}

}  // namespace quarch

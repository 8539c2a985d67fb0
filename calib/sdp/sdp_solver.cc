// SolveSdp (model -> conic standard form, log-det reformulation, equality
// elimination, results mapped back), IsStrictlyFeasible and the
// generalized-eigenvalue bisection.
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "calib/sdp/sdp.h"
#include "calib/sdp/sdp_ipm.h"
#include "calib/sdp/small_eigen.h"
#include "calib/util/check.h"

namespace quarch {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using sdp_internal::ConeBlock;
using sdp_internal::ConeProblem;
using sdp_internal::ConeSolution;

namespace {

double MinEigenvalue(const MatrixXd& S) {
  if (S.rows() == 0) return std::numeric_limits<double>::infinity();
  if (S.rows() == 1) return S(0, 0);
  if (S.rows() == 2) return sdp_internal::SmallestEigenvalue2(S(0, 0), 0.5 * (S(0, 1) + S(1, 0)), S(1, 1));
  Eigen::SelfAdjointEigenSolver<MatrixXd> es(0.5 * (S + S.transpose()), Eigen::EigenvaluesOnly);
  return es.eigenvalues()(0);
}

// Whether x satisfies every constraint of `model` (LMIs and inequalities
// >= 0, equalities within 1e-12 of 0 relative to x).
bool InFeasibleSet(const SdpModel& model, const VectorXd& x) {
  for (int l = 0; l < model.num_inequalities(); ++l) {
    if (!(model.EvaluateInequality(l, x) >= 0.0)) return false;
  }
  for (int j = 0; j < model.num_equalities(); ++j) {
    if (!(std::abs(model.EvaluateEquality(j, x)) <= 1e-12 * std::max(1.0, x.norm()))) return false;
  }
  for (int k = 0; k < model.num_lmis(); ++k) {
    if (!(MinEigenvalue(model.EvaluateLmi(k, x)) >= 0.0)) return false;
  }
  return true;
}

// -min(0, smallest eigenvalue of S): 0 when a Cholesky factorisation shows
// S > 0 (the common case), else from the eigenvalues.
double NegativePart(const MatrixXd& S) {
  if (S.rows() == 0) return 0.0;
  if (S.rows() <= 2) return std::max(0.0, -MinEigenvalue(S));
  Eigen::LLT<MatrixXd> llt(S);
  if (llt.info() == Eigen::Success) return 0.0;
  return std::max(0.0, -MinEigenvalue(S));
}

// F as block *b of a problem in m variables: its constant and the
// coefficient matrices of the variables it uses (found first, so that only
// those are stored), written into *b's storage (no allocation when *b held a
// block of the same shape). `used` is a work vector (any size).
void CompileBlock(const AffineMatrix& F, int m, std::vector<int>* used, ConeBlock* b) {
  const int n = F.rows();
  const int nv = std::min(F.num_vars(), m);
  used->assign(nv, -1);
  // F is symmetric (one stored entry per pair (i, j)): the upper triangle.
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i <= j; ++i) {
      const AffineExpr& e = F(i, j);
      const int ne = std::min(e.num_vars(), nv);
      for (int v = 0; v < ne; ++v) {
        if (e.coeffs()(v) != 0.0 && (*used)[v] < 0) (*used)[v] = 0;
      }
    }
  }
  std::vector<int>& vars = b->vars;
  vars.clear();
  for (int v = 0; v < nv; ++v) {
    if ((*used)[v] < 0) continue;
    (*used)[v] = static_cast<int>(vars.size());
    vars.push_back(v);
  }
  std::vector<MatrixXd>& coef = b->coef;
  coef.resize(vars.size());
  for (MatrixXd& C : coef) C.setZero(n, n);
  MatrixXd& h = b->h;
  h.resize(n, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i <= j; ++i) {
      const AffineExpr& e = F(i, j);
      h(i, j) = h(j, i) = e.constant();
      const int ne = std::min(e.num_vars(), nv);
      for (int v = 0; v < ne; ++v) {
        if ((*used)[v] >= 0) coef[(*used)[v]](i, j) = coef[(*used)[v]](j, i) = e.coeffs()(v);
      }
    }
  }
  b->Normalize(m);
}

// The conic form of a model: where each caller constraint went.
struct Compiled {
  ConeProblem P;
  MatrixXd E;  // equalities E x + f = 0
  VectorXd f;
  double objective_constant = 0.0;
  std::vector<int> lmi_block;  // block index, or -1 if 1x1 (then lmi_lp)
  std::vector<int> lmi_lp;
  std::vector<int> ineq_lp;
  std::vector<int> used;  // CompileBlock's work vector
};

// Compile's output storage, kept per thread between solves (as the
// interior-point method's work storage: sdp_ipm.cc), so that compiling a
// model of the same shape as the last one, e.g. the LM step SDPs (22) of one
// run, allocates nothing: exchanged with the thread's copy on construction
// and on destruction. A CompiledStorage constructed while another is alive
// on the same thread gets the (empty) copy the other left, and the outer one
// puts its own back last. Kept whatever its size (O(size of the model);
// ~0.5 MB for an SDP with 2016 2x2 blocks).
class CompiledStorage {
 public:
  CompiledStorage() { std::swap(C, Pool()); }
  ~CompiledStorage() { std::swap(C, Pool()); }
  CompiledStorage(const CompiledStorage&) = delete;
  CompiledStorage& operator=(const CompiledStorage&) = delete;
  Compiled C;

 private:
  static Compiled& Pool() {
    thread_local Compiled pool;
    return pool;
  }
};

}  // namespace

SdpModel LinearizeLogDet(const SdpModel& model) {
  if (!model.has_log_det()) return model;
  SdpModel lin(model.num_vars());
  for (int k = 0; k < model.num_lmis(); ++k) lin.AddLmi(model.lmi(k));
  for (int l = 0; l < model.num_inequalities(); ++l) lin.AddLinearInequality(model.inequality(l));
  for (int j = 0; j < model.num_equalities(); ++j) lin.AddEquality(model.equality(j));
  const AffineMatrix& G = model.log_det_matrix();
  const int n = G.rows();
  if (n == 1) {
    lin.AddLinearInequality(G(0, 0));
    lin.SetObjective(-G(0, 0));
    return lin;
  }
  if (n == 2) {
    // c >= 0, a c >= b^2 + t^2 (t <= sqrt(det G)) as two 2x2 LMIs with an
    // auxiliary u: [a t; t u] >= 0 (a u >= t^2) and [a b; b c - u] >= 0
    // (a (c - u) >= b^2); summed, a c >= b^2 + t^2, and conversely u = t^2 / a
    // satisfies both (u = 0 when a = 0, where then b = t = 0). The same set as
    // the 3x3 LMI [a b t; b c 0; t 0 c] >= 0, but the solver batches 2x2
    // blocks (SdpOptions::batch_2x2_blocks). u before t: t stays last.
    const AffineExpr u = AffineExpr::Var(lin.AddVariable());
    const AffineExpr t = AffineExpr::Var(lin.AddVariable());
    AffineMatrix L1(2);
    L1.Set(0, 0, G(0, 0));
    L1.Set(0, 1, t);
    L1.Set(1, 1, u);
    lin.AddLmi(std::move(L1));
    AffineMatrix L2(2);
    L2.Set(0, 0, G(0, 0));
    L2.Set(0, 1, G(0, 1));
    L2.Set(1, 1, G(1, 1) - u);
    lin.AddLmi(std::move(L2));
    lin.SetObjective(-t);
    return lin;
  }
  // [G D; D' Diag(D)] >= 0, D lower triangular; t <= geomean(diag D) by a
  // tree of 2x2 LMIs [u w; w v] >= 0 (w <= sqrt(u v)), padded with t.
  AffineMatrix L(2 * n);
  std::vector<AffineExpr> diag;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j) L.Set(i, j, G(i, j));
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j) {
      const AffineExpr d = AffineExpr::Var(lin.AddVariable());
      L.Set(i, n + j, d);  // D(i, j), i >= j, in the top-right block
      if (i == j) {
        L.Set(n + i, n + i, d);
        diag.push_back(d);
      }
    }
  }
  lin.AddLmi(std::move(L));
  const AffineExpr t = AffineExpr::Var(lin.AddVariable());
  int k = 1;
  while (k < n) k *= 2;
  std::vector<AffineExpr> level = diag;
  while (static_cast<int>(level.size()) < k) level.push_back(t);
  while (level.size() > 1) {
    std::vector<AffineExpr> next;
    for (size_t i = 0; i + 1 < level.size(); i += 2) {
      const AffineExpr w = level.size() == 2 ? t : AffineExpr::Var(lin.AddVariable());
      AffineMatrix T(2);
      T.Set(0, 0, level[i]);
      T.Set(1, 1, level[i + 1]);
      T.Set(0, 1, w);
      lin.AddLmi(std::move(T));
      next.push_back(w);
    }
    level = next;
  }
  lin.SetObjective(-t);
  return lin;
}

namespace {

// The conic form of model into *out, overwriting all of it and reusing its
// storage.
void Compile(const SdpModel& model, Compiled* out) {
  THROW_CHECK(!model.has_log_det());
  Compiled& C = *out;
  const int m = model.num_vars();
  ConeProblem& P = C.P;
  P.m = m;
  P.c = model.objective_coeffs();
  C.objective_constant = model.objective_constant();
  // The LP rows (1x1 LMIs, then the inequalities), allocated once.
  int num_lp = model.num_inequalities(), num_blocks = 0;
  for (int k = 0; k < model.num_lmis(); ++k) {
    if (model.lmi(k).rows() == 1) {
      ++num_lp;
    } else {
      ++num_blocks;
    }
  }
  P.A_lp.setZero(num_lp, m);
  P.h_lp.resize(num_lp);
  P.blocks.resize(num_blocks);
  C.lmi_block.clear();
  C.lmi_lp.clear();
  C.ineq_lp.clear();
  C.lmi_block.reserve(model.num_lmis());
  C.lmi_lp.reserve(model.num_lmis());
  C.ineq_lp.reserve(model.num_inequalities());
  int lp = 0, block = 0;
  auto lp_row = [&](const AffineExpr& e) {
    THROW_CHECK_LE(e.num_vars(), m);
    P.A_lp.row(lp).head(e.num_vars()) = e.coeffs().transpose();
    P.h_lp(lp) = e.constant();
    return lp++;
  };
  for (int k = 0; k < model.num_lmis(); ++k) {
    const AffineMatrix& F = model.lmi(k);
    if (F.rows() == 1) {
      C.lmi_block.push_back(-1);
      C.lmi_lp.push_back(lp_row(F(0, 0)));
    } else {
      C.lmi_block.push_back(block);
      C.lmi_lp.push_back(-1);
      CompileBlock(F, m, &C.used, &P.blocks[block++]);
    }
  }
  for (int l = 0; l < model.num_inequalities(); ++l) {
    C.ineq_lp.push_back(lp_row(model.inequality(l)));
  }
  C.E.setZero(model.num_equalities(), m);
  C.f.resize(model.num_equalities());
  for (int j = 0; j < model.num_equalities(); ++j) {
    const AffineExpr& e = model.equality(j);
    THROW_CHECK_LE(e.num_vars(), m);
    C.E.row(j).head(e.num_vars()) = e.coeffs().transpose();
    C.f(j) = e.constant();
  }
}

// A'z of the conic problem.
VectorXd ApplyAt(const ConeProblem& P, const std::vector<MatrixXd>& Z, const VectorXd& zl) {
  VectorXd g = VectorXd::Zero(P.m);
  for (size_t k = 0; k < P.blocks.size(); ++k) {
    const ConeBlock& b = P.blocks[k];
    for (size_t j = 0; j < b.vars.size(); ++j) g(b.vars[j]) += b.coef[j].cwiseProduct(Z[k]).sum();
  }
  if (P.num_lp() > 0) g += P.A_lp.transpose() * zl;
  return g;
}

// *S = h + sum_j x_{vars[j]} coef[j] of block b, reusing *S's storage.
void BlockSlackInto(const ConeBlock& b, const VectorXd& x, MatrixXd* S) {
  *S = b.h;
  for (size_t j = 0; j < b.vars.size(); ++j) S->noalias() += x(b.vars[j]) * b.coef[j];
}

MatrixXd BlockSlack(const ConeBlock& b, const VectorXd& x) {
  MatrixXd S;
  BlockSlackInto(b, x, &S);
  return S;
}

// Least-squares y with E'y ~ r.
VectorXd SolveEt(const MatrixXd& E, const VectorXd& r) {
  if (E.rows() == 0) return VectorXd();
  return E.transpose().jacobiSvd(Eigen::ComputeThinU | Eigen::ComputeThinV).solve(r);
}

}  // namespace

SdpResult SolveSdp(const SdpModel& model, const SdpOptions& options) {
  THROW_CHECK(options.Check()) << "invalid SdpOptions";
  if (model.has_log_det()) {
    // Solve the exact linear reformulation and map back (see sdp.h).
    const SdpModel lin = LinearizeLogDet(model);
    SdpResult r = SolveSdp(lin, options);
    const int n = model.log_det_matrix().rows();
    if (r.x.size() > 0) r.x.conservativeResize(model.num_vars());
    if (r.direction.size() > 0) r.direction.conservativeResize(model.num_vars());
    r.lmi_duals.resize(model.num_lmis());
    r.inequality_duals.conservativeResize(model.num_inequalities());
    if (r.usable() || r.status == SdpStatus::kIterationLimit ||
        r.status == SdpStatus::kNumericalError) {
      r.objective = model.EvaluateObjective(r.x);
      // dual <= -t (or -G)  =>  log det G <= n log(-dual).
      const double ub = -r.dual_objective;
      r.dual_objective = ub > 0 ? n * std::log(ub) : -std::numeric_limits<double>::infinity();
    } else if (r.status == SdpStatus::kDualInfeasible) {
      r.objective = r.dual_objective = std::numeric_limits<double>::infinity();
    } else if (r.status == SdpStatus::kPrimalInfeasible) {
      r.objective = r.dual_objective = -std::numeric_limits<double>::infinity();
    }
    return r;
  }
  CompiledStorage storage;
  Compiled& C = storage.C;
  Compile(model, &C);
  const ConeProblem& P0 = C.P;
  const int m0 = P0.m;
  const int p = static_cast<int>(C.E.rows());
  SdpResult result;

  // Equality elimination: x = x0 + N w.
  VectorXd x0 = VectorXd::Zero(m0);
  MatrixXd N;
  ConeProblem P1;
  const ConeProblem* Psolve = &P0;
  // (Takes the blocks' duals over: Z is left empty.)
  auto fill_user_duals = [&](std::vector<MatrixXd>& Z, const VectorXd& zl, const VectorXd& y) {
    result.lmi_duals.assign(model.num_lmis(), MatrixXd());
    for (int k = 0; k < model.num_lmis(); ++k) {
      if (C.lmi_block[k] >= 0) {
        result.lmi_duals[k] = std::move(Z[C.lmi_block[k]]);
      } else {
        result.lmi_duals[k] = MatrixXd::Constant(1, 1, zl(C.lmi_lp[k]));
      }
    }
    result.inequality_duals.resize(model.num_inequalities());
    for (int l = 0; l < model.num_inequalities(); ++l) result.inequality_duals(l) = zl(C.ineq_lp[l]);
    result.equality_duals = y.size() == p ? y : VectorXd::Zero(p);
  };
  if (p > 0) {
    Eigen::JacobiSVD<MatrixXd> svd(C.E, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const VectorXd& sv = svd.singularValues();
    const double smax = sv.size() > 0 ? sv(0) : 0.0;
    int r = 0;
    while (r < sv.size() && sv(r) > options.equality_rank_tolerance * std::max(smax, 1e-300)) ++r;
    if (smax == 0.0) r = 0;
    const MatrixXd& U = svd.matrixU();
    const MatrixXd& V = svd.matrixV();
    x0 = -V.leftCols(r) * (sv.head(r).cwiseInverse().asDiagonal() * (U.leftCols(r).transpose() * C.f));
    const VectorXd res = C.E * x0 + C.f;
    if (res.norm() > options.feasibility_tolerance * std::max(1.0, C.f.norm())) {
      result.status = SdpStatus::kPrimalInfeasible;
      result.message = "the linear equalities are inconsistent";
      result.x = x0.head(model.num_vars());
      std::vector<MatrixXd> Z;
      for (const ConeBlock& b : P0.blocks) Z.push_back(MatrixXd::Zero(b.n, b.n));
      fill_user_duals(Z, VectorXd::Zero(P0.num_lp()), -res / res.squaredNorm());
      result.objective = model.EvaluateObjective(result.x);
      return result;
    }
    N = V.rightCols(m0 - r);
    const int m1 = m0 - r;
    P1.m = m1;
    P1.c = N.transpose() * P0.c;
    for (const ConeBlock& b : P0.blocks) {
      MatrixXd h = BlockSlack(b, x0);
      std::vector<int> vars;
      std::vector<MatrixXd> coef;
      for (int j = 0; j < m1; ++j) {
        MatrixXd Cj = MatrixXd::Zero(b.n, b.n);
        for (size_t i = 0; i < b.vars.size(); ++i) Cj += N(b.vars[i], j) * b.coef[i];
        if (Cj.cwiseAbs().maxCoeff() > 1e-15 * (1.0 + b.h.cwiseAbs().maxCoeff())) {
          vars.push_back(j);
          coef.push_back(Cj);
        }
      }
      P1.AddBlock(std::move(h), std::move(vars), std::move(coef));
    }
    P1.A_lp = P0.A_lp * N;
    P1.h_lp = P0.h_lp + P0.A_lp * x0;
    Psolve = &P1;
  }

  ConeSolution s = sdp_internal::SolveCone(*Psolve, options);
  result.status = s.status;
  result.iterations = s.iterations;
  VectorXd x = p > 0 ? VectorXd(x0 + N * s.x) : s.x;
  const VectorXd g = ApplyAt(P0, s.z, s.z_lp);

  if (s.status == SdpStatus::kDualInfeasible) {
    VectorXd d = p > 0 ? VectorXd(N * s.x) : s.x;
    const double cd = P0.c.dot(d);
    if (cd < 0) d /= -cd;
    result.direction = d.head(model.num_vars());
    result.x = VectorXd::Zero(model.num_vars());
    fill_user_duals(s.z, s.z_lp, VectorXd::Zero(p));
    result.message = s.message;
    result.objective = -std::numeric_limits<double>::infinity();
    result.dual_objective = -std::numeric_limits<double>::infinity();
    // Residual of the ray: max violation of A d >= 0.
    double viol = 0.0;
    for (const ConeBlock& b : P0.blocks) {
      MatrixXd S = BlockSlack(b, d) - b.h;
      viol = std::max(viol, -MinEigenvalue(S));
    }
    if (P0.num_lp() > 0) viol = std::max(viol, -(P0.A_lp * d).minCoeff());
    if (p > 0) viol = std::max(viol, (C.E * d).cwiseAbs().maxCoeff());
    result.primal_residual = viol;
    return result;
  }

  VectorXd y = VectorXd::Zero(p);
  if (s.status == SdpStatus::kPrimalInfeasible) {
    if (p > 0) y = SolveEt(C.E, -g);
    fill_user_duals(s.z, s.z_lp, y);
    result.x = VectorXd::Zero(model.num_vars());
    result.message = s.message;
    result.objective = std::numeric_limits<double>::infinity();
    result.dual_objective = std::numeric_limits<double>::infinity();
    VectorXd gr = g;
    if (p > 0) gr += C.E.transpose() * y;
    result.dual_residual = gr.cwiseAbs().maxCoeff();
    return result;
  }

  // Solved or stopped: x, duals, residuals on the caller's problem.
  if (p > 0) y = SolveEt(C.E, P0.c - g);
  result.x = x.head(model.num_vars());
  double pres = 0.0, gap = 0.0, hz = 0.0;
  MatrixXd S;
  for (size_t k = 0; k < P0.blocks.size(); ++k) {
    BlockSlackInto(P0.blocks[k], x, &S);
    pres = std::max(pres, NegativePart(S));
    gap += S.cwiseProduct(s.z[k]).sum();
    hz += P0.blocks[k].h.cwiseProduct(s.z[k]).sum();
  }
  fill_user_duals(s.z, s.z_lp, y);
  if (P0.num_lp() > 0) {
    const VectorXd sl = P0.h_lp + P0.A_lp * x;
    pres = std::max(pres, -sl.minCoeff());
    gap += sl.dot(s.z_lp);
    hz += P0.h_lp.dot(s.z_lp);
  }
  if (p > 0) pres = std::max(pres, (C.E * x + C.f).cwiseAbs().maxCoeff());
  VectorXd dr = P0.c - g;
  if (p > 0) dr -= C.E.transpose() * y;
  result.primal_residual = pres;
  result.dual_residual = m0 > 0 ? dr.cwiseAbs().maxCoeff() : 0.0;
  result.gap = gap;
  const double dual = -hz - (p > 0 ? C.f.dot(y) : 0.0);
  result.objective = P0.c.dot(x) + C.objective_constant;
  result.dual_objective = dual + C.objective_constant;
  result.message = s.message;
  return result;
}

// ---------------------------------------------------------------------------

namespace {

double MaxAbsCoefficient(const AffineMatrix& F) {
  double v = 0.0;
  for (int i = 0; i < F.rows(); ++i) {
    for (int j = 0; j < F.rows(); ++j) {
      const AffineExpr& e = F(i, j);
      v = std::max(v, std::abs(e.constant()));
      if (e.num_vars() > 0) v = std::max(v, e.coeffs().cwiseAbs().maxCoeff());
    }
  }
  return v > 0 ? v : 1.0;
}

double MaxAbsCoefficient(const AffineExpr& e) {
  double v = std::abs(e.constant());
  if (e.num_vars() > 0) v = std::max(v, e.coeffs().cwiseAbs().maxCoeff());
  return v > 0 ? v : 1.0;
}

AffineMatrix ScaledIdentity(int n, const AffineExpr& t) {
  AffineMatrix I(n);
  for (int i = 0; i < n; ++i) I.Set(i, i, t);
  return I;
}

// No constant term in any LMI or inequality, and no equality.
bool IsHomogeneous(const SdpModel& model) {
  if (model.num_equalities() > 0) return false;
  for (int k = 0; k < model.num_lmis(); ++k) {
    const AffineMatrix& F = model.lmi(k);
    for (int i = 0; i < F.rows(); ++i) {
      for (int j = 0; j < F.rows(); ++j) {
        if (F(i, j).constant() != 0.0) return false;
      }
    }
  }
  for (int l = 0; l < model.num_inequalities(); ++l) {
    if (model.inequality(l).constant() != 0.0) return false;
  }
  return true;
}

}  // namespace

SdpModel MarginModel(const SdpModel& model, const FeasibilityOptions& options) {
  const int n = model.num_vars();
  SdpModel fm(n + 1);
  const AffineExpr t = AffineExpr::Var(n);
  for (int k = 0; k < model.num_lmis(); ++k) {
    const AffineMatrix& F = model.lmi(k);
    const double s = options.normalize ? MaxAbsCoefficient(F) : 1.0;
    fm.AddLmi((1.0 / s) * F - ScaledIdentity(F.rows(), t));
  }
  for (int l = 0; l < model.num_inequalities(); ++l) {
    const double s = options.normalize ? MaxAbsCoefficient(model.inequality(l)) : 1.0;
    fm.AddLinearInequality((1.0 / s) * model.inequality(l) - t);
  }
  for (int j = 0; j < model.num_equalities(); ++j) fm.AddEquality(model.equality(j));
  fm.AddLinearInequality(1.0 - t);
  if (options.box > 0) {
    for (int i = 0; i < n; ++i) fm.AddBounds(i, -options.box, options.box);
  }
  fm.SetObjective(-t);
  return fm;
}

FeasibilityResult IsStrictlyFeasible(const SdpModel& model, const FeasibilityOptions& options) {
  THROW_CHECK(options.Check()) << "invalid FeasibilityOptions";
  const int n = model.num_vars();
  std::vector<double> lmi_scale(model.num_lmis()), ineq_scale(model.num_inequalities());
  for (int k = 0; k < model.num_lmis(); ++k) {
    lmi_scale[k] = options.normalize ? MaxAbsCoefficient(model.lmi(k)) : 1.0;
  }
  for (int l = 0; l < model.num_inequalities(); ++l) {
    ineq_scale[l] = options.normalize ? MaxAbsCoefficient(model.inequality(l)) : 1.0;
  }
  const SdpModel fm = MarginModel(model, options);
  FeasibilityResult result;
  result.sdp = SolveSdp(fm, options.sdp);
  const SdpResult& r = result.sdp;
  result.x = r.x.size() == n + 1 ? VectorXd(r.x.head(n)) : VectorXd::Zero(n);
  result.margin = r.x.size() == n + 1 ? r.x(n) : 0.0;

  // Verify the witness independently of the solver: its normalised margin,
  // by eigenvalues.
  auto witness_margin = [&](const VectorXd& x) {
    double margin = std::numeric_limits<double>::infinity();
    for (int k = 0; k < model.num_lmis(); ++k) {
      margin = std::min(margin, MinEigenvalue(model.EvaluateLmi(k, x)) / lmi_scale[k]);
    }
    for (int l = 0; l < model.num_inequalities(); ++l) {
      margin = std::min(margin, model.EvaluateInequality(l, x) / ineq_scale[l]);
    }
    return margin;
  };
  const double wmargin = witness_margin(result.x);
  double eq_res = 0.0;
  for (int j = 0; j < model.num_equalities(); ++j) {
    eq_res = std::max(eq_res, std::abs(model.EvaluateEquality(j, result.x)));
  }
  const bool eq_ok = eq_res <= 1e3 * options.sdp.feasibility_tolerance;
  if (r.usable() || r.status == SdpStatus::kIterationLimit ||
      r.status == SdpStatus::kNumericalError) {
    if (eq_ok && wmargin > options.margin_tolerance) {
      result.status = FeasibilityStatus::kStrictlyFeasible;
      result.message = StrCat("strictly feasible: witness margin ", wmargin);
      return result;
    }
  }
  if (r.status == SdpStatus::kSolved && result.margin <= options.margin_tolerance) {
    result.status = FeasibilityStatus::kNotStrictlyFeasible;
    result.message = StrCat("not strictly feasible: optimal margin ", result.margin,
                            " <= ", options.margin_tolerance);
    return result;
  }
  if (r.status == SdpStatus::kPrimalInfeasible) {
    // Only the equalities can make the margin problem infeasible.
    result.status = FeasibilityStatus::kNotStrictlyFeasible;
    result.margin = -std::numeric_limits<double>::infinity();
    result.message = StrCat("not strictly feasible: ", r.message);
    return result;
  }
  result.status = FeasibilityStatus::kUndetermined;
  result.message = StrCat("undetermined: solver status '", SdpStatusToString(r.status), "' (",
                          r.message, "), margin ", result.margin, ", witness margin ", wmargin);
  if (IsHomogeneous(model)) {
    // Every constraint is linear in x (no constant term, no equality), e.g.
    // the QUARCH LMIs (11) / (15) in the plane: at x = 0 every constraint is
    // 0, so the margin is always >= 0, and when no x is strictly feasible its
    // maximum 0 is attained there, where every block of the margin problem
    // vanishes at once (no strictly complementary solution): the interior
    // point method then stalls or runs to the iteration limit (a 150-view
    // sequence's 298 QUARCH LMIs: margin -3.6e-11, 'no further progress').
    // Strict feasibility of a homogeneous system is invariant to scaling x,
    // so the question is asked again on the normalised slice
    //   sum_k tr F_k(x) / s_k + sum_l (a_l'x) / s_l = 1,
    // which contains a positive multiple of every strictly feasible x and
    // excludes x = 0. Its maximal margin is > 0 exactly when the system is
    // strictly feasible; when the slice is empty (the sum vanishes
    // identically) no x is. The margin reported for "not strictly feasible"
    // is the one of the problem as posed, 0 (at x = 0).
    SdpModel slice = fm;  // the margin problem above, plus the slice's equality
    AffineExpr sum;
    for (int k = 0; k < model.num_lmis(); ++k) {
      const AffineMatrix& F = model.lmi(k);
      for (int i = 0; i < F.rows(); ++i) sum += (1.0 / lmi_scale[k]) * F(i, i);
    }
    for (int l = 0; l < model.num_inequalities(); ++l) {
      sum += (1.0 / ineq_scale[l]) * model.inequality(l);
    }
    slice.AddEquality(sum - 1.0);
    const SdpResult rs = SolveSdp(slice, options.sdp);
    const VectorXd xs = rs.x.size() == n + 1 ? VectorXd(rs.x.head(n)) : VectorXd::Zero(n);
    const double smargin = witness_margin(xs);
    if (rs.usable() && smargin > options.margin_tolerance) {
      result.status = FeasibilityStatus::kStrictlyFeasible;
      result.x = xs;
      result.margin = smargin;
      result.sdp = rs;
      result.message = StrCat("strictly feasible: witness margin ", smargin,
                              " (homogeneous constraints, normalised slice)");
    } else if ((rs.status == SdpStatus::kSolved && rs.x(n) <= options.margin_tolerance) ||
               rs.status == SdpStatus::kPrimalInfeasible) {
      result.status = FeasibilityStatus::kNotStrictlyFeasible;
      result.x = VectorXd::Zero(n);
      result.margin = 0.0;
      result.sdp = rs;
      result.message =
          rs.status == SdpStatus::kPrimalInfeasible
              ? StrCat("not strictly feasible: homogeneous constraints whose normalised traces "
                       "sum to zero (", rs.message, ")")
              : StrCat("not strictly feasible: homogeneous constraints, optimal margin ",
                       rs.x(n), " <= ", options.margin_tolerance, " on the normalised slice");
    } else {
      result.message += StrCat("; on the normalised slice (homogeneous constraints): '",
                               SdpStatusToString(rs.status), "' (", rs.message, ")");
    }
  }
  return result;
}

// ---------------------------------------------------------------------------

GevResult MaximizeMinGeneralizedEigenvalue(const SdpModel& model, const AffineMatrix& A,
                                           const AffineMatrix& B, const GevOptions& options) {
  THROW_CHECK(options.Check()) << "invalid GevOptions";
  THROW_CHECK_EQ(A.rows(), B.rows());
  THROW_CHECK_GE(A.rows(), 1);
  const int n = std::max({model.num_vars(), A.num_vars(), B.num_vars()});
  GevResult result;
  result.x = VectorXd::Zero(n);

  struct Probe {
    bool solved = false;
    bool feasible = false;
    VectorXd x;
  };
  auto probe = [&](double lambda) {
    SdpModel fm(n + 1);
    const AffineExpr t = AffineExpr::Var(n);
    for (int k = 0; k < model.num_lmis(); ++k) fm.AddLmi(model.lmi(k));
    for (int l = 0; l < model.num_inequalities(); ++l) fm.AddLinearInequality(model.inequality(l));
    for (int j = 0; j < model.num_equalities(); ++j) fm.AddEquality(model.equality(j));
    fm.AddLmi(B);
    const AffineMatrix D = A - lambda * B;
    const double s = MaxAbsCoefficient(D);
    fm.AddLmi((1.0 / s) * D - ScaledIdentity(D.rows(), t));
    fm.AddLinearInequality(1.0 - t);
    fm.SetObjective(-t);
    const SdpResult r = SolveSdp(fm, options.sdp);
    result.sdp_iterations += r.iterations;
    Probe pr;
    if (r.usable()) {
      pr.solved = true;
      pr.feasible = r.x(n) >= -options.margin_tolerance;
      pr.x = r.x.head(n);
    } else if (r.status == SdpStatus::kPrimalInfeasible) {
      pr.solved = true;  // the model constraints with B >= 0 are infeasible
      pr.feasible = false;
    }
    return pr;
  };
  // The generalized eigenvalue at a witness (if B(x) > 0): lambda_min(L^-1 A L^-T).
  auto gev_at = [&](const VectorXd& x) {
    const MatrixXd Bx = B.Evaluate(x), Ax = A.Evaluate(x);
    Eigen::LLT<MatrixXd> llt(Bx);
    if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
    const MatrixXd L = llt.matrixL();
    const MatrixXd Li = L.inverse();
    return MinEigenvalue(Li * Ax * Li.transpose());
  };

  double lo = options.lambda_lower, hi = options.lambda_upper;
  VectorXd xlo;
  bool have_lo = false;
  if (options.start.size() == n && InFeasibleSet(model, options.start)) {
    const double g = gev_at(options.start);
    if (std::isfinite(g) && g >= lo && g < hi) {
      lo = g;
      xlo = options.start;
      have_lo = true;
    }
  }
  Probe ph;
  if (options.upper_known_infeasible) {
    ph.solved = true;  // known: not probed
  } else {
    ph = probe(hi);
  }
  int expansions = 0;
  while (ph.solved && ph.feasible) {
    lo = hi;
    xlo = ph.x;
    have_lo = true;
    if (++expansions > options.max_bracket_expansions) {
      result.status = GevStatus::kUnbounded;
      result.message = StrCat("no infeasible lambda found up to ", hi);
      result.lambda = lo;
      result.x = xlo;
      return result;
    }
    hi += 2.0 * std::max(1.0, std::abs(hi));
    ph = probe(hi);
  }
  if (!ph.solved) {
    result.status = GevStatus::kNumericalError;
    result.message = StrCat("solver failure at lambda = ", hi);
    return result;
  }
  if (!have_lo) {
    Probe pl = probe(lo);
    expansions = 0;
    while (pl.solved && !pl.feasible) {
      hi = lo;
      if (++expansions > options.max_bracket_expansions) {
        result.status = GevStatus::kInfeasible;
        result.message = StrCat("no feasible lambda found down to ", lo);
        result.lambda_upper = hi;
        return result;
      }
      lo -= 2.0 * std::max(1.0, std::abs(lo));
      pl = probe(lo);
    }
    if (!pl.solved) {
      result.status = GevStatus::kNumericalError;
      result.message = StrCat("solver failure at lambda = ", lo);
      return result;
    }
    xlo = pl.x;
  }
  // Raise lo with the exact generalized eigenvalue of the witness.
  const double g0 = gev_at(xlo);
  if (g0 > lo && g0 < hi) lo = g0;
  while (hi - lo > options.tolerance * std::max(1.0, std::abs(lo)) &&
         result.bisections < options.max_bisections) {
    ++result.bisections;
    const double mid = 0.5 * (lo + hi);
    const Probe pm = probe(mid);
    if (!pm.solved) {
      result.status = GevStatus::kNumericalError;
      result.message = StrCat("solver failure at lambda = ", mid);
      result.lambda = lo;
      result.lambda_upper = hi;
      result.x = xlo;
      return result;
    }
    if (pm.feasible) {
      // The witness attains its own generalized eigenvalue g (when B(x) > 0),
      // which can lie a hair below mid (its margin is only >= -tolerance):
      // lambda is g, so that the witness attains lambda exactly. If g does
      // not improve on lo, mid is the optimum within the margin tolerance.
      const double g = gev_at(pm.x);
      const double attained = std::isfinite(g) ? std::min(g, hi) : mid;
      if (attained > lo) {
        lo = attained;
        xlo = pm.x;
      } else {
        hi = mid;
      }
    } else {
      hi = mid;
    }
  }
  result.status = GevStatus::kSolved;
  result.lambda = lo;
  result.lambda_upper = hi;
  result.x = xlo;
  result.message = StrCat("lambda in [", lo, ", ", hi, "] after ", result.bisections, " bisections");
  return result;
}

}  // namespace quarch

// The interior-point core: homogeneous self-dual embedding, Nesterov-Todd
// scaling, Mehrotra predictor-corrector (after CVXOPT's conelp, Vandenberghe,
// "The CVXOPT linear and quadratic cone program solvers", 2010), specialised
// to a handful of variables: every Newton system is reduced to the m x m
// Schur complement M = A~'A~ (A~ the NT-scaled constraint matrices), which is
// assembled block by block over the variables each block actually uses; the
// 2x2 blocks (the QUARCH LMIs) as one batch of stacked svec rows (PairBatch,
// SdpOptions::batch_2x2_blocks).
//
// Embedding (x, z, tau; s, kappa):
//   r_x = A'z - c tau = 0,  r_z = s - A x - h tau = 0,  r_t = kappa + c'x + h'z = 0,
//   s o z = 0, tau kappa = 0, s, z >= 0, tau, kappa >= 0.
// tau > 0 at the limit gives the optimum (x, s, z) / tau; kappa > 0 gives a
// certificate: h'z < 0 with A'z = 0 (primal infeasible) or c'x < 0 with
// A x = s >= 0 (dual infeasible).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <tuple>
#include <type_traits>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "calib/sdp/sdp_ipm.h"
#include "calib/sdp/nt_scaling.h"
#include "calib/sdp/small_eigen.h"
#include "calib/util/check.h"

namespace quarch {
namespace sdp_internal {

using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
// Where each column of the 2x2 batch's 3k x m svec rows has its nonzeros:
// rows [begin[j], end[j]) of column j (empty when no block uses variable j).
// A variable that only some blocks use has a short range: in the LM step SDP
// (22) each epigraph variable t_i is in one 2x2 block of ~15 (the QUARCH LMIs
// use only v), in the linearised (19) the auxiliaries only in the log-det
// tree's blocks.
struct ColumnRanges {
  std::vector<int> begin, end;
};

// y += alpha A'v and y += alpha A x, column by column over each column's
// nonzero rows (the other products are exact zeros: the sums differ from the
// dense ones only in their rounding order). Over all rows (the LP part) this
// column-by-column form is slower than Eigen's products, which stay there.
void AddAtv(const MatrixXd& A, const ColumnRanges& cr, const VectorXd& v, double alpha,
            VectorXd* y) {
  for (Eigen::Index j = 0; j < A.cols(); ++j) {
    const Eigen::Index b = cr.begin[j], n = cr.end[j] - cr.begin[j];
    if (n > 0) (*y)(j) += alpha * A.col(j).segment(b, n).dot(v.segment(b, n));
  }
}
void AddAx(const MatrixXd& A, const ColumnRanges& cr, const VectorXd& x, double alpha,
           VectorXd* y) {
  for (Eigen::Index j = 0; j < A.cols(); ++j) {
    const Eigen::Index b = cr.begin[j], n = cr.end[j] - cr.begin[j];
    if (n > 0) y->segment(b, n).noalias() += (alpha * x(j)) * A.col(j).segment(b, n);
  }
}

// A <- (A + A') / 2 in place.
void Symmetrize(MatrixXd* A) {
  for (int j = 0; j < A->cols(); ++j) {
    for (int i = j + 1; i < A->rows(); ++i) {
      const double v = 0.5 * ((*A)(i, j) + (*A)(j, i));
      (*A)(i, j) = (*A)(j, i) = v;
    }
  }
}
}  // namespace

void ConeBlock::Normalize(int m) {
  THROW_CHECK_EQ(vars.size(), coef.size());
  n = static_cast<int>(h.rows());
  Symmetrize(&h);
  // Drop the zero matrices and merge repeated variables, in place.
  size_t out = 0;
  for (size_t j = 0; j < vars.size(); ++j) {
    THROW_CHECK(vars[j] >= 0 && vars[j] < m);
    if (coef[j].cwiseAbs().maxCoeff() == 0.0) continue;
    Symmetrize(&coef[j]);
    const auto first = vars.begin(), last = vars.begin() + static_cast<std::ptrdiff_t>(out);
    const auto it = std::find(first, last, vars[j]);
    if (it != last) {
      coef[it - first] += coef[j];
      continue;
    }
    if (out != j) {
      vars[out] = vars[j];
      std::swap(coef[out], coef[j]);  // (keeps both storages)
    }
    ++out;
  }
  vars.resize(out);
  coef.resize(out);
}

void ConeProblem::AddBlock(MatrixXd h, std::vector<int> vars, std::vector<MatrixXd> coef) {
  ConeBlock b;
  b.h = std::move(h);
  b.vars = std::move(vars);
  b.coef = std::move(coef);
  b.Normalize(m);
  blocks.push_back(std::move(b));
}

void ConeProblem::AddLpRow(const VectorXd& a, double h) {
  THROW_CHECK_LE(a.size(), m);
  const int l = num_lp();
  A_lp.conservativeResize(l + 1, m);
  A_lp.row(l).setZero();
  A_lp.row(l).head(a.size()) = a.transpose();
  h_lp.conservativeResize(l + 1);
  h_lp(l) = h;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Blocks up to kMaxSmallBlock rows keep their state in matrices of bounded
// size (storage inline, no heap allocation, Eigen's small-matrix kernels);
// the interior-point method is instantiated for those and for MatrixXd (a
// problem with a larger block).
constexpr int kMaxSmallBlock = 12;
using SmallMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxSmallBlock, kMaxSmallBlock>;
using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxSmallBlock, 1>;

// A symmetric coefficient matrix C by the nonzeros of its upper triangle,
// grouped by row, the diagonal halved: C = U + U' with U = sum_r e_r u_r',
// so that Q C Q' = Y + Y' with Y = sum_r q_r (Q u_r)' (q_r the r-th column
// of Q). For the LMIs of the papers each coefficient matrix has a few
// nonzero rows (in the DAQ pruning LMI (11) a variable of omega touches one
// or two rows and their mirror entries): Y then costs n (nonzeros) + n^2
// (rows) multiply-adds against the 2 n^3 of the dense Q C Q'.
struct SparseCoef {
  std::vector<int> row;  // the nonzero rows r of U
  std::vector<int> end;  // row[g]'s entries are [end[g - 1], end[g])
  std::vector<int> col;  // their columns (>= row[g]) and values
  std::vector<double> val;
  bool empty() const { return row.empty(); }
  void Clear() {
    row.clear();
    end.clear();
    col.clear();
    val.clear();
  }
  // Fills the representation from C (n x n, symmetric) if it is worth it:
  // n (nonzeros) + n^2 (rows + 1) <= kMaxCostRatio 2 n^3; else leaves it
  // empty. Only for n = 3..8 (the fixed-size kernels; a 2x2 block's dense
  // product is a handful of operations).
  template <typename Mat>
  void Build(const Mat& C) {
    Clear();
    const int n = static_cast<int>(C.rows());
    if (n < 3 || n > 8) return;
    for (int r = 0; r < n; ++r) {
      bool any = false;
      for (int c = r; c < n; ++c) {
        const double v = r == c ? 0.5 * C(r, c) : C(r, c);
        if (v == 0.0) continue;
        any = true;
        col.push_back(c);
        val.push_back(v);
      }
      if (any) {
        row.push_back(r);
        end.push_back(static_cast<int>(col.size()));
      }
    }
    constexpr double kMaxCostRatio = 0.6;
    const double cost = n * static_cast<double>(col.size()) + n * n * (row.size() + 1.0);
    if (cost > kMaxCostRatio * 2.0 * n * n * n) Clear();
  }
};

template <typename BMat, typename BVec>
struct BlockStateT {
  // User-provided, so that value-initialisation (std::vector::resize) does not
  // zero-fill the object first: the members are empty (0 x 0) matrices either
  // way, but the zero fill wrote their unused inline storage, ~20 matrices of
  // kMaxSmallBlock^2 doubles, ~23 KB per block per solve (a 64-view QUARCH
  // problem: 126 blocks, ~3 MB).
  BlockStateT() {}
  int n = 0;
  const ConeBlock* blk = nullptr;  // the block's data
  int index = 0;                   // its index in ConeProblem::blocks
  BMat r, Q;  // s = r diag(lam) r', z = Q' diag(lam) Q, Q = r^{-1}
  BVec lam;
  BMat s, z;
  std::vector<BMat> At;  // Q coef_j Q'
  BMat ht;               // Q h Q'
  BMat rz, rzt;          // residual s - A x - h tau, and Q rz Q'
  BMat dsa, dza, ds, dz, u, z1, z2, tmp, dcomp;
  BMat r_new, Q_new;  // the scaling update of the step being taken
  BVec lam_new;
  BMat h;                   // the block's data (copied from ConeBlock)
  std::vector<BMat> coef;
  // coef_sparse[j]: coef[j]'s nonzeros, when Q coef[j] Q' is cheaper from
  // them (SparseCoef; empty otherwise).
  std::vector<SparseCoef> coef_sparse;
  SparseCoef h_sparse;  // the same for h
};

// The per-block kernels (smallest eigenvalue, NT scaling, step length, the
// Newton system's block products, residuals) run on fixed-size Eigen
// matrices for the block sizes of the papers' problems, 2..8 (no heap
// allocation, unrolled loops; see DispatchSize); they dominated the
// iteration cost with dynamic sizes (e.g. the DAQ margin problem: 16 blocks
// of 3x3 to 6x6).
template <typename Mat>
double SmallestEigenvalue(const Mat& E) {
  constexpr int N = Mat::RowsAtCompileTime;
  if constexpr (N >= 3 && N <= 8) {
    Eigen::Matrix<double, N, 1> ev;
    if (SymmetricEigenFixed<N>(E, &ev, nullptr)) return ev(0);
  }
  Eigen::SelfAdjointEigenSolver<Mat> es(E, Eigen::EigenvaluesOnly);
  return es.eigenvalues()(0);
}

// Whether I + alpha E > 0 (E symmetric n x n), by an unpivoted Cholesky.
template <typename Mat>
bool ShiftedIsPositiveDefinite(const Mat& E, double alpha) {
  const int n = static_cast<int>(E.rows());
  constexpr int kMax = 16;
  if (n > kMax) {
    MatrixXd T = alpha * E;
    T.diagonal().array() += 1.0;
    Eigen::LLT<MatrixXd> llt(T);
    return llt.info() == Eigen::Success;
  }
  double L[kMax * kMax];
  for (int j = 0; j < n; ++j) {
    double d = 1.0 + alpha * E(j, j);
    for (int k = 0; k < j; ++k) d -= L[j * kMax + k] * L[j * kMax + k];
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    L[j * kMax + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double v = alpha * E(i, j);
      for (int k = 0; k < j; ++k) v -= L[i * kMax + k] * L[j * kMax + k];
      L[i * kMax + j] = v / d;
    }
  }
  return true;
}

// Fixed-size block kernels: the per-block congruences of every iteration on
// Eigen::Map<Matrix<N, N>> views of the blocks' (contiguous, leading
// dimension n) storage, N = 2..8, else dynamic. Dispatch by block size.
template <int N>
using MapMat = Eigen::Map<Eigen::Matrix<double, N, N>>;
template <int N>
using CMapMat = Eigen::Map<const Eigen::Matrix<double, N, N>>;

template <int N, typename BMat>
MapMat<N> Mp(BMat& A) {
  return MapMat<N>(A.data(), A.rows(), A.cols());
}
template <int N, typename BMat>
CMapMat<N> CMp(const BMat& A) {
  return CMapMat<N>(A.data(), A.rows(), A.cols());
}

template <typename F>
void DispatchSize(int n, F&& f) {
  switch (n) {
    case 2: f(std::integral_constant<int, 2>()); break;
    case 3: f(std::integral_constant<int, 3>()); break;
    case 4: f(std::integral_constant<int, 4>()); break;
    case 5: f(std::integral_constant<int, 5>()); break;
    case 6: f(std::integral_constant<int, 6>()); break;
    case 7: f(std::integral_constant<int, 7>()); break;
    case 8: f(std::integral_constant<int, 8>()); break;
    default: f(std::integral_constant<int, Eigen::Dynamic>()); break;
  }
}

// Solves lam o U = D (Jordan product (LU + UL)/2 with L = diag(lam)).
template <typename BMat, typename BVec>
void JordanDivide(const BVec& lam, const BMat& D, BMat* U) {
  const int n = static_cast<int>(lam.size());
  U->resize(n, n);
  DispatchSize(n, [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    auto u = Mp<N>(*U);
    const auto d = CMp<N>(D);
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) u(i, j) = 2.0 * d(i, j) / (lam(i) + lam(j));
    }
  });
}

// *out = Q C Q' from C's SparseCoef (non-empty; n = 3..8).
template <typename BMat>
void SparseCongruence(const BMat& Qm, const SparseCoef& C, BMat* out) {
  out->resize(Qm.rows(), Qm.rows());
  DispatchSize(static_cast<int>(Qm.rows()), [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    if constexpr (N != Eigen::Dynamic) {
      const auto Q = CMp<N>(Qm);
      // Q u_r for the nonzero row g (its entries from e on; e advances).
      int e = 0;
      auto qu = [&](size_t g) {
        Eigen::Matrix<double, N, 1> v = C.val[e] * Q.col(C.col[e]);
        for (++e; e < C.end[g]; ++e) v.noalias() += C.val[e] * Q.col(C.col[e]);
        return v;
      };
      Eigen::Matrix<double, N, N> Y = Q.col(C.row[0]) * qu(0).transpose();
      for (size_t g = 1; g < C.row.size(); ++g) Y.noalias() += Q.col(C.row[g]) * qu(g).transpose();
      Mp<N>(*out) = Y + Y.transpose();
    }
  });
}

// *out = Q A Q' (all n x n; out is resized).
template <typename BMat>
void Congruence(const BMat& Q, const BMat& A, BMat* out) {
  out->resize(Q.rows(), Q.rows());
  DispatchSize(static_cast<int>(Q.rows()), [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    using Fixed = std::conditional_t<N == Eigen::Dynamic, BMat, Eigen::Matrix<double, N, N>>;
    const Fixed T = CMp<N>(Q) * CMp<N>(A);
    Mp<N>(*out).noalias() = T * CMp<N>(Q).transpose();
  });
}

// *out = Q C Q' of a block's coefficient matrix C, from its nonzeros
// (SparseCongruence) when Cs holds them, else dense (Congruence).
template <typename BMat>
void CoefCongruence(const BMat& Q, const BMat& C, const SparseCoef& Cs, BMat* out) {
  if (Cs.empty()) {
    Congruence(Q, C, out);
  } else {
    SparseCongruence(Q, Cs, out);
  }
}

// min(bound, max alpha with diag(lam) + alpha D >= 0) (inf if unlimited).
// A block that does not limit the step below `bound` is recognised by one
// Cholesky factorisation of I + bound E (E = L^-1/2 D L^-1/2), so the
// eigenvalue problem is solved only for the blocks that bind: most blocks of
// a problem with many LMIs (e.g. the DAQ margin problem) never do.
// MaxStep of a 2x2 block, D = [d00 d01; d01 d11] (closed form).
inline double MaxStep2(double l0, double l1, double d00, double d01, double d11, double bound) {
  const double emin = SmallestEigenvalue2(d00 / l0, d01 / std::sqrt(l0 * l1), d11 / l1);
  return emin < 0 ? std::min(bound, -1.0 / emin) : bound;
}
// The same for a block of the 2x2 batch, from the svec (D0, D1, D2) of D and
// the precomputed reciprocals inv = (1 / l0, 1 / l1, ., 1 / sqrt(2 l0 l1))
// (PairBatch::inv), with the screening of MaxStep in closed form: a block
// with I + bound E > 0 (positive diagonal and determinant; no square root,
// no division) does not limit the step below the bound. (An infinite bound
// is never screened: a, b or c is then infinite or NaN and the test fails.)
inline double MaxStep2Batch(const Eigen::Vector4d& inv, const double* D, double bound) {
  const double e00 = D[0] * inv(0), e01 = D[1] * inv(3), e11 = D[2] * inv(1);
  const double a = 1.0 + bound * e00, c = 1.0 + bound * e11, b = bound * e01;
  if (a > 0 && c > 0 && a * c > b * b) return bound;
  const double emin = SmallestEigenvalue2(e00, e01, e11);
  return emin < 0 ? std::min(bound, -1.0 / emin) : bound;
}

template <typename BMat, typename BVec>
double MaxStep(const BVec& lam, const BMat& D, double bound) {
  const int n = static_cast<int>(lam.size());
  if (n == 1) return D(0, 0) < 0 ? std::min(bound, -lam(0) / D(0, 0)) : bound;
  if (n == 2) return MaxStep2(lam(0), lam(1), D(0, 0), D(0, 1), D(1, 1), bound);
  double emin = 0.0;
  bool screened = false;
  DispatchSize(n, [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    using Fixed = std::conditional_t<N == Eigen::Dynamic, BMat, Eigen::Matrix<double, N, N>>;
    using FixedVec = std::conditional_t<N == Eigen::Dynamic, BVec, Eigen::Matrix<double, N, 1>>;
    const FixedVec isq = lam.cwiseSqrt().cwiseInverse();
    const Fixed E = isq.asDiagonal() * CMp<N>(D) * isq.asDiagonal();
    if (std::isfinite(bound) && ShiftedIsPositiveDefinite(E, bound)) {
      screened = true;
      return;
    }
    emin = SmallestEigenvalue(E);
  });
  if (screened) return bound;
  return emin < 0 ? std::min(bound, -1.0 / emin) : bound;
}

// diag(lam) + alpha D (D symmetrised), the new iterate s~ or z~ of a block,
// as an N x N matrix (BMat when N is dynamic).
template <int N, typename BMat, typename BVec>
auto SteppedIterate(const BVec& lam, const BMat& D, double alpha) {
  using Fixed = std::conditional_t<N == Eigen::Dynamic, BMat, Eigen::Matrix<double, N, N>>;
  Fixed X = (0.5 * alpha) * (CMp<N>(D) + CMp<N>(D).transpose());
  X.diagonal() += lam;
  return X;
}

// The NT scaling of the new iterate (s~, z~) = (diag(lam) + alpha ds,
// diag(lam) + alpha dz) (symmetrised), on fixed-size matrices for n <= 8.
template <typename BMat, typename BVec>
bool NtScaling(const BVec& lam, const BMat& ds, const BMat& dz, double alpha, BMat* rt, BMat* Qt,
               BVec* lam_new) {
  bool ok = false;
  DispatchSize(static_cast<int>(lam.size()), [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    const auto S = SteppedIterate<N>(lam, ds, alpha);
    const auto Z = SteppedIterate<N>(lam, dz, alpha);
    ok = NtScalingT(S, Z, rt, Qt, lam_new);
  });
  return ok;
}

// NtScaling for L blocks st[0..L-1] of the same size n = 3..8
// (NtScalingTLanes: the same results, their eigendecompositions
// interleaved); each block NtScalingTLanes could not do goes through
// NtScalingT. False if any fails.
template <int L, typename BlockState>
bool NtScalingGroup(BlockState* const* st, double alpha) {
  bool ok = true;
  DispatchSize(st[0]->n, [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    if constexpr (N >= 3 && N <= 8) {
      using Fixed = Eigen::Matrix<double, N, N>;
      Fixed S[L], Z[L];
      decltype(st[0]->r_new)* rt[L];
      decltype(st[0]->Q_new)* Qt[L];
      decltype(st[0]->lam_new)* lam[L];
      for (int l = 0; l < L; ++l) {
        S[l] = SteppedIterate<N>(st[l]->lam, st[l]->ds, alpha);
        Z[l] = SteppedIterate<N>(st[l]->lam, st[l]->dz, alpha);
        rt[l] = &st[l]->r_new;
        Qt[l] = &st[l]->Q_new;
        lam[l] = &st[l]->lam_new;
      }
      bool done[L];
      NtScalingTLanes<N, L>(S, Z, rt, Qt, lam, done);
      for (int l = 0; l < L && ok; ++l) {
        if (!done[l]) ok = NtScalingT<Fixed>(S[l], Z[l], rt[l], Qt[l], lam[l]);
      }
    } else {
      for (int l = 0; l < L && ok; ++l) {
        ok = NtScaling(st[l]->lam, st[l]->ds, st[l]->dz, alpha, &st[l]->r_new, &st[l]->Q_new,
                       &st[l]->lam_new);
      }
    }
  });
  return ok;
}

// The scaling update: r <- r r~, Q <- Q~ Q, s = r diag(lam) r', z = Q' diag(lam) Q.
template <typename BMat, typename BVec>
void UpdateScaling(const BMat& rt, const BMat& Qt, const BVec& lam, BMat* r, BMat* Q, BMat* s,
                   BMat* z) {
  DispatchSize(static_cast<int>(lam.size()), [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    using Fixed = std::conditional_t<N == Eigen::Dynamic, BMat, Eigen::Matrix<double, N, N>>;
    const Fixed rn = CMp<N>(*r) * CMp<N>(rt);
    const Fixed Qn = CMp<N>(Qt) * CMp<N>(*Q);
    Mp<N>(*r) = rn;
    Mp<N>(*Q) = Qn;
    const Fixed rl = rn * lam.asDiagonal();
    Mp<N>(*s).noalias() = rl * rn.transpose();
    const Fixed lq = lam.asDiagonal() * Qn;
    Mp<N>(*z).noalias() = Qn.transpose() * lq;
  });
}

// *out = (A B + B A) / 2.
template <typename BMat>
void SymProduct(const BMat& A, const BMat& B, BMat* out) {
  out->resize(A.rows(), A.rows());
  DispatchSize(static_cast<int>(A.rows()), [&](auto nc) {
    constexpr int N = decltype(nc)::value;
    using Fixed = std::conditional_t<N == Eigen::Dynamic, BMat, Eigen::Matrix<double, N, N>>;
    const Fixed T = CMp<N>(A) * CMp<N>(B);
    Mp<N>(*out) = 0.5 * (T + T.transpose());
  });
}

// ---- The batch of 2x2 blocks (SdpOptions::batch_2x2_blocks) ----
// A symmetric 2x2 matrix [a b; b c] is stored as its svec (a, sqrt2 b, c):
// the Euclidean inner product of two svecs is the trace inner product of the
// matrices, so the scaled constraint rows of all 2x2 blocks stack into one
// dense matrix whose Gram matrix is their share of the Schur complement. The
// scaling matrices r, Q (general 2x2) and lam are kept per block as in the
// generic code; every kernel below is that code's, written for 2x2.
constexpr double kSqrt2 = 1.4142135623730951;

inline Eigen::Matrix2d Unsvec(const double* v) {
  Eigen::Matrix2d M;
  M << v[0], v[1] / kSqrt2, v[1] / kSqrt2, v[2];
  return M;
}
inline void Svec(const Eigen::Matrix2d& M, double* v) {
  v[0] = M(0, 0);
  v[1] = 0.5 * kSqrt2 * (M(0, 1) + M(1, 0));
  v[2] = M(1, 1);
}
// T with svec(Q X Q') = T svec(X) for symmetric X (the symmetric Kronecker
// product of Q with itself in svec coordinates).
inline Eigen::Matrix3d SvecCongruence(const Eigen::Matrix2d& Q) {
  const double a = Q(0, 0), b = Q(0, 1), c = Q(1, 0), d = Q(1, 1);
  Eigen::Matrix3d T;
  T << a * a, kSqrt2 * a * b, b * b,               //
      kSqrt2 * a * c, a * d + b * c, kSqrt2 * b * d,  //
      c * c, kSqrt2 * c * d, d * d;
  return T;
}
// svec((A B + B A) / 2) for symmetric A, B given as svecs.
inline void SvecSymProduct(const double* a, const double* b, double* out) {
  const double a1 = a[0], a2 = a[1] / kSqrt2, a3 = a[2];
  const double b1 = b[0], b2 = b[1] / kSqrt2, b3 = b[2];
  out[0] = a1 * b1 + a2 * b2;
  out[1] = kSqrt2 * 0.5 * ((a1 + a3) * b2 + a2 * (b1 + b3));
  out[2] = a2 * b2 + a3 * b3;
}
// svec(R diag(lam) R').
inline void SvecRLRt(const Eigen::Matrix2d& R, const Eigen::Vector2d& lam, double* out) {
  const Eigen::Matrix2d M = R * lam.asDiagonal() * R.transpose();
  out[0] = M(0, 0);
  out[1] = kSqrt2 * M(0, 1);
  out[2] = M(1, 1);
}

// The Ruiz equilibration of a cone problem as factors (SolveCone): the
// problem solved is
//   c^ = d .* c / gamma,  block k: D_k h_k D_k / rho and D_k C_kj D_k d_j
//   (D_k = diag(beta_k)),  LP row l: beta_lp(l) (A_lp(l, :) diag(d), h_lp(l) / rho),
// and x = rho d .* x^, Z_k = gamma D_k Z^_k D_k, z_lp = gamma beta_lp .* z^_lp.
// The scaled problem is never formed as a ConeProblem: the interior-point
// state is built from the caller's problem and these factors (before, each
// solve copied the whole problem, one heap allocation per coefficient
// matrix, a visible share of a small step SDP's fixed cost).
struct ConeScaling {
  VectorXd d;               // per variable
  VectorXd beta;            // per block row, all blocks (offset[k] + r)
  std::vector<int> offset;  // block k's first entry in beta
  VectorXd beta_lp;         // per LP row
  double gamma = 1.0, rho = 1.0;

  const double* Beta(int k) const { return beta.data() + offset[k]; }
  // max |(D_k M D_k)(r, c)| s over the entries (M n x n).
  double MaxScaledEntry(int k, const MatrixXd& M, double s) const {
    const double* b = Beta(k);
    double v = 0.0;
    for (int c = 0; c < M.cols(); ++c) {
      for (int r = 0; r < M.rows(); ++r) v = std::max(v, b[r] * b[c] * std::abs(M(r, c)) * s);
    }
    return v;
  }
  // |A_lp(l, i)| scaled: beta_lp(l) |A_lp(l, i)| d(i).
  double ScaledLpEntry(const MatrixXd& A_lp, int l, int i) const {
    return beta_lp(l) * std::abs(A_lp(l, i)) * d(i);
  }
  // out = D_k M D_k * s (M symmetric n x n, out resized).
  template <typename Out>
  void ScaleBlock(int k, const MatrixXd& M, double s, Out* out) const {
    const int n = static_cast<int>(M.rows());
    const double* b = Beta(k);
    out->resize(n, n);
    for (int c = 0; c < n; ++c) {
      for (int r = 0; r < n; ++r) (*out)(r, c) = (b[r] * b[c] * s) * M(r, c);
    }
  }
};

struct PairBatch {
  int k = 0;               // number of 2x2 blocks
  std::vector<int> index;  // their indices in ConeProblem::blocks
  MatrixXd A;              // 3k x m: svec of coef (column j: variable j)
  VectorXd h;              // 3k: svec of h
  MatrixXd At;             // 3k x m: the scaled rows, svec(Q coef Q')
  ColumnRanges cols;       // the rows of A's (and At's) nonzeros per column
  // Stacked svecs (3k): s, z (unscaled), the residual and the scaled data,
  // the directions and the Newton system's work vectors, as BlockStateT.
  VectorXd s, z, rz, rzt, ht, ds, dz, dsa, dza, dcomp, u, z1, z2;
  std::vector<Eigen::Matrix2d> r, Q, r_new, Q_new;
  std::vector<Eigen::Vector2d> lam, lam_new;
  // Per block, from lam (SetReciprocals): 1 / lam0, 1 / lam1, 2 / (lam0 +
  // lam1) (the Jordan division) and 1 / sqrt(2 lam0 lam1) (the step length's
  // scaled svec off-diagonal): computed once per iteration instead of in each
  // of the two Jordan divisions and four step-length scans.
  std::vector<Eigen::Vector4d> inv;
  void SetReciprocals(int p) {
    const double l0 = lam[p](0), l1 = lam[p](1);
    inv[p] << 1.0 / l0, 1.0 / l1, 2.0 / (l0 + l1), 1.0 / std::sqrt(2.0 * l0 * l1);
  }
};

// The generic blocks' states of the last solve on this thread, kept for the
// next one. A state holds ~20 fixed-capacity matrices (~23 KB per block for
// kMaxSmallBlock = 12) plus its coefficient matrices: a DAQ margin problem
// (16 blocks, ~10 variables) takes ~0.7 MB, which the allocator could return
// to the system at the end of each solve (heap trimming) and fault back in
// at the next: sdp_benchmark's DAQ solves ran 1.4x slower with ~10x the page
// faults when another class had run before (the heap's layout decides).
// Reused, the storage stays mapped; the states are re-initialised by Run as
// fresh ones are (every member is written before it is read). Not kept above
// kMaxPooledBytes.
template <typename BMat, typename BVec>
std::vector<BlockStateT<BMat, BVec>>& BlockStatePool() {
  thread_local std::vector<BlockStateT<BMat, BVec>> pool;
  return pool;
}
constexpr size_t kMaxPooledBytes = size_t{64} << 20;

// A tuple of the types a tuple of references refers to.
template <typename Tuple>
struct DecayedTuple;
template <typename... T>
struct DecayedTuple<std::tuple<T...>> {
  using type = std::tuple<std::decay_t<T>...>;
};
template <typename Refs, typename Values, size_t... I>
void SwapElements(Refs& refs, Values& values, std::index_sequence<I...>) {
  using std::swap;
  (swap(std::get<I>(refs), std::get<I>(values)), ...);
}

template <typename BMat, typename BVec>
class Ipm {
 public:
  using BlockState = BlockStateT<BMat, BVec>;
  // P as scaled by sc (see ConeScaling).
  Ipm(const ConeProblem& P, const ConeScaling& sc, const SdpOptions& o) : P_(P), sc_(sc), o_(o) {
    B_.swap(BlockStatePool<BMat, BVec>());
    SwapWorkStorage();
  }
  ~Ipm() {
    if (B_.capacity() * sizeof(BlockState) <= kMaxPooledBytes) B_.swap(BlockStatePool<BMat, BVec>());
    SwapWorkStorage();
  }
  Ipm(const Ipm&) = delete;
  Ipm& operator=(const Ipm&) = delete;
  ConeSolution Run();

 private:
  void ComputeResiduals();
  bool FactorSchur();
  // R_ (upper triangle; the strict lower one is not written) with
  // R'R = M_ + reg I, M_'s lower triangle read; false if that is not
  // numerically positive definite. Written out for the few variables of
  // these problems, where Eigen's LLT (its blocked driver and rank updates)
  // spent ~1.2k instructions on a 6x6 factorisation; the same arithmetic
  // as its unblocked kernel up to the order of the sums.
  bool CholeskyUpper(double reg);
  // *x = M^-1 b (x must not alias b).
  void SolveSchur(const VectorXd& b, VectorXd* x);
  // The same for two right-hand sides at once (*x1 = M^-1 b1, *x2 = M^-1 *b2;
  // b2 and x2 null: b1 alone, as SolveSchur): every operation on each is the
  // same, in the same order; the two substitution chains are interleaved so
  // that their latencies overlap.
  void SolveSchur2(const VectorXd& b1, const VectorXd* b2, VectorXd* x1, VectorXd* x2);
  // Solves the Newton system with the given complementarity right-hand sides
  // (stored in BlockState::dcomp / dcomp_lp_) and eta; fills ds, dz (scaled),
  // dx_, dtau_, dkappa_. In two halves (SolveNewton is BuildNewtonRhs, the
  // Schur solve of rhs_ into x1_, FinishNewton), so that the predictor's
  // Schur solve can share SolveSchur2 with x2's.
  void SolveNewton(double eta, double dkappa_rhs);
  void BuildNewtonRhs(double eta);
  void FinishNewton(double eta, double dkappa_rhs);
  // min(bound, the largest step that keeps the iterate in the cone).
  double StepLength(double bound) const;
  // (*z)[k] = Z_k / divisor for every block k (in ConeProblem order).
  void StoreDuals(double divisor, std::vector<MatrixXd>* z) const {
    z->resize(P_.blocks.size());
    for (const BlockState& st : B_) (*z)[st.index] = st.z / divisor;
    for (int p = 0; p < W_.k; ++p) (*z)[W_.index[p]] = Unsvec(W_.z.data() + 3 * p) / divisor;
  }
  // The same from a copy of the duals' state (the generic blocks' Z packed
  // one after the other, column-major, and the batch's stacked svecs, as
  // KeepDuals stores them).
  void StoreDuals(double divisor, const VectorXd& zb, const VectorXd& zw,
                  std::vector<MatrixXd>* z) const {
    z->resize(P_.blocks.size());
    Eigen::Index offset = 0;
    for (const BlockState& st : B_) {
      (*z)[st.index] = Eigen::Map<const MatrixXd>(zb.data() + offset, st.n, st.n) / divisor;
      offset += static_cast<Eigen::Index>(st.n) * st.n;
    }
    for (int p = 0; p < W_.k; ++p) (*z)[W_.index[p]] = Unsvec(zw.data() + 3 * p) / divisor;
  }
  // h'z of the current iterate (the LP part, the generic blocks, the batch).
  double HDotZ() const {
    double hz = P_.num_lp() > 0 ? hlp_.dot(zl_) : 0.0;
    for (const BlockState& st : B_) hz += st.h.cwiseProduct(st.z).sum();
    if (W_.k > 0) hz += W_.h.dot(W_.z);
    return hz;
  }
  // Copies the duals' state into two flat vectors (no allocation once they
  // have their size; packed, n^2 doubles per block instead of one
  // fixed-capacity matrix, ~1.2 KB, so that the copy stays small).
  void KeepDuals(VectorXd* zb, VectorXd* zw) const {
    Eigen::Index size = 0;
    for (const BlockState& st : B_) size += static_cast<Eigen::Index>(st.n) * st.n;
    zb->resize(size);
    Eigen::Index offset = 0;
    for (const BlockState& st : B_) {
      Eigen::Map<MatrixXd>(zb->data() + offset, st.n, st.n) = st.z;
      offset += static_cast<Eigen::Index>(st.n) * st.n;
    }
    *zw = W_.z;
  }

  // The members that own heap storage (every vector and matrix but the
  // block states, which BlockStatePool keeps), and their exchange with a
  // per-thread copy: the constructor takes the storage the last Ipm on this
  // thread left, the destructor gives its own back. A solve of the same
  // shape as the last one (the LM step SDPs (22) of one constrained LM run)
  // then allocates nothing here: ~50 allocations and frees per solve
  // before. Run writes every member before reading it, as for fresh
  // (empty) ones; the batch is re-initialised member by member (Run). An
  // Ipm constructed while another is alive on the same thread starts empty.
  // Unlike the block states it is kept whatever its size: O(rows m) doubles
  // for rows the stacked svec and LP rows, ~0.1 MB for the LM step SDP at 64
  // views (consecutive pairs, ~390 rows, m = 6), ~4 MB with all 2016 pairs.
  auto WorkStorage() {
    return std::tie(c_, Alp_, hlp_, W_, x_, sl_, zl_, rl_, laml_, rzl_, Atl_, htl_, dsl_, dzl_,
                    dsla_, dzla_, dcomp_lp_, rx_, S_, qr_, R_, Rinv_diag_, M_, x2_, z2_,
                    z2l_, dx_, schur_ax_, schur_r_, schur_r2_, rhs_, rhs2_, x1_, ul_, z1l_);
  }
  void SwapWorkStorage() {
    using Refs = decltype(WorkStorage());
    using Values = typename DecayedTuple<Refs>::type;
    thread_local Values pool;
    Refs refs = WorkStorage();
    SwapElements(refs, pool, std::make_index_sequence<std::tuple_size<Values>::value>());
  }

  const ConeProblem& P_;  // the structure (sizes, variables) and, scaled by sc_, the data
  const ConeScaling& sc_;
  const SdpOptions& o_;
  int m_ = 0;
  // The scaled objective and LP part (the blocks' scaled data are in their
  // states: BlockState::h, coef and PairBatch::A, h).
  VectorXd c_;
  MatrixXd Alp_;
  VectorXd hlp_;
  std::vector<BlockState> B_;  // the blocks not in the batch
  PairBatch W_;                // the 2x2 blocks (batch_2x2_blocks)
  VectorXd x_;
  double tau_ = 1.0, kappa_ = 1.0;
  // LP part (all scalars): s = r lam, z = lam / r.
  VectorXd sl_, zl_, rl_, laml_;
  VectorXd rzl_;
  MatrixXd Atl_;  // diag(1/r) A_lp
  VectorXd htl_;
  VectorXd dsl_, dzl_, dsla_, dzla_, dcomp_lp_;
  VectorXd rx_;
  double rt_ = 0.0;
  MatrixXd S_;  // A~ stacked (see FactorSchur; built on the QR path only)
  Eigen::HouseholderQR<MatrixXd> qr_;
  int rows_ = 0;  // rows of A~ in S_ (without the regularisation rows)
  MatrixXd R_;    // R'R = M = A~'A~ (+ tiny regularisation)
  VectorXd Rinv_diag_;  // 1 / diag(R_) (SolveSchur multiplies: 6 solves per iteration)
  MatrixXd M_;    // M (lower triangle, unregularised)
  bool use_qr_ = false;  // R_ from the QR of S_ (M ill conditioned)
  VectorXd x2_;
  double t2_ = 0.0;  // c'x2 + h~'z2
  std::vector<BMat> z2_;
  VectorXd z2l_;
  VectorXd dx_;
  // Work vectors of SolveSchur / SolveNewton (kept to avoid reallocation).
  VectorXd schur_ax_, schur_r_, schur_r2_, rhs_, rhs2_, x1_, ul_, z1l_;
  double dtau_ = 0.0, dkappa_ = 0.0;
};

template <typename BMat, typename BVec>
void Ipm<BMat, BVec>::ComputeResiduals() {
  rx_ = -tau_ * c_;
  double hz = 0.0;
  for (size_t k = 0; k < B_.size(); ++k) {
    BlockState& st = B_[k];
    const ConeBlock& b = *st.blk;
    st.rz.resize(st.n, st.n);
    DispatchSize(st.n, [&](auto nc) {
      constexpr int N = decltype(nc)::value;
      auto rz = Mp<N>(st.rz);
      const auto z = CMp<N>(st.z);
      rz = CMp<N>(st.s) - tau_ * CMp<N>(st.h);
      for (size_t j = 0; j < b.vars.size(); ++j) {
        const auto C = CMp<N>(st.coef[j]);
        rx_(b.vars[j]) += C.cwiseProduct(z).sum();
        rz -= x_(b.vars[j]) * C;
      }
      hz += CMp<N>(st.h).cwiseProduct(z).sum();
    });
  }
  if (W_.k > 0) {
    AddAtv(W_.A, W_.cols, W_.z, 1.0, &rx_);
    W_.rz = W_.s - tau_ * W_.h;
    AddAx(W_.A, W_.cols, x_, -1.0, &W_.rz);
    hz += W_.h.dot(W_.z);
  }
  if (P_.num_lp() > 0) {
    rx_.noalias() += Alp_.transpose() * zl_;
    rzl_ = sl_ - tau_ * hlp_ - Alp_ * x_;
    hz += hlp_.dot(zl_);
  }
  rt_ = kappa_ + c_.dot(x_) + hz;
}

// R'R y = v in place for each of the kV vectors y[v] (R upper triangular
// m x m, column-major, rd its diagonal's reciprocals): forward substitution
// with R', back substitution with R. Every vector goes through the same
// operations in the same order whatever kV; with kV = 2 their two chains of
// dependent operations are interleaved, so that their latencies overlap.
// kM > 0: m == kM at compile time (the loops unroll); otherwise (Eigen::Dynamic)
// any m.
template <int kM, int kV>
void SubstituteUpper(const double* R, const double* rd, int m_dynamic, double* const (&y)[kV]) {
  const int m = kM > 0 ? kM : m_dynamic;
  double t[kV];
  for (int i = 0; i < m; ++i) {
    for (int v = 0; v < kV; ++v) t[v] = y[v][i];
    const double* col = R + static_cast<size_t>(i) * m;  // R(0..i, i)
    for (int k = 0; k < i; ++k) {
      for (int v = 0; v < kV; ++v) t[v] -= col[k] * y[v][k];
    }
    for (int v = 0; v < kV; ++v) y[v][i] = t[v] * rd[i];
  }
  for (int i = m - 1; i >= 0; --i) {
    for (int v = 0; v < kV; ++v) t[v] = y[v][i];
    for (int k = i + 1; k < m; ++k) {
      const double r = R[static_cast<size_t>(k) * m + i];
      for (int v = 0; v < kV; ++v) t[v] -= r * y[v][k];
    }
    for (int v = 0; v < kV; ++v) y[v][i] = t[v] * rd[i];
  }
}

// SubstituteUpper at the compile-time size m (2..8, DispatchSize) or any,
// for y1 alone (y2 == nullptr) or for y1 and y2.
inline void SubstituteUpperAnySize(const double* R, const double* rd, int m, double* y1,
                                   double* y2) {
  DispatchSize(m, [&](auto kc) {
    constexpr int kM = decltype(kc)::value;
    if (y2 == nullptr) {
      double* const y[1] = {y1};
      SubstituteUpper<kM, 1>(R, rd, m, y);
    } else {
      double* const y[2] = {y1, y2};
      SubstituteUpper<kM, 2>(R, rd, m, y);
    }
  });
}

template <typename BMat, typename BVec>
bool Ipm<BMat, BVec>::FactorSchur() {
  // The Schur complement M = A~'A~ of the scaled constraint matrices,
  // M_ij = sum_k <Q C_ki Q', Q C_kj Q'> + (LP rows), accumulated block by
  // block over the pairs of variables each block uses (the Frobenius inner
  // products of the fixed-size scaled matrices).
  for (size_t k = 0; k < B_.size(); ++k) {
    BlockState& st = B_[k];
    const ConeBlock& b = *st.blk;
    const int nv = static_cast<int>(b.vars.size());
    for (int j = 0; j < nv; ++j) CoefCongruence(st.Q, st.coef[j], st.coef_sparse[j], &st.At[j]);
    CoefCongruence(st.Q, st.h, st.h_sparse, &st.ht);
    // Q rz Q' (the residual is fixed for both Newton solves of the iteration).
    Congruence(st.Q, st.rz, &st.rzt);
  }
  for (int p = 0; p < W_.k; ++p) {
    const Eigen::Matrix3d T = SvecCongruence(W_.Q[p]);
    // Only the block's own variables' columns: the others stay zero.
    for (const int v : P_.blocks[W_.index[p]].vars) {
      W_.At.block<3, 1>(3 * p, v).noalias() = T * W_.A.block<3, 1>(3 * p, v);
    }
    W_.ht.segment<3>(3 * p).noalias() = T * W_.h.segment<3>(3 * p);
    W_.rzt.segment<3>(3 * p).noalias() = T * W_.rz.segment<3>(3 * p);
  }
  if (P_.num_lp() > 0) {
    Atl_ = rl_.cwiseInverse().asDiagonal() * Alp_;
    htl_ = hlp_.cwiseQuotient(rl_);
  }
  if (m_ == 0) return true;
  M_.setZero(m_, m_);
  for (size_t k = 0; k < B_.size(); ++k) {
    const BlockState& st = B_[k];
    const ConeBlock& b = *st.blk;
    const int nv = static_cast<int>(b.vars.size());
    // <At_i, At_j> into M's lower triangle (variables b.vars[i], b.vars[j]).
    // (Forced inline: GCC otherwise calls it, ~1.5 % of the DAQ margin
    // problem's instructions for one add.)
    auto add = [&](int i, int j, double v) __attribute__((always_inline)) {
      const int a = b.vars[i], c = b.vars[j];
      if (a >= c) {
        M_(a, c) += v;
      } else {
        M_(c, a) += v;
      }
    };
    DispatchSize(st.n, [&](auto nc) {
      constexpr int N = decltype(nc)::value;
      if constexpr (N != Eigen::Dynamic && N >= 3) {
        // The scaled matrices' lower triangles packed (off-diagonal entries
        // times sqrt 2, so that the packed dot products are the trace inner
        // products): N (N + 1) / 2 products per pair instead of N^2.
        constexpr int T = N * (N + 1) / 2;
        constexpr int kMaxPacked = 16;
        if (nv <= kMaxPacked) {
          double pk[kMaxPacked][T];
          const double sqrt2 = std::sqrt(2.0);
          for (int i = 0; i < nv; ++i) {
            const auto Ai = CMp<N>(st.At[i]);
            int t = 0;
            for (int c = 0; c < N; ++c) {
              pk[i][t++] = Ai(c, c);
              for (int r = c + 1; r < N; ++r) pk[i][t++] = sqrt2 * Ai(r, c);
            }
          }
          using Packed = Eigen::Map<const Eigen::Matrix<double, T, 1>>;
          for (int i = 0; i < nv; ++i) {
            const Packed pi(pk[i]);
            for (int j = 0; j <= i; ++j) add(i, j, pi.dot(Packed(pk[j])));
          }
          return;
        }
      }
      for (int i = 0; i < nv; ++i) {
        const auto Ai = CMp<N>(st.At[i]);
        for (int j = 0; j <= i; ++j) add(i, j, Ai.cwiseProduct(CMp<N>(st.At[j])).sum());
      }
    });
  }
  // The batch's share W_.At' W_.At and the LP rows' share Atl_' Atl_, by
  // column inner products into M's lower triangle (m is a few: Eigen's rank
  // update, a blocked GEMM, spends more on its packing and blocking than on
  // these products).
  // (Over all rows, the exact zeros included: restricted to the rows where
  // both columns have nonzeros (PairBatch::cols) the products cost ~1/3 in
  // the LM step SDP, but the changed rounding order of M moved the duals of
  // (19) by up to 2e-5 relative against the generic blocks' (sdp_batch_test,
  // seeds 100-109; 8e-6 before), over SdpBatch2x2.QuarchLogDet19's 1e-6.)
  auto add_gram = [&](const MatrixXd& A) {
    for (int i = 0; i < m_; ++i) {
      for (int j = 0; j <= i; ++j) M_(i, j) += A.col(i).dot(A.col(j));
    }
  };
  if (W_.k > 0) add_gram(W_.At);
  if (P_.num_lp() > 0) add_gram(Atl_);
  // Its Cholesky factor R'R = M + reg I (a tiny Tikhonov term keeps R
  // invertible) unless M is very badly conditioned: the factor's diagonal
  // spreads by less than kCholeskyMinDiagonalRatio (cond(M) < ~1e14); the
  // refinement step in SolveSchur then recovers what forming M loses.
  // Otherwise M is not factored directly: a QR factorisation of the stacked
  // scaled constraint matrix A~ (one row per upper-triangular entry of each
  // block, off-diagonal entries weighted by sqrt 2 so that row inner products
  // give traces, then the LP rows and m rows for the Tikhonov term) yields R
  // with R'R = M + reg I and cond(R) = sqrt(cond(M)), which keeps the dual
  // residual from stagnating on badly conditioned problems. (With the former
  // ratio 1e-4, cond(M) < ~1e8, ~40 % of the DAQ margin problem's iterations
  // took the QR path, ~11 % of its instructions with the stacking and the
  // refinement's products with A~. At 1e-7 none did, on 500 seeded instances
  // each of the DAQ margin, QUARCH (19) at 8 and 32 views and the LM step
  // (22) at 4 and 8 views: no status changed, the iterations changed by
  // -4 .. +1 in total per class, the objectives by at most 2e-8 relative and
  // the final residuals not at all; 1e-8 and no QR path at all gave the same
  // there, and every SDP test passes with either.)
  const double reg = 1e-14 * std::max(1.0, M_.diagonal().maxCoeff());
  constexpr double kCholeskyMinDiagonalRatio = 1e-7;
  use_qr_ = false;
  if (CholeskyUpper(reg)) {
    const auto d = R_.diagonal();
    if (d.allFinite() && d.minCoeff() > kCholeskyMinDiagonalRatio * d.maxCoeff()) {
      Rinv_diag_ = d.cwiseInverse();
      return true;
    }
  }
  use_qr_ = true;
  int rows = P_.num_lp() + m_ + 3 * W_.k;
  for (const BlockState& st : B_) rows += st.n * (st.n + 1) / 2;
  S_.setZero(rows, m_);
  int row = 0;
  const double sqrt2 = std::sqrt(2.0);
  for (size_t k = 0; k < B_.size(); ++k) {
    const BlockState& st = B_[k];
    const ConeBlock& b = *st.blk;
    const int nv = static_cast<int>(b.vars.size());
    for (int r = 0; r < st.n; ++r) {
      for (int c = r; c < st.n; ++c, ++row) {
        const double w = r == c ? 1.0 : sqrt2;
        for (int j = 0; j < nv; ++j) S_(row, b.vars[j]) = w * st.At[j](r, c);
      }
    }
  }
  if (W_.k > 0) {
    S_.middleRows(row, 3 * W_.k) = W_.At;
    row += 3 * W_.k;
  }
  if (P_.num_lp() > 0) {
    S_.middleRows(row, P_.num_lp()) = Atl_;
    row += P_.num_lp();
  }
  rows_ = row;
  S_.bottomRows(m_) = std::sqrt(reg) * MatrixXd::Identity(m_, m_);
  qr_.compute(S_);
  R_ = qr_.matrixQR().topRows(m_).triangularView<Eigen::Upper>();
  for (int i = 0; i < m_; ++i) {
    if (!(std::abs(R_(i, i)) > 0) || !std::isfinite(R_(i, i))) return false;
  }
  Rinv_diag_ = R_.diagonal().cwiseInverse();
  return true;
}

// R'R = M + reg I (M m x m, its lower triangle read; R upper triangular,
// column-major) column by column: R(0..j, j) from R(0..j-1, 0..j-1) and
// M(j, 0..j), each entry a dot of two contiguous column pieces of R. kM > 0:
// m == kM at compile time (the loops unroll; the same operations in the same
// order); otherwise (Eigen::Dynamic) any m. Returns false if a pivot is not
// positive.
template <int kM>
bool CholeskyUpperLoop(const double* M, double reg, int m_dynamic, double* R) {
  const int m = kM > 0 ? kM : m_dynamic;
  for (int j = 0; j < m; ++j) {
    double* rj = R + static_cast<size_t>(j) * m;
    for (int i = 0; i < j; ++i) {
      const double* ri = R + static_cast<size_t>(i) * m;
      double t = M[static_cast<size_t>(i) * m + j];  // M(j, i), lower triangle
      for (int k = 0; k < i; ++k) t -= ri[k] * rj[k];
      rj[i] = t / ri[i];
    }
    double d = M[static_cast<size_t>(j) * m + j] + reg;
    for (int k = 0; k < j; ++k) d -= rj[k] * rj[k];
    if (!(d > 0)) return false;
    rj[j] = std::sqrt(d);
  }
  return true;
}

template <typename BMat, typename BVec>
bool Ipm<BMat, BVec>::CholeskyUpper(double reg) {
  R_.resize(m_, m_);
  const double* M = M_.data();
  double* R = R_.data();
  bool ok = false;
  DispatchSize(m_, [&](auto kc) { ok = CholeskyUpperLoop<decltype(kc)::value>(M, reg, m_, R); });
  return ok;
}

template <typename BMat, typename BVec>
void Ipm<BMat, BVec>::SolveSchur(const VectorXd& b, VectorXd* x) {
  SolveSchur2(b, nullptr, x, nullptr);
}

template <typename BMat, typename BVec>
void Ipm<BMat, BVec>::SolveSchur2(const VectorXd& b1, const VectorXd* b2, VectorXd* x1,
                                  VectorXd* x2) {
  if (m_ == 0) {
    x1->resize(0);
    if (x2 != nullptr) x2->resize(0);
    return;
  }
  // R'R y = v in place: forward substitution with R', back substitution with
  // R (plain loops: for the few variables of these problems Eigen's
  // triangular solver spends more on its dispatch than on the arithmetic;
  // at a compile-time size they unroll completely, the operations and their
  // order the same for every size; two vectors' chains interleaved). The
  // diagonal's reciprocals are precomputed (FactorSchur): with a division per
  // row the substitutions, a chain of long-latency divisions, were ~14 % of
  // a 4-view LM step SDP's profile.
  auto solve = [&](VectorXd* v1, VectorXd* v2) {
    SubstituteUpperAnySize(R_.data(), Rinv_diag_.data(), m_, v1->data(),
                           v2 != nullptr ? v2->data() : nullptr);
  };
  // One step of iterative refinement against the unregularised M = A~'A~:
  // its residual from M itself when it was factored directly, from two
  // products with A~ on the QR path (M is ill conditioned there, and forming
  // it would lose what the QR keeps).
  auto residual = [&](const VectorXd& b, const VectorXd& x, VectorXd* r) {
    *r = b;
    if (use_qr_) {
      const auto A = S_.topRows(rows_);
      schur_ax_.noalias() = A * x;
      r->noalias() -= A.transpose() * schur_ax_;
    } else {
      r->noalias() -= M_.template selfadjointView<Eigen::Lower>() * x;
    }
  };
  VectorXd* r2 = x2 != nullptr ? &schur_r2_ : nullptr;
  *x1 = b1;
  if (x2 != nullptr) *x2 = *b2;
  solve(x1, x2);
  residual(b1, *x1, &schur_r_);
  if (x2 != nullptr) residual(*b2, *x2, r2);
  solve(&schur_r_, r2);
  *x1 += schur_r_;
  if (x2 != nullptr) *x2 += *r2;
}

template <typename BMat, typename BVec>
void Ipm<BMat, BVec>::SolveNewton(double eta, double dkappa_rhs) {
  BuildNewtonRhs(eta);
  SolveSchur(rhs_, &x1_);
  FinishNewton(eta, dkappa_rhs);
}

template <typename BMat, typename BVec>
void Ipm<BMat, BVec>::BuildNewtonRhs(double eta) {
  // u = lam \ dcomp; right-hand side of the Schur system.
  VectorXd& rhs = rhs_;
  rhs = eta * rx_;
  for (size_t k = 0; k < B_.size(); ++k) {
    BlockState& st = B_[k];
    const ConeBlock& b = *st.blk;
    JordanDivide(st.lam, st.dcomp, &st.u);
    st.z1.resize(st.n, st.n);
    DispatchSize(st.n, [&](auto nc) {
      constexpr int N = decltype(nc)::value;
      Mp<N>(st.z1) = CMp<N>(st.u) + eta * CMp<N>(st.rzt);  // temporarily: u + eta rz~
      const auto z1 = CMp<N>(st.z1);
      for (size_t j = 0; j < b.vars.size(); ++j) rhs(b.vars[j]) += CMp<N>(st.At[j]).cwiseProduct(z1).sum();
    });
  }
  for (int p = 0; p < W_.k; ++p) {
    // u = lam \ dcomp (JordanDivide for 2x2, svec).
    const Eigen::Vector4d& inv = W_.inv[p];
    const double* d = W_.dcomp.data() + 3 * p;
    double* u = W_.u.data() + 3 * p;
    u[0] = d[0] * inv(0);
    u[1] = d[1] * inv(2);
    u[2] = d[2] * inv(1);
  }
  if (W_.k > 0) {
    W_.z1 = W_.u + eta * W_.rzt;
    AddAtv(W_.At, W_.cols, W_.z1, 1.0, &rhs);
  }
  VectorXd& ul = ul_;
  VectorXd& z1l = z1l_;
  if (P_.num_lp() > 0) {
    ul = dcomp_lp_.cwiseQuotient(laml_);
    z1l = ul + eta * rzl_.cwiseQuotient(rl_);
    rhs.noalias() += Atl_.transpose() * z1l;
  }
}

template <typename BMat, typename BVec>
void Ipm<BMat, BVec>::FinishNewton(double eta, double dkappa_rhs) {
  VectorXd& ul = ul_;
  VectorXd& z1l = z1l_;
  const VectorXd& x1 = x1_;
  double t1 = c_.dot(x1);
  for (size_t k = 0; k < B_.size(); ++k) {
    BlockState& st = B_[k];
    const ConeBlock& b = *st.blk;
    DispatchSize(st.n, [&](auto nc) {
      constexpr int N = decltype(nc)::value;
      auto z1 = Mp<N>(st.z1);
      for (size_t j = 0; j < b.vars.size(); ++j) z1 -= x1(b.vars[j]) * CMp<N>(st.At[j]);
      t1 += CMp<N>(st.ht).cwiseProduct(z1).sum();
    });
  }
  if (W_.k > 0) {
    AddAx(W_.At, W_.cols, x1, -1.0, &W_.z1);
    t1 += W_.ht.dot(W_.z1);
  }
  if (P_.num_lp() > 0) {
    z1l.noalias() -= Atl_ * x1;
    t1 += htl_.dot(z1l);
  }
  dtau_ = (-eta * rt_ - dkappa_rhs / tau_ - t1) / (-kappa_ / tau_ + t2_);
  dx_ = x1 + dtau_ * x2_;
  for (size_t k = 0; k < B_.size(); ++k) {
    BlockState& st = B_[k];
    st.dz.resize(st.n, st.n);
    st.ds.resize(st.n, st.n);
    DispatchSize(st.n, [&](auto nc) {
      constexpr int N = decltype(nc)::value;
      Mp<N>(st.dz) = CMp<N>(st.z1) + dtau_ * CMp<N>(z2_[k]);
      Mp<N>(st.ds) = CMp<N>(st.u) - CMp<N>(st.dz);
    });
  }
  if (W_.k > 0) {
    W_.dz = W_.z1 + dtau_ * W_.z2;
    W_.ds = W_.u - W_.dz;
  }
  if (P_.num_lp() > 0) {
    dzl_ = z1l + dtau_ * z2l_;
    dsl_ = ul - dzl_;
  }
  dkappa_ = (dkappa_rhs - kappa_ * dtau_) / tau_;
}

template <typename BMat, typename BVec>
double Ipm<BMat, BVec>::StepLength(double bound) const {
  // The scalar cones first: they give the blocks' screening a tighter bound.
  double a = bound;
  for (int l = 0; l < P_.num_lp(); ++l) {
    if (dsl_(l) < 0) a = std::min(a, -laml_(l) / dsl_(l));
    if (dzl_(l) < 0) a = std::min(a, -laml_(l) / dzl_(l));
  }
  if (dtau_ < 0) a = std::min(a, -tau_ / dtau_);
  if (dkappa_ < 0) a = std::min(a, -kappa_ / dkappa_);
  for (int p = 0; p < W_.k; ++p) {
    a = MaxStep2Batch(W_.inv[p], W_.ds.data() + 3 * p, a);
    a = MaxStep2Batch(W_.inv[p], W_.dz.data() + 3 * p, a);
  }
  for (const BlockState& st : B_) {
    a = MaxStep(st.lam, st.ds, a);
    a = MaxStep(st.lam, st.dz, a);
  }
  return a;
}

template <typename BMat, typename BVec>
ConeSolution Ipm<BMat, BVec>::Run() {
  ConeSolution sol;
  m_ = P_.m;
  const int nl = P_.num_lp();
  int nu = nl;
  // The scaled data (ConeScaling).
  c_ = P_.c.cwiseProduct(sc_.d) / sc_.gamma;
  if (nl > 0) {
    Alp_ = sc_.beta_lp.asDiagonal() * P_.A_lp * sc_.d.asDiagonal();
    hlp_ = sc_.beta_lp.cwiseProduct(P_.h_lp) / sc_.rho;
  } else {
    Alp_.resize(0, m_);
    hlp_.resize(0);
  }
  double hnorm2 = hlp_.squaredNorm();
  // (W_ may hold the storage of an earlier solve: SwapWorkStorage.)
  W_.index.clear();
  std::vector<int> generic;
  W_.index.reserve(P_.blocks.size());
  // The batch stores its rows densely over all m variables (3k x m): for the
  // few variables of these problems that is what makes it fast; for a
  // problem with many variables (each 2x2 block using a handful) the
  // generic per-block code, which only touches the variables a block uses,
  // is kept.
  constexpr int kMaxBatchVariables = 40;
  const bool batch = o_.batch_2x2_blocks && m_ <= kMaxBatchVariables;
  for (size_t k = 0; k < P_.blocks.size(); ++k) {
    if (batch && P_.blocks[k].n == 2) {
      W_.index.push_back(static_cast<int>(k));
    } else {
      generic.push_back(static_cast<int>(k));
    }
  }
  W_.k = static_cast<int>(W_.index.size());
  if (W_.k == 0) W_ = PairBatch();  // no stale rows (KeepDuals copies W_.z)
  if (W_.k > 0) {
    const int n3 = 3 * W_.k;
    W_.A = MatrixXd::Zero(n3, m_);
    W_.At = MatrixXd::Zero(n3, m_);
    W_.h.resize(n3);
    for (VectorXd* v : {&W_.s, &W_.z, &W_.rz, &W_.rzt, &W_.ht, &W_.ds, &W_.dz, &W_.dsa, &W_.dza,
                        &W_.dcomp, &W_.u, &W_.z1, &W_.z2}) {
      v->setZero(n3);
    }
    W_.r.assign(W_.k, Eigen::Matrix2d::Identity());
    W_.Q = W_.r_new = W_.Q_new = W_.r;
    W_.lam.assign(W_.k, Eigen::Vector2d::Ones());
    W_.lam_new = W_.lam;
    W_.inv.resize(W_.k);
    for (int p = 0; p < W_.k; ++p) W_.SetReciprocals(p);
    W_.cols.begin.assign(m_, n3);
    W_.cols.end.assign(m_, 0);
    for (int p = 0; p < W_.k; ++p) {
      const int k = W_.index[p];
      const ConeBlock& b = P_.blocks[k];
      Eigen::Matrix2d M;
      sc_.ScaleBlock(k, b.h, 1.0 / sc_.rho, &M);
      Svec(M, W_.h.data() + 3 * p);
      for (size_t j = 0; j < b.vars.size(); ++j) {
        double v[3];
        sc_.ScaleBlock(k, b.coef[j], sc_.d(b.vars[j]), &M);
        Svec(M, v);
        for (int i = 0; i < 3; ++i) W_.A(3 * p + i, b.vars[j]) += v[i];
        W_.cols.begin[b.vars[j]] = std::min(W_.cols.begin[b.vars[j]], 3 * p);
        W_.cols.end[b.vars[j]] = 3 * p + 3;
      }
      const double id[3] = {1.0, 0.0, 1.0};
      for (int i = 0; i < 3; ++i) W_.s(3 * p + i) = W_.z(3 * p + i) = id[i];
      nu += 2;
      hnorm2 += W_.h.segment<3>(3 * p).squaredNorm();
    }
    for (int j = 0; j < m_; ++j) {
      if (W_.cols.end[j] == 0) W_.cols.begin[j] = 0;  // unused: an empty range
    }
  }
  B_.resize(generic.size());
  for (size_t k = 0; k < generic.size(); ++k) {
    BlockState& st = B_[k];
    st.index = generic[k];
    st.blk = &P_.blocks[generic[k]];
    const ConeBlock& b = *st.blk;
    st.n = b.n;
    nu += b.n;
    st.r = MatrixXd::Identity(b.n, b.n);
    st.Q = st.r;
    st.lam = VectorXd::Ones(b.n);
    st.s = st.r;
    st.z = st.r;
    st.At.assign(b.vars.size(), BMat::Zero(b.n, b.n));
    sc_.ScaleBlock(st.index, b.h, 1.0 / sc_.rho, &st.h);
    st.coef.resize(b.vars.size());
    st.coef_sparse.resize(b.vars.size());
    for (size_t j = 0; j < b.vars.size(); ++j) {
      sc_.ScaleBlock(st.index, b.coef[j], sc_.d(b.vars[j]), &st.coef[j]);
      st.coef_sparse[j].Build(st.coef[j]);
    }
    st.h_sparse.Build(st.h);
    st.tmp.resize(b.n, b.n);
    hnorm2 += st.h.squaredNorm();
  }
  const double hnorm = std::max(1.0, std::sqrt(hnorm2));
  const double cnorm = std::max(1.0, c_.norm());
  x_ = VectorXd::Zero(m_);
  tau_ = kappa_ = 1.0;
  sl_ = zl_ = rl_ = laml_ = VectorXd::Ones(nl);
  z2_.resize(B_.size());

  // The best iterate so far (by max(pres, dres, relgap)), returned when the
  // method stalls.
  struct Best {
    double merit = std::numeric_limits<double>::infinity();
    VectorXd x, zl;
    // Its duals' state (KeepDuals; unpacked by StoreDuals only when returned).
    VectorXd zb, zw;
    double tau = 1.0;
    double pcost = 0, dcost = 0, pres = 0, dres = 0, gap = 0;
  } best;
  int stall = 0;
  // The best infeasibility (unboundedness) certificate so far, by its
  // normalised residual, kept while the embedding points to infeasibility
  // (kappa > tau) and the residual is within reduced_tolerance: on some
  // nearly singular problems the iterates stop improving the certificate
  // just above infeasibility_tolerance (the Newton directions' accuracy
  // limit), and the method would otherwise run on to the iteration limit.
  struct Certificate {
    double residual = std::numeric_limits<double>::infinity();
    // Primal infeasibility: the duals' state (KeepDuals) and -h'z, unpacked
    // as Z_k / -h'z by StoreDuals only when returned; zl is z_lp / -h'z.
    VectorXd zb, zw, zl;
    double divisor = 1.0;
    VectorXd x;  // dual infeasibility: x / -c'x
  } pcert, dcert;
  int cert_stall = 0;  // iterations without a 10 % better certificate
  auto finish = [&](SdpStatus status, const std::string& msg, int it) {
    sol.status = status;
    sol.message = msg;
    const bool stalled = status == SdpStatus::kNumericalError || status == SdpStatus::kIterationLimit;
    auto rel = [](double gap, double p, double d) {
      return gap / std::max({std::abs(p), std::abs(d), 1e-300});
    };
    const double cur_merit = std::max({sol.primal_residual, sol.dual_residual,
                                       rel(sol.gap, sol.primal_objective, sol.dual_objective)});
    const bool use_best = stalled && best.merit < cur_merit && best.x.size() == m_;
    // Stalled with a certificate within reduced_tolerance (and no solution
    // within it, checked below): the certificate, to reduced accuracy.
    const Certificate* cert = nullptr;
    if (stalled) {
      cert = pcert.residual <= dcert.residual ? &pcert : &dcert;
      if (!(cert->residual <= o_.reduced_tolerance)) cert = nullptr;
    }
    if (use_best) {
      sol.primal_objective = best.pcost;
      sol.dual_objective = best.dcost;
      sol.primal_residual = best.pres;
      sol.dual_residual = best.dres;
      sol.gap = best.gap;
    }
    if (stalled && tau_ > 0 && sol.primal_residual <= o_.reduced_tolerance &&
        sol.dual_residual <= o_.reduced_tolerance &&
        (sol.gap <= o_.absolute_gap_tolerance ||
         rel(sol.gap, sol.primal_objective, sol.dual_objective) <= o_.reduced_tolerance)) {
      sol.status = SdpStatus::kSolvedInaccurate;
      sol.message = StrCat("solved to reduced accuracy (stopped: ", msg, "; relative primal ",
                           sol.primal_residual, ", dual ", sol.dual_residual, ", gap ", sol.gap, ")");
    } else if (cert != nullptr) {
      const bool primal = cert == &pcert;
      sol.status = primal ? SdpStatus::kPrimalInfeasible : SdpStatus::kDualInfeasible;
      sol.message = StrCat(primal ? "primal infeasible" : "dual infeasible: unbounded",
                           " (certificate to reduced accuracy, normalised residual ",
                           cert->residual, "; stopped: ", msg, ")");
    }
    sol.iterations = it;
    sol.z.resize(P_.blocks.size());
    if (sol.status == SdpStatus::kPrimalInfeasible) {
      if (cert != nullptr) {
        StoreDuals(cert->divisor, cert->zb, cert->zw, &sol.z);
        sol.z_lp = cert->zl;
      } else {
        const double hz = HDotZ();
        StoreDuals(-hz, &sol.z);
        sol.z_lp = zl_ / (-hz);
      }
      sol.x = VectorXd::Zero(m_);
    } else if (sol.status == SdpStatus::kDualInfeasible) {
      sol.x = cert != nullptr ? cert->x : VectorXd(x_ / (-c_.dot(x_)));
      for (size_t k = 0; k < P_.blocks.size(); ++k) {
        sol.z[k] = MatrixXd::Zero(P_.blocks[k].n, P_.blocks[k].n);
      }
      sol.z_lp = VectorXd::Zero(nl);
    } else if (use_best) {
      sol.x = best.x;
      StoreDuals(best.tau, best.zb, best.zw, &sol.z);
      sol.z_lp = best.zl;
    } else {
      sol.x = x_ / tau_;
      StoreDuals(tau_, &sol.z);
      sol.z_lp = zl_ / tau_;
    }
    return sol;
  };

  for (int it = 0;; ++it) {
    ComputeResiduals();
    double sz = laml_.squaredNorm();
    for (const BlockState& st : B_) sz += st.lam.squaredNorm();
    for (const Eigen::Vector2d& l : W_.lam) sz += l.squaredNorm();
    const double hz = HDotZ();
    const double cx = c_.dot(x_);
    double rz2 = rzl_.squaredNorm();
    for (const BlockState& st : B_) rz2 += st.rz.squaredNorm();
    if (W_.k > 0) rz2 += W_.rz.squaredNorm();
    const double pcost = cx / tau_, dcost = -hz / tau_;
    const double gap = sz / (tau_ * tau_);
    const double pres = std::sqrt(rz2) / tau_ / hnorm;
    const double dres = rx_.norm() / tau_ / cnorm;
    const double relgap = gap / std::max({std::abs(pcost), std::abs(dcost), 1e-300});
    sol.primal_objective = pcost;
    sol.dual_objective = dcost;
    sol.primal_residual = pres;
    sol.dual_residual = dres;
    sol.gap = gap;
    if (o_.verbose) {
      std::printf("%3d pcost %+.8e dcost %+.8e gap %.2e pres %.2e dres %.2e tau %.2e kappa %.2e\n",
                  it, pcost, dcost, gap, pres, dres, tau_, kappa_);
    }
    if (!std::isfinite(pcost) || !std::isfinite(dcost) || !std::isfinite(gap)) {
      return finish(SdpStatus::kNumericalError, "non-finite iterate", it);
    }
    bool merit_improved = false;  // by 10 % towards an optimum, this iteration
    {
      const double merit = std::max({pres, dres, relgap});
      merit_improved = merit < 0.9 * best.merit;
      if (merit < best.merit) {
        best.merit = merit;
        best.x = x_ / tau_;
        KeepDuals(&best.zb, &best.zw);
        best.tau = tau_;
        best.zl = zl_ / tau_;
        best.pcost = pcost;
        best.dcost = dcost;
        best.pres = pres;
        best.dres = dres;
        best.gap = gap;
        stall = 0;
      } else if (pres <= o_.feasibility_tolerance && dres <= o_.reduced_tolerance &&
                 (gap <= o_.absolute_gap_tolerance || relgap <= o_.relative_gap_tolerance)) {
        // Only the dual residual is above tolerance and it no longer improves:
        // the limit of the arithmetic (ill-conditioned Schur complement).
        if (++stall >= 3) return finish(SdpStatus::kNumericalError, "no further progress", it);
      }
    }
    if (pres <= o_.feasibility_tolerance && dres <= o_.feasibility_tolerance &&
        (gap <= o_.absolute_gap_tolerance || relgap <= o_.relative_gap_tolerance)) {
      return finish(SdpStatus::kSolved, "optimal", it);
    }
    const double cert_before = std::min(pcert.residual, dcert.residual);
    if (hz < 0) {
      const double pinf = (rx_ + tau_ * c_).norm() / (-hz) / cnorm;
      if (pinf <= o_.infeasibility_tolerance) {
        return finish(SdpStatus::kPrimalInfeasible, "primal infeasible (certificate found)", it);
      }
      if (kappa_ > tau_ && pinf <= o_.reduced_tolerance && pinf < pcert.residual) {
        pcert.residual = pinf;
        KeepDuals(&pcert.zb, &pcert.zw);
        pcert.divisor = -hz;
        pcert.zl = zl_ / (-hz);
      }
    }
    if (cx < 0) {
      double r2 = 0.0;
      for (size_t k = 0; k < B_.size(); ++k) {
        const BMat d = B_[k].rz + tau_ * B_[k].h;
        r2 += d.squaredNorm();
      }
      if (W_.k > 0) r2 += (W_.rz + tau_ * W_.h).squaredNorm();
      if (nl > 0) r2 += (rzl_ + tau_ * hlp_).squaredNorm();
      const double dinf = std::sqrt(r2) / (-cx) / hnorm;
      if (dinf <= o_.infeasibility_tolerance) {
        return finish(SdpStatus::kDualInfeasible, "dual infeasible: unbounded (ray found)", it);
      }
      if (kappa_ > tau_ && dinf <= o_.reduced_tolerance && dinf < dcert.residual) {
        dcert.residual = dinf;
        dcert.x = x_ / (-cx);
      }
    }
    {
      // A certificate within reduced_tolerance that five iterations in a row
      // have not improved by 10 %, nor the best optimality measure (merit):
      // stop (finish reports the certificate).
      const double cert_now = std::min(pcert.residual, dcert.residual);
      if (cert_now <= o_.reduced_tolerance && kappa_ > tau_ && !merit_improved &&
          !(cert_now < 0.9 * cert_before)) {
        if (++cert_stall >= 5) {
          return finish(SdpStatus::kNumericalError, "no further progress towards a certificate", it);
        }
      } else {
        cert_stall = 0;
      }
    }
    if (it >= o_.max_iterations) {
      return finish(SdpStatus::kIterationLimit, "iteration limit reached", it);
    }

    // Scaled data and the Schur complement.
    if (!FactorSchur()) {
      return finish(SdpStatus::kNumericalError, "Schur complement factorisation failed", it);
    }
    {
      VectorXd& rhs2 = rhs2_;
      rhs2 = -c_;
      for (size_t k = 0; k < B_.size(); ++k) {
        const ConeBlock& b = *B_[k].blk;
        DispatchSize(B_[k].n, [&](auto nc) {
          constexpr int N = decltype(nc)::value;
          const auto ht = CMp<N>(B_[k].ht);
          for (size_t j = 0; j < b.vars.size(); ++j) {
            rhs2(b.vars[j]) -= CMp<N>(B_[k].At[j]).cwiseProduct(ht).sum();
          }
        });
      }
      if (W_.k > 0) AddAtv(W_.At, W_.cols, W_.ht, -1.0, &rhs2);
      if (nl > 0) rhs2.noalias() -= Atl_.transpose() * htl_;
      // The predictor's (affine scaling) right-hand side, so that its Schur
      // solve runs with x2's (SolveSchur2; nothing below reads what it writes).
      for (BlockState& st : B_) {
        st.dcomp.setZero(st.n, st.n);
        st.dcomp.diagonal() = -st.lam.cwiseAbs2();
      }
      for (int p = 0; p < W_.k; ++p) {
        W_.dcomp(3 * p) = -W_.lam[p](0) * W_.lam[p](0);
        W_.dcomp(3 * p + 1) = 0.0;
        W_.dcomp(3 * p + 2) = -W_.lam[p](1) * W_.lam[p](1);
      }
      dcomp_lp_ = -laml_.cwiseAbs2();
      BuildNewtonRhs(1.0);
      SolveSchur2(rhs2, &rhs_, &x2_, &x1_);
      t2_ = c_.dot(x2_);
      for (size_t k = 0; k < B_.size(); ++k) {
        const ConeBlock& b = *B_[k].blk;
        z2_[k].resize(B_[k].n, B_[k].n);
        DispatchSize(B_[k].n, [&](auto nc) {
          constexpr int N = decltype(nc)::value;
          const auto ht = CMp<N>(B_[k].ht);
          auto z2 = Mp<N>(z2_[k]);
          z2 = -ht;
          for (size_t j = 0; j < b.vars.size(); ++j) z2 -= x2_(b.vars[j]) * CMp<N>(B_[k].At[j]);
          t2_ += ht.cwiseProduct(z2).sum();
        });
      }
      if (W_.k > 0) {
        W_.z2 = -W_.ht;
        AddAx(W_.At, W_.cols, x2_, -1.0, &W_.z2);
        t2_ += W_.ht.dot(W_.z2);
      }
      if (nl > 0) {
        z2l_ = -htl_ - Atl_ * x2_;
        t2_ += htl_.dot(z2l_);
      }
    }
    const double mu = (sz + tau_ * kappa_) / (nu + 1);

    // Predictor (affine scaling): its right-hand side and Schur solve are
    // done (above, with x2's).
    FinishNewton(1.0, -tau_ * kappa_);
    const double alpha_a = StepLength(1.0);
    const double sigma = std::pow(std::max(0.0, 1.0 - alpha_a), 3);
    const double eta = 1.0 - sigma;
    // Corrector.
    for (BlockState& st : B_) {
      st.dsa = st.ds;
      st.dza = st.dz;
      SymProduct(st.dsa, st.dza, &st.dcomp);
      st.dcomp = -st.dcomp;
      st.dcomp.diagonal() -= st.lam.cwiseAbs2();
      st.dcomp.diagonal().array() += sigma * mu;
    }
    if (W_.k > 0) {
      W_.dsa = W_.ds;
      W_.dza = W_.dz;
      for (int p = 0; p < W_.k; ++p) {
        double* dc = W_.dcomp.data() + 3 * p;
        SvecSymProduct(W_.dsa.data() + 3 * p, W_.dza.data() + 3 * p, dc);
        dc[0] = -dc[0] - W_.lam[p](0) * W_.lam[p](0) + sigma * mu;
        dc[1] = -dc[1];
        dc[2] = -dc[2] - W_.lam[p](1) * W_.lam[p](1) + sigma * mu;
      }
    }
    if (nl > 0) {
      dsla_ = dsl_;
      dzla_ = dzl_;
      dcomp_lp_ = -laml_.cwiseAbs2() - dsla_.cwiseProduct(dzla_);
      dcomp_lp_.array() += sigma * mu;
    }
    const double dka = dkappa_, dta = dtau_;
    SolveNewton(eta, -tau_ * kappa_ - dta * dka + sigma * mu);
    // alpha = min(1, gamma amax), gamma the fraction of the way to the
    // boundary: step_fraction (0.99) for an unblocked step (amax >= 1), down
    // to 0.9 for a blocked one, gamma = 0.9 + (step_fraction - 0.9) min(1,
    // amax), after SDPT3's step-length parameter 0.9 + 0.09 min(alpha_p,
    // alpha_d) (Toh, Todd & Tutuncu, 1999): a blocked step stops further from
    // the boundary and keeps the iterate central. (alpha = 1 exactly when
    // amax >= 1 / step_fraction, so amax is needed only below that.) On 100
    // seeded instances per class and size (200 DAQ margins) against a fixed
    // 0.99: iterations QUARCH (19) 11.42 -> 11.10 (4 views), +-0.5 % at 8-64;
    // LM step (22) 16.71 -> 15.00 (4 views), -2 .. -5 % at 8-64, fully solved
    // (not kSolvedInaccurate) 80 -> 84 (4 views), 95 -> 99 (32), 96 -> 100
    // (64); DAQ 14.43 -> 13.94. (A fixed 0.98 or 0.985 gained about half as
    // much; 0.995 and 0.999 took more iterations.)
    const double gamma_min = std::min(0.9, o_.step_fraction);
    const double amax = StepLength(1.0 / o_.step_fraction);
    const double gamma = gamma_min + (o_.step_fraction - gamma_min) * std::min(1.0, amax);
    double alpha = std::min(1.0, gamma * amax);
    if (o_.verbose) {
      std::printf("    step: predictor %.4f sigma %.2e corrector max %.4f taken %.4f\n", alpha_a,
                  sigma, amax, alpha);
    }
    if (!(alpha > 1e-12)) {
      return finish(SdpStatus::kNumericalError, "step length too small", it);
    }

    // Update: all new scalings first, so that a failure leaves the iterate intact.
    // Backtrack (halve the step) if rounding makes a new iterate indefinite.
    bool scaled = false;
    for (int bt = 0; bt < 8 && !scaled; ++bt, alpha *= 0.5) {
      scaled = true;
      // Runs of consecutive blocks of the same size 3..8 up to kMaxLanes at
      // a time (NtScalingGroup: the same results as NtScaling block by
      // block).
      constexpr size_t kMaxLanes = 4;
      for (size_t k = 0; k < B_.size() && scaled;) {
        BlockState& st = B_[k];
        size_t run = 1;
        if (st.n >= 3 && st.n <= 8) {
          while (run < kMaxLanes && k + run < B_.size() && B_[k + run].n == st.n) ++run;
        }
        BlockState* group[kMaxLanes];
        for (size_t l = 0; l < run; ++l) group[l] = &B_[k + l];
        switch (run) {
          case 4: scaled = NtScalingGroup<4>(group, alpha); break;
          case 3: scaled = NtScalingGroup<3>(group, alpha); break;
          case 2: scaled = NtScalingGroup<2>(group, alpha); break;
          default:
            scaled = NtScaling(st.lam, st.ds, st.dz, alpha, &st.r_new, &st.Q_new, &st.lam_new);
        }
        k += run;
      }
      // The batch kLanes blocks at a time (NtScaling2Lanes), each block
      // that needs it through NtScalingT: the same results as NtScalingT
      // block by block.
      constexpr int kLanes = 4;
      for (int p = 0; p < W_.k && scaled; p += kLanes) {
        const int lanes = std::min(kLanes, W_.k - p);
        Eigen::Matrix2d S[kLanes], Z[kLanes];
        for (int l = 0; l < lanes; ++l) {
          S[l] = alpha * Unsvec(W_.ds.data() + 3 * (p + l));
          Z[l] = alpha * Unsvec(W_.dz.data() + 3 * (p + l));
          S[l].diagonal() += W_.lam[p + l];
          Z[l].diagonal() += W_.lam[p + l];
        }
        bool ok[kLanes];
        NtScaling2Lanes<kLanes>(S, Z, lanes, &W_.r_new[p], &W_.Q_new[p], &W_.lam_new[p], ok);
        for (int l = 0; l < lanes && scaled; ++l) {
          if (!ok[l]) {
            scaled = NtScalingT(S[l], Z[l], &W_.r_new[p + l], &W_.Q_new[p + l], &W_.lam_new[p + l]);
          }
        }
      }
      if (scaled) break;
    }
    if (!scaled) {
      return finish(SdpStatus::kNumericalError, "scaling update failed (loss of definiteness)", it);
    }
    for (size_t k = 0; k < B_.size(); ++k) {
      BlockState& st = B_[k];
      st.lam = st.lam_new;
      UpdateScaling(st.r_new, st.Q_new, st.lam, &st.r, &st.Q, &st.s, &st.z);
    }
    for (int p = 0; p < W_.k; ++p) {
      W_.lam[p] = W_.lam_new[p];
      W_.SetReciprocals(p);
      W_.r[p] = W_.r[p] * W_.r_new[p];
      W_.Q[p] = W_.Q_new[p] * W_.Q[p];
      SvecRLRt(W_.r[p], W_.lam[p], W_.s.data() + 3 * p);
      SvecRLRt(W_.Q[p].transpose(), W_.lam[p], W_.z.data() + 3 * p);
    }
    if (nl > 0) {
      sl_ = rl_.cwiseProduct(laml_ + alpha * dsl_);
      zl_ = (laml_ + alpha * dzl_).cwiseQuotient(rl_);
      rl_ = sl_.cwiseQuotient(zl_).cwiseSqrt();
      laml_ = sl_.cwiseProduct(zl_).cwiseSqrt();
    }
    x_ += alpha * dx_;
    tau_ += alpha * dtau_;
    kappa_ += alpha * dkappa_;
  }
}

}  // namespace

ConeSolution SolveCone(const ConeProblem& P0, const SdpOptions& options) {
  // Ruiz equilibration (as factors, see ConeScaling): per pass, each block's
  // rows and columns by D_k = diag(1 / sqrt(largest |entry| of the row over
  // the block's coefficient matrices)), a congruence that keeps S_k >= 0,
  // each LP row likewise, then each variable by 1 / sqrt(its largest
  // |coefficient|); then c and h normalised (gamma, rho).
  const int m = P0.m;
  const int nb = static_cast<int>(P0.blocks.size());
  ConeScaling sc;
  sc.d = VectorXd::Ones(m);
  sc.offset.resize(nb);
  int rows = 0, max_block = 0;
  for (int k = 0; k < nb; ++k) {
    sc.offset[k] = rows;
    rows += P0.blocks[k].n;
    max_block = std::max(max_block, P0.blocks[k].n);
  }
  sc.beta = VectorXd::Ones(rows);
  sc.beta_lp = VectorXd::Ones(P0.num_lp());
  if (options.scale) {
    VectorXd f(max_block), colmax(m);
    for (int pass = 0; pass < options.scaling_passes; ++pass) {
      // The current scaled coefficient (r, c) of block k, variable j, in
      // absolute value: beta_r beta_c |C_kj(r, c)| d_j.
      for (int k = 0; k < nb; ++k) {
        const ConeBlock& b = P0.blocks[k];
        double* beta = sc.beta.data() + sc.offset[k];
        for (int r = 0; r < b.n; ++r) {
          double rmax = 0.0;
          for (size_t j = 0; j < b.vars.size(); ++j) {
            const MatrixXd& C = b.coef[j];
            const double dj = sc.d(b.vars[j]);
            for (int c = 0; c < b.n; ++c) rmax = std::max(rmax, beta[r] * beta[c] * std::abs(C(r, c)) * dj);
          }
          f(r) = rmax > 0 ? 1.0 / std::sqrt(rmax) : 1.0;
        }
        for (int r = 0; r < b.n; ++r) beta[r] *= f(r);
      }
      for (int l = 0; l < P0.num_lp(); ++l) {
        double rmax = 0.0;
        for (int i = 0; i < m; ++i) rmax = std::max(rmax, sc.ScaledLpEntry(P0.A_lp, l, i));
        if (rmax > 0) sc.beta_lp(l) *= 1.0 / std::sqrt(rmax);
      }
      // Column maxima after the row scaling.
      colmax.setZero();
      for (int k = 0; k < nb; ++k) {
        const ConeBlock& b = P0.blocks[k];
        for (size_t j = 0; j < b.vars.size(); ++j) {
          const int v = b.vars[j];
          colmax(v) = std::max(colmax(v), sc.MaxScaledEntry(k, b.coef[j], sc.d(v)));
        }
      }
      for (int l = 0; l < P0.num_lp(); ++l) {
        for (int i = 0; i < m; ++i) colmax(i) = std::max(colmax(i), sc.ScaledLpEntry(P0.A_lp, l, i));
      }
      for (int i = 0; i < m; ++i) {
        if (colmax(i) > 0) sc.d(i) *= 1.0 / std::sqrt(colmax(i));
      }
    }
  }
  if (options.scale) {
    const double gamma = m > 0 ? P0.c.cwiseProduct(sc.d).cwiseAbs().maxCoeff() : 0.0;
    if (gamma > 0) sc.gamma = gamma;
    double rho = 0.0;
    for (int l = 0; l < P0.num_lp(); ++l) rho = std::max(rho, sc.beta_lp(l) * std::abs(P0.h_lp(l)));
    for (int k = 0; k < nb; ++k) rho = std::max(rho, sc.MaxScaledEntry(k, P0.blocks[k].h, 1.0));
    if (rho > 0) sc.rho = rho;
  }
  const double gamma = sc.gamma, rho = sc.rho;

  ConeSolution s = max_block <= kMaxSmallBlock ? Ipm<SmallMat, SmallVec>(P0, sc, options).Run()
                                               : Ipm<MatrixXd, VectorXd>(P0, sc, options).Run();

  // Undo: x = rho d .* x^ (a ray: d .* x^), Z_k = gamma beta_k Z^_k.
  if (s.status == SdpStatus::kDualInfeasible) {
    s.x = s.x.cwiseProduct(sc.d);
    const double cx = P0.c.dot(s.x);
    if (cx < 0) s.x /= -cx;
  } else {
    s.x = rho * s.x.cwiseProduct(sc.d);
  }
  for (size_t k = 0; k < s.z.size(); ++k) {
    const double* beta = sc.Beta(static_cast<int>(k));
    MatrixXd& Z = s.z[k];
    for (int c = 0; c < Z.cols(); ++c) {
      for (int r = 0; r < Z.rows(); ++r) Z(r, c) *= gamma * beta[r] * beta[c];
    }
  }
  if (s.z_lp.size() > 0) s.z_lp = gamma * s.z_lp.cwiseProduct(sc.beta_lp);
  if (s.status == SdpStatus::kPrimalInfeasible) {
    double hz = P0.num_lp() > 0 ? P0.h_lp.dot(s.z_lp) : 0.0;
    for (size_t k = 0; k < s.z.size(); ++k) hz += P0.blocks[k].h.cwiseProduct(s.z[k]).sum();
    if (hz < 0) {
      for (MatrixXd& Z : s.z) Z /= -hz;
      s.z_lp /= -hz;
    }
  }
  s.primal_objective *= gamma * rho;
  s.dual_objective *= gamma * rho;
  s.gap *= gamma * rho;
  return s;
}

}  // namespace sdp_internal
}  // namespace quarch

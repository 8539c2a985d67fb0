// The Nesterov-Todd scaling update of one semidefinite block (the
// interior-point method's per-block kernel, calib/sdp/sdp_ipm.cc), in a
// header so that its closed forms for 2x2 blocks and their lane-parallel
// form are tested against each other directly (tests/sdp/nt_scaling_test.cc).
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "calib/sdp/small_eigen.h"

namespace quarch {
namespace sdp_internal {

// The lower Cholesky factor L L' = A of a fixed-size symmetric positive
// definite matrix (A's lower triangle read; L's strict upper triangle set to
// zero), by columns (Golub & Van Loan, Matrix Computations, Alg. 4.2.2).
// False if a pivot is not positive (or not a number). Eigen's LLT, which
// this replaces in the scaling update, spent ~860 instructions on a 6x6
// factor (its copy of A, the L1 norm it keeps for rcond(), its blocked
// driver); this is the same unblocked algorithm written out, with one
// reciprocal per column instead of a division per entry.
template <int N>
bool CholeskyLowerFixed(const Eigen::Matrix<double, N, N>& A, Eigen::Matrix<double, N, N>* L) {
  for (int j = 0; j < N; ++j) {
    double d = A(j, j);
    for (int k = 0; k < j; ++k) d -= (*L)(j, k) * (*L)(j, k);
    if (!(d > 0.0)) return false;
    const double ljj = std::sqrt(d);
    const double inv = 1.0 / ljj;
    (*L)(j, j) = ljj;
    for (int i = 0; i < j; ++i) (*L)(i, j) = 0.0;
    for (int i = j + 1; i < N; ++i) {
      double t = A(i, j);
      for (int k = 0; k < j; ++k) t -= (*L)(i, k) * (*L)(j, k);
      (*L)(i, j) = t * inv;
    }
  }
  return true;
}

// NT scaling of (s~, z~): s~ = r~ L r~', z~ = Q~' L Q~. Returns false on failure.
// With s~ = Ls Ls', z~ = Lz Lz' and the SVD Lz' Ls = U L V': r~ = Ls V L^-1/2,
// Q~ = L^-1/2 U' Lz' (CVXOPT's update). The SVD is taken from the symmetric
// eigendecomposition P'P = V L^2 V' (P = Lz' Ls), U = P V L^-1, which is 2-3x
// cheaper than a Jacobi SVD for these sizes; it is exact up to a relative
// error ~ eps * (L_max / L_min)^2 in the small singular values, so the
// Jacobi SVD of P is used instead when L_min / L_max < 1e-3 (on the central
// path all L_i equal sqrt(mu), so this is the rare case).
// Eigen-decomposition A = V diag(ev) V' of a symmetric 2x2 matrix by one
// Jacobi rotation (Golub & Van Loan, Matrix Computations, 8.5.2: the
// rotation that zeroes the off-diagonal entry, t = tan theta the smaller
// root of t^2 + 2 tau t - 1 = 0), ev ascending. Exact up to rounding, and
// several times cheaper than the general tridiagonal QR for this size (the
// QUARCH LMIs (11) / (15) are 2x2: one NT scaling per pair per iteration).
inline void SymmetricEigen2(const Eigen::Matrix2d& A, Eigen::Vector2d* ev, Eigen::Matrix2d* V) {
  const double a = A(0, 0), b = 0.5 * (A(0, 1) + A(1, 0)), c = A(1, 1);
  double cs = 1.0, sn = 0.0, l0 = a, l1 = c;
  if (b != 0.0) {
    // sqrt(1 + tau^2) without std::hypot (several times slower; this runs
    // once per 2x2 block per iteration): tau^2 overflows only for
    // |tau| > 1e154, where sqrt(1 + tau^2) = |tau| to double precision.
    const double tau = (c - a) / (2.0 * b);
    const double at = std::abs(tau);
    const double t = (tau >= 0 ? 1.0 : -1.0) / (at + (at < 1e150 ? std::sqrt(1.0 + at * at) : at));
    cs = 1.0 / std::sqrt(1.0 + t * t);  // |t| <= 1
    sn = t * cs;
    l0 = a - t * b;
    l1 = c + t * b;
  }
  // Columns (cs, -sn) and (sn, cs) are the eigenvectors of l0 and l1.
  if (l0 <= l1) {
    *ev << l0, l1;
    *V << cs, sn, -sn, cs;
  } else {
    *ev << l1, l0;
    *V << sn, cs, cs, -sn;
  }
}

// NtScalingT for 2x2 blocks (the QUARCH LMIs; one per block and iteration)
// in scalar closed form, from the Cholesky factors Ls, Lz of S~, Z~: the same
// formulas (P = Lz' Ls, the Jacobi rotation of P'P (SymmetricEigen2), lam,
// r~ = Ls V L^-1/2, Q~ = L^-1/2 U' Lz', U = P V L^-1), written out on the
// entries instead of Eigen's 2x2 products and vectors (which cost ~1.3x the
// time of this in a microbenchmark). Returns false when P'P is too
// ill-conditioned for its eigenvectors (lam_min / lam_max < 1e-3: NtScalingT
// then takes the Jacobi SVD of P).
template <typename BMat, typename BVec>
bool NtScaling2(const Eigen::Matrix2d& Ls, const Eigen::Matrix2d& Lz, BMat* rt, BMat* Qt,
                BVec* lam) {
  const double a0 = Ls(0, 0), a1 = Ls(1, 0), a2 = Ls(1, 1);
  const double b0 = Lz(0, 0), b1 = Lz(1, 0), b2 = Lz(1, 1);
  const double P00 = b0 * a0 + b1 * a1, P01 = b1 * a2, P10 = b2 * a1, P11 = b2 * a2;
  const double q00 = P00 * P00 + P10 * P10, q01 = P00 * P01 + P10 * P11,
               q11 = P01 * P01 + P11 * P11;  // P'P
  Eigen::Matrix2d PtP, V;
  PtP << q00, q01, q01, q11;
  Eigen::Vector2d ev;  // ascending
  SymmetricEigen2(PtP, &ev, &V);
  const double e0 = ev(0), e1 = ev(1);
  const double V00 = V(0, 0), V01 = V(0, 1), V10 = V(1, 0), V11 = V(1, 1);
  if (!(e0 > 1e-6 * e1) || !std::isfinite(e1)) return false;
  const double L0 = std::sqrt(e0), L1 = std::sqrt(e1);
  const double i0 = 1.0 / std::sqrt(L0), i1 = 1.0 / std::sqrt(L1);  // L^-1/2
  const double il0 = i0 * i0, il1 = i1 * i1;
  const double U00 = (P00 * V00 + P01 * V10) * il0, U01 = (P00 * V01 + P01 * V11) * il1;
  const double U10 = (P10 * V00 + P11 * V10) * il0, U11 = (P10 * V01 + P11 * V11) * il1;
  lam->resize(2);
  rt->resize(2, 2);
  Qt->resize(2, 2);
  (*lam)(0) = L0;
  (*lam)(1) = L1;
  (*rt)(0, 0) = a0 * V00 * i0;
  (*rt)(1, 0) = (a1 * V00 + a2 * V10) * i0;
  (*rt)(0, 1) = a0 * V01 * i1;
  (*rt)(1, 1) = (a1 * V01 + a2 * V11) * i1;
  (*Qt)(0, 0) = i0 * U00 * b0;
  (*Qt)(0, 1) = i0 * (U00 * b1 + U10 * b2);
  (*Qt)(1, 0) = i1 * U01 * b0;
  (*Qt)(1, 1) = i1 * (U01 * b1 + U11 * b2);
  return true;
}

// NtScalingT's scaling from the eigendecomposition P'P = V diag(ev) V'
// (ev ascending); false (nothing set) when P'P is too ill-conditioned for
// it (ev_min / ev_max <= 1e-6: NtScalingT then takes the Jacobi SVD of P).
template <typename Mat, typename Vec, typename BMat, typename BVec>
bool NtScalingFromEigen(const Mat& P, const Mat& Ls, const Mat& Lz, const Vec& ev, const Mat& V,
                        BMat* rt, BMat* Qt, BVec* lam) {
  const double emax = ev(ev.size() - 1);
  if (!(ev(0) > 1e-6 * emax && std::isfinite(emax))) return false;
  *lam = ev.cwiseSqrt();
  const BVec isq = lam->cwiseSqrt().cwiseInverse();
  const BVec il = isq.cwiseAbs2();  // 1 / lam
  const Mat U = P * V * il.asDiagonal();
  *rt = Ls * V * isq.asDiagonal();
  *Qt = isq.asDiagonal() * U.transpose() * Lz.transpose();
  return true;
}

template <typename Mat, typename BMat, typename BVec>
bool NtScalingT(const Mat& S, const Mat& Z, BMat* rt, BMat* Qt, BVec* lam) {
  constexpr bool k2x2 = Mat::RowsAtCompileTime == 2 && Mat::ColsAtCompileTime == 2;
  Mat Ls, Lz;
  if constexpr (k2x2) {
    // The Cholesky factors in closed form (the same factors as Eigen's LLT,
    // whose out-of-line call dominated the 2x2 blocks' scaling update), then
    // NtScaling2, or the Jacobi SVD below when P'P is ill-conditioned.
    auto chol = [](const Mat& A, Mat* L) {
      if (!(A(0, 0) > 0)) return false;
      const double l00 = std::sqrt(A(0, 0)), l10 = A(1, 0) / l00;
      const double d = A(1, 1) - l10 * l10;
      if (!(d > 0)) return false;
      *L << l00, 0.0, l10, std::sqrt(d);
      return true;
    };
    if (!chol(S, &Ls) || !chol(Z, &Lz)) return false;
    if (NtScaling2(Ls, Lz, rt, Qt, lam)) return true;
  } else if constexpr (Mat::RowsAtCompileTime != Eigen::Dynamic) {
    if (!CholeskyLowerFixed(S, &Ls) || !CholeskyLowerFixed(Z, &Lz)) return false;
  } else {
    Eigen::LLT<Mat> ls(S), lz(Z);
    if (ls.info() != Eigen::Success || lz.info() != Eigen::Success) return false;
    Ls = ls.matrixL();
    Lz = lz.matrixL();
  }
  const Mat P = Lz.transpose() * Ls;
  if constexpr (!k2x2) {
    // P'P = V diag(ev) V', ev ascending: SymmetricEigenFixed for 3x3 .. 8x8
    // (small_eigen.h), Eigen's symmetric eigensolver otherwise.
    constexpr int N = Mat::RowsAtCompileTime;
    const Mat PtP = P.transpose() * P;
    Mat V;
    Eigen::Matrix<double, N, 1> ev;
    bool ok = true;
    bool done = false;
    if constexpr (N >= 3 && N <= 8) done = SymmetricEigenFixed<N>(PtP, &ev, &V);
    if (!done) {
      Eigen::SelfAdjointEigenSolver<Mat> es(PtP);
      ok = es.info() == Eigen::Success;
      if (ok) {
        ev = es.eigenvalues();
        V = es.eigenvectors();
      }
    }
    if (ok && NtScalingFromEigen(P, Ls, Lz, ev, V, rt, Qt, lam)) return true;
  }
  Eigen::JacobiSVD<Mat> svd(P, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *lam = svd.singularValues();
  if (!(lam->minCoeff() > 0) || !lam->allFinite()) return false;
  const BVec isq = lam->cwiseSqrt().cwiseInverse();
  *rt = Ls * svd.matrixV() * isq.asDiagonal();
  *Qt = isq.asDiagonal() * svd.matrixU().transpose() * Lz.transpose();
  return true;
}

// NtScalingT for L blocks of the same size N = 3..8 at once, their
// eigendecompositions of P'P interleaved (SymmetricEigenLanes<N, L>): lane
// l's results are bit for bit NtScalingT(S[l], Z[l], ...)'s when done[l];
// done[l] false: block l needs NtScalingT itself (a Cholesky factor failed,
// in any lane, the QR iteration did not converge, or P'P is too
// ill-conditioned for its eigenvectors), and its outputs are not set.
template <int N, int L, typename BMat, typename BVec>
void NtScalingTLanes(const Eigen::Matrix<double, N, N>* S, const Eigen::Matrix<double, N, N>* Z,
                     BMat* const* rt, BMat* const* Qt, BVec* const* lam, bool* done) {
  using Mat = Eigen::Matrix<double, N, N>;
  using Vec = Eigen::Matrix<double, N, 1>;
  Mat Ls[L], Lz[L], P[L], PtP[L], V[L];
  Vec ev[L];
  for (int l = 0; l < L; ++l) {
    if (!CholeskyLowerFixed(S[l], &Ls[l]) || !CholeskyLowerFixed(Z[l], &Lz[l])) {
      for (int i = 0; i < L; ++i) done[i] = false;  // (rare: all through NtScalingT)
      return;
    }
    P[l] = Lz[l].transpose() * Ls[l];
    PtP[l] = P[l].transpose() * P[l];
  }
  const Mat* a[L];
  Vec* e[L];
  Mat* v[L];
  for (int l = 0; l < L; ++l) {
    a[l] = &PtP[l];
    e[l] = &ev[l];
    v[l] = &V[l];
  }
  bool ok[L];
  SymmetricEigenLanes<N, L>(a, e, v, ok);
  for (int l = 0; l < L; ++l) {
    done[l] = ok[l] && NtScalingFromEigen(P[l], Ls[l], Lz[l], ev[l], V[l], rt[l], Qt[l], lam[l]);
  }
}

// NtScalingT's 2x2 path (the closed-form Cholesky factors, then NtScaling2)
// for kLanes blocks at once: lane l of every array below is block l, and
// each lane goes through exactly NtScaling2's operations in the same order
// (the branches of SymmetricEigen2 and of the eigenvalue order become
// lane-wise selects), so its results are bit for bit NtScalingT's. The
// square roots and divisions, most of the scaling update's time, run as
// packet operations (Eigen's packet math: SSE2 / NEON) over independent
// lanes, so that the long chain of dependent square roots and divisions of
// one block no longer sets the pace. Blocks 0 .. lanes - 1 are used (the
// others are identities); ok[l] false: block l needs NtScalingT itself (a
// Cholesky factor failed, or P'P is too ill-conditioned for NtScaling2 and
// NtScalingT takes its Jacobi SVD path), and its outputs are not set.
template <int kLanes>
void NtScaling2Lanes(const Eigen::Matrix2d* S, const Eigen::Matrix2d* Z, int lanes,
                     Eigen::Matrix2d* rt, Eigen::Matrix2d* Qt, Eigen::Vector2d* lam, bool* ok) {
  using A = Eigen::Array<double, kLanes, 1>;
  auto gather = [&](const Eigen::Matrix2d* M, int i, int j) {
    A v = A::Constant(i == j ? 1.0 : 0.0);
    for (int l = 0; l < lanes; ++l) v(l) = M[l](i, j);
    return v;
  };
  // The Cholesky factors (NtScalingT's chol).
  const A s00 = gather(S, 0, 0), s10 = gather(S, 1, 0), s11 = gather(S, 1, 1);
  const A z00 = gather(Z, 0, 0), z10 = gather(Z, 1, 0), z11 = gather(Z, 1, 1);
  const A a0 = s00.sqrt(), a1 = s10 / a0, ds = s11 - a1 * a1, a2 = ds.sqrt();
  const A b0 = z00.sqrt(), b1 = z10 / b0, dz = z11 - b1 * b1, b2 = dz.sqrt();
  // NtScaling2.
  const A P00 = b0 * a0 + b1 * a1, P01 = b1 * a2, P10 = b2 * a1, P11 = b2 * a2;
  const A q00 = P00 * P00 + P10 * P10, q01 = P00 * P01 + P10 * P11, q11 = P01 * P01 + P11 * P11;
  // SymmetricEigen2 of P'P = [q00 q01; q01 q11].
  const A ea = q00, eb = 0.5 * (q01 + q01), ec = q11;
  const A tau = (ec - ea) / (2.0 * eb);
  const A at = tau.abs();
  const A sgn = (tau >= 0.0).select(A::Constant(1.0), A::Constant(-1.0));
  const A root = (at < 1e150).select((1.0 + at * at).sqrt(), at);
  const A t = sgn / (at + root);
  const A cs_r = 1.0 / (1.0 + t * t).sqrt();
  const A sn_r = t * cs_r;
  const A l0_r = ea - t * eb, l1_r = ec + t * eb;
  const auto rotated = (eb != 0.0);
  const A cs = rotated.select(cs_r, A::Constant(1.0)), sn = rotated.select(sn_r, A::Zero());
  const A l0 = rotated.select(l0_r, ea), l1 = rotated.select(l1_r, ec);
  const auto in_order = (l0 <= l1);
  const A e0 = in_order.select(l0, l1), e1 = in_order.select(l1, l0);
  const A V00 = in_order.select(cs, sn), V01 = in_order.select(sn, cs);
  const A V10 = in_order.select(-sn, cs), V11 = in_order.select(cs, -sn);
  const A L0 = e0.sqrt(), L1 = e1.sqrt();
  const A i0 = 1.0 / L0.sqrt(), i1 = 1.0 / L1.sqrt();
  const A il0 = i0 * i0, il1 = i1 * i1;
  const A U00 = (P00 * V00 + P01 * V10) * il0, U01 = (P00 * V01 + P01 * V11) * il1;
  const A U10 = (P10 * V00 + P11 * V10) * il0, U11 = (P10 * V01 + P11 * V11) * il1;
  const A r00 = a0 * V00 * i0, r10 = (a1 * V00 + a2 * V10) * i0;
  const A r01 = a0 * V01 * i1, r11 = (a1 * V01 + a2 * V11) * i1;
  const A Q00 = i0 * U00 * b0, Q01 = i0 * (U00 * b1 + U10 * b2);
  const A Q10 = i1 * U01 * b0, Q11 = i1 * (U01 * b1 + U11 * b2);
  for (int l = 0; l < lanes; ++l) {
    // NtScalingT's and NtScaling2's tests.
    ok[l] = s00(l) > 0 && ds(l) > 0 && z00(l) > 0 && dz(l) > 0 && e0(l) > 1e-6 * e1(l) &&
            std::isfinite(e1(l));
    if (!ok[l]) continue;
    lam[l] << L0(l), L1(l);
    rt[l] << r00(l), r01(l), r10(l), r11(l);
    Qt[l] << Q00(l), Q01(l), Q10(l), Q11(l);
  }
}

}  // namespace sdp_internal
}  // namespace quarch

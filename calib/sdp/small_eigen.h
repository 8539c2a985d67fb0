// Symmetric eigendecomposition of small fixed-size matrices (N = 3..8), for
// the interior-point core's per-block kernels (the NT scaling's P'P and the
// step length's smallest eigenvalue).
//
// Algorithm: Householder reduction to tridiagonal form (Golub & Van Loan,
// Matrix Computations, 4th ed., Alg. 5.1.1 and 8.3.1), the orthogonal factor
// accumulated backwards, then implicit symmetric QR steps with the Wilkinson
// shift (Alg. 8.3.2) and deflation of negligible subdiagonal entries
// (|e_i| <= eps (|d_i| + |d_i+1|), Sec. 8.3.5), the Givens rotations applied
// to the accumulated factor.
//
// Why not Eigen::SelfAdjointEigenSolver: it is the same algorithm, but its
// QR steps and rotations run on dynamic-size code paths whatever the matrix
// size; on 4x4 to 8x8 matrices this version, on fixed-size arrays, takes
// 0.6-0.7x its time with the same residuals (~2e-15 relative, orthogonality
// ~5e-15), and the eigensolves were ~20 % of the DAQ margin problem's and the
// LM step's solve time. Tests: tests/sdp/small_eigen_test.cc.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

namespace quarch {
namespace sdp_internal {

// The smallest eigenvalue of the symmetric 2x2 matrix [a b; b c], closed
// form (accurate to ~eps times the largest eigenvalue's magnitude, as the
// general solvers).
inline double SmallestEigenvalue2(double a, double b, double c) {
  return 0.5 * (a + c) - std::sqrt(0.25 * (a - c) * (a - c) + b * b);
}

// A = Q T Q' with T tridiagonal (diagonal d, subdiagonal e[0..N-2]); a is
// overwritten; q filled when `vectors`.
template <int N>
void TridiagonalizeFixed(double (&a)[N][N], double (&d)[N], double (&e)[N], double (&q)[N][N],
                         bool vectors) {
  static_assert(N >= 3, "use the closed forms for N < 3");
  double house[N][N];  // Householder vector of step k (v(0) = 1) in house[k]
  double betas[N];
  for (int k = 0; k + 2 < N; ++k) {
    const int m = N - k - 1;  // the reflected part: x = a[k+1..N-1][k]
    double* v = house[k];
    double sigma = 0.0;
    for (int i = 1; i < m; ++i) sigma += a[k + 1 + i][k] * a[k + 1 + i][k];
    const double x0 = a[k + 1][k];
    v[0] = 1.0;
    for (int i = 1; i < m; ++i) v[i] = a[k + 1 + i][k];
    double beta = 0.0;
    double alpha = x0;  // the new subdiagonal entry: (I - beta v v') x = alpha e_1
    if (sigma > 0.0) {
      const double mu = std::sqrt(x0 * x0 + sigma);
      const double v0 = x0 <= 0.0 ? x0 - mu : -sigma / (x0 + mu);
      beta = 2.0 * v0 * v0 / (sigma + v0 * v0);
      for (int i = 1; i < m; ++i) v[i] /= v0;
      alpha = mu;
    }
    betas[k] = beta;
    d[k] = a[k][k];
    e[k] = alpha;
    if (beta != 0.0) {
      // A22 <- H A22 H = A22 - v w' - w v', p = beta A22 v, w = p - (beta p'v / 2) v.
      double p[N], w[N];
      double pv = 0.0;
      for (int i = 0; i < m; ++i) {
        double s = 0.0;
        for (int j = 0; j < m; ++j) s += a[k + 1 + i][k + 1 + j] * v[j];
        p[i] = beta * s;
        pv += p[i] * v[i];
      }
      for (int i = 0; i < m; ++i) w[i] = p[i] - 0.5 * beta * pv * v[i];
      for (int i = 0; i < m; ++i) {
        for (int j = 0; j < m; ++j) a[k + 1 + i][k + 1 + j] -= v[i] * w[j] + w[i] * v[j];
      }
    }
  }
  d[N - 2] = a[N - 2][N - 2];
  e[N - 2] = a[N - 1][N - 2];
  d[N - 1] = a[N - 1][N - 1];
  e[N - 1] = 0.0;
  if (!vectors) return;
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) q[i][j] = i == j ? 1.0 : 0.0;
  }
  // Q = H_0 H_1 ... H_{N-3}, applied backwards (each H_k touches rows and
  // columns k+1.. only).
  for (int k = N - 3; k >= 0; --k) {
    const double beta = betas[k];
    if (beta == 0.0) continue;
    const int m = N - k - 1;
    const double* v = house[k];
    for (int j = 0; j < m; ++j) {
      double s = 0.0;
      for (int i = 0; i < m; ++i) s += v[i] * q[k + 1 + i][k + 1 + j];
      s *= beta;
      for (int i = 0; i < m; ++i) q[k + 1 + i][k + 1 + j] -= s * v[i];
    }
  }
}

// SymmetricEigenFixed for L matrices at once (L = 1 is SymmetricEigenFixed
// itself): lane l is A[l]'s decomposition, through exactly the operations
// of a single one in the same order, so that its results are bit for bit
// the same. The implicit QR steps are a chain of dependent rotations, each
// waiting for a square root and a division; the lanes' chains are
// interleaved rotation by rotation so that their latencies overlap (the
// NT scaling update of up to four blocks of the same size,
// NtScalingTLanes).
// ok[l] false: lane l's QR iteration did not converge (30 N steps; ev[l],
// V[l] not set). V null: eigenvalues only.
template <int N, int L>
void SymmetricEigenLanes(const Eigen::Matrix<double, N, N>* const* A,
                         Eigen::Matrix<double, N, 1>* const* ev,
                         Eigen::Matrix<double, N, N>* const* V, bool* ok) {
  const bool vectors = V != nullptr;
  double a[L][N][N], q[L][N][N], d[L][N], e[L][N];
  int end[L], steps[L];
  for (int l = 0; l < L; ++l) {
    for (int i = 0; i < N; ++i) {
      for (int j = 0; j < N; ++j) a[l][i][j] = 0.5 * ((*A[l])(i, j) + (*A[l])(j, i));
    }
    TridiagonalizeFixed<N>(a[l], d[l], e[l], q[l], vectors);
    end[l] = N - 1;
    steps[l] = 0;
    ok[l] = true;
  }
  constexpr double kEps = 0.5 * std::numeric_limits<double>::epsilon();  // unit roundoff
  for (;;) {
    int start[L], len[L];
    double x[L], z[L];
    int max_len = 0;
    for (int l = 0; l < L; ++l) {
      len[l] = 0;
      if (end[l] <= 0 || !ok[l]) continue;
      double* dl = d[l];
      double* el = e[l];
      for (int i = 0; i < end[l]; ++i) {
        if (std::abs(el[i]) <= kEps * (std::abs(dl[i]) + std::abs(dl[i + 1]))) el[i] = 0.0;
      }
      while (end[l] > 0 && el[end[l] - 1] == 0.0) --end[l];
      if (end[l] == 0) continue;
      if (steps[l] >= 30 * N) {
        ok[l] = false;
        continue;
      }
      ++steps[l];
      const int en = end[l];
      int st = en - 1;
      while (st > 0 && el[st - 1] != 0.0) --st;
      start[l] = st;
      // Wilkinson shift: the eigenvalue of the trailing 2x2 closer to d[end].
      const double td = 0.5 * (dl[en - 1] - dl[en]);
      const double e2 = el[en - 1] * el[en - 1];
      const double shift = dl[en] - e2 / (td + (td >= 0.0 ? 1.0 : -1.0) * std::sqrt(td * td + e2));
      x[l] = dl[st] - shift;
      z[l] = el[st];
      len[l] = en - st;
      max_len = std::max(max_len, len[l]);
    }
    if (max_len == 0) break;
    // Implicit QR step on rows start..end of each lane: chase the bulge with
    // Givens rotations G_k = [c s; -s c] acting on rows / columns (k, k+1).
    for (int i = 0; i < max_len; ++i) {
      for (int l = 0; l < L; ++l) {
        if (i >= len[l]) continue;
        const int k = start[l] + i;
        double* dl = d[l];
        double* el = e[l];
        double c = 1.0, s = 0.0;
        // (c, s) = (x, -z) / sqrt(x^2 + z^2): one square root and one
        // division on the chain of dependent rotations (the forms with
        // t = -x / z or -z / x below take one division more: 0.93x the DAQ
        // margin problem's solve time with this); those, safe from overflow
        // and underflow, when x^2 + z^2 is outside [1e-300, 1e300].
        const double xl = x[l], zl = z[l];
        const double rr = xl * xl + zl * zl;
        if (rr >= 1e-300 && rr <= 1e300) {
          const double inv = 1.0 / std::sqrt(rr);
          c = xl * inv;
          s = -zl * inv;
        } else if (zl != 0.0) {
          if (std::abs(zl) > std::abs(xl)) {
            const double t = -xl / zl;
            s = 1.0 / std::sqrt(1.0 + t * t);
            c = s * t;
          } else {
            const double t = -zl / xl;
            c = 1.0 / std::sqrt(1.0 + t * t);
            s = c * t;
          }
        }
        const double dk = dl[k], ek = el[k], dk1 = dl[k + 1];
        const double u = c * dk - s * ek, w = c * ek - s * dk1;
        dl[k] = c * u - s * w;
        el[k] = s * u + c * w;
        dl[k + 1] = s * (s * dk + c * ek) + c * (s * ek + c * dk1);
        if (k > start[l]) el[k - 1] = c * el[k - 1] - s * zl;
        x[l] = el[k];
        if (k + 1 < end[l]) {
          z[l] = -s * el[k + 1];
          el[k + 1] *= c;
        }
        if (vectors) {
          for (int r = 0; r < N; ++r) {
            const double qa = q[l][r][k], qb = q[l][r][k + 1];
            q[l][r][k] = c * qa - s * qb;
            q[l][r][k + 1] = s * qa + c * qb;
          }
        }
      }
    }
  }
  for (int l = 0; l < L; ++l) {
    if (!ok[l]) continue;
    int order[N];
    for (int i = 0; i < N; ++i) order[i] = i;
    for (int i = 1; i < N; ++i) {  // insertion sort by eigenvalue
      const int k = order[i];
      int j = i - 1;
      for (; j >= 0 && d[l][order[j]] > d[l][k]; --j) order[j + 1] = order[j];
      order[j + 1] = k;
    }
    for (int i = 0; i < N; ++i) {
      (*ev[l])(i) = d[l][order[i]];
      if (vectors) {
        for (int r = 0; r < N; ++r) (*V[l])(r, i) = q[l][r][order[i]];
      }
    }
  }
}

// Eigenvalues of the symmetric part of A in ascending order into *ev, and
// (if V) the orthonormal eigenvectors as the columns of *V. Returns false if
// the QR iteration did not converge (30 N steps; not seen in practice): the
// caller then uses a general solver.
template <int N>
bool SymmetricEigenFixed(const Eigen::Matrix<double, N, N>& A, Eigen::Matrix<double, N, 1>* ev,
                         Eigen::Matrix<double, N, N>* V) {
  const Eigen::Matrix<double, N, N>* a[1] = {&A};
  Eigen::Matrix<double, N, 1>* e[1] = {ev};
  Eigen::Matrix<double, N, N>* v[1] = {V};
  bool ok[1];
  SymmetricEigenLanes<N, 1>(a, e, V != nullptr ? v : nullptr, ok);
  return ok[0];
}

}  // namespace sdp_internal
}  // namespace quarch

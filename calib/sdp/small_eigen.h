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

// Eigenvalues of the symmetric part of A in ascending order into *ev, and
// (if V) the orthonormal eigenvectors as the columns of *V. Returns false if
// the QR iteration did not converge (30 N steps; not seen in practice): the
// caller then uses a general solver.
template <int N>
bool SymmetricEigenFixed(const Eigen::Matrix<double, N, N>& A, Eigen::Matrix<double, N, 1>* ev,
                         Eigen::Matrix<double, N, N>* V) {
  const bool vectors = V != nullptr;
  double a[N][N], q[N][N], d[N], e[N];
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) a[i][j] = 0.5 * (A(i, j) + A(j, i));
  }
  TridiagonalizeFixed<N>(a, d, e, q, vectors);
  constexpr double kEps = 0.5 * std::numeric_limits<double>::epsilon();  // unit roundoff
  int end = N - 1;
  for (int steps = 0; end > 0; ++steps) {
    for (int i = 0; i < end; ++i) {
      if (std::abs(e[i]) <= kEps * (std::abs(d[i]) + std::abs(d[i + 1]))) e[i] = 0.0;
    }
    while (end > 0 && e[end - 1] == 0.0) --end;
    if (end == 0) break;
    if (steps >= 30 * N) return false;
    int start = end - 1;
    while (start > 0 && e[start - 1] != 0.0) --start;
    // Wilkinson shift: the eigenvalue of the trailing 2x2 closer to d[end].
    const double td = 0.5 * (d[end - 1] - d[end]);
    const double e2 = e[end - 1] * e[end - 1];
    const double shift = d[end] - e2 / (td + (td >= 0.0 ? 1.0 : -1.0) * std::sqrt(td * td + e2));
    // Implicit QR step on rows start..end: chase the bulge with Givens
    // rotations G_k = [c s; -s c] acting on rows / columns (k, k+1).
    double x = d[start] - shift, z = e[start];
    for (int k = start; k < end; ++k) {
      double c = 1.0, s = 0.0;
      // (c, s) = (x, -z) / sqrt(x^2 + z^2): one square root and one
      // division on the chain of dependent rotations (the forms with
      // t = -x / z or -z / x below take one division more: 0.93x the DAQ
      // margin problem's solve time with this); those, safe from overflow
      // and underflow, when x^2 + z^2 is outside [1e-300, 1e300].
      const double rr = x * x + z * z;
      if (rr >= 1e-300 && rr <= 1e300) {
        const double inv = 1.0 / std::sqrt(rr);
        c = x * inv;
        s = -z * inv;
      } else if (z != 0.0) {
        if (std::abs(z) > std::abs(x)) {
          const double t = -x / z;
          s = 1.0 / std::sqrt(1.0 + t * t);
          c = s * t;
        } else {
          const double t = -z / x;
          c = 1.0 / std::sqrt(1.0 + t * t);
          s = c * t;
        }
      }
      const double dk = d[k], ek = e[k], dk1 = d[k + 1];
      const double u = c * dk - s * ek, w = c * ek - s * dk1;
      d[k] = c * u - s * w;
      e[k] = s * u + c * w;
      d[k + 1] = s * (s * dk + c * ek) + c * (s * ek + c * dk1);
      if (k > start) e[k - 1] = c * e[k - 1] - s * z;
      x = e[k];
      if (k + 1 < end) {
        z = -s * e[k + 1];
        e[k + 1] *= c;
      }
      if (vectors) {
        for (int i = 0; i < N; ++i) {
          const double qa = q[i][k], qb = q[i][k + 1];
          q[i][k] = c * qa - s * qb;
          q[i][k + 1] = s * qa + c * qb;
        }
      }
    }
  }
  int order[N];
  for (int i = 0; i < N; ++i) order[i] = i;
  for (int i = 1; i < N; ++i) {  // insertion sort by eigenvalue
    const int k = order[i];
    int j = i - 1;
    for (; j >= 0 && d[order[j]] > d[k]; --j) order[j + 1] = order[j];
    order[j + 1] = k;
  }
  for (int i = 0; i < N; ++i) {
    (*ev)(i) = d[order[i]];
    if (vectors) {
      for (int r = 0; r < N; ++r) (*V)(r, i) = q[r][order[i]];
    }
  }
  return true;
}

}  // namespace sdp_internal
}  // namespace quarch

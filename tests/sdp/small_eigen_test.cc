// SymmetricEigenFixed (calib/sdp/small_eigen.h) against the definition
// (residual A V - V diag(ev), orthogonality, ascending order) and against
// Eigen's SelfAdjointEigenSolver, on random, clustered, repeated, diagonal,
// zero, rank-one, tridiagonal and badly scaled matrices of every size 3..8.
#include <random>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "calib/sdp/small_eigen.h"

namespace quarch {
namespace {

using sdp_internal::SymmetricEigenFixed;

template <int N>
using Mat = Eigen::Matrix<double, N, N>;
template <int N>
using Vec = Eigen::Matrix<double, N, 1>;

template <int N>
Mat<N> RandomOrthogonal(std::mt19937* rng) {
  std::normal_distribution<double> g;
  Mat<N> X;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) X(i, j) = g(*rng);
  return Eigen::HouseholderQR<Mat<N>>(X).householderQ() * Mat<N>::Identity();
}

template <int N>
void ExpectDecomposes(const Mat<N>& A, const std::string& what) {
  Vec<N> ev;
  Mat<N> V;
  ASSERT_TRUE(SymmetricEigenFixed<N>(A, &ev, &V)) << what;
  const double scale = std::max(A.norm(), 1e-300);
  EXPECT_LE((A * V - V * ev.asDiagonal()).norm(), 1e-14 * N * scale) << what;
  EXPECT_LE((V.transpose() * V - Mat<N>::Identity()).norm(), 1e-14 * N) << what;
  for (int i = 0; i + 1 < N; ++i) EXPECT_LE(ev(i), ev(i + 1)) << what;
  const Eigen::SelfAdjointEigenSolver<Mat<N>> es(A);
  EXPECT_LE((ev - es.eigenvalues()).cwiseAbs().maxCoeff(), 1e-14 * N * scale) << what;
  // Eigenvalues only: the same values.
  Vec<N> ev_only;
  ASSERT_TRUE(SymmetricEigenFixed<N>(A, &ev_only, nullptr));
  EXPECT_LE((ev_only - ev).cwiseAbs().maxCoeff(), 1e-15 * N * scale) << what;
}

template <int N>
void RunSize() {
  std::mt19937 rng(17 + N);
  std::normal_distribution<double> g;
  for (int t = 0; t < 200; ++t) {
    Mat<N> X;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) X(i, j) = g(rng);
    ExpectDecomposes<N>(X + X.transpose(), "random symmetric");
    // Positive definite with eigenvalues spread over 12 decades (the NT
    // scaling's P'P near the boundary of the cone).
    Vec<N> d;
    for (int i = 0; i < N; ++i) d(i) = std::pow(10.0, -12.0 * i / (N - 1));
    const Mat<N> Q = RandomOrthogonal<N>(&rng);
    ExpectDecomposes<N>(Q * d.asDiagonal() * Q.transpose(), "spread spectrum");
    // Clusters and exact repeats (the central path: all eigenvalues equal).
    for (int i = 0; i < N; ++i) d(i) = 1.0 + (i % 2) + 1e-9 * g(rng);
    ExpectDecomposes<N>(Q * d.asDiagonal() * Q.transpose(), "clustered");
    d.setConstant(2.5);
    ExpectDecomposes<N>(Q * d.asDiagonal() * Q.transpose(), "multiple of the identity");
  }
  ExpectDecomposes<N>(Mat<N>::Zero(), "zero");
  Vec<N> diag;
  for (int i = 0; i < N; ++i) diag(i) = N - i - 0.5 * (i % 3);
  ExpectDecomposes<N>(Mat<N>(diag.asDiagonal()), "diagonal, unsorted");
  Vec<N> u;
  for (int i = 0; i < N; ++i) u(i) = g(rng);
  ExpectDecomposes<N>(u * u.transpose(), "rank one");
  Mat<N> T = Mat<N>::Zero();
  for (int i = 0; i < N; ++i) {
    T(i, i) = 2.0;
    if (i + 1 < N) T(i, i + 1) = T(i + 1, i) = -1.0;
  }
  ExpectDecomposes<N>(T, "already tridiagonal");
  T(0, 1) = T(1, 0) = 0.0;  // split into two blocks
  ExpectDecomposes<N>(T, "block tridiagonal");
  ExpectDecomposes<N>(1e-150 * T, "tiny entries");
  ExpectDecomposes<N>(1e150 * T, "huge entries");
}

TEST(SmallEigen, MatchesTheDefinitionAndEigenAtEverySize) {
  RunSize<3>();
  RunSize<4>();
  RunSize<5>();
  RunSize<6>();
  RunSize<7>();
  RunSize<8>();
}

TEST(SmallEigen, UsesTheSymmetricPart) {
  Mat<4> A;
  A << 4, 1, 0, 0,  //
      3, 3, 0, 1,   //
      0, 0, 2, 0,   //
      0, 1, 0, 1;
  Vec<4> ev, ev_sym;
  Mat<4> V;
  ASSERT_TRUE(SymmetricEigenFixed<4>(A, &ev, &V));
  const Mat<4> S = 0.5 * (A + A.transpose());
  ASSERT_TRUE(SymmetricEigenFixed<4>(S, &ev_sym, nullptr));
  EXPECT_LE((ev - ev_sym).norm(), 1e-14);
  EXPECT_LE((S * V - V * ev.asDiagonal()).norm(), 1e-13);
}

}  // namespace
}  // namespace quarch

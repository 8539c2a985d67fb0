// SymmetricEigenFixed (calib/sdp/small_eigen.h) against the definition
// (residual A V - V diag(ev), orthogonality, ascending order) and against
// Eigen's SelfAdjointEigenSolver, on random, clustered, repeated, diagonal,
// zero, rank-one, tridiagonal and badly scaled matrices of every size 3..8;
// and SymmetricEigenLanes<N, 2> (two decompositions interleaved) bit for bit
// against two single ones.
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "calib/sdp/small_eigen.h"

namespace quarch {
namespace {

using sdp_internal::SymmetricEigenFixed;
using sdp_internal::SymmetricEigenLanes;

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

// Two lanes, each pairing matrices of different kinds (so that the lanes
// deflate and converge at different steps), with and without vectors: each
// lane's eigenvalues and vectors are bit for bit a single decomposition's.
template <int N>
void LanesAreBitForBit() {
  std::mt19937 rng(20261224);
  std::normal_distribution<double> g;
  std::vector<Mat<N>> kinds;
  for (int t = 0; t < 6; ++t) {
    Mat<N> X;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) X(i, j) = g(rng);
    kinds.push_back(X + X.transpose());
  }
  Vec<N> d;
  for (int i = 0; i < N; ++i) d(i) = 1.0 + 1e-9 * g(rng);  // clustered
  const Mat<N> Q = RandomOrthogonal<N>(&rng);
  kinds.push_back(Q * d.asDiagonal() * Q.transpose());
  kinds.push_back(Mat<N>::Identity());
  kinds.push_back(Mat<N>::Zero());
  kinds.push_back(1e-150 * kinds[0]);
  kinds.push_back(1e150 * kinds[1]);
  for (size_t a = 0; a < kinds.size(); ++a) {
    for (size_t b = 0; b < kinds.size(); ++b) {
      for (const bool vectors : {true, false}) {
        const Mat<N>* A[2] = {&kinds[a], &kinds[b]};
        Vec<N> ev[2], ev1[2];
        Mat<N> V[2], V1[2];
        Vec<N>* e[2] = {&ev[0], &ev[1]};
        Mat<N>* v[2] = {&V[0], &V[1]};
        bool ok[2];
        SymmetricEigenLanes<N, 2>(A, e, vectors ? v : nullptr, ok);
        for (int l = 0; l < 2; ++l) {
          const bool ok1 = SymmetricEigenFixed<N>(*A[l], &ev1[l], vectors ? &V1[l] : nullptr);
          ASSERT_EQ(ok[l], ok1);
          ASSERT_TRUE(ok1);
          for (int i = 0; i < N; ++i) {
            EXPECT_EQ(ev[l](i), ev1[l](i)) << "N " << N << " kinds " << a << ", " << b;
            if (!vectors) continue;
            for (int r = 0; r < N; ++r) EXPECT_EQ(V[l](r, i), V1[l](r, i));
          }
        }
      }
    }
  }
}

TEST(SmallEigen, LanesAreBitForBitSingleDecompositions) {
  LanesAreBitForBit<3>();
  LanesAreBitForBit<4>();
  LanesAreBitForBit<5>();
  LanesAreBitForBit<6>();
  LanesAreBitForBit<7>();
  LanesAreBitForBit<8>();
}

}  // namespace
}  // namespace quarch

// The 2x2 Nesterov-Todd scaling update (calib/sdp/nt_scaling.h): the
// lane-parallel form NtScaling2Lanes against NtScalingT block by block, bit
// for bit, on seeded random pairs of every kind the closed forms branch on
// (well and badly conditioned, diagonal, eigenvalues in either order,
// indefinite and non-finite input), and NtScalingT's outputs against the
// definition: S = r~ diag(lam) r~', Z = Q~' diag(lam) Q~, Q~ r~ = I. And
// NtScalingTLanes (two blocks of size 3..8 at once) bit for bit against
// NtScalingT block by block.
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <gtest/gtest.h>

#include "calib/sdp/nt_scaling.h"

namespace quarch {
namespace {

using Eigen::Matrix2d;
using Eigen::Vector2d;
using sdp_internal::NtScaling2Lanes;
using sdp_internal::NtScalingT;
using sdp_internal::NtScalingTLanes;

Matrix2d Rotation(double theta) {
  Matrix2d R;
  R << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return R;
}

// A symmetric matrix with eigenvalues (e0, e1) and eigenvectors rotated by theta.
Matrix2d WithEigen(double e0, double e1, double theta) {
  const Matrix2d R = Rotation(theta);
  Matrix2d M = R * Vector2d(e0, e1).asDiagonal() * R.transpose();
  M(1, 0) = M(0, 1);  // exactly symmetric
  return M;
}

struct Case {
  Matrix2d S, Z;
  std::string what;
};

std::vector<Case> Cases() {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(0.0, 3.14159), unit(0.0, 1.0);
  auto logu = [&](double lo, double hi) { return std::pow(10.0, lo + (hi - lo) * unit(rng)); };
  std::vector<Case> cases;
  for (int i = 0; i < 200; ++i) {
    cases.push_back({WithEigen(logu(-1, 1), logu(-1, 1), angle(rng)),
                     WithEigen(logu(-1, 1), logu(-1, 1), angle(rng)), "well conditioned"});
    cases.push_back({WithEigen(logu(-9, -3), logu(-1, 1), angle(rng)),
                     WithEigen(logu(-1, 1), logu(-9, -3), angle(rng)), "badly conditioned"});
    cases.push_back({WithEigen(logu(-12, -8), logu(-1, 1), angle(rng)),
                     WithEigen(logu(-12, -8), logu(-1, 1), angle(rng)), "both near singular"});
    const double s = logu(-3, 3);
    cases.push_back({Vector2d(logu(-2, 2), logu(-2, 2)).asDiagonal(),
                     Vector2d(logu(-2, 2), logu(-2, 2)).asDiagonal(), "diagonal"});
    cases.push_back({s * Matrix2d::Identity(), (1.0 / s) * Matrix2d::Identity(), "central"});
    cases.push_back({WithEigen(-logu(-3, 0), logu(-1, 1), angle(rng)),
                     WithEigen(logu(-1, 1), logu(-1, 1), angle(rng)), "S indefinite"});
    cases.push_back({WithEigen(logu(-1, 1), logu(-1, 1), angle(rng)),
                     WithEigen(logu(-1, 1), -logu(-3, 0), angle(rng)), "Z indefinite"});
  }
  Matrix2d nan = Matrix2d::Identity();
  nan(1, 1) = std::numeric_limits<double>::quiet_NaN();
  cases.push_back({nan, Matrix2d::Identity(), "NaN"});
  cases.push_back({Matrix2d::Zero(), Matrix2d::Identity(), "zero"});
  return cases;
}

bool SameBits(const Matrix2d& a, const Matrix2d& b) {
  for (int i = 0; i < 4; ++i) {
    if (!(a.data()[i] == b.data()[i]) && !(std::isnan(a.data()[i]) && std::isnan(b.data()[i]))) {
      return false;
    }
  }
  return true;
}

TEST(NtScaling2x2, LanesAreBitForBitNtScalingT) {
  const std::vector<Case> cases = Cases();
  int ok_lanes = 0, fallback_lanes = 0;
  for (int lanes = 1; lanes <= 4; ++lanes) {
    for (size_t c = 0; c + lanes <= cases.size(); c += lanes) {
      Matrix2d S[4], Z[4], rt[4], Qt[4];
      Vector2d lam[4];
      bool ok[4];
      for (int l = 0; l < lanes; ++l) {
        S[l] = cases[c + l].S;
        Z[l] = cases[c + l].Z;
      }
      NtScaling2Lanes<4>(S, Z, lanes, rt, Qt, lam, ok);
      for (int l = 0; l < lanes; ++l) {
        const std::string what = cases[c + l].what + " (case " + std::to_string(c + l) + ")";
        Matrix2d rt_ref, Qt_ref;
        Vector2d lam_ref;
        const bool ref = NtScalingT(S[l], Z[l], &rt_ref, &Qt_ref, &lam_ref);
        if (!ok[l]) {
          // The lane hands the block to NtScalingT: a Cholesky factor failed
          // (NtScalingT fails too) or P'P is too ill-conditioned for the
          // closed form (NtScalingT's Jacobi SVD path).
          ++fallback_lanes;
          continue;
        }
        ++ok_lanes;
        ASSERT_TRUE(ref) << what;
        EXPECT_TRUE(SameBits(rt[l], rt_ref)) << what;
        EXPECT_TRUE(SameBits(Qt[l], Qt_ref)) << what;
        EXPECT_TRUE(lam[l](0) == lam_ref(0) && lam[l](1) == lam_ref(1)) << what;
      }
    }
  }
  // Every kind of case was seen, on both paths.
  EXPECT_GT(ok_lanes, 1000);
  EXPECT_GT(fallback_lanes, 100);
}

TEST(NtScaling2x2, FallbackOnlyWhereTheClosedFormCannotServe) {
  // A lane reports !ok only for input that is not positive definite or whose
  // P'P = (Lz'Ls)'(Lz'Ls) has eigenvalues spread by more than 1e6 (NtScaling2's
  // limit, checked here with slack by Eigen's own factorisations).
  for (const Case& c : Cases()) {
    Matrix2d rt, Qt;
    Vector2d lam;
    bool ok[1];
    NtScaling2Lanes<4>(&c.S, &c.Z, 1, &rt, &Qt, &lam, ok);
    if (ok[0]) continue;
    const Eigen::LLT<Matrix2d> ls(c.S), lz(c.Z);
    if (!c.S.allFinite() || ls.info() != Eigen::Success || lz.info() != Eigen::Success ||
        c.S.determinant() <= 0 || c.Z.determinant() <= 0) {
      continue;
    }
    const Matrix2d P = Matrix2d(lz.matrixL()).transpose() * Matrix2d(ls.matrixL());
    const Eigen::SelfAdjointEigenSolver<Matrix2d> es(P.transpose() * P);
    EXPECT_LT(es.eigenvalues()(0), 2e-6 * es.eigenvalues()(1)) << c.what;
  }
}

TEST(NtScaling2x2, NtScalingTMeetsItsDefinition) {
  for (const Case& c : Cases()) {
    Matrix2d rt, Qt;
    Vector2d lam;
    if (!NtScalingT(c.S, c.Z, &rt, &Qt, &lam)) {
      const Eigen::SelfAdjointEigenSolver<Matrix2d> s(c.S), z(c.Z);
      EXPECT_TRUE(!c.S.allFinite() || s.eigenvalues()(0) <= 0 || z.eigenvalues()(0) <= 0)
          << c.what;
      continue;
    }
    if (c.what != "well conditioned" && c.what != "diagonal" && c.what != "central") continue;
    const Matrix2d L = lam.asDiagonal();
    EXPECT_LE((rt * L * rt.transpose() - c.S).norm(), 1e-12 * c.S.norm()) << c.what;
    EXPECT_LE((Qt.transpose() * L * Qt - c.Z).norm(), 1e-12 * c.Z.norm()) << c.what;
    EXPECT_LE((Qt * rt - Matrix2d::Identity()).norm(), 1e-12) << c.what;
  }
}

// Random positive definite pairs (S, Z) of size N: well conditioned, near
// the central path (S Z ~ mu I), badly conditioned (P'P beyond the
// eigenvector path's 1e-6: NtScalingT's Jacobi SVD), and indefinite (both
// fail): NtScalingTLanes' lanes, where done, are bit for bit NtScalingT's,
// and where not, NtScalingT is what the caller runs.
template <int N>
void PairIsBitForBit() {
  using Mat = Eigen::Matrix<double, N, N>;
  using Vec = Eigen::Matrix<double, N, 1>;
  std::mt19937 rng(1224);
  std::normal_distribution<double> g;
  auto spd = [&](double cond) {
    Mat X;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) X(i, j) = g(rng);
    const Mat Q = Eigen::HouseholderQR<Mat>(X).householderQ() * Mat::Identity();
    Vec d;
    for (int i = 0; i < N; ++i) d(i) = std::pow(cond, static_cast<double>(i) / (N - 1));
    Mat M = Q * d.asDiagonal() * Q.transpose();
    return Mat(0.5 * (M + M.transpose()));
  };
  std::vector<Mat> mats = {spd(2.0), spd(10.0), spd(1e3), spd(1e9), spd(1.0 + 1e-9)};
  Mat indefinite = spd(10.0);
  indefinite(0, 0) = -1.0;
  mats.push_back(indefinite);
  int done_count = 0, pairs = 0;
  for (size_t i = 0; i < mats.size(); ++i) {
    for (size_t j = 0; j < mats.size(); ++j) {
      const Mat S[2] = {mats[i], mats[j]};
      const Mat Z[2] = {mats[(i + 1) % mats.size()], mats[(j + 2) % mats.size()]};
      Mat rt[2], Qt[2];
      Vec lam[2];
      Mat* prt[2] = {&rt[0], &rt[1]};
      Mat* pQt[2] = {&Qt[0], &Qt[1]};
      Vec* plam[2] = {&lam[0], &lam[1]};
      bool done[2];
      NtScalingTLanes<N, 2>(S, Z, prt, pQt, plam, done);
      for (int l = 0; l < 2; ++l) {
        ++pairs;
        Mat rt1, Qt1;
        Vec lam1;
        const bool ok1 = NtScalingT(S[l], Z[l], &rt1, &Qt1, &lam1);
        if (!done[l]) continue;
        ++done_count;
        ASSERT_TRUE(ok1);
        for (int a = 0; a < N; ++a) {
          EXPECT_EQ(lam[l](a), lam1(a)) << "N " << N;
          for (int b = 0; b < N; ++b) {
            EXPECT_EQ(rt[l](a, b), rt1(a, b));
            EXPECT_EQ(Qt[l](a, b), Qt1(a, b));
          }
        }
      }
    }
  }
  // (An indefinite matrix in either lane sends both through NtScalingT.)
  EXPECT_GE(done_count, pairs / 4) << "N " << N;
}

TEST(NtScalingPair, IsBitForBitNtScalingT) {
  PairIsBitForBit<3>();
  PairIsBitForBit<4>();
  PairIsBitForBit<6>();
  PairIsBitForBit<8>();
}

}  // namespace
}  // namespace quarch

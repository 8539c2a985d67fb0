// Seeded random SDP instances for the cross-check test and the benchmark:
// random feasible / infeasible / unbounded problems with known status, and
// the problem shapes of the two papers: QUARCH (19), the LM step (22) and the
// DAQ rank-3 + chirality pruning LMIs (11), (13) (as their margin problem).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "calib/sdp/sdp.h"

namespace quarch {
namespace sdp_test {

using Rng = std::mt19937;

inline double Uniform(Rng& rng, double a, double b) {
  return std::uniform_real_distribution<double>(a, b)(rng);
}
inline double Normal(Rng& rng) { return std::normal_distribution<double>()(rng); }

inline Eigen::MatrixXd RandomSymmetric(Rng& rng, int n) {
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = Normal(rng);
  return 0.5 * (A + A.transpose());
}

inline Eigen::MatrixXd RandomPd(Rng& rng, int n, double min_eig = 0.1) {
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = Normal(rng);
  return A * A.transpose() / n + min_eig * Eigen::MatrixXd::Identity(n, n);
}

enum class RandomKind { kFeasible, kInfeasible, kUnbounded };

// A random LMI problem with m variables and blocks of sizes 1..max_block:
//  kFeasible: strictly primal and dual feasible (an optimum exists);
//  kInfeasible: a positive definite Z0 with tr(F_i Z0) = 0, tr(F_0 Z0) < 0;
//  kUnbounded: strictly feasible and a direction d with sum d_i F_i >= 0, c'd < 0.
inline SdpModel RandomLmiProblem(Rng& rng, RandomKind kind, int m, int num_blocks, int max_block) {
  SdpModel model(m);
  Eigen::VectorXd x0(m);
  for (int i = 0; i < m; ++i) x0(i) = Normal(rng);
  Eigen::VectorXd d = Eigen::VectorXd::Zero(m);
  if (kind == RandomKind::kUnbounded) {
    for (int i = 0; i < m; ++i) d(i) = Normal(rng);
    d.normalize();
  }
  Eigen::VectorXd c = Eigen::VectorXd::Zero(m);
  for (int k = 0; k < num_blocks; ++k) {
    const int n = 1 + static_cast<int>(rng() % max_block);
    std::vector<Eigen::MatrixXd> F(m);
    for (int i = 0; i < m; ++i) F[i] = RandomSymmetric(rng, n);
    Eigen::MatrixXd Z0 = RandomPd(rng, n);
    if (kind == RandomKind::kInfeasible) {
      for (int i = 0; i < m; ++i) F[i] -= F[i].cwiseProduct(Z0).sum() / Z0.squaredNorm() * Z0;
    }
    if (kind == RandomKind::kUnbounded) {
      // Make sum_i d_i F_i = P >= 0 by correcting along d.
      Eigen::MatrixXd Fd = Eigen::MatrixXd::Zero(n, n);
      for (int i = 0; i < m; ++i) Fd += d(i) * F[i];
      const Eigen::MatrixXd P = RandomPd(rng, n, 0.0);
      for (int i = 0; i < m; ++i) F[i] += d(i) * (P - Fd);
    }
    // F0 such that F(x0) = S0 > 0 (feasible kinds).
    Eigen::MatrixXd F0 = RandomPd(rng, n);
    for (int i = 0; i < m; ++i) F0 -= x0(i) * F[i];
    if (kind == RandomKind::kInfeasible) {
      F0 -= (F0.cwiseProduct(Z0).sum() + Uniform(rng, 0.1, 1.0)) / Z0.squaredNorm() * Z0;
    }
    for (int i = 0; i < m; ++i) c(i) += F[i].cwiseProduct(Z0).sum();
    if (n == 1) {
      Eigen::VectorXd a(m);
      for (int i = 0; i < m; ++i) a(i) = F[i](0, 0);
      model.AddLinearInequality(a, F0(0, 0));
    } else {
      model.AddLmi(F0, F);
    }
  }
  if (kind == RandomKind::kInfeasible) {
    for (int i = 0; i < m; ++i) c(i) = Normal(rng);
  }
  if (kind == RandomKind::kUnbounded) {
    // c'd < 0 (c otherwise random).
    for (int i = 0; i < m; ++i) c(i) = Normal(rng);
    c -= (c.dot(d) + Uniform(rng, 0.5, 1.0)) * d;
  }
  model.SetObjective(c);
  return model;
}

// A generalized-eigenvalue instance (the DAQ paper's (5), (7), (10); solved
// by MaximizeMinGeneralizedEigenvalue): maximise lambda_min(A(x), B(x)) over
// the box |x_i| <= 1 (the model), A and B affine symmetric n x n in m
// variables, A's scale 1e-2 .. 1e2.
//  kConstantB: B = B0 > 0, so the problem is the linear SDP
//    max lambda s.t. A(x) - lambda B0 >= 0 (a closed reference);
//  kAffineB: B(x) >= 0.2 b I on the box, b = lambda_min(B0) > 0 (quasi-convex,
//    bounded);
//  kInfeasible: B(x) <= -0.2 b I on the box, so no x has B(x) >= 0.
enum class GevKind { kConstantB, kAffineB, kInfeasible };

struct GevInstance {
  SdpModel model;
  AffineMatrix A, B;
};

inline GevInstance RandomGevInstance(Rng& rng, GevKind kind, int n, int m) {
  GevInstance g{SdpModel(m), AffineMatrix(), AffineMatrix()};
  for (int i = 0; i < m; ++i) g.model.AddBounds(i, -1.0, 1.0);
  const double a_scale = std::pow(10.0, Uniform(rng, -2.0, 2.0));
  std::vector<Eigen::MatrixXd> Ai(m), Bi(m);
  for (int i = 0; i < m; ++i) Ai[i] = a_scale * RandomSymmetric(rng, n);
  const Eigen::MatrixXd A0 = a_scale * RandomSymmetric(rng, n);
  Eigen::MatrixXd B0 = RandomPd(rng, n, 0.2);
  const double bmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(B0).eigenvalues()(0);
  if (kind == GevKind::kInfeasible) B0 = -B0;
  for (int i = 0; i < m; ++i) {
    Bi[i] = Eigen::MatrixXd::Zero(n, n);
    if (kind == GevKind::kConstantB) continue;
    const Eigen::MatrixXd R = RandomSymmetric(rng, n);
    const double r = R.jacobiSvd().singularValues()(0);
    // sum_i |x_i| ||B_i|| <= 0.8 lambda_min(+-B0) on the box.
    if (r > 0) Bi[i] = (0.8 * bmin / m / r) * R;
  }
  g.A = AffineMatrix::FromCoefficients(A0, Ai);
  g.B = AffineMatrix::FromCoefficients(B0, Bi);
  return g;
}

// The data of a QUARCH problem: per view a "camera centre" vector C_i and
// per consecutive pair T_ij, T_ji (4-vectors), built so that a plane Pi* with
// |Pi*_k| <= 0.8 satisfies the LMIs (11) strictly.
struct QuarchData {
  std::vector<Eigen::Vector4d> C;
  std::vector<Eigen::Vector4d> Tij, Tji;  // pair (i, i+1)
};

inline Eigen::Vector4d WithValue(Rng& rng, const Eigen::Vector4d& plane, double value, double scale) {
  Eigen::Vector4d v;
  for (int k = 0; k < 4; ++k) v(k) = scale * Normal(rng);
  return v + (value - plane.dot(v)) / plane.squaredNorm() * plane;
}

inline QuarchData RandomQuarchData(Rng& rng, int views) {
  Eigen::Vector4d plane;
  for (int k = 0; k < 4; ++k) plane(k) = Uniform(rng, -0.8, 0.8);
  plane(3) = Uniform(rng, 0.3, 0.8);  // finite plane (the LM step fixes Pi_4 = 1)
  QuarchData d;
  const double scale = std::pow(10.0, Uniform(rng, -1.0, 1.0));
  for (int i = 0; i < views; ++i) d.C.push_back(WithValue(rng, plane, scale * Uniform(rng, 1.0, 2.0), scale));
  for (int i = 0; i + 1 < views; ++i) {
    d.Tij.push_back(WithValue(rng, plane, scale * Uniform(rng, 0.3, 0.6), scale));
    d.Tji.push_back(WithValue(rng, plane, scale * Uniform(rng, 0.3, 0.6), scale));
  }
  return d;
}

// The 2x2 LMIs (11) of pair (i, i+1) at plane p(x) = x0 + (linear in x).
inline AffineMatrix QuarchLmi(const AffineExpr& c, const AffineExpr& tij, const AffineExpr& tji) {
  AffineMatrix M(2);
  M.Set(0, 0, c);
  M.Set(0, 1, tij);
  M.Set(1, 1, 3.0 * tji);
  return M;
}

// QUARCH (19): max log det Z s.t. LMI_k(Pi) >= Z, -1 <= Pi_k <= 1, Z 2x2.
// Variables: Pi (0..3), Z (4..6).
inline SdpModel QuarchModel(const QuarchData& d) {
  SdpModel m(4);
  const AffineMatrix Z = m.AddSymmetricMatrixVariable(2);
  for (int k = 0; k < 4; ++k) m.AddBounds(k, -1.0, 1.0);
  for (size_t p = 0; p < d.Tij.size(); ++p) {
    const AffineExpr ci = AffineExpr::Dot(d.C[p]), cj = AffineExpr::Dot(d.C[p + 1]);
    const AffineExpr tij = AffineExpr::Dot(d.Tij[p]), tji = AffineExpr::Dot(d.Tji[p]);
    m.AddLmi(QuarchLmi(ci, tij, tji) - Z);
    m.AddLmi(QuarchLmi(cj, tji, tij) - Z);
  }
  m.MaximizeLogDet(Z);
  return m;
}

// The LM-step SDP (22) at a QUARCH plane x_k (4th coordinate 1): variables
// d (0..2, d_4 = 0) and delta (3), minimize delta.
inline SdpModel LmStepModel(Rng& rng, const QuarchData& d, const Eigen::Vector4d& xk) {
  const int residuals = static_cast<int>(d.Tij.size()) + 1;
  Eigen::MatrixXd J(residuals, 3);
  for (int c = 0; c < 3; ++c) {
    const double s = std::pow(10.0, Uniform(rng, -1.5, 1.5));  // H from ~1e-3 to ~1e4
    for (int r = 0; r < residuals; ++r) J(r, c) = s * Normal(rng);
  }
  Eigen::VectorXd F(residuals);
  for (int r = 0; r < residuals; ++r) F(r) = 1e-3 * Normal(rng);
  const double mu = 1e-6 * F.norm();
  const Eigen::Matrix3d H = J.transpose() * J + mu * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d g = J.transpose() * F;
  SdpModel m(4);
  AffineMatrix L(4);
  for (int i = 0; i < 3; ++i) {
    for (int j = i; j < 3; ++j) L.Set(i, j, H(i, j));
    L.Set(i, 3, AffineExpr::Dot(H.row(i).transpose(), 0));
  }
  L.Set(3, 3, AffineExpr::Var(3) - F.squaredNorm() - AffineExpr::Dot(2.0 * g, 0));
  m.AddLmi(L);
  for (size_t p = 0; p < d.Tij.size(); ++p) {
    auto at = [&](const Eigen::Vector4d& v) { return AffineExpr::Dot(v.head<3>(), 0, xk.dot(v)); };
    m.AddLmi(QuarchLmi(at(d.C[p]), at(d.Tij[p]), at(d.Tji[p])));
    m.AddLmi(QuarchLmi(at(d.C[p + 1]), at(d.Tji[p]), at(d.Tij[p])));
  }
  m.SetObjective(AffineExpr::Var(3));
  return m;
}

// A QUARCH plane for the LM step: solve (19) and normalise Pi_4 = 1 (falls
// back to a strictly feasible plane of the data otherwise).
inline Eigen::Vector4d QuarchPlane(const QuarchData& d) {
  const SdpResult r = SolveSdp(QuarchModel(d));
  Eigen::Vector4d p = r.x.head<4>();
  if (std::abs(p(3)) < 1e-3) p(3) = 1e-3;
  return p / p(3);
}

// The unconstrained minimiser (d, delta) of an LmStepModel (its first LMI,
// [H g; g' F'F - delta] >= 0 read from the constants: d = -H^-1 g,
// delta = F'F - g'H^-1 g) and the smallest eigenvalue of the other LMIs
// there: when that margin is positive, it is the SDP's optimum (a closed
// form for the cross-checks).
inline Eigen::VectorXd LmStepClosedForm(const SdpModel& m, double* margin) {
  Eigen::Matrix3d H;
  Eigen::Vector3d g;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) H(i, j) = m.lmi(0)(i, j).constant();
    g(i) = -0.5 * m.lmi(0)(3, 3).coeff(i);
  }
  const double ftf = -m.lmi(0)(3, 3).constant();
  Eigen::VectorXd xu(4);
  const Eigen::Vector3d Hg = H.ldlt().solve(g);
  xu.head<3>() = -Hg;
  xu(3) = ftf - g.dot(Hg);
  *margin = std::numeric_limits<double>::infinity();
  for (int k = 1; k < m.num_lmis(); ++k) {
    const Eigen::MatrixXd F = m.EvaluateLmi(k, xu);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (F + F.transpose()),
                                                            Eigen::EigenvaluesOnly);
    *margin = std::min(*margin, es.eigenvalues()(0));
  }
  return xu;
}

// DAQ pruning test at `views` views: rank-3 LMIs (11) for i = 2..n, the
// chirality LMIs (13) for consecutive views, Omega >= 0, omega >= 0 and bounds
// on omega (omega_33 = 1). Variables: omega11, omega12, omega13, omega22,
// omega23 (0..4), n (5..7), s (8). If `contains_truth`, the bounds contain the
// true DIAC (the LMIs are then feasible), else they are shifted away from it.
inline SdpModel DaqModel(Rng& rng, int views, bool contains_truth) {
  // Camera K, rotations with < 40 degrees between consecutive views.
  Eigen::Matrix3d K;
  const double f = Uniform(rng, 0.8, 1.5);
  K << f, Uniform(rng, -0.05, 0.05), Uniform(rng, -0.1, 0.1), 0, f * Uniform(rng, 0.9, 1.1),
      Uniform(rng, -0.1, 0.1), 0, 0, 1;
  Eigen::Matrix3d KKt = K * K.transpose();
  const Eigen::Matrix3d omega = KKt / KKt(2, 2);
  Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
  H.topLeftCorner<3, 3>() = K.inverse();
  for (int k = 0; k < 3; ++k) H(3, k) = Uniform(rng, -0.5, 0.5);
  H(3, 3) = Uniform(rng, 0.5, 1.5);
  std::vector<Eigen::Matrix<double, 3, 4>> P;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int i = 0; i < views; ++i) {
    if (i > 0) {
      Eigen::Vector3d axis(Normal(rng), Normal(rng), Normal(rng));
      R = Eigen::AngleAxisd(Uniform(rng, 0.05, 0.6), axis.normalized()).toRotationMatrix() * R;
      c += Eigen::Vector3d(Normal(rng), Normal(rng), Normal(rng));
    }
    Eigen::Matrix<double, 3, 4> Pm;
    Pm.leftCols<3>() = K * R;
    Pm.col(3) = -K * R * c;
    P.push_back(Uniform(rng, 0.5, 2.0) * (Pm * H));
  }
  P[0] /= P[0](0, 0);  // P_1 = [I | 0] up to scale
  // True Omega: H^-1 diag(KK', 0) H^-T / (KK')_33.
  Eigen::Matrix4d Om = Eigen::Matrix4d::Zero();
  Om.topLeftCorner<3, 3>() = KKt / KKt(2, 2);
  const Eigen::Matrix4d Hi = H.inverse();
  Om = (Hi * Om * Hi.transpose()).eval();
  Om /= Om(2, 2);
  // Affine Omega in the 9 variables.
  AffineMatrix W(4);
  const int idx[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, -1}};
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) W.Set(i, j, idx[i][j] < 0 ? AffineExpr(1.0) : AffineExpr::Var(idx[i][j]));
  for (int i = 0; i < 3; ++i) W.Set(i, 3, AffineExpr::Var(5 + i));
  W.Set(3, 3, AffineExpr::Var(8));
  auto congruence = [](const Eigen::Matrix<double, 3, 4>& A, const AffineMatrix& X,
                       const Eigen::Matrix<double, 3, 4>& B) {
    // (A X B' + B X A')/2 entrywise.
    AffineMatrix R(3);
    for (int r = 0; r < 3; ++r) {
      for (int s = r; s < 3; ++s) {
        AffineExpr e;
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b) e += (0.5 * (A(r, a) * B(s, b) + B(r, a) * A(s, b))) * X(a, b);
        R.Set(r, s, e);
      }
    }
    return R;
  };
  SdpModel m(9);
  m.AddLmi(W);  // Omega >= 0
  AffineMatrix w3(3);
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) w3.Set(i, j, W(i, j));
  m.AddLmi(w3);  // omega >= 0 (strict in the margin problem)
  // Bounds on omega (5 free entries), +-15% around the truth or shifted.
  const double shift = contains_truth ? 0.0 : Uniform(rng, 0.2, 0.5);
  const double ov[5] = {omega(0, 0), omega(0, 1), omega(0, 2), omega(1, 1), omega(1, 2)};
  for (int k = 0; k < 5; ++k) {
    const double w = 0.15 * std::max(0.1, std::abs(ov[k]));
    const double center = ov[k] + (k == 0 ? shift * std::abs(ov[k]) : 0.0);
    m.AddBounds(k, center - w, center + w);
  }
  for (int i = 1; i < views; ++i) {
    // lambda_i: P_i Omega P_i' = lambda_i omega at the truth; use 1.05 lambda_i.
    const Eigen::Matrix3d Q = P[i] * Om * P[i].transpose();
    const double lam = 1.05 * Q(2, 2);
    // [omega, [omega n] P_i'; P_i [omega; n'], lam omega] (6x6), (11).
    AffineMatrix L(6);
    for (int r = 0; r < 3; ++r)
      for (int s = r; s < 3; ++s) {
        L.Set(r, s, W(r, s));
        L.Set(3 + r, 3 + s, lam * W(r, s));
      }
    for (int r = 0; r < 3; ++r) {
      for (int s = 0; s < 3; ++s) {
        // ([omega n] P_i')(r, s) = sum_a W(r, a) P_i(s, a), a = 0..3.
        AffineExpr e;
        for (int a = 0; a < 4; ++a) e += P[i](s, a) * W(r, a);
        L.Set(r, 3 + s, e);
      }
    }
    m.AddLmi(L);
  }
  for (int i = 0; i + 1 < views; ++i) {
    const Eigen::Matrix3d S = P[i] * Om * P[i + 1].transpose();
    const double zeta = (S + S.transpose()).trace() >= 0 ? 1.0 : -1.0;
    m.AddLmi(zeta * congruence(P[i], W, P[i + 1]));  // (13) (times 1/2)
  }
  return m;
}

}  // namespace sdp_test
}  // namespace quarch

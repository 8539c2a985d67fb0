// Unit tests of the bundled SDP solver: closed-form answers, infeasible and
// unbounded problems, bad scaling, equalities, log-det, strict feasibility and
// GEV. Every solution is re-verified from the model (tests/sdp/sdp_check.h).
#include <cmath>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "calib/sdp/sdp.h"
#include "tests/sdp/sdp_check.h"
#include "tests/sdp/sdp_instances.h"

namespace quarch {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using sdp_test::Check;
using sdp_test::MinEig;
using sdp_test::Recompute;

// Checks an optimal result: feasibility, dual feasibility, complementarity,
// and the optimal value.
void ExpectOptimal(const SdpModel& model, const SdpResult& r, double expected, double tol = 1e-6) {
  ASSERT_EQ(r.status, SdpStatus::kSolved) << r.message;
  const Check c = Recompute(model, r);
  const double scale = std::max(1.0, std::abs(expected));
  EXPECT_LE(c.primal_violation, 1e-7 * scale);
  EXPECT_LE(c.dual_psd_violation, 1e-7 * scale);
  EXPECT_NEAR(c.objective, expected, tol * scale);
  if (!model.has_log_det()) {
    EXPECT_LE(c.dual_residual, 1e-7 * scale);
    EXPECT_NEAR(c.dual_objective, expected, tol * scale);
    EXPECT_LE(std::abs(c.gap), 1e-6 * scale);
  }
}

AffineMatrix Mat2(const AffineExpr& a, const AffineExpr& b, const AffineExpr& c) {
  AffineMatrix M(2);
  M.Set(0, 0, a);
  M.Set(0, 1, b);
  M.Set(1, 1, c);
  return M;
}

TEST(SdpModel, AffineAlgebra) {
  const AffineExpr e = 2.0 * AffineExpr::Var(1) + 3.0 - AffineExpr::Var(0);
  VectorXd x(2);
  x << 5.0, 7.0;
  EXPECT_DOUBLE_EQ(e.Evaluate(x), 2 * 7 + 3 - 5);
  const AffineExpr d = AffineExpr::Dot(Eigen::Vector2d(1.0, -1.0), 1, 0.5);
  VectorXd y(3);
  y << 100.0, 2.0, 3.0;
  EXPECT_DOUBLE_EQ(d.Evaluate(y), 2.0 - 3.0 + 0.5);
  const AffineMatrix M = Mat2(AffineExpr::Var(0), 1.0, AffineExpr::Var(1));
  EXPECT_EQ(M.num_vars(), 2);
  const MatrixXd Mx = M.Evaluate(x);
  EXPECT_DOUBLE_EQ(Mx(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(Mx(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(Mx(1, 1), 7.0);
  SdpModel model(1);
  const AffineMatrix Z = model.AddSymmetricMatrixVariable(2);
  EXPECT_EQ(model.num_vars(), 4);
  EXPECT_EQ(Z(1, 0).coeff(2), 1.0);
}

TEST(SdpOptions, Check) {
  EXPECT_TRUE(SdpOptions().Check());
  SdpOptions o;
  o.step_fraction = 1.5;
  EXPECT_FALSE(o.Check());
  EXPECT_TRUE(FeasibilityOptions().Check());
  EXPECT_TRUE(GevOptions().Check());
}

TEST(SolveSdp, LinearProgram) {
  // min x0 + 2 x1  s.t. x0 + x1 >= 1, x0 >= 0, x1 >= 0, x0 <= 0.25 -> 0.25 + 1.5.
  SdpModel m(2);
  m.AddLinearInequality(AffineExpr::Var(0) + AffineExpr::Var(1) - 1.0);
  m.AddBounds(0, 0.0, 0.25);
  m.AddBounds(1, 0.0, std::numeric_limits<double>::infinity());
  m.SetObjective(Eigen::Vector2d(1.0, 2.0));
  const SdpResult r = SolveSdp(m);
  ExpectOptimal(m, r, 1.75);
  EXPECT_NEAR(r.x(0), 0.25, 1e-7);
  EXPECT_NEAR(r.x(1), 0.75, 1e-7);
}

TEST(SolveSdp, MinMaxEigenvalue) {
  std::mt19937 rng(3);
  std::normal_distribution<double> nd;
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 2 + trial % 10;
    MatrixXd A(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) A(i, j) = nd(rng);
    A = (A + A.transpose()).eval();
    // min t s.t. t I - A >= 0.
    SdpModel m(1);
    m.AddLmi(-A, {MatrixXd::Identity(n, n)});
    m.SetObjective(VectorXd::Ones(1));
    const SdpResult r = SolveSdp(m);
    Eigen::SelfAdjointEigenSolver<MatrixXd> es(A);
    ExpectOptimal(m, r, es.eigenvalues()(n - 1));
  }
}

// A model whose LMI data is set in place between solves (AssignLmiEntry, as
// the LM step SDPs (22) are) solves exactly as a model built afresh with the
// same data, also with solves of other shapes in between (the per-thread
// compiled storage is overwritten, whatever it held).
TEST(SolveSdp, DataAssignedInPlaceSolvesAsAFreshModel) {
  std::mt19937 rng(5);
  std::normal_distribution<double> nd;
  // min t_0 + t_1 - 2 x_0 - 2 x_1 s.t. [1 x_k; x_k t_k] >= 0 and two 2x2
  // LMIs affine in x (x = (1, 1) without them).
  auto build = [](const std::vector<Eigen::Vector3d>& d) {
    SdpModel m(4);
    for (int k = 0; k < 2; ++k) m.AddLmi(Mat2(1.0, AffineExpr::Var(k), AffineExpr::Var(2 + k)));
    for (int l = 0; l < 2; ++l) {
      AffineMatrix F(2);
      for (int e = 0; e < 3; ++e) {
        const auto& v = d[3 * l + e];
        F.Set(e == 2 ? 1 : 0, e == 0 ? 0 : 1, AffineExpr::Dot(v.tail<2>(), 0, v(0)));
      }
      m.AddLmi(std::move(F));
    }
    m.SetObjective(AffineExpr::Var(2) + AffineExpr::Var(3) - 2.0 * AffineExpr::Var(0) -
                   2.0 * AffineExpr::Var(1));
    return m;
  };
  std::vector<Eigen::Vector3d> d(6, Eigen::Vector3d::Zero());
  SdpModel assigned = build(d);
  for (int trial = 0; trial < 10; ++trial) {
    for (int l = 0; l < 2; ++l) {
      for (int e = 0; e < 3; ++e) {
        Eigen::Vector3d& v = d[3 * l + e];
        v << (e == 1 ? 0.1 * nd(rng) : 0.5 + 0.5 * std::abs(nd(rng))), nd(rng), nd(rng);
        assigned.AssignLmiEntry(2 + l, e == 2 ? 1 : 0, e == 0 ? 0 : 1, v(0), v.tail<2>());
      }
    }
    const SdpModel fresh = build(d);
    const SdpResult a = SolveSdp(assigned);
    if (trial % 2 == 1) {  // a solve of another shape in between
      SdpModel other(1);
      other.AddLmi(-MatrixXd::Identity(3, 3), {MatrixXd::Identity(3, 3)});
      other.SetObjective(VectorXd::Ones(1));
      ExpectOptimal(other, SolveSdp(other), 1.0);
    }
    const SdpResult f = SolveSdp(fresh);
    ASSERT_EQ(a.status, SdpStatus::kSolved) << a.message;
    ASSERT_EQ(f.status, a.status);
    EXPECT_EQ(a.iterations, f.iterations);
    EXPECT_EQ(a.x, f.x);
    ASSERT_EQ(a.lmi_duals.size(), f.lmi_duals.size());
    for (size_t k = 0; k < a.lmi_duals.size(); ++k) EXPECT_EQ(a.lmi_duals[k], f.lmi_duals[k]);
    ExpectOptimal(assigned, a, f.objective);
  }
  EXPECT_ANY_THROW(assigned.AssignLmiEntry(4, 0, 0, 1.0, Eigen::Vector2d::Zero()));
  EXPECT_ANY_THROW(assigned.AssignLmiEntry(2, 2, 0, 1.0, Eigen::Vector2d::Zero()));
}

TEST(SolveSdp, LovaszThetaOfPentagon) {
  // theta(C5) = sqrt(5) = min lambda_max(J + sum_{ij in E} y_ij (E_ij + E_ji)).
  const int n = 5;
  SdpModel m(1 + n);
  AffineMatrix F(n);
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j) F.Set(i, j, (i == j ? AffineExpr::Var(0) : AffineExpr(0.0)) - 1.0);
  }
  for (int e = 0; e < n; ++e) {
    const int i = e, j = (e + 1) % n;
    F.Set(i, j, -AffineExpr::Var(1 + e));
  }
  m.AddLmi(F);
  m.SetObjective(AffineExpr::Var(0));
  const SdpResult r = SolveSdp(m);
  ExpectOptimal(m, r, std::sqrt(5.0), 1e-7);
}

TEST(SolveSdp, EqualitiesAndMatrixVariable) {
  // min tr(C X) s.t. tr X = 1, X >= 0 (X 3x3) -> lambda_min(C).
  Eigen::Matrix3d C;
  C << 2, 1, 0, 1, 3, 1, 0, 1, 4;
  SdpModel m(0);
  const AffineMatrix X = m.AddSymmetricMatrixVariable(3);
  m.AddLmi(X);
  AffineExpr tr, obj;
  for (int i = 0; i < 3; ++i) {
    tr += X(i, i);
    for (int j = 0; j < 3; ++j) obj += C(i, j) * X(i, j);
  }
  m.AddEquality(tr - 1.0);
  m.SetObjective(obj);
  const SdpResult r = SolveSdp(m);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  ExpectOptimal(m, r, es.eigenvalues()(0));
}

TEST(SolveSdp, InfeasibleWithCertificate) {
  // [x 1; 1 -x] >= 0 is infeasible (x >= 0, -x >= 0, -x^2 >= 1).
  SdpModel m(1);
  m.AddLmi(Mat2(AffineExpr::Var(0), 1.0, -AffineExpr::Var(0)));
  m.SetObjective(VectorXd::Ones(1));
  const SdpResult r = SolveSdp(m);
  ASSERT_EQ(r.status, SdpStatus::kPrimalInfeasible) << r.message;
  const Check c = Recompute(m, r);
  EXPECT_LE(c.dual_psd_violation, 1e-9);
  EXPECT_LE(c.farkas_residual, 1e-7);
  EXPECT_NEAR(c.farkas_value, -1.0, 1e-7);
}

TEST(SolveSdp, InfeasibleLinearAndEqualities) {
  SdpModel m(2);
  m.AddLinearInequality(AffineExpr::Var(0) - 1.0);  // x0 >= 1
  m.AddEquality(AffineExpr::Var(0) + AffineExpr::Var(1));  // x0 + x1 = 0
  m.AddLinearInequality(AffineExpr::Var(1));  // x1 >= 0
  const SdpResult r = SolveSdp(m);
  ASSERT_EQ(r.status, SdpStatus::kPrimalInfeasible) << r.message;
  const Check c = Recompute(m, r);
  EXPECT_LE(c.dual_psd_violation, 1e-9);
  EXPECT_LE(c.farkas_residual, 1e-7);
  EXPECT_NEAR(c.farkas_value, -1.0, 1e-7);
  // Inconsistent equalities.
  SdpModel e(2);
  e.AddEquality(AffineExpr::Var(0) + AffineExpr::Var(1) - 1.0);
  e.AddEquality(AffineExpr::Var(0) + AffineExpr::Var(1) + 1.0);
  const SdpResult re = SolveSdp(e);
  ASSERT_EQ(re.status, SdpStatus::kPrimalInfeasible);
  const Check ce = Recompute(e, re);
  EXPECT_LE(ce.farkas_residual, 1e-9);
  EXPECT_NEAR(ce.farkas_value, -1.0, 1e-9);
}

TEST(SolveSdp, UnboundedWithRay) {
  // min x0 s.t. [1 x1; x1 1 - x0] >= 0: x0 -> -inf.
  SdpModel m(2);
  m.AddLmi(Mat2(1.0, AffineExpr::Var(1), 1.0 - AffineExpr::Var(0)));
  m.SetObjective(AffineExpr::Var(0));
  const SdpResult r = SolveSdp(m);
  ASSERT_EQ(r.status, SdpStatus::kDualInfeasible) << r.message;
  const Check c = Recompute(m, r);
  EXPECT_LE(c.ray_violation, 1e-7);
  EXPECT_NEAR(c.ray_cost, -1.0, 1e-9);
}

// Random infeasible problems of 2x2 blocks, some nearly singular: on 7 of
// these 2000 solves (1000 problems, batched and generic) the iterates used
// to stop improving the certificate just above infeasibility_tolerance and
// run on to the iteration limit (or stall), where DSDP reports them
// infeasible; now every solve ends with a valid certificate, the solver's
// own (to reduced accuracy when the iterates stall, see SdpOptions), checked
// here from the model.
TEST(SolveSdp, NearlySingularInfeasibleProblemsAreCertified) {
  int reduced = 0, solves = 0;
  for (int seed = 100; seed < 125; ++seed) {
    sdp_test::Rng rng(seed);
    for (auto kind : {sdp_test::RandomKind::kFeasible, sdp_test::RandomKind::kInfeasible}) {
      for (int t = 0; t < 40; ++t) {
        const int m = 2 + static_cast<int>(rng() % 6);
        const SdpModel model =
            sdp_test::RandomLmiProblem(rng, kind, m, 4 + static_cast<int>(rng() % 12), 2 + t % 2);
        // The feasible problems are drawn (the infeasible ones follow them in
        // the random stream) but not solved here.
        if (kind == sdp_test::RandomKind::kFeasible) continue;
        for (bool batch : {true, false}) {
          SdpOptions o;
          o.batch_2x2_blocks = batch;
          const SdpResult r = SolveSdp(model, o);
          ++solves;
          const Check c = Recompute(model, r);
          if (r.status == SdpStatus::kPrimalInfeasible) {
            EXPECT_LE(c.dual_psd_violation, 1e-7) << seed << " " << t;
            EXPECT_LE(c.farkas_residual, 1e-6) << seed << " " << t;
            EXPECT_LT(c.farkas_value, -0.5) << seed << " " << t;
          } else if (r.status == SdpStatus::kDualInfeasible) {
            // Both primal and dual infeasible (the generator's infeasible
            // problems can be): the ray is a certificate too.
            EXPECT_LE(c.ray_violation, 1e-6) << seed << " " << t;
            EXPECT_LT(c.ray_cost, -0.5) << seed << " " << t;
          } else {
            ADD_FAILURE() << "seed " << seed << " t " << t << " batch " << batch << ": "
                          << SdpStatusToString(r.status) << " (" << r.message << ")";
          }
          if (r.message.find("reduced accuracy") != std::string::npos) ++reduced;
        }
      }
    }
  }
  EXPECT_EQ(solves, 2000);
  EXPECT_GT(reduced, 0);  // the instances this test is for are still among them
}

TEST(SolveSdp, BadlyScaled) {
  // min lambda_max with the data scaled by 1e-6 .. 1e6 per block and per variable.
  std::mt19937 rng(5);
  std::normal_distribution<double> nd;
  for (double s : {1e-6, 1e-3, 1e3, 1e6}) {
    MatrixXd A(3, 3);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) A(i, j) = nd(rng);
    A = (A + A.transpose()).eval();
    Eigen::SelfAdjointEigenSolver<MatrixXd> es(A);
    // min t s.t. s (t' I / s2 - A) >= 0 with t = t'/s2, plus a redundant
    // 1x1 block 1e6 scale: 1e6 (t'/s2 + 100) >= 0.
    const double s2 = 1.0 / s;
    SdpModel m(1);
    m.AddLmi(-s * A, {s / s2 * MatrixXd::Identity(3, 3)});
    m.AddLinearInequality(1e6 * (AffineExpr::Var(0) * (1.0 / s2) + 100.0));
    m.SetObjective(VectorXd::Constant(1, 1.0 / s2));
    const SdpResult r = SolveSdp(m);
    ASSERT_EQ(r.status, SdpStatus::kSolved) << "scale " << s << ": " << r.message;
    EXPECT_NEAR(r.objective, es.eigenvalues()(2), 1e-7 * std::max(1.0, std::abs(es.eigenvalues()(2))));
  }
}

TEST(SolveSdp, LogDet2x2) {
  // max log det Z s.t. A - Z >= 0 -> Z = A, log det A; and tr Z <= 2 -> Z = I.
  Eigen::Matrix2d A;
  A << 2.0, 0.5, 0.5, 1.0;
  SdpModel m(0);
  const AffineMatrix Z = m.AddSymmetricMatrixVariable(2);
  m.AddLmi(AffineMatrix::Constant(A) - Z);
  m.MaximizeLogDet(Z);
  const SdpResult r = SolveSdp(m);
  ExpectOptimal(m, r, std::log(A.determinant()), 1e-6);
  EXPECT_NEAR(r.dual_objective, std::log(A.determinant()), 1e-6);

  SdpModel t(0);
  const AffineMatrix Zt = t.AddSymmetricMatrixVariable(2);
  t.AddLinearInequality(2.0 - Zt(0, 0) - Zt(1, 1));
  t.MaximizeLogDet(Zt);
  const SdpResult rt = SolveSdp(t);
  ExpectOptimal(t, rt, 0.0, 1e-6);
  EXPECT_NEAR(rt.x(0), 1.0, 1e-5);
  EXPECT_NEAR(rt.x(1), 0.0, 1e-5);
}

TEST(SolveSdp, LogDetGeneral) {
  // max log det X s.t. tr X <= n, X n x n  ->  X = I, 0; and X <= A -> log det A.
  for (int n : {1, 3, 4, 5}) {
    SdpModel m(0);
    const AffineMatrix X = m.AddSymmetricMatrixVariable(n);
    AffineExpr tr = static_cast<double>(n);
    for (int i = 0; i < n; ++i) tr -= X(i, i);
    m.AddLinearInequality(tr);
    m.MaximizeLogDet(X);
    const SdpResult r = SolveSdp(m);
    ExpectOptimal(m, r, 0.0, 1e-6);
    MatrixXd A = MatrixXd::Random(n, n);
    A = A * A.transpose() + MatrixXd::Identity(n, n);
    SdpModel a(0);
    const AffineMatrix Y = a.AddSymmetricMatrixVariable(n);
    a.AddLmi(AffineMatrix::Constant(A) - Y);
    a.MaximizeLogDet(Y);
    const SdpResult ra = SolveSdp(a);
    ExpectOptimal(a, ra, std::log(A.determinant()), 1e-6);
  }
}

TEST(IsStrictlyFeasible, Cases) {
  // [x 1; 1 y] > 0 with x, y <= 2: strictly feasible.
  SdpModel a(2);
  a.AddLmi(Mat2(AffineExpr::Var(0), 1.0, AffineExpr::Var(1)));
  a.AddBounds(0, -10, 2);
  a.AddBounds(1, -10, 2);
  const FeasibilityResult fa = IsStrictlyFeasible(a);
  EXPECT_EQ(fa.status, FeasibilityStatus::kStrictlyFeasible) << fa.message;
  EXPECT_GT(MinEig(a.EvaluateLmi(0, fa.x)), 0.0);
  // x <= 0.5, y <= 2: x y <= 1 ... needs xy > 1: infeasible.
  SdpModel b(2);
  b.AddLmi(Mat2(AffineExpr::Var(0), 1.0, AffineExpr::Var(1)));
  b.AddBounds(0, -10, 0.4);
  b.AddBounds(1, -10, 2);
  const FeasibilityResult fb = IsStrictlyFeasible(b);
  EXPECT_EQ(fb.status, FeasibilityStatus::kNotStrictlyFeasible) << fb.message;
  EXPECT_LT(fb.margin, 0.0);
  // Feasible but not strictly: x >= 0, x <= 0 (margin 0).
  SdpModel c(1);
  c.AddLinearInequality(AffineExpr::Var(0));
  c.AddLinearInequality(-AffineExpr::Var(0));
  const FeasibilityResult fc = IsStrictlyFeasible(c);
  EXPECT_EQ(fc.status, FeasibilityStatus::kNotStrictlyFeasible) << fc.message;
  EXPECT_NEAR(fc.margin, 0.0, 1e-7);
  // The certificate: Z >= 0, sum tr Z = 1, sum tr(F_i Z) = 0 (normalised).
  const SdpResult& s = fb.sdp;
  ASSERT_EQ(s.lmi_duals.size(), 1u);
  EXPECT_GE(MinEig(s.lmi_duals[0]), -1e-9);
}

// Homogeneous systems (every constraint linear in x, like the QUARCH LMIs in
// the plane): the margin is 0 at x = 0, where every block vanishes when no x
// is strictly feasible.
TEST(IsStrictlyFeasible, HomogeneousSystems) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g;
  auto random_lmi = [&](int vars, const Eigen::VectorXd* at, const Eigen::Matrix2d* value) {
    AffineMatrix F(2);
    std::vector<Eigen::Vector3d> coef(vars);  // (a, b, c) of [a b; b c] per variable
    for (auto& c : coef) c = Eigen::Vector3d(g(rng), g(rng), g(rng));
    if (at) {
      // Make F(at) = value: solve for the last variable's coefficients.
      Eigen::Vector3d rest = Eigen::Vector3d::Zero();
      for (int i = 0; i + 1 < vars; ++i) rest += (*at)(i) * coef[i];
      const Eigen::Vector3d target((*value)(0, 0), (*value)(0, 1), (*value)(1, 1));
      coef[vars - 1] = (target - rest) / (*at)(vars - 1);
    }
    Eigen::VectorXd a(vars), b(vars), c(vars);
    for (int i = 0; i < vars; ++i) {
      a(i) = coef[i](0);
      b(i) = coef[i](1);
      c(i) = coef[i](2);
    }
    return Mat2(AffineExpr::Dot(a), AffineExpr::Dot(b), AffineExpr::Dot(c));
  };
  for (int trial = 0; trial < 5; ++trial) {
    // 300 LMIs in 4 variables, all strictly satisfied at a random x*.
    Eigen::VectorXd xs(4);
    for (int i = 0; i < 4; ++i) xs(i) = 0.5 + std::abs(g(rng));
    SdpModel feasible(4);
    for (int k = 0; k < 300; ++k) {
      Eigen::Matrix2d L;
      L << g(rng), g(rng), 0, g(rng);
      L(1, 0) = 0;
      const Eigen::Matrix2d M = L * L.transpose() + 0.1 * Eigen::Matrix2d::Identity();
      feasible.AddLmi(random_lmi(4, &xs, &M));
    }
    const FeasibilityResult ff = IsStrictlyFeasible(feasible);
    EXPECT_EQ(ff.status, FeasibilityStatus::kStrictlyFeasible) << ff.message;
    double margin = 1e300;
    for (int k = 0; k < feasible.num_lmis(); ++k) margin = std::min(margin, MinEig(feasible.EvaluateLmi(k, ff.x)));
    EXPECT_GT(margin, 0.0);
    // The same with diag(x_i, -x_i) for every i: only x = 0 satisfies them,
    // and the 300 random LMIs vanish there too.
    SdpModel infeasible = feasible;
    for (int i = 0; i < 4; ++i) {
      infeasible.AddLmi(Mat2(AffineExpr::Var(i), 0.0, -AffineExpr::Var(i)));
    }
    const FeasibilityResult fi = IsStrictlyFeasible(infeasible);
    EXPECT_EQ(fi.status, FeasibilityStatus::kNotStrictlyFeasible) << fi.message;
    EXPECT_NEAR(fi.margin, 0.0, 1e-7);
    // Without the random LMIs the normalised traces sum to zero identically.
    SdpModel diag(4);
    for (int i = 0; i < 4; ++i) diag.AddLmi(Mat2(AffineExpr::Var(i), 0.0, -AffineExpr::Var(i)));
    const FeasibilityResult fd = IsStrictlyFeasible(diag);
    EXPECT_EQ(fd.status, FeasibilityStatus::kNotStrictlyFeasible) << fd.message;
  }
}

// A real instance: the 298 QUARCH LMIs (11) of a 150-view sequence whose
// projective reconstruction drifted (scripts/render_demo_scene.py
// --num_views 150 --azimuth_sweep 340 --seed 11, colmap sequential_matcher
// with overlap 5, quarch projective_reconstructor; the coefficients of the
// LMIs in the plane from SolveQuarchLogDetSdp's model, one line per LMI:
// a(0..3) b(0..3) c(0..3) of [a'Pi b'Pi; b'Pi c'Pi]). No plane satisfies
// them strictly (beyond the margin tolerance); the plain margin problem stalls at margin ~ -4e-11 ('no
// further progress': every block vanishes at Pi = 0), the normalised slice
// decides.
TEST(IsStrictlyFeasible, DegenerateQuarchInstanceIsDecided) {
  std::ifstream in(std::string(QUARCH_SOURCE_DIR) + "/tests/sdp/data/quarch_lmis_150_views.txt");
  ASSERT_TRUE(in.good());
  int num_lmis = 0, num_vars = 0;
  in >> num_lmis >> num_vars;
  ASSERT_EQ(num_vars, 4);
  SdpModel model(4);
  for (int k = 0; k < num_lmis; ++k) {
    Eigen::VectorXd a(4), b(4), c(4);
    for (Eigen::VectorXd* v : {&a, &b, &c})
      for (int i = 0; i < 4; ++i) in >> (*v)(i);
    ASSERT_TRUE(in.good());
    model.AddLmi(Mat2(AffineExpr::Dot(a), AffineExpr::Dot(b), AffineExpr::Dot(c)));
  }
  const FeasibilityResult f = IsStrictlyFeasible(model);
  EXPECT_EQ(f.status, FeasibilityStatus::kNotStrictlyFeasible) << f.message;
  EXPECT_NE(f.message.find("normalised slice"), std::string::npos) << f.message;
  // The slice's optimum (-5.5e-9 here: the 150 views' QUARCH set is all
  // but empty) is below the margin tolerance and its duals are feasible.
  ASSERT_EQ(f.sdp.status, SdpStatus::kSolved);
  EXPECT_LE(f.sdp.x(4), FeasibilityOptions().margin_tolerance);
  for (const Eigen::MatrixXd& Z : f.sdp.lmi_duals) EXPECT_GE(MinEig(Z), -1e-9);
}

TEST(Gev, ClosedForm) {
  // max lambda s.t. diag(x0, 1 - x0) - lambda I >= 0 on 0 <= x0 <= 1: 0.5.
  SdpModel m(1);
  m.AddBounds(0, 0.0, 1.0);
  AffineMatrix A(2);
  A.Set(0, 0, AffineExpr::Var(0));
  A.Set(1, 1, 1.0 - AffineExpr::Var(0));
  const AffineMatrix B = AffineMatrix::Constant(MatrixXd::Identity(2, 2));
  const GevResult g = MaximizeMinGeneralizedEigenvalue(m, A, B);
  ASSERT_EQ(g.status, GevStatus::kSolved) << g.message;
  EXPECT_NEAR(g.lambda, 0.5, 1e-6);
  // A fixed pair: GEV of (A, B) is lambda_min(B^-1/2 A B^-1/2).
  Eigen::Matrix3d A3, B3;
  A3 << 4, 1, 0, 1, 3, 1, 0, 1, 2;
  B3 << 2, 0.5, 0, 0.5, 1, 0, 0, 0, 1;
  SdpModel f(0);
  const GevResult g3 = MaximizeMinGeneralizedEigenvalue(f, AffineMatrix::Constant(A3),
                                                        AffineMatrix::Constant(B3));
  ASSERT_EQ(g3.status, GevStatus::kSolved) << g3.message;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix3d> ges(A3, B3);
  EXPECT_NEAR(g3.lambda, ges.eigenvalues()(0), 1e-6);
}

// GevOptions::start and upper_known_infeasible (the branch-and-prune DAQ
// search's warm brackets): started from a feasible point (x = 0, where B =
// B0 > 0) under the proven-infeasible upper end of a plain solve, the
// bisection ends at the same lambda within its tolerance, solving fewer
// margin problems; its witness attains lambda (recomputed with Eigen's
// generalized eigensolver); a start outside the feasible set is ignored.
TEST(Gev, StartPointAndKnownUpperEnd) {
  sdp_test::Rng rng(4242);
  int fewer = 0;
  for (int t = 0; t < 40; ++t) {
    const sdp_test::GevKind kind =
        t % 2 == 0 ? sdp_test::GevKind::kConstantB : sdp_test::GevKind::kAffineB;
    const int n = 2 + t % 4, m = 1 + t % 4;
    const sdp_test::GevInstance g = sdp_test::RandomGevInstance(rng, kind, n, m);
    GevOptions o;
    o.tolerance = 1e-6;
    o.lambda_lower = -1e3;
    const GevResult plain = MaximizeMinGeneralizedEigenvalue(g.model, g.A, g.B, o);
    ASSERT_EQ(plain.status, GevStatus::kSolved) << "t " << t << ": " << plain.message;
    GevOptions w = o;
    w.lambda_upper = plain.lambda_upper;
    w.upper_known_infeasible = true;
    w.start = VectorXd::Zero(m);
    const GevResult warm = MaximizeMinGeneralizedEigenvalue(g.model, g.A, g.B, w);
    ASSERT_EQ(warm.status, GevStatus::kSolved) << "t " << t << ": " << warm.message;
    const double tol = 2e-6 * std::max(1.0, std::abs(plain.lambda));
    EXPECT_NEAR(warm.lambda, plain.lambda, tol) << "t " << t;
    EXPECT_LE(warm.lambda_upper, plain.lambda_upper) << "t " << t;
    EXPECT_LE(warm.lambda_upper - warm.lambda, tol) << "t " << t;
    const Eigen::MatrixXd Ax = g.A.Evaluate(warm.x), Bx = g.B.Evaluate(warm.x);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(Ax, Bx);
    EXPECT_GE(ges.eigenvalues()(0), warm.lambda - 1e-9 * std::max(1.0, std::abs(warm.lambda)))
        << "t " << t;
    for (int i = 0; i < m; ++i) EXPECT_LE(std::abs(warm.x(i)), 1.0 + 1e-7) << "t " << t;
    fewer += warm.sdp_iterations < plain.sdp_iterations;
    // A start outside the box is not used: the plain bisection's result.
    GevOptions out = o;
    out.start = VectorXd::Constant(m, 2.0);
    const GevResult outside = MaximizeMinGeneralizedEigenvalue(g.model, g.A, g.B, out);
    EXPECT_EQ(outside.lambda, plain.lambda) << "t " << t;
    EXPECT_EQ(outside.sdp_iterations, plain.sdp_iterations) << "t " << t;
  }
  EXPECT_EQ(fewer, 40);
}

}  // namespace
}  // namespace quarch

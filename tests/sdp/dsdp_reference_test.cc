// Checks the DSDP reference adapter (tests/sdp/dsdp_reference.h), not our
// solver: on small closed-form problems (which pin the packed index order,
// the off-diagonal convention, the signs of C / A_i / b, the LP cone,
// equalities and the status mapping) DSDP's answer is the known one; on the
// seeded instance generators of sdp_instances.h (random feasible /
// infeasible / unbounded, QUARCH (19) through LinearizeLogDet, the LM step
// (22), the DAQ margin problem), 500 per class, DSDP's objective agrees with
// the bundled SolveSdp's and, wherever DSDP is confident, so does the status:
// a second 500-instance cross-check of our solver beside sdp_crosscheck_test
// (SDPA), with the reference at a tighter gap (1e-9) so that the DAQ margins
// are checked to 1e-6 relative too.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <string>

#include <Eigen/Dense>

#include <gtest/gtest.h>

#include "calib/sdp/sdp.h"
#include "tests/sdp/sdp_check.h"
#include "tests/sdp/sdp_instances.h"

#ifndef QUARCH_HAVE_DSDP
// Built without DSDP (tests/CMakeLists.txt did not find libdsdp-dev).
TEST(DsdpReference, NotBuilt) { GTEST_SKIP() << "DSDP (libdsdp-dev) not found at configure time"; }
#else
#include "tests/sdp/dsdp_reference.h"

namespace quarch {
namespace sdp_test {
namespace {

// 500 per class, as the SDPA cross-check (sdp_crosscheck_test): with DSDP
// at a relative gap of 1e-9 (TestOptions) every class, the DAQ margins too,
// is checked to 1e-6 relative (SDPA at 1e-7 resolves the margins to ~1e-5).
constexpr int kInstances = 500;

double RelDiff(double a, double b, double scale) {
  return std::abs(a - b) / std::max({std::abs(a), std::abs(b), scale});
}

// ---------------------------------------------------------------------------
// Closed form.

TEST(DsdpReference, LinearInequality) {
  // min x s.t. x - 1 >= 0.
  SdpModel m(1);
  m.AddLinearInequality(AffineExpr::Var(0) - 1.0);
  m.SetObjective(AffineExpr::Var(0));
  const ReferenceResult r = SolveWithDsdp(m);
  EXPECT_TRUE(r.confident) << r.phase;
  EXPECT_EQ(r.status, SdpStatus::kSolved) << r.phase;
  EXPECT_NEAR(r.x(0), 1.0, 1e-6);
  EXPECT_NEAR(r.objective, 1.0, 1e-6);
  EXPECT_NEAR(r.dual_objective, 1.0, 1e-5);
}

TEST(DsdpReference, OneByOneLmiAndTwoVariables) {
  // min x0 + 2 x1 s.t. [x0 - 1] >= 0 (a 1x1 LMI), x1 >= 3, x0 + x1 <= 10.
  SdpModel m(2);
  AffineMatrix F(1);
  F.Set(0, 0, AffineExpr::Var(0) - 1.0);
  m.AddLmi(F);
  m.AddLinearInequality(AffineExpr::Var(1) - 3.0);
  m.AddLinearInequality(10.0 - AffineExpr::Var(0) - AffineExpr::Var(1));
  m.SetObjective(AffineExpr::Var(0) + 2.0 * AffineExpr::Var(1));
  const ReferenceResult r = SolveWithDsdp(m);
  EXPECT_EQ(r.status, SdpStatus::kSolved) << r.phase;
  EXPECT_NEAR(r.x(0), 1.0, 1e-6);
  EXPECT_NEAR(r.x(1), 3.0, 1e-6);
  EXPECT_NEAR(r.objective, 7.0, 1e-6);
}

TEST(DsdpReference, TwoByTwoOffDiagonal) {
  // min x s.t. [x 1; 1 x] >= 0: x* = 1 (2 if off-diagonals were doubled,
  // 1/2 if halved).
  SdpModel m(1);
  AffineMatrix F(2);
  F.Set(0, 0, AffineExpr::Var(0));
  F.Set(0, 1, 1.0);
  F.Set(1, 1, AffineExpr::Var(0));
  m.AddLmi(F);
  m.SetObjective(AffineExpr::Var(0));
  const ReferenceResult r = SolveWithDsdp(m);
  EXPECT_EQ(r.status, SdpStatus::kSolved) << r.phase;
  EXPECT_NEAR(r.objective, 1.0, 1e-6);
  // max y s.t. [1 y; y 1] >= 0: y* = 1 (a variable off the diagonal).
  SdpModel m2(1);
  AffineMatrix G(2);
  G.Set(0, 0, 1.0);
  G.Set(0, 1, AffineExpr::Var(0));
  G.Set(1, 1, 1.0);
  m2.AddLmi(G);
  m2.SetObjective(-AffineExpr::Var(0));
  const ReferenceResult r2 = SolveWithDsdp(m2);
  EXPECT_EQ(r2.status, SdpStatus::kSolved) << r2.phase;
  EXPECT_NEAR(r2.x(0), 1.0, 1e-6);
}

TEST(DsdpReference, ThreeByThreePackedOrder) {
  // min x0 + x1 s.t. [x0 0 1; 0 1 0; 1 0 2] >= 0 (x0 >= 1/2) and
  // [1 0 0; 0 x1 1; 0 1 4] >= 0 (x1 >= 1/4), one block each and both in one
  // block-diagonal sense: a wrong packed index order mixes (2, 0) with (1, 1)
  // or (2, 1) and changes the answer.
  SdpModel m(2);
  AffineMatrix A(3), B(3);
  A.Set(0, 0, AffineExpr::Var(0));
  A.Set(0, 2, 1.0);
  A.Set(1, 1, 1.0);
  A.Set(2, 2, 2.0);
  B.Set(0, 0, 1.0);
  B.Set(1, 1, AffineExpr::Var(1));
  B.Set(1, 2, 1.0);
  B.Set(2, 2, 4.0);
  m.AddLmi(A);
  m.AddLmi(B);
  m.SetObjective(AffineExpr::Var(0) + AffineExpr::Var(1));
  const ReferenceResult r = SolveWithDsdp(m);
  EXPECT_EQ(r.status, SdpStatus::kSolved) << r.phase;
  EXPECT_NEAR(r.x(0), 0.5, 1e-6);
  EXPECT_NEAR(r.x(1), 0.25, 1e-6);
  EXPECT_NEAR(r.objective, 0.75, 1e-6);
}

TEST(DsdpReference, Equality) {
  // min x0 + x1 s.t. x0 - x1 - 1 = 0, x1 >= 0: x = (1, 0).
  SdpModel m(2);
  m.AddEquality(AffineExpr::Var(0) - AffineExpr::Var(1) - 1.0);
  m.AddLinearInequality(AffineExpr::Var(1));
  m.SetObjective(AffineExpr::Var(0) + AffineExpr::Var(1));
  const ReferenceResult r = SolveWithDsdp(m);
  EXPECT_EQ(r.status, SdpStatus::kSolved) << r.phase;
  EXPECT_NEAR(r.x(0), 1.0, 1e-5);
  EXPECT_NEAR(r.x(1), 0.0, 1e-5);
  EXPECT_NEAR(r.objective, 1.0, 1e-5);
}

TEST(DsdpReference, LogDetThroughLinearization) {
  // max log det [x0 x1; x1 x2] s.t. x0 + x2 <= 2: the identity, log det 0;
  // the linearised objective is -t with t = sqrt(det).
  SdpModel m(3);
  AffineMatrix G(2);
  G.Set(0, 0, AffineExpr::Var(0));
  G.Set(0, 1, AffineExpr::Var(1));
  G.Set(1, 1, AffineExpr::Var(2));
  m.AddLinearInequality(2.0 - AffineExpr::Var(0) - AffineExpr::Var(2));
  m.MaximizeLogDet(G);
  const ReferenceResult r = SolveWithDsdp(LinearizeLogDet(m));
  EXPECT_EQ(r.status, SdpStatus::kSolved) << r.phase;
  EXPECT_NEAR(r.objective, -1.0, 1e-6);
  EXPECT_NEAR(r.x(0), 1.0, 1e-4);
  EXPECT_NEAR(r.x(1), 0.0, 1e-4);
  EXPECT_NEAR(r.x(2), 1.0, 1e-4);
}

TEST(DsdpReference, InfeasibleAndUnbounded) {
  // x - 1 >= 0 and -x >= 0: no x (our kPrimalInfeasible = DSDP's (D)
  // infeasible).
  SdpModel inf(1);
  inf.AddLinearInequality(AffineExpr::Var(0) - 1.0);
  inf.AddLinearInequality(-AffineExpr::Var(0));
  inf.SetObjective(AffineExpr::Var(0));
  const ReferenceResult ri = SolveWithDsdp(inf);
  EXPECT_TRUE(ri.confident) << ri.phase;
  EXPECT_EQ(ri.status, SdpStatus::kPrimalInfeasible) << ri.phase;
  // The same with a 2x2 LMI [x 0; 0 -x - 1] >= 0.
  SdpModel inf2(1);
  AffineMatrix F(2);
  F.Set(0, 0, AffineExpr::Var(0));
  F.Set(1, 1, -AffineExpr::Var(0) - 1.0);
  inf2.AddLmi(F);
  inf2.SetObjective(AffineExpr::Var(0));
  const ReferenceResult ri2 = SolveWithDsdp(inf2);
  EXPECT_TRUE(ri2.confident) << ri2.phase;
  EXPECT_EQ(ri2.status, SdpStatus::kPrimalInfeasible) << ri2.phase;
  // min x s.t. 5 - x >= 0: unbounded below (our kDualInfeasible = DSDP's (D)
  // unbounded).
  SdpModel unb(1);
  unb.AddLinearInequality(5.0 - AffineExpr::Var(0));
  unb.SetObjective(AffineExpr::Var(0));
  const ReferenceResult ru = SolveWithDsdp(unb);
  EXPECT_NE(ru.status, SdpStatus::kSolved) << ru.phase;
  if (ru.confident) {
    EXPECT_EQ(ru.status, SdpStatus::kDualInfeasible) << ru.phase;
  }
  std::printf("unbounded 1-D LP: DSDP %s x = %g\n", ru.phase.c_str(), ru.x(0));
}

// ---------------------------------------------------------------------------
// The seeded instance classes, DSDP vs the bundled solver.

struct Stats {
  int n = 0, confident = 0, status_mismatch = 0, both_solved = 0, ours_inaccurate = 0;
  // Primal and dual infeasible at once: DSDP certified the one, ours the other.
  int both_infeasible = 0;
  double max_rel_diff = 0.0, max_rel_diff_inaccurate = 0.0, max_abs_x = 0.0;
  double mean_iterations = 0.0;
  std::map<std::string, int> not_confident;  // DSDP's phase -> count
};

void Print(const char* name, const Stats& s) {
  std::printf("%-12s n=%d dsdp_confident=%d status_mismatch=%d both_solved=%d "
              "(ours inaccurate %d) primal_and_dual_infeasible=%d max_rel_obj_diff=%.2e (ours "
              "inaccurate: %.2e) max_abs_x=%.2e dsdp_iters=%.1f\n",
              name, s.n, s.confident, s.status_mismatch, s.both_solved, s.ours_inaccurate,
              s.both_infeasible, s.max_rel_diff, s.max_rel_diff_inaccurate, s.max_abs_x,
              s.mean_iterations);
  for (const auto& kv : s.not_confident) {
    std::printf("%-12s   DSDP not confident: %s x%d\n", name, kv.first.c_str(), kv.second);
  }
}

// DSDP's relative gap tolerance here. ReferenceOptions' 1e-7 (the
// benchmark's) has an absolute floor of 1 (the gap is relative to
// 1 + |pp|/2 + |dd|/2), i.e. ~1e-7 absolute on objectives ~1e-2 (DAQ margins,
// log det Z), which is ~1e-5 relative; 1e-9 resolves them to 1e-6.
ReferenceOptions TestOptions() {
  ReferenceOptions o = DsdpDefaultOptions();
  o.epsilon = 1e-9;
  return o;
}

// `to_objective` maps DSDP's linear objective (of LinearizeLogDet(model)) to
// ours; `scale` is the floor of the relative difference's denominator.
// `inaccurate_tolerance` applies where ours is kSolvedInaccurate.
void Compare(const SdpModel& model, Stats* s, const std::function<double(double)>& to_objective,
             double scale, double tolerance, double inaccurate_tolerance = 1e-4) {
  const SdpResult ours = SolveSdp(model);
  const ReferenceResult ref = SolveWithDsdp(LinearizeLogDet(model), TestOptions());
  ++s->n;
  s->mean_iterations += (ref.iterations - s->mean_iterations) / s->n;
  if (ref.x.size() > 0) s->max_abs_x = std::max(s->max_abs_x, ref.x.cwiseAbs().maxCoeff());
  if (!ref.confident) {
    ++s->not_confident[ref.phase];
    return;
  }
  ++s->confident;
  const SdpStatus ours_status = ours.usable() ? SdpStatus::kSolved : ours.status;
  if (ours_status == SdpStatus::kDualInfeasible && ref.status == SdpStatus::kPrimalInfeasible) {
    // A problem can be primal and dual infeasible at once (seen once in 500
    // of the "infeasible" generator's instances, t = 229 of seed 222): then
    // DSDP's primal-infeasibility verdict and our unboundedness ray are both
    // right. Ours is accepted if its ray, recomputed from the model, is one:
    // A d >= 0 (to 1e-8) with c'd = -1.
    const Check c = Recompute(model, ours);
    if (c.ray_violation <= 1e-8 && std::abs(c.ray_cost + 1.0) <= 1e-8) {
      ++s->both_infeasible;
      return;
    }
  }
  if (ours_status != ref.status) {
    ++s->status_mismatch;
    ADD_FAILURE() << "status: ours " << SdpStatusToString(ours.status) << " (" << ours.message
                  << "), DSDP " << ref.phase << " objective " << ref.objective;
    return;
  }
  if (ref.status == SdpStatus::kSolved && ours.usable()) {
    ++s->both_solved;
    const double d = RelDiff(ours.objective, to_objective(ref.objective), scale);
    if (ours.status == SdpStatus::kSolved) {
      s->max_rel_diff = std::max(s->max_rel_diff, d);
      EXPECT_LE(d, tolerance) << "ours " << ours.objective << " DSDP "
                              << to_objective(ref.objective) << " (" << ref.phase << ")";
    } else {
      ++s->ours_inaccurate;
      s->max_rel_diff_inaccurate = std::max(s->max_rel_diff_inaccurate, d);
      EXPECT_LE(d, inaccurate_tolerance) << "ours (inaccurate) " << ours.objective << " DSDP "
                                         << to_objective(ref.objective);
    }
  }
}

double Identity(double v) { return v; }

// Random LMI problems of one kind (3..12 variables, 3..14 blocks of up to 6 rows,
// cycling), solved by both; the statuses agree wherever DSDP is confident.
Stats CompareRandom(RandomKind kind, uint64_t seed, const char* name) {
  Rng rng(seed);
  Stats s;
  for (int t = 0; t < kInstances; ++t) {
    Compare(RandomLmiProblem(rng, kind, 3 + t % 10, 3 + t % 12, 6), &s, Identity, 1e-3, 1e-6);
  }
  Print(name, s);
  EXPECT_EQ(s.status_mismatch, 0);
  return s;
}

TEST(DsdpReference, RandomFeasible) {
  EXPECT_GE(CompareRandom(RandomKind::kFeasible, 111, "feasible").both_solved, 0.9 * kInstances);
}

TEST(DsdpReference, RandomInfeasible) {
  EXPECT_GE(CompareRandom(RandomKind::kInfeasible, 222, "infeasible").confident, 0.5 * kInstances);
}

TEST(DsdpReference, RandomUnbounded) {
  EXPECT_GE(CompareRandom(RandomKind::kUnbounded, 333, "unbounded").confident, 0.5 * kInstances);
}

TEST(DsdpReference, Quarch19) {
  Rng rng(444);
  Stats s;
  for (int t = 0; t < kInstances; ++t) {
    // DSDP maximises t = sqrt(det Z) (minimises -t): log det Z = 2 log t.
    Compare(QuarchModel(RandomQuarchData(rng, 4 + t % 13)), &s,
            [](double v) { return 2.0 * std::log(-v); }, 1e-3, 1e-6);
  }
  Print("quarch19", s);
  EXPECT_EQ(s.status_mismatch, 0);
  EXPECT_GE(s.both_solved, 0.9 * kInstances);
}

// The LM step: delta* ~ 1e-6 against data up to ~1e4 (H from ~1e-3 to ~1e4);
// DSDP's gap has an absolute floor of 1, so at 1e-9 its delta is within
// ~1e-4 of F'F of the closed form (max 1.09e-4 over the 425 confident of 500
// instances; at the benchmark's 1e-7: ~1e-3, like SDPA at 1e-7, see
// sdp_crosscheck_test), and it is checked to 2e-4. Against the bundled
// solver the check is 1e-3 of F'F (observed 1.09e-4: DSDP's own error).
constexpr double kLmClosedFormTolerance = 2e-4;
constexpr double kLmTolerance = 1e-3;

// The LM step, also against its closed form delta* = F'F - g'H^-1 g whenever
// the unconstrained minimiser d = -H^-1 g is strictly feasible for the LMIs
// (independent of our solver).
TEST(DsdpReference, LmStep22) {
  Rng rng(555);
  Stats s;
  int closed_form = 0;
  double max_closed_diff = 0.0;
  for (int t = 0; t < kInstances; ++t) {
    const QuarchData d = RandomQuarchData(rng, 4 + t % 13);
    const SdpModel m = LmStepModel(rng, d, QuarchPlane(d));
    // delta is in [0, F'F]: relative to F'F.
    const double ftf = -m.lmi(0)(3, 3).constant();
    // Where ours is kSolvedInaccurate (a stalled solve, 52 of 500) it is not
    // checked against DSDP here (observed up to 1.8e-5 of F'F): that is our
    // solver's accuracy, not the adapter's; the closed form below checks DSDP.
    Compare(m, &s, Identity, ftf, kLmTolerance, /*inaccurate_tolerance=*/1.0);
    double margin = 0.0;
    const Eigen::VectorXd xu = LmStepClosedForm(m, &margin);
    if (margin > 1e-9) {
      const ReferenceResult r = SolveWithDsdp(m, TestOptions());
      if (!r.confident) continue;
      ASSERT_EQ(r.status, SdpStatus::kSolved) << r.phase;
      ++closed_form;
      const double diff = std::abs(r.objective - xu(3)) / ftf;
      max_closed_diff = std::max(max_closed_diff, diff);
      EXPECT_LE(diff, kLmClosedFormTolerance) << "DSDP " << r.objective << " closed form " << xu(3);
    }
  }
  Print("lm_step22", s);
  std::printf("lm_step22 closed-form instances=%d max_rel_diff_dsdp_vs_closed_form=%.2e\n",
              closed_form, max_closed_diff);
  EXPECT_GT(closed_form, kInstances / 2);
  EXPECT_EQ(s.status_mismatch, 0);
  EXPECT_GE(s.both_solved, 0.7 * kInstances);
}

TEST(DsdpReference, DaqMargin) {
  Rng rng(666);
  Stats s;
  for (int t = 0; t < kInstances; ++t) {
    Compare(MarginModel(DaqModel(rng, 3 + t % 6, t % 2 == 0)), &s, Identity, 1e-3, 1e-6);
  }
  Print("daq_margin", s);
  EXPECT_EQ(s.status_mismatch, 0);
  EXPECT_GE(s.both_solved, 0.7 * kInstances);
}

// ---------------------------------------------------------------------------
// The generalized-eigenvalue problem (MaximizeMinGeneralizedEigenvalue: a
// bisection on lambda over our margin problems), 500 instances
// (RandomGevInstance: 200 with a constant B, 200 with an affine B, 100
// infeasible). Checked independently of our solver:
//  - the witness: lambda_min(A(x), B(x)) at the returned x, recomputed by
//    Eigen's generalized eigensolver, is >= the returned lambda, and x is in
//    the box;
//  - constant B: DSDP solves max lambda s.t. A(x) - lambda B >= 0 on the box
//    as one linear SDP; the two lambdas agree to 1e-6 relative;
//  - affine B: DSDP confirms the bracket: its margin max t s.t. A(x) -
//    lambda B(x) >= t I, B(x) >= 0, box, is > 0 at lambda - delta and < 0 at
//    lambda_upper + delta (delta = 1e-6 max(1, |lambda|)), i.e. the optimum
//    is within 1e-6 relative of ours;
//  - infeasible: ours reports kInfeasible and DSDP's margin of B(x) >= 0 on
//    the box is < 0.

// t I (n x n), t = x_v.
AffineMatrix VarTimesIdentity(int n, int v) {
  AffineMatrix T(n);
  for (int i = 0; i < n; ++i) T.Set(i, i, AffineExpr::Var(v));
  return T;
}

// max t s.t. model, B(x) >= 0, A(x) - lambda B(x) - t I >= 0, t <= 1 (t the
// last variable), as minimise -t.
SdpModel GevMarginAt(const GevInstance& g, double lambda) {
  const int m = g.model.num_vars();
  SdpModel fm(m + 1);
  for (int k = 0; k < g.model.num_lmis(); ++k) fm.AddLmi(g.model.lmi(k));
  for (int l = 0; l < g.model.num_inequalities(); ++l) fm.AddLinearInequality(g.model.inequality(l));
  fm.AddLmi(g.B);
  fm.AddLmi(g.A - lambda * g.B - VarTimesIdentity(g.A.rows(), m));
  fm.AddLinearInequality(1.0 - AffineExpr::Var(m));
  fm.SetObjective(-AffineExpr::Var(m));
  return fm;
}

TEST(DsdpReference, GeneralizedEigenvalue) {
  Rng rng(777);
  int solved = 0, infeasible = 0, infeasible_not_confident = 0, direct = 0, direct_not_confident = 0, bracket = 0, bracket_not_confident = 0;
  double max_direct_diff = 0.0, min_witness_excess = std::numeric_limits<double>::infinity();
  for (int t = 0; t < kInstances; ++t) {
    const GevKind kind = t % 5 == 4 ? GevKind::kInfeasible
                         : t % 2 == 0 ? GevKind::kConstantB
                                      : GevKind::kAffineB;
    const int n = 2 + t % 5, m = 1 + t % 4;
    const GevInstance g = RandomGevInstance(rng, kind, n, m);
    const GevResult r = MaximizeMinGeneralizedEigenvalue(g.model, g.A, g.B);
    if (kind == GevKind::kInfeasible) {
      EXPECT_EQ(r.status, GevStatus::kInfeasible) << "t " << t << ": " << r.message;
      // max t s.t. B(x) - t I >= 0, |x_i| <= 1 (t the last variable).
      SdpModel feas(m + 1);
      for (int i = 0; i < m; ++i) feas.AddBounds(i, -1.0, 1.0);
      feas.AddLmi(g.B - VarTimesIdentity(n, m));
      feas.SetObjective(-AffineExpr::Var(m));
      const ReferenceResult ref = SolveWithDsdp(feas, TestOptions());
      ++infeasible;
      if (!ref.confident) {
        ++infeasible_not_confident;
        continue;
      }
      EXPECT_EQ(ref.status, SdpStatus::kSolved) << ref.phase;
      EXPECT_GT(ref.objective, 0.0) << "t " << t << ": DSDP's margin of B(x) >= 0 is " << -ref.objective;
      continue;
    }
    ASSERT_EQ(r.status, GevStatus::kSolved) << "t " << t << ": " << r.message;
    ++solved;
    const double scale = std::max(1.0, std::abs(r.lambda));
    EXPECT_LE(r.lambda_upper - r.lambda, 1e-7 * scale);
    // The witness, recomputed.
    ASSERT_EQ(r.x.size(), m);
    EXPECT_LE(r.x.cwiseAbs().maxCoeff(), 1.0 + 1e-9);
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(g.A.Evaluate(r.x),
                                                                       g.B.Evaluate(r.x));
    const double witness = ges.eigenvalues()(0);
    min_witness_excess = std::min(min_witness_excess, (witness - r.lambda) / scale);
    EXPECT_GE(witness, r.lambda - 1e-9 * scale) << "t " << t;
    if (kind == GevKind::kConstantB) {
      // max lambda s.t. A(x) - lambda B0 >= 0, |x_i| <= 1 (lambda the last variable).
      SdpModel lin(m + 1);
      for (int i = 0; i < m; ++i) lin.AddBounds(i, -1.0, 1.0);
      AffineMatrix LB(n);  // lambda B0
      for (int i = 0; i < n; ++i) {
        for (int j = i; j < n; ++j) LB.Set(i, j, g.B(i, j).constant() * AffineExpr::Var(m));
      }
      lin.AddLmi(g.A - LB);
      lin.SetObjective(-AffineExpr::Var(m));
      const ReferenceResult ref = SolveWithDsdp(lin, TestOptions());
      if (!ref.confident) {
        ++direct_not_confident;
        continue;
      }
      ASSERT_EQ(ref.status, SdpStatus::kSolved) << ref.phase;
      const double d = RelDiff(r.lambda, -ref.objective, 1.0);
      max_direct_diff = std::max(max_direct_diff, d);
      EXPECT_LE(d, 1e-6) << "t " << t << ": ours " << r.lambda << " DSDP " << -ref.objective;
      ++direct;
    } else {
      const double delta = 1e-6 * scale;
      const ReferenceResult below = SolveWithDsdp(GevMarginAt(g, r.lambda - delta), TestOptions());
      const ReferenceResult above =
          SolveWithDsdp(GevMarginAt(g, r.lambda_upper + delta), TestOptions());
      if (!below.confident || !above.confident) {
        ++bracket_not_confident;
        continue;
      }
      ++bracket;
      EXPECT_LT(below.objective, 0.0) << "t " << t << ": DSDP margin at lambda - delta " << -below.objective;
      EXPECT_GT(above.objective, 0.0) << "t " << t << ": DSDP margin at lambda_upper + delta "
                                      << -above.objective;
    }
  }
  std::printf("gev n=%d solved=%d infeasible=%d (dsdp not confident %d) "
              "constant_B_vs_dsdp=%d (max_rel_diff %.2e, dsdp not confident %d) "
              "affine_B_bracket_confirmed_by_dsdp=%d (dsdp not confident %d) "
              "min_witness_excess=%.2e\n",
              kInstances, solved, infeasible, infeasible_not_confident, direct, max_direct_diff,
              direct_not_confident, bracket, bracket_not_confident, min_witness_excess);
  EXPECT_EQ(solved + infeasible, kInstances);
  EXPECT_GE(direct, 0.9 * 200);
  EXPECT_GE(bracket, 0.9 * 200);
  EXPECT_GE(infeasible - infeasible_not_confident, 0.9 * 100);
}

}  // namespace
}  // namespace sdp_test
}  // namespace quarch
#endif  // QUARCH_HAVE_DSDP

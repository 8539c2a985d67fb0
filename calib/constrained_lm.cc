#include "calib/constrained_lm.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "calib/util/check.h"

namespace quarch {
namespace {

Eigen::Vector4d Plane(const Eigen::Vector3d& x) { return Eigen::Vector4d(x(0), x(1), x(2), 1.0); }

}  // namespace

const char* ConstrainedLmDampingToString(ConstrainedLmDamping damping) {
  switch (damping) {
    case ConstrainedLmDamping::kLevenbergMarquardt:
      return "levenberg_marquardt";
    case ConstrainedLmDamping::kPaper:
      return "paper";
  }
  return "unknown";
}

bool ConstrainedLmOptions::Check() const {
  return mu > 0 && initial_lambda > 0 && max_steps >= 0 && max_iterations >= 0 && function_tolerance >= 0 && parameter_tolerance >= 0 &&
         gradient_tolerance >= 0 && absolute_cost_tolerance >= 0 && rejection_factor > 1 &&
         max_consecutive_rejections >= 1 && backtrack_factor > 0 && backtrack_factor < 1 &&
         max_backtracks >= 0 && initial_lmi_tolerance >= 0 && sdp.Check();
}

ConstrainedLmSummary MinimizeConstrainedLm(const ModulusCost& cost,
                                           const std::vector<Lmi2>& lmis, Eigen::Vector3d* x,
                                           const ConstrainedLmOptions& options) {
  THROW_CHECK(options.Check()) << "invalid ConstrainedLmOptions";
  THROW_CHECK(x != nullptr);
  ConstrainedLmSummary summary;
  Eigen::VectorXd F;
  Eigen::MatrixXd J;
  if (!cost.Evaluate(*x, &F, &J) || !F.allFinite() || !J.allFinite()) {
    summary.message = "The residuals are undefined at the initial point";
    return summary;
  }
  summary.min_lmi_eigenvalue = MinLmiEigenvalue(lmis, Plane(*x));
  // A start on the boundary within the solver's tolerance (e.g. the SDP (17)
  // plane, whose LMIs can be active) is accepted; the iterates then never go
  // below its smallest eigenvalue (0 for a start inside C).
  const double floor = std::min(0.0, summary.min_lmi_eigenvalue);
  const Eigen::Vector3d x0 = *x;
  if (!(summary.min_lmi_eigenvalue >= -options.initial_lmi_tolerance)) {
    summary.message = StrCat("The initial point violates the LMIs (smallest eigenvalue ",
                             summary.min_lmi_eigenvalue, ")");
    return summary;
  }
  double f = F.squaredNorm();
  summary.initial_cost = summary.final_cost = f;
  summary.cost_history.push_back(f);
  // mu_0 = mu ||F(x_0)|| (paper), in units of J'J: times max diag(J_0'J_0)
  // when scale_aware_mu (deviation; the paper's data have J'J = O(1), ours
  // may not: the damping is then mu ||F|| relative to J'J, invariant to a
  // rescaling of x).
  // kLevenbergMarquardt: mu_0 = initial_lambda max diag(J_0'J_0), exactly as
  // MinimizeLevenbergMarquardt.
  const bool lm_damping = options.damping == ConstrainedLmDamping::kLevenbergMarquardt;
  const double max_diag_jtj = std::max((J.transpose() * J).diagonal().maxCoeff(), 1e-300);
  const double jtj_scale = options.scale_aware_mu ? max_diag_jtj : 1.0;
  double mu = lm_damping ? options.initial_lambda * max_diag_jtj
                         : options.mu * std::sqrt(f) * jtj_scale;
  int rejections = 0;
  // The factor mu is raised by on a rejected step: 2 (kLevenbergMarquardt, as
  // MinimizeLevenbergMarquardt) or rejection_factor (kPaper), doubled after
  // each further consecutive rejection (as Nielsen's nu), reset when a step
  // is accepted.
  const double nu0 = lm_damping ? 2.0 : options.rejection_factor;
  double nu = nu0;
  std::string why;
  // The step SDP (22) (see below), built at the first step that needs it:
  // min t_1 + t_2 + t_3 over (v, t) subject to [1 v_i; v_i t_i] >= 0 and
  // one 2x2 LMI per QUARCH LMI, whose data (affine in v) each step sets in
  // place.
  SdpModel step_model;
  auto build_step_model = [&]() {
    step_model = SdpModel(6);
    for (int r = 0; r < 3; ++r) {
      AffineMatrix Q(2);
      Q.Set(0, 0, AffineExpr(1.0));
      Q.Set(0, 1, AffineExpr::Var(r));
      Q.Set(1, 1, AffineExpr::Var(3 + r));
      step_model.AddLmi(std::move(Q));
    }
    for (size_t l = 0; l < lmis.size(); ++l) {
      AffineMatrix Lm(2);
      for (const auto& [i, j] : {std::pair(0, 0), std::pair(0, 1), std::pair(1, 1)}) {
        Lm.Set(i, j, AffineExpr(0.0, Eigen::VectorXd::Zero(3)));
      }
      step_model.AddLmi(std::move(Lm));
    }
    step_model.SetObjective(AffineExpr::Var(3) + AffineExpr::Var(4) + AffineExpr::Var(5));
  };
  while (true) {
    const Eigen::Vector3d g = J.transpose() * F;
    if (CostBelowTolerance(f, options.absolute_cost_tolerance, &why) ||
        GradientToleranceReached(g, options.gradient_tolerance, &why)) {
      summary.termination_type = TerminationType::kConvergence;
      break;
    }
    if (IterationLimitReached(summary.iterations, options.max_iterations, &why) ||
        IterationLimitReached(summary.steps, options.max_steps, &why)) {
      summary.termination_type = TerminationType::kNoConvergence;
      break;
    }
    if (rejections >= options.max_consecutive_rejections) {
      summary.termination_type = TerminationType::kFailure;
      why = StrCat(rejections, " consecutive steps were rejected (mu ", mu, ")");
      break;
    }
    ++summary.steps;
    const Eigen::Matrix3d A = J.transpose() * J + mu * Eigen::Matrix3d::Identity();
    const Eigen::Vector3d d_free = A.ldlt().solve(-g);
    const double s = d_free.norm();
    if (!(s > 0) || !std::isfinite(s)) {
      summary.termination_type = TerminationType::kConvergence;
      why = "Zero step: the gradient vanishes";
      break;
    }
    // If the LM step d_free stays in C (skip_sdp_for_feasible_steps), it is
    // the exact solution of (22): the minimiser of the strictly convex
    // objective of (20) over all d is feasible. No SDP is needed.
    Eigen::Vector3d d = d_free;
    bool inexact_step = false;  // the step SDP stalled (its last iterate is used)
    double min_eig = options.skip_sdp_for_feasible_steps
                         ? MinLmiEigenvalue(lmis, Plane(*x + d_free))
                         : -std::numeric_limits<double>::infinity();
    if (!(min_eig >= floor)) {
      ++summary.iterations;
      // (22) in the variables v (0..2) and t (3..5), with d = d_free + sigma L^-T v,
      // A = L L': since ||F + J d||^2 + mu ||d||^2 = const + (d - d_free)'A(d - d_free)
      // = const + sigma^2 ||v||^2, (22) is (exactly)
      //   min t_1 + t_2 + t_3  s.t.  [1 v_i; v_i t_i] >= 0 (i = 1..3),
      //                              LMIs at (x + d_free + sigma L^-T v, 1) >= 0,
      // with sigma = ||L' d_free|| (the LM step's length in the A-norm): the
      // current plane (d = 0, in C) is then v0 = -L'd_free / sigma, of unit
      // norm, so the optimum has ||v|| <= 1 and sum t_i <= 1 (v = 0 when the
      // LMIs are inactive) whatever the conditioning of A. The epigraph
      // t >= ||v||^2 is split into t_i >= v_i^2 (three 2x2 LMIs instead of
      // [I v; v' t] >= 0, exactly the same set): the solver batches 2x2 blocks
      // (SdpOptions::batch_2x2_blocks), and a 4x4 block's eigendecompositions
      // were the largest fixed cost of each step SDP at 4-8 views.
      const Eigen::LLT<Eigen::Matrix3d> llt(A);
      const Eigen::Matrix3d L = llt.matrixL();
      const Eigen::Matrix3d LinvT = L.transpose().inverse();
      const double sigma = (L.transpose() * d_free).norm();
      const Eigen::Matrix3d D = sigma * LinvT;  // d = d_free + D v
      // The LMIs' data of this step, in place (step_model's structure is
      // the same at every step).
      if (step_model.num_lmis() == 0) build_step_model();
      const Eigen::Vector4d p = Plane(*x + d_free);
      for (size_t l = 0; l < lmis.size(); ++l) {
        const Lmi2& lmi = lmis[l];
        const int k = 3 + static_cast<int>(l);
        const Eigen::Vector3d a = D.transpose() * lmi.va.head<3>();
        const Eigen::Vector3d b = D.transpose() * lmi.vb.head<3>();
        const Eigen::Vector3d c = D.transpose() * lmi.vc.head<3>();
        step_model.AssignLmiEntry(k, 0, 0, p.dot(lmi.va), a);
        step_model.AssignLmiEntry(k, 0, 1, p.dot(lmi.vb), b);
        step_model.AssignLmiEntry(k, 1, 1, p.dot(lmi.vc), c);
      }
      const SdpResult sdp = SolveSdpWith(options.sdp_solver, step_model, options.sdp);
      summary.sdp_iterations += sdp.iterations;
      const bool stalled = (sdp.status == SdpStatus::kNumericalError ||
                            sdp.status == SdpStatus::kIterationLimit) &&
                           sdp.x.size() >= 3 && sdp.x.allFinite();
      if (stalled) ++summary.inexact_steps;  // the step is still checked below
      inexact_step = stalled;
      if (!sdp.ok() && !stalled) {
        summary.termination_type = TerminationType::kFailure;
        why = StrCat("The step SDP (22) failed: ", SdpStatusToString(sdp.status), ": ",
                     sdp.message);
        break;
      }
      d = d_free + D * sdp.x.head<3>();
      // Where the LM step itself stays in C, (22)'s exact solution is v = 0,
      // d = d_free (as for skip_sdp_for_feasible_steps): the SDP's answer,
      // exact only to its tolerance (||v|| ~ sqrt of its absolute gap, in
      // units of sigma L^-T), is replaced by it.
      if (MinLmiEigenvalue(lmis, Plane(*x + d_free)) >= floor) d = d_free;
      // Stay in C. The SDP solution may violate an active LMI by the solver's
      // tolerance. First pull it slightly towards the start x_0 (inside C, and
      // strictly inside for the (19) plane): the smallest eigenvalue is concave
      // in the plane, so a small pull restores feasibility while keeping the
      // progress along the boundary; otherwise shorten the step.
      min_eig = MinLmiEigenvalue(lmis, Plane(*x + d));
      for (double beta = 1e-8; !(min_eig >= floor) && beta <= 0.11; beta *= 10.0) {
        const Eigen::Vector3d pulled = d + beta * (x0 - *x - d);
        const double e = MinLmiEigenvalue(lmis, Plane(*x + pulled));
        if (e >= floor) {
          d = pulled;
          min_eig = e;
        }
      }
      for (int b = 0; b < options.max_backtracks && !(min_eig >= floor); ++b) {
        d *= options.backtrack_factor;
        min_eig = MinLmiEigenvalue(lmis, Plane(*x + d));
      }
      if (!(min_eig >= floor)) d.setZero();
    }
    if (ParameterToleranceReached(d, *x, options.parameter_tolerance, &why)) {
      summary.termination_type = TerminationType::kConvergence;
      break;
    }
    const Eigen::Vector3d x_new = *x + d;
    Eigen::VectorXd F_new;
    Eigen::MatrixXd J_new;
    const bool defined = cost.Evaluate(x_new, &F_new, &J_new) && F_new.allFinite() &&
                         J_new.allFinite();
    const double f_new = defined ? F_new.squaredNorm() : 0.0;
    // Decrease predicted by the Gauss-Newton model: f - ||F + J d||^2.
    const double predicted = -(2.0 * g.dot(d) + (J * d).squaredNorm());
    if (defined && f_new < f) {
      // (kLevenbergMarquardt: rho = 1 when the predicted decrease is not
      // positive, as MinimizeLevenbergMarquardt.)
      const double rho = predicted > 0 ? (f - f_new) / predicted : lm_damping ? 1.0 : 0.0;
      const bool small_change =
          FunctionToleranceReached(f, f_new, options.function_tolerance, &why);
      *x = x_new;
      F = F_new;
      J = J_new;
      f = f_new;
      summary.cost_history.push_back(f);
      summary.min_lmi_eigenvalue = std::min(summary.min_lmi_eigenvalue, min_eig);
      ++summary.accepted_steps;
      rejections = 0;
      nu = nu0;
      if (lm_damping) {
        // The unconstrained LM's rule (Nielsen), as MinimizeLevenbergMarquardt.
        mu *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
        if (small_change) {
          summary.termination_type = TerminationType::kConvergence;
          break;
        }
        continue;
      }
      // The paper's rule (Sec. 5): mu_{k+1} = min(mu_k, mu_k ||F(x_{k+1})||).
      double mu_next = std::min(mu, mu * std::sqrt(f));
      // Deviation (gain ratio): the paper's rule never lowers mu while
      // ||F|| >= 1, and mu_0 = mu ||F_0|| is not related to the scale of J'J
      // (which depends on the frame of the cameras): with J'J << mu_k every
      // step is a tiny gradient step and the method stalls (seen on a front
      // end's output: 50 accepted steps, cost 2.23 -> 2.19). Where the
      // Gauss-Newton model predicts the decrease well (gain ratio rho), mu is
      // also lowered as in standard LM (Nielsen: mu *= max(1/3, 1 - (2 rho - 1)^3)).
      // And where the model predicts the decrease poorly (rho < 1/4: an
      // accepted but poor step), mu is not lowered (the paper's rule would
      // lower it by ||F|| anyway): Nielsen's factor raises it (up to 2x).
      // Without this, on a flat valley with ||F|| << 1 the paper's rule
      // shrinks mu by ||F|| per accepted step faster than rejections raise
      // it, and the method crawls with near Gauss-Newton steps of gain ratio
      // ~0.05 (seen: 50 SDPs, cost 2% above the interior minimum).
      if (options.gain_ratio_update && predicted > 0) {
        const double nielsen = std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
        mu_next = rho < 0.25 ? mu * nielsen : std::min(mu_next, mu * nielsen);
      }
      mu = mu_next;
      if (small_change) {
        summary.termination_type = TerminationType::kConvergence;
        break;
      }
    } else {
      // A rejected step that the model does not expect to lower the cost
      // either: x is a minimum on C to the accuracy of the step SDP (e.g. on
      // C's boundary, where (22)'s answer is d ~ 0 up to its tolerance, and
      // the pull back into C makes the step slightly worse). Raising mu
      // cannot help there, and without this rule such steps are rejected
      // until the parameter tolerance or the rejection limit stops the
      // method (seen: 54 SDPs, 26 of them rejected at the final cost).
      if (defined && !inexact_step &&
          ModelDecreaseToleranceReached(f, predicted, options.function_tolerance, &why)) {
        summary.termination_type = TerminationType::kConvergence;
        break;
      }
      ++rejections;
      // Raise mu (kPaper: from at least a small fraction of J'J, in case the
      // paper's rule has driven it to ~0).
      mu = lm_damping ? mu * nu
                      : std::max(mu * nu, 1e-8 * (J.transpose() * J).diagonal().maxCoeff());
      nu *= 2.0;
    }
  }
  summary.final_cost = f;
  summary.message = why;
  return summary;
}

}  // namespace quarch

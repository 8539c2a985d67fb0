// The constrained Levenberg-Marquardt method of Section 4 of the QUARCH paper
// (QUARCH*M): min ||F(x)||^2 subject to x in C, the set of planes (x, 1) that
// satisfy LMIs (11) (and/or (15)) of the given pairs; one SDP (22) per step:
//
//   min_{d, delta} delta  s.t.  [A  A d; d'A  delta - F'F - 2 F'J d] >= 0,
//                               LMIs at the plane (x_k + d, 1) >= 0,
//   A = J'J + mu_k I_3,
//
// i.e. min ||F + J d||^2 + mu_k ||d||^2 over x_k + d in C (20). (The text of
// (22) garbles its LMIs; these are (11) at x_k + d.)
//
// What the paper leaves open, and what is done here:
//  - Scaling: written literally, (22) is badly scaled near convergence. We use
//    the exact identity ||F + J d||^2 + mu ||d||^2 = const + (d - d_f)'A(d - d_f),
//    d_f = -A^-1 J'F (the unconstrained LM step), write d = d_f + sigma L^-T v
//    with A = L L' and sigma = ||L' d_f|| (the LM step's A-norm), and solve
//      min t  s.t.  [I_3 v; v' t] >= 0,  LMIs at (x_k + d, 1) >= 0,
//    which is (22) up to the constant and the positive factor sigma^2 (the
//    Schur complement of I_3 is t - ||v||^2). x_k itself (d = 0, in C) is
//    v0 = -L'd_f / sigma, of unit norm, so the optimum has ||v|| <= 1 and
//    t <= 1; v = 0 when the LMIs are inactive (the step is then the LM step).
//    (sigma = ||d_f|| / ||L^-T||, used before, put v0 up to cond(L) away
//    from 0: on the drifted 6-view windows of a 150-view sequence, v ~ 1e3
//    and t ~ 1e6, and about 1 step SDP in 16 ended at the iteration limit or
//    at reduced accuracy.) Where x_k + d_f is in C the SDP's v (exact to its
//    tolerance only) is replaced by the exact solution v = 0.
//  - mu (damping = kLevenbergMarquardt; not the default, see damping): the unconstrained LM's
//    schedule (Nielsen's gain-ratio rule from initial_lambda max diag J'J),
//    so that QUARCH*M and QUARCH-M take the same steps from the same start
//    while no LMI binds (see ConstrainedLmDamping), and the two methods
//    differ only where QUARCH-M would leave the QUARCH set.
//  - mu (damping = kPaper, the default): mu_0 = mu ||F(x_0)||, then mu_{k+1} = min(mu_k, mu_k ||F(x_{k+1})||)
//    after an accepted step (the paper's rule, mu = 0.5), and (deviation,
//    gain_ratio_update) mu_{k+1} <= mu_k max(1/3, 1 - (2 rho - 1)^3), rho the
//    ratio of actual to Gauss-Newton-predicted decrease; after an accepted
//    step with rho < 1/4, mu is not lowered but multiplied by that factor
//    (which then raises it, up to 2x). Reason: the paper's
//    rule never lowers mu while ||F|| >= 1, and mu ||F|| has no relation to the
//    scale of J'J (it depends on the cameras' frame); with J'J << mu every step
//    is a tiny gradient step and the method stalls far from the minimum (a
//    projective front end's unit-Frobenius cameras: 50 steps, cost
//    2.23 -> 2.19). Where the model is good (rho ~ 1) mu now shrinks by 3 per
//    step until the steps are Gauss-Newton steps. And (scale_aware_mu) mu_0
//    is taken relative to J'J: mu_0 = mu ||F(x_0)|| max diag(J_0'J_0), which
//    is the paper's value when J'J = O(1) and invariant to a rescaling of x.
//  - Acceptance: a step that does not lower the cost is rejected and mu_k is
//    multiplied by nu = rejection_factor, nu doubling after each further
//    consecutive rejection (reset on acceptance). (With the paper's rule
//    alone, mu shrinks by ||F|| < 1 on every accepted step and a fixed factor
//    on rejections cannot keep up: on a flat valley the method crawled with
//    near Gauss-Newton steps of gain ratio ~0.05 and hit the iteration limit
//    2% above an interior minimum the unconstrained LM reached.)
//  - Feasibility: the SDP solution satisfies the LMIs up to the solver's
//    tolerance; if the new plane violates them (smallest normalised eigenvalue
//    < 0), it is first pulled towards x_0 by a small fraction (1e-8 .. 1e-1;
//    C is convex and the smallest eigenvalue concave, so this restores
//    feasibility without losing the progress along an active LMI), else the
//    step is shortened (d *= backtrack_factor, at most max_backtracks times;
//    x_k is in C, so the segment is in C).
//    Every accepted iterate satisfies the LMIs (min eigenvalue >= 0; for a
//    start on the boundary within initial_lmi_tolerance, >= the start's).
//  - Stopping: relative cost change, step size, gradient, cost, iterations
//    (SDPs solved, max_iterations, and steps tried, max_steps), with the
//    unconstrained LM's tolerances.
//  - skip_sdp_for_feasible_steps: where the LM step is feasible it is (22)'s
//    exact solution and no SDP is solved (default off: one SDP per step).
//  - If the step SDP stalls (numerical error or iteration limit), its last
//    iterate is used as the step, subject to the same feasibility and descent
//    checks (counted in inexact_steps).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/levenberg_marquardt.h"
#include "calib/modulus_cost.h"
#include "calib/quarch_lmi.h"
#include "calib/quarch_plane.h"
#include "calib/sdp/sdp.h"

namespace quarch {

// The damping schedule of the constrained LM (mu_k in (20)/(22)).
enum class ConstrainedLmDamping {
  // The unconstrained LM's schedule (MinimizeLevenbergMarquardt, QUARCH-M):
  // mu_0 = initial_lambda max diag(J_0'J_0); accepted step: mu *= max(1/3,
  // 1 - (2 rho - 1)^3) (Nielsen), rho the gain ratio (1 if the predicted
  // decrease is not positive); rejected step: mu *= nu, nu = 2, 4, 8, ...
  // (reset on acceptance). Where no LMI binds, SDP (22) is the damped
  // least-squares step (20) for that mu, so the iterates are QUARCH-M's until
  // QUARCH-M's step would leave the QUARCH set; only then does the constrained
  // LM take a different (feasible) step. A deviation from the paper's mu rule
  // (Sec. 5), which the paper gives for its constrained LM only (it does not
  // say how its unconstrained LM is damped).
  kLevenbergMarquardt,
  // The paper's rule (Sec. 5): mu_0 = mu ||F(x_0)||, mu_{k+1} = min(mu_k,
  // mu_k ||F(x_{k+1})||), with the deviations gain_ratio_update,
  // scale_aware_mu and rejection_factor below (see the header comment).
  kPaper,
};

const char* ConstrainedLmDampingToString(ConstrainedLmDamping damping);

struct ConstrainedLmOptions {
  // The step SDPs stop at an absolute gap of 1e-10 (on the solver's scaled
  // problem) as well as at its relative 1e-8: their objective t = ||v||^2 is
  // ~0 whenever no LMI binds (v = 0: the step is the LM step), where a
  // relative gap cannot be met and, with the solver's default absolute floor
  // (1e-16), some solves stalled (kSolvedInaccurate). quarch_benchmark seed 1,
  // 100 trials (throwaway drivers): 4-5 views at 0 / 1 px, 12.4 -> 9.0 solver
  // iterations per step SDP but ~25 % more steps, i.e. ~7 % fewer solver
  // iterations in all, kSolvedInaccurate steps 26 -> 0; success and "same
  // minimum" rates unchanged in all 15 cells (4-6 views, 0-2 px; seed 2 at
  // 4-5 views too). (1e-12 moved one trial at 4 views 2 px; 1e-14 left 5
  // stalls.)
  ConstrainedLmOptions() { sdp.absolute_gap_tolerance = 1e-10; }
  // Default: the paper's rule with its deviations (kPaper). The unconstrained
  // LM's schedule (kLevenbergMarquardt) makes QUARCH*M follow QUARCH-M inside
  // the set, but over 2 x 10 cells of 100 trials (seeds 1, 2; 4-5 views; 0-2
  // px) it fell short of QUARCH-M in as many cells (4) as kPaper and its
  // "same minimum" rate was lower (sum 15.58 vs 15.80; seed 2, 4 views: 2-5
  // points lower): the heavier early damping of kPaper keeps more starts in
  // their basin.
  ConstrainedLmDamping damping = ConstrainedLmDamping::kPaper;
  // kLevenbergMarquardt: mu_0 = initial_lambda max diag(J_0'J_0) (the same
  // default as LevenbergMarquardtOptions::initial_lambda).
  double initial_lambda = 1e-3;       // default 1e-3
  // kPaper only (mu, rejection_factor, gain_ratio_update, scale_aware_mu):
  double mu = 0.5;                    // default 0.5 (paper, Sec. 5)
  // (50 cut off runs that were converging: seed 1, 4 views, 2 px, trial 8
  // of quarch_benchmark reached QUARCH-M's minimum after 56 SDPs.)
  int max_iterations = 100;           // default 100 (SDPs solved)
  // Steps tried (with or without an SDP), as LevenbergMarquardtOptions::max_iterations.
  int max_steps = 200;                // default 200
  // Where the LM step d_free = -(J'J + mu I)^-1 J'F satisfies the LMIs, take
  // it without solving (22): it is then (22)'s exact solution (the
  // unconstrained minimiser of its strictly convex objective is feasible).
  // false: one SDP per step, as the paper (the SDP then returns d_free up to
  // its tolerance).
  bool skip_sdp_for_feasible_steps = false;  // default false
  // The stopping rules and their defaults are the unconstrained LM's
  // (LevenbergMarquardtOptions), so that from the same start the two stop at
  // the same point when no LMI binds (with 1e-10 the constrained LM stopped
  // earlier in flat valleys: same minimum to 4 digits of cost, but a metric
  // cloud more than 1e-3 from the unconstrained LM's).
  double function_tolerance = 1e-12;  // default 1e-12 (relative cost change)
  double parameter_tolerance = 1e-12; // default 1e-12 (||d|| vs ||x||)
  double gradient_tolerance = 1e-16;  // default 1e-16 (max |J'F|)
  double absolute_cost_tolerance = 1e-30;  // default 1e-30
  double rejection_factor = 4.0;      // default 4: mu_k *= 4, 8, 16, ... on rejected steps
  // Also lower mu by the gain ratio after an accepted step (a deviation from
  // the paper; see the header comment). false: the paper's rule only.
  bool gain_ratio_update = true;      // default true
  // mu_0 = mu ||F(x_0)|| max diag(J_0'J_0) instead of mu ||F(x_0)|| (a
  // deviation: damping relative to the scale of J'J). false: the paper's mu_0.
  bool scale_aware_mu = true;         // default true
  int max_consecutive_rejections = 20;  // default 20
  double backtrack_factor = 0.9;      // default 0.9
  int max_backtracks = 60;            // default 60
  // x_0 may violate the LMIs by this much (normalised smallest eigenvalue); the
  // iterates then stay at or above x_0's smallest eigenvalue.
  // (1e-8: the SDP (17) plane lies on the boundary within its solver's
  // tolerance (relative gap 1e-7); its normalised eigenvalue depends on the
  // frame, e.g. -1.7e-9 in the QUARCH frame built from unit-norm P~_1, Pi_Q.)
  double initial_lmi_tolerance = 1e-8;  // default 1e-8
  SdpOptions sdp;  // default: SdpOptions() with absolute_gap_tolerance 1e-10 (above)
  // The solver of the step SDPs (see SdpSolverFunction in quarch_plane.h);
  // empty (default): the bundled SolveSdp.
  SdpSolverFunction sdp_solver;  // default empty
  bool Check() const;
};

struct ConstrainedLmSummary {
  TerminationType termination_type = TerminationType::kFailure;
  std::string message;
  int iterations = 0;  // SDPs solved
  int steps = 0;       // steps tried (iterations + those taken without an SDP)
  int accepted_steps = 0;
  int sdp_iterations = 0;
  // Steps taken from the solver's last iterate after it stalled (numerical
  // error / iteration limit): still kept in C and accepted only if they lower
  // the cost.
  int inexact_steps = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  std::vector<double> cost_history;
  // Smallest normalised LMI eigenvalue over all accepted iterates (and x_0).
  double min_lmi_eigenvalue = 0.0;
  bool converged() const { return termination_type == TerminationType::kConvergence; }
};

// x: the first three coordinates of the plane (fourth = 1), in the frame of
// the cameras that built `cost` and `lmis`; x_0 must satisfy the LMIs (up to
// initial_lmi_tolerance).
ConstrainedLmSummary MinimizeConstrainedLm(const ModulusCost& cost,
                                           const std::vector<Lmi2>& lmis, Eigen::Vector3d* x,
                                           const ConstrainedLmOptions& options = {});

}  // namespace quarch

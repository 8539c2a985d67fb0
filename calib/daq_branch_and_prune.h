// Globally optimal estimation of the rank-3 dual absolute quadric (DAQ) by
// branch-and-prune over the DIAC's five free entries, after Habed, Paudel,
// Demonceaux, Fofi, "Efficient pruning LMI conditions for branch-and-prune
// rank and chirality-constrained estimation of the dual absolute quadric"
// (CVPR 2014; ../shared/papers/daq-branch-and-prune.md).
//
// In a frame with P_1 = [I | 0], the DAQ Omega = [omega n; n' s] satisfies
// P_i Omega P_i' = lambda_i omega (3) for a DIAC omega = K K' (omega_33 = 1).
// The search keeps a list of boxes lo <= omega_kl <= hi over the five free
// entries of omega (omega11, omega12, omega13, omega22, omega23); for each box:
//   1. for every view i >= 2 an upper bound lambda_i on the largest smallest
//      generalized eigenvalue of Kruppa's LMI (10) over the box: the GEV
//      problem max lambda s.t. [q]x H omega H'[q]x' >= lambda [q]x omega [q]x',
//      omega > 0 (P_i = [H | q]); see "Deviations" for the projection onto
//      the complement of q;
//   2. the pruning test: are LMIs (11) for i = 2..n, omega > 0 and the box
//      (with chirality: also Omega >= 0 and the chirality/rotation LMIs (13)
//      sym(P_i Omega P_i+1') >= 0 of consecutive views, for rotations under
//      90 degrees between consecutive views) feasible? If not (Prop. 3.3, 3.4,
//      3.5), no rank-3 DAQ with that chirality has its DIAC in the box: the box
//      is discarded; otherwise it is alive, ranked by the cost (14) of the
//      rank-3 DAQ [omega n; n' n'omega^-1 n] of its feasibility witness.
// Best first: the alive box of lowest cost is split in two across its widest
// entry (Sec. 4); the witness of every box kept alive (refine_every_witness;
// otherwise each new best witness) is refined by Levenberg-Marquardt on
// the DAQ projection error (the paper's Sec. 5: the normalised residuals
// P_i Omega P_i' / ||.|| - omega / ||omega|| of views 2..n, over omega and the
// plane at infinity, Omega rank 3 by construction). The search stops when a
// refined cost (14) is at most `cost_tolerance` (the paper's rule: the cost
// is >= 0, so that is a global optimum within the tolerance, as with exact
// cameras), when the lowest-cost alive box is narrower than `min_box_width`
// in every entry (the resolution stop; with `exhaustive`, such boxes are set
// aside and the search goes on until no box is left to split: every box
// discarded or at the resolution, the paper's termination when the cost
// tolerance is not reached), when `max_boxes_without_improvement` boxes
// have been evaluated since the result last improved (the stall stop; not
// with `exhaustive`), or at the box budget. The best refined
// candidate is returned: the lowest cost among those the refinement left
// inside the bounds (more than min_box_width from every face of the initial
// box), if any, since the LM is unconstrained and with noisy cameras it can
// run from a witness to a degenerate DAQ beyond the bounds (focal lengths
// near 0: 7 of 100 trials at 4 views, 2 px, before this rule, all with a
// wrong K; 0 after). A result at the bounds is flagged (at_bounds).
//
// Deviations from the paper, and why:
//   - (10)'s matrices share the null vector q (both sides are congruences by
//     [q]x), so neither side is ever definite and a margin (strict
//     feasibility) test at any lambda would sit at exactly 0. Both sides are
//     taken in an orthonormal basis U of q's orthogonal complement (2x2:
//     U'[q]x H omega H'[q]x'U >= lambda U'[q]x omega [q]x'U), which has the
//     same feasible lambdas.
//   - The GEV bound used for (11) is the smallest lambda the bisection proved
//     infeasible (GevResult::lambda_upper), not its feasible end: an upper
//     bound keeps (11) feasible at the true DAQ whatever the bisection's
//     tolerance. A child box's GEV maximum is at most its parent's, so the
//     parent's bound is the child's upper end, known infeasible (not probed
//     again), and the generalized eigenvalue at the child's centre its lower
//     end (no margin problem at lambda = 0): 1.6x less GEV time per problem
//     than a bracket [0, parent's bound] probed at both ends; and when the
//     parent's GEV witness lies in the child, the child's maximum is within
//     the parent's bracket, which is taken over without solving anything.
//   - A box is discarded only when the feasibility problem's optimal margin
//     is below -prune_margin (infeasible even non-strictly, beyond rounding):
//     an undetermined test keeps the box, so no box holding a solution is
//     lost to the solver's accuracy.
//
// Measured (session 31, README, Benchmarks: scripts/daq_search_report.py,
// the DAQ paper's protocol, 5 and 8 views, 0 / 1 / 2 px, 10 trials): in the
// conditioned frame (DaqFrame) 0-3 % of the feasibility tests end
// undetermined, with and without the chirality LMIs, and none of their SDPs
// at the iteration limit. Before it (the frame [P_1^+ | C_1] alone, session
// 30) 51-56 % ended undetermined without the chirality LMIs and 93-96 % with
// them, 32-74 % of those SDPs at the iteration limit: the true DAQ's n and s
// there were ~1e5 and ~3e10, and the search's success rested on keeping
// those boxes and on the witnesses of diverging runs. With noisy cameras
// the LMIs of small boxes around the true DIAC are infeasible (no DAQ of
// rank 3 fits them exactly), so the search now mostly ends as the paper's
// does, every box discarded and the best refined witness returned
// (kExhausted). At 4 views and low noise that took longer than the
// resolution stop did (0.5 px: median 1.7 s against 0.22 s; 20 trials, the
// DAQ paper's protocol, seed 2); a prune margin of 1e-2, which keeps boxes
// near the truth alive, took it to 0.28 s but made 2 px slower (0.65 s
// against 0.24 s) and lost a trial's minimum there, so the default stays.
// Session 32: in those searches the result's minimum (its cost within 1e-6)
// was found by the 17th box in every one of 120 trials (4, 5 views, 0.5, 1,
// 2 px, the DAQ paper's protocol, seed 2) and of 200 (4 views, 1.5, 2 px,
// the QUARCH protocol, seed 1), mostly by the first box's refined witness;
// the thousands of boxes after it re-found it. Hence the stall stop
// (max_boxes_without_improvement, 200 by default, ~10x the latest find
// seen): the same minimum in every trial measured, 3-13x faster at 4-5
// views (README, The branch-and-prune DAQ search).
//   - Boxes narrower than min_box_width are not split (the paper stops
//     "when the bounds on omega are tight enough"). With noisy cameras no
//     refined cost reaches the tolerance, and the exhaustive search to that
//     resolution takes 10^4 boxes and more at 5 views (~10 s); by default
//     the search stops instead when the lowest-cost alive box reaches the
//     resolution (not a proof of global optimality: the witnesses' costs
//     only rank the boxes, and the best refined candidate so far is
//     returned).
//   - Witnesses are refined during the search (not only the final one), so
//     that the cost tolerance can stop it, and every alive box's (not only
//     the best), so that the result is the best of more local minima.
//
// The cameras are taken as sign-corrected (Nister's signatures applied, e.g.
// by CorrectSigns): (13) is written with zeta_i zeta_i+1 = +1. They should be
// in normalised image coordinates (f ~ 1, principal point ~ 0, see
// ImageSizeNormalization), the units of the bounds.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "projective/projective_reconstruction.h"

namespace quarch {

// Bounds on the intrinsics K = [fx s u; 0 fy v; 0 0 1] (normalised image
// coordinates), turned into the initial box on omega = K K' by interval
// arithmetic (DiacBoxFromIntrinsics).
struct IntrinsicsBounds {
  double focal_min = 0.3;       // fx and fy
  double focal_max = 3.0;
  double skew_max = 0.1;        // |s|
  double principal_point_max = 0.25;  // |u| and |v|
  bool Check() const;
};

struct DiacBox {
  // omega11, omega12, omega13, omega22, omega23.
  Eigen::Matrix<double, 5, 1> lo = Eigen::Matrix<double, 5, 1>::Zero();
  Eigen::Matrix<double, 5, 1> hi = Eigen::Matrix<double, 5, 1>::Zero();
  bool Contains(const Eigen::Matrix3d& omega) const;
};

DiacBox DiacBoxFromIntrinsics(const IntrinsicsBounds& bounds);

struct DaqBranchAndPruneOptions {
  IntrinsicsBounds bounds;
  // Add Omega >= 0 and the chirality/rotation LMIs (13) of consecutive views
  // (valid when consecutive views are less than 90 degrees apart; the
  // paper's variant B). Default off: on quarch_benchmark's QUARCH protocol
  // (rotations 20-60 degrees) both variants reach the same minimum as often
  // (4-6 views, 0-2 px, 100 trials each), on the DAQ paper's protocol
  // (rotations up to 90 degrees, 1 px, 4-8 views) K is within 20 % as often
  // (0.97-1.00 since refine_every_witness; before it 94-100 % against 87-98
  // %), and the rank-3 test alone takes half the time.
  bool use_chirality = false;  // default false
  // Stop when a refined witness has cost (14) at most this.
  double cost_tolerance = 1e-6;
  // The search's resolution: boxes narrower than this in every entry of
  // omega are not split; the search stops when the lowest-cost alive box is
  // that narrow, unless `exhaustive`.
  double min_box_width = 1e-3;
  // Go on until every box is discarded or at min_box_width (the paper's
  // exhaustive search; much slower with noisy cameras).
  bool exhaustive = false;  // default false
  // The budget of boxes evaluated (each: n - 1 GEV problems and one
  // feasibility problem).
  int max_boxes = 20000;
  // Stop when this many boxes have been evaluated since the result last
  // improved (its cost by more than 1e-6 relative, or it moved inside the
  // bounds); 0: never. Not with `exhaustive`. Not a proof of optimality
  // (neither is the resolution stop): the witnesses' costs only rank the
  // boxes, and with noisy cameras the rest of the search re-finds the
  // result's minimum until every box is discarded (see "Measured" above).
  int max_boxes_without_improvement = 200;  // default 200
  // Relative tolerance of the GEV bisections (the bound is their upper end,
  // so a looser tolerance only prunes less).
  double gev_tolerance = 1e-3;
  // A box is discarded when its feasibility margin is below -prune_margin
  // (the margin problem solved).
  double prune_margin = 1e-7;
  // Refine witnesses by LM on the DAQ projection error (each new best, or
  // every alive box's with refine_every_witness).
  bool refine = true;  // default true
  // With refine: refine the witness of every box kept alive, not only each
  // new best, so that the result is the best of more local minima. On
  // quarch_benchmark's 4-view trials at 1.5 and 2 px (seed 1) this removed
  // the searches that returned a cost (14) 7-15x that of the refinement
  // from the true plane, with focal lengths of 0.27-0.45 (3 of 200), for
  // 5-9 % more time.
  bool refine_every_witness = true;  // default true
  bool Check() const;
};

enum class DaqBranchAndPruneStatus {
  kConverged,        // a refined witness reached cost_tolerance
  kResolved,         // the lowest-cost alive box reached min_box_width
                     // (exhaustive: every box discarded or there): the best
                     // refined witness
  kExhausted,        // every box was discarded after the first: the best
                     // refined witness of an earlier, larger box
  kBudgetExhausted,  // max_boxes reached first: the best refined witness so far
  kStalled,          // max_boxes_without_improvement boxes evaluated since the
                     // result last improved: the best refined witness so far
  kNoFeasibleBox,    // the initial box was discarded: no rank-3 DAQ (with
                     // the chirality, if used) has its DIAC within the bounds
  kInvalidInput,     // fewer than 3 views, or P_1's frame cannot be formed
};

const char* DaqBranchAndPruneStatusToString(DaqBranchAndPruneStatus status);

struct DaqBranchAndPruneResult {
  DaqBranchAndPruneStatus status = DaqBranchAndPruneStatus::kInvalidInput;
  std::string message;
  bool usable() const {
    return status == DaqBranchAndPruneStatus::kConverged ||
           status == DaqBranchAndPruneStatus::kResolved ||
           status == DaqBranchAndPruneStatus::kExhausted ||
           status == DaqBranchAndPruneStatus::kBudgetExhausted ||
           status == DaqBranchAndPruneStatus::kStalled;
  }
  // In the input cameras' frame: the rank-3 DAQ (scaled to omega_33 = 1 in
  // P_1's frame), the plane at infinity (unit norm, Omega * plane = 0), the
  // DIAC omega = P_1-frame top-left block (omega_33 = 1) and K (upper
  // triangular, K K' = omega, K_33 = 1) when omega is positive definite.
  Eigen::Matrix4d daq = Eigen::Matrix4d::Zero();
  Eigen::Vector4d plane_at_infinity = Eigen::Vector4d::Zero();
  Eigen::Matrix3d omega = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  bool has_K = false;
  // The (refined) omega is outside the initial box or within min_box_width of
  // one of its faces: the bounds may have cut the search short (widen them).
  bool at_bounds = false;
  // Cost (14) of the best witness of the search, and of the result (the best
  // refined witness).
  double search_cost = 0.0;
  double cost = 0.0;
  // The box of the result's witness.
  DiacBox box;
  // Work done.
  int boxes_evaluated = 0;
  int boxes_discarded = 0;
  int boxes_at_resolution = 0;  // alive boxes narrower than min_box_width
  int gev_problems = 0;
  // GEV brackets taken over from the parent box: its witness lies in the
  // child, so the child's maximum is in the parent's bracket (no SDP).
  int gev_reused = 0;
  int feasibility_problems = 0;
  // Of which: answered not strictly feasible (the box is discarded only when
  // its margin is also below -prune_margin) and undetermined (kept), and the
  // margin problems whose SDP ran to its iteration limit, whatever status it
  // then reported (e.g. a margin only approached as the DAQ entries grow
  // without bound).
  int feasibility_not_feasible = 0;
  int feasibility_undetermined = 0;
  int feasibility_iteration_limit = 0;
  // Witnesses refined (see refine_every_witness), and of those, how many the
  // refinement took to or beyond the bounds (within min_box_width of a face
  // of the initial box): the result is one of the others when there are
  // any (a cost within cost_tolerance excepted).
  int refined_candidates = 0;
  int candidates_at_bounds = 0;
  // boxes_evaluated when the result last improved (as for the stall stop: a
  // cost lower by more than 1e-6 relative, or a result now inside the
  // bounds); the boxes after it did not.
  int boxes_at_result = 0;
  int sdp_iterations = 0;
  double time_s = 0.0;
  // Of which: the GEV problems (step 1), the feasibility problems (step 2)
  // and the refinement.
  double gev_seconds = 0.0;
  double feasibility_seconds = 0.0;
  double refine_seconds = 0.0;
};

// P: at least 3 sign-corrected cameras in normalised image coordinates.
DaqBranchAndPruneResult BranchAndPruneDaq(const std::vector<Matrix34d>& P,
                                          const DaqBranchAndPruneOptions& options = {});

// The refinement alone from a given plane at infinity and DIAC of the first
// view (input frame; omega scaled to omega_33 = 1): the local minimum of the
// DAQ projection error the search's result would be refined to from there
// (benchmarks: the "same minimum" reference from the true plane). Status
// kConverged, or kInvalidInput.
DaqBranchAndPruneResult RefineDaqFrom(const std::vector<Matrix34d>& P,
                                      const Eigen::Vector4d& plane,
                                      const Eigen::Matrix3d& omega_first_view);

// The frame of the search: P_1 H = [I | 0] with H = [P_1^+ | C_1] [I 0; v' alpha]
// (the DAQ there is H^-1 Omega H^-T), the other cameras P_i H scaled to the
// Frobenius norm of [I | 0]; v and alpha condition the frame whatever the
// input's projective frame (see DaqFrame's comment in the .cc): the plane
// (v, 1) of least-norm homographies, the last column balanced against the
// left blocks. False (with a message) if P_1 is rank-deficient or a camera
// is zero or not finite.
bool DaqFrame(const std::vector<Matrix34d>& P_in, std::vector<Matrix34d>* P, Eigen::Matrix4d* H,
              std::string* message = nullptr);

// One box's pruning test (steps 1 and 2 above) for cameras already in the
// search's frame (DaqFrame), without a parent's GEV bounds: whether the box is
// kept, the GEV bounds of views 2..n (inf where none was proven, e.g. after
// the box was discarded at step 1), the feasibility witness (omega's five
// entries, n, and s with chirality) and its cost (14).
struct DaqBoxTest {
  bool alive = false;
  std::vector<double> lambda_bounds;
  Eigen::VectorXd witness;
  double cost = 0.0;
  // The feasibility problem's margin (its witness's), the dual bound on
  // it, its status and SDP status.
  double margin = 0.0;
  double margin_upper = 0.0;
  std::string feasibility;
  std::string sdp_status;
};
DaqBoxTest TestDaqBox(const std::vector<Matrix34d>& P, const DiacBox& box,
                      const DaqBranchAndPruneOptions& options = {});

// The cost (14): max over views i >= 2 of || A_i / ||A_i|| - omega / ||omega|| ||_F
// with A_i = P_i Omega P_i' (Frobenius norms), cameras in a frame with
// P_1 = [I | 0] and omega Omega's top-left block.
double DaqProjectionCost(const std::vector<Matrix34d>& P, const Eigen::Matrix4d& daq);

}  // namespace quarch

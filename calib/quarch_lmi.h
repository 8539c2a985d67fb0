// The QUARCH constraints on a plane Pi, Section 3.2 of the QUARCH paper, for
// sign-corrected cameras P~_i (centres C~_i = N(P~_i) on the positive side of
// Pi_inf):
//   - under 120 degrees (Prop. 3.3, LMIs (11)):
//       [Pi'C~_i  Pi'T~_ij; Pi'T~_ij 3 Pi'T~_ji] >= 0,
//       [Pi'C~_j  Pi'T~_ji; Pi'T~_ji 3 Pi'T~_ij] >= 0;
//   - over 120 degrees (Prop. 3.4, LMIs (15)):
//       [Pi'C~_i  Pi'T~_ij; Pi'T~_ij  -Pi'T~_ji] >= 0,
//       [Pi'C~_j  Pi'T~_ji; Pi'T~_ji  -Pi'T~_ij] >= 0.
// (The text of (17) garbles the second LMI of each set; these are the forms of
// (11) and (15).) Each LMI is a 2x2 symmetric matrix [a b; b c] whose entries
// are linear in Pi: a = Pi'va, b = Pi'vb, c = Pi'vc. Each is scaled by a
// positive constant (the largest norm of va, vb, vc) so that its eigenvalues
// are comparable across pairs; the scale does not change the feasible set.
#pragma once

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "calib/horopter.h"

namespace quarch {

// A camera pair with its orientation prior: |theta_ij| under or over 120 degrees.
struct OrientedPair {
  int i = -1;
  int j = -1;
  bool over_120 = false;
};

// The default prior of the paper: consecutive views under 120 degrees.
std::vector<OrientedPair> ConsecutivePairsUnder120(int num_views);
// The given pairs (i, j), each under 120 degrees (e.g. a spanning tree of the
// view graph).
std::vector<OrientedPair> PairsUnder120(const std::vector<std::pair<int, int>>& pairs);

struct Lmi2 {
  Eigen::Vector4d va, vb, vc;
  int i = -1, j = -1;
  bool over_120 = false;
  Eigen::Matrix2d Evaluate(const Eigen::Vector4d& plane) const;
  double MinEigenvalue(const Eigen::Vector4d& plane) const;
};

// Two LMIs per pair, from the horopter points of sign-corrected cameras;
// normalize = false keeps the raw entries Pi'C~, Pi'T~ (as in (19)).
std::vector<Lmi2> QuarchLmis(const std::vector<Matrix34d>& P_corrected,
                             const std::vector<OrientedPair>& pairs, bool normalize = true);

// The smallest eigenvalue over all the LMIs at a plane (>= 0 means the plane
// satisfies them all). The plane is normalised to unit norm first.
double MinLmiEigenvalue(const std::vector<Lmi2>& lmis, const Eigen::Vector4d& plane);

// Smallest Pi'C~_l / (||Pi|| ||C~_l||): > 0 for a QUARC plane.
double MinCentreMargin(const std::vector<Matrix34d>& P_corrected, const Eigen::Vector4d& plane);

}  // namespace quarch

// Linear estimate of the dual absolute quadric with weak priors on the
// intrinsics (Pollefeys, Van Gool, Vergauwen, Verbiest, Cornelis, Tops, Koch,
// "Visual modeling with a hand-held camera", IJCV 59(3), 2004, Sec. 5.2; also
// Hartley & Zisserman, 2nd ed., Sec. 19.3): in image coordinates normalised so
// that a typical camera has f ~ 1 and the principal point at the origin, the
// DIAC of view i is w*_i ~ P_i Q* P_i', and each view gives the equations
//   (p1 Q p1' - p3 Q p3') / (9 nu)   = 0   (fx ~ 1, loose)
//   (p2 Q p2' - p3 Q p3') / (9 nu)   = 0   (fy ~ 1, loose)
//   (p1 Q p1' - p2 Q p2') / (0.2 nu) = 0   (aspect ~ 1)
//   (p1 Q p2') / (0.01 nu)           = 0   (skew ~ 0)
//   (p1 Q p3') / (0.1 nu)            = 0   (cx ~ 0)
//   (p2 Q p3') / (0.1 nu)            = 0   (cy ~ 0)
// (p_k the rows of P_i, nu = p3 Q p3' from the previous solve, 1 at first),
// linear in the 10 entries of the symmetric Q*; solved by SVD and reweighted a
// few times; rank 3 is imposed last. Its null vector is the plane at infinity.
//
// In quarch this is not the self-calibration: it is a fallback plane used by
// the multistart only when no minimum of the modulus cost (18) gives a
// plausible K (near-degenerate projective reconstructions, e.g. scenes of
// walls, where the modulus minima are off); the priors are the generic ones
// above, the final intrinsics come from the metric bundle adjustment.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "projective/projective_reconstruction.h"

namespace quarch {

struct LinearDaqOptions {
  int num_reweightings = 3;  // solves after the first
  bool Check() const { return num_reweightings >= 0; }
};

struct LinearDaqResult {
  bool success = false;
  std::string message;
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();  // rank 3, positive semidefinite
  Eigen::Vector4d plane_at_infinity = Eigen::Vector4d::Zero();  // Q * plane = 0, unit norm
};

// P: cameras in normalised image coordinates (f ~ 1, principal point ~ 0).
LinearDaqResult EstimateLinearDaqWithPriors(const std::vector<Matrix34d>& P,
                                            const LinearDaqOptions& options = LinearDaqOptions());

}  // namespace quarch

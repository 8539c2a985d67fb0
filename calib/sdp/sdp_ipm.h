// Internal: the conic problem in standard form and the interior-point core.
//
//   minimize c'x  s.t.  s = h + A x >= 0 (block-diagonal: SDP blocks and an LP
//   vector part),
//   dual: maximize -h'z  s.t.  A'z = c, z >= 0,
//
// solved by a homogeneous self-dual embedding with Nesterov-Todd scaling and
// Mehrotra predictor-corrector (the scheme of CVXOPT's conelp, written for
// this form). Not part of the public API (use sdp.h).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/sdp/sdp.h"

namespace quarch {
namespace sdp_internal {

// One SDP block: S = h + sum_j x_{vars[j]} coef[j] (symmetric n x n).
struct ConeBlock {
  int n = 0;
  Eigen::MatrixXd h;
  std::vector<int> vars;
  std::vector<Eigen::MatrixXd> coef;
  // With h, vars and coef filled in (vars in [0, m)): n set, h and coef
  // symmetrised, zero coefficient matrices dropped and repeated variables
  // merged, in place.
  void Normalize(int m);
};

struct ConeProblem {
  int m = 0;  // number of variables
  Eigen::VectorXd c;
  std::vector<ConeBlock> blocks;
  // LP part: s_lp = h_lp + A_lp x >= 0.
  Eigen::MatrixXd A_lp;  // num_lp x m
  Eigen::VectorXd h_lp;

  int num_lp() const { return static_cast<int>(h_lp.size()); }
  // Adds a block; zero coefficient matrices are dropped and repeated
  // variables merged. The vectors and matrices are taken over (pass them
  // with std::move to avoid copies), then symmetrised in place.
  void AddBlock(Eigen::MatrixXd h, std::vector<int> vars, std::vector<Eigen::MatrixXd> coef);
  void AddLpRow(const Eigen::VectorXd& a, double h);
};

struct ConeSolution {
  SdpStatus status = SdpStatus::kNumericalError;
  std::string message;
  int iterations = 0;
  // For kSolved: the optimum; kPrimalInfeasible: z is a certificate
  // (A'z ~ 0, h'z = -1); kDualInfeasible: x is a ray (A x >= 0, c'x = -1).
  Eigen::VectorXd x;
  std::vector<Eigen::MatrixXd> z;  // per block
  Eigen::VectorXd z_lp;
  double primal_objective = 0.0;
  double dual_objective = 0.0;
  // On the problem as solved (after the internal scaling).
  double primal_residual = 0.0;
  double dual_residual = 0.0;
  double gap = 0.0;
};

// Solves P, with Ruiz equilibration if options.scale, and undoes the scaling.
ConeSolution SolveCone(const ConeProblem& P, const SdpOptions& options);

}  // namespace sdp_internal
}  // namespace quarch

#include "calib/daq_branch_and_prune.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include "calib/diac.h"
#include "calib/sdp/sdp.h"
#include "calib/util/check.h"
#include "calib/util/timer.h"

namespace quarch {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kOmegaVars = 5;  // omega11, omega12, omega13, omega22, omega23

// omega as an affine matrix of variables 0..4 (omega33 = 1).
AffineMatrix OmegaExpr() {
  AffineMatrix w(3);
  const int idx[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, -1}};
  for (int i = 0; i < 3; ++i) {
    for (int j = i; j < 3; ++j) {
      w.Set(i, j, idx[i][j] < 0 ? AffineExpr(1.0) : AffineExpr::Var(idx[i][j]));
    }
  }
  return w;
}

// Omega = [omega n; n' s]: n variables 5..7, s variable 8.
AffineMatrix DaqExpr() {
  const AffineMatrix w = OmegaExpr();
  AffineMatrix W(4);
  for (int i = 0; i < 3; ++i) {
    for (int j = i; j < 3; ++j) W.Set(i, j, w(i, j));
    W.Set(i, 3, AffineExpr::Var(5 + i));
  }
  W.Set(3, 3, AffineExpr::Var(8));
  return W;
}

// (A X B' + B X A') / 2 for constant A, B (k x m) and an affine symmetric X (m x m).
AffineMatrix SymmetricProduct(const Eigen::MatrixXd& A, const AffineMatrix& X,
                              const Eigen::MatrixXd& B) {
  const int k = static_cast<int>(A.rows()), m = static_cast<int>(A.cols());
  AffineMatrix R(k);
  for (int r = 0; r < k; ++r) {
    for (int s = r; s < k; ++s) {
      AffineExpr e;
      for (int a = 0; a < m; ++a) {
        for (int b = 0; b < m; ++b) {
          const double c = 0.5 * (A(r, a) * B(s, b) + B(r, a) * A(s, b));
          if (c != 0.0) e += c * X(a, b);
        }
      }
      R.Set(r, s, e);
    }
  }
  return R;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return S;
}

Eigen::Matrix3d OmegaFromVector(const Eigen::VectorXd& x) {
  Eigen::Matrix3d w;
  w << x(0), x(1), x(2), x(1), x(3), x(4), x(2), x(4), 1.0;
  return w;
}

// omega's five free entries (the box's coordinates).
Eigen::Matrix<double, 5, 1> OmegaEntries(const Eigen::Matrix3d& w) {
  Eigen::Matrix<double, 5, 1> v;
  v << w(0, 0), w(0, 1), w(0, 2), w(1, 1), w(1, 2);
  return v;
}

// The rank-3 DAQ of a feasibility witness x (omega's entries, n, ...): its
// omega and pi = -omega^-1 n. False if omega is not positive definite.
bool WitnessOmegaAndPlane(const Eigen::VectorXd& x, Eigen::Matrix3d* omega, Eigen::Vector3d* pi) {
  if (x.size() < 8 || !x.allFinite()) return false;
  *omega = OmegaFromVector(x);
  Eigen::LLT<Eigen::Matrix3d> llt(*omega);
  if (llt.info() != Eigen::Success) return false;
  *pi = -llt.solve(Eigen::Vector3d(x(5), x(6), x(7)));
  return true;
}

// The rank-3 DAQ [omega n; n' n'omega^-1 n] = [I; -pi'] omega [I -pi], pi = -omega^-1 n.
Eigen::Matrix4d RankThreeDaq(const Eigen::Matrix3d& omega, const Eigen::Vector3d& pi) {
  Eigen::Matrix<double, 3, 4> G;
  G.leftCols<3>().setIdentity();
  G.col(3) = -pi;
  return G.transpose() * omega * G;
}

void AddBoxBounds(const DiacBox& box, SdpModel* m) {
  for (int k = 0; k < kOmegaVars; ++k) m->AddBounds(k, box.lo(k), box.hi(k));
}

// The DAQ projection error of the refinement: for views i >= 2 the upper
// triangle of A_i / ||A_i|| - omega / ||omega|| (off-diagonal entries times
// sqrt 2, so that the squared norm is the squared Frobenius norm of (14)'s
// term), A_i = P_i Omega P_i', Omega = [I; -pi'] omega [I -pi].
struct DaqProjectionResidual {
  explicit DaqProjectionResidual(const Matrix34d& P) : P_(P) {}
  template <typename T>
  bool operator()(const T* w, const T* pi, T* residual) const {
    Eigen::Matrix<T, 3, 3> omega;
    omega << w[0], w[1], w[2], w[1], w[3], w[4], w[2], w[4], T(1.0);
    // M = P_i [I; -pi'] (3x3), A = M omega M'.
    Eigen::Matrix<T, 3, 3> M;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) M(r, c) = T(P_(r, c)) - T(P_(r, 3)) * pi[c];
    }
    const Eigen::Matrix<T, 3, 3> A = M * omega * M.transpose();
    const T na = A.norm(), nw = omega.norm();
    int k = 0;
    for (int r = 0; r < 3; ++r) {
      for (int c = r; c < 3; ++c) {
        const T d = A(r, c) / na - omega(r, c) / nw;
        residual[k++] = r == c ? d : T(std::sqrt(2.0)) * d;
      }
    }
    return true;
  }
  Matrix34d P_;
};

// A view's GEV problem (10) over a box: the bracket [lo, hi] of its maximum
// (hi proven infeasible: the bound of (11)) and the witness x attaining lo.
struct GevBracket {
  bool solved = false;
  double lo = -kInf, hi = kInf;
  Eigen::VectorXd x;
};

struct EvaluatedBox {
  DiacBox box;
  std::vector<GevBracket> gev;  // views 1..n-1; hi = inf: no bound
  Eigen::VectorXd witness;
  double cost = kInf;
  double margin = 0.0;
  double margin_upper = 0.0;
  FeasibilityStatus feasibility = FeasibilityStatus::kUndetermined;
  SdpStatus sdp_status = SdpStatus::kNumericalError;
};

bool InBox(const DiacBox& box, const Eigen::VectorXd& x) {
  if (x.size() < kOmegaVars) return false;
  for (int k = 0; k < kOmegaVars; ++k) {
    if (!(x(k) >= box.lo(k) && x(k) <= box.hi(k))) return false;
  }
  return true;
}

struct ByCost {
  bool operator()(const EvaluatedBox& a, const EvaluatedBox& b) const { return a.cost > b.cost; }
};

double MaxWidth(const DiacBox& b) { return (b.hi - b.lo).maxCoeff(); }

class BranchAndPrune {
 public:
  BranchAndPrune(const std::vector<Matrix34d>& P, const DaqBranchAndPruneOptions& options,
                 DaqBranchAndPruneResult* result)
      : P_(P), options_(options), result_(result), omega_(OmegaExpr()), daq_(DaqExpr()) {
    const int n = static_cast<int>(P_.size());
    // Kruppa's LMI (10) of view i in the basis U of q_i's complement.
    for (int i = 1; i < n; ++i) {
      const Eigen::Vector3d q = P_[i].col(3);
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(q * q.transpose(), Eigen::ComputeFullU);
      const Eigen::Matrix<double, 3, 2> U = svd.matrixU().rightCols<2>();
      const Eigen::Matrix3d S = Skew(q);
      const Eigen::MatrixXd GA = U.transpose() * S * P_[i].leftCols<3>();
      const Eigen::MatrixXd GB = U.transpose() * S;
      gev_A_.push_back(SymmetricProduct(GA, omega_, GA));
      gev_B_.push_back(SymmetricProduct(GB, omega_, GB));
    }
    // LMI (11)'s blocks: [omega n] P_i' (3x3) and omega (lambda_i omega below).
    for (int i = 1; i < n; ++i) {
      std::vector<AffineExpr> e(9);
      for (int r = 0; r < 3; ++r) {
        for (int s = 0; s < 3; ++s) {
          AffineExpr v;
          for (int a = 0; a < 4; ++a) v += P_[i](s, a) * daq_(r, a);
          e[3 * r + s] = v;
        }
      }
      lmi11_offdiag_.push_back(e);
    }
    if (options_.use_chirality) {
      for (int i = 0; i + 1 < n; ++i) {
        chirality_.push_back(SymmetricProduct(P_[i], daq_, P_[i + 1]));  // (13), times 1/2
      }
    }
  }

  // Steps 1 and 2 of the pruning test for `box` (a half of `parent`, or the
  // initial box: parent null); false if it is discarded.
  bool Evaluate(const DiacBox& box, const EvaluatedBox* parent, EvaluatedBox* out) {
    ++result_->boxes_evaluated;
    Timer timer;
    out->box = box;
    out->gev.assign(gev_A_.size(), GevBracket());
    SdpModel gev_model(kOmegaVars);
    gev_model.AddLmi(omega_);  // omega > 0
    AddBoxBounds(box, &gev_model);
    for (size_t v = 0; v < gev_A_.size(); ++v) {
      const GevBracket* pg = parent != nullptr ? &parent->gev[v] : nullptr;
      // The box is inside its parent, so its maximum is at most the parent's
      // (below pg->hi); if the parent's witness is in the box, it is at least
      // pg->lo: the parent's bracket is the box's, no SDP needed.
      if (pg != nullptr && pg->solved && InBox(box, pg->x)) {
        out->gev[v] = *pg;
        ++result_->gev_reused;
        continue;
      }
      GevOptions g;
      g.lambda_lower = 0.0;
      g.tolerance = options_.gev_tolerance;
      if (pg != nullptr && pg->solved && std::isfinite(pg->hi) && pg->hi > 0.0) {
        // The parent's bound is infeasible on the parent, hence on the box.
        g.lambda_upper = pg->hi;
        g.upper_known_infeasible = true;
      } else {
        g.lambda_upper = pg != nullptr && std::isfinite(pg->hi) ? pg->hi : 1.0;
      }
      // The box's centre (when omega > 0 there) starts the lower end.
      g.start = 0.5 * (box.lo + box.hi);
      const GevResult r = MaximizeMinGeneralizedEigenvalue(gev_model, gev_A_[v], gev_B_[v], g);
      ++result_->gev_problems;
      result_->sdp_iterations += r.sdp_iterations;
      if (r.status == GevStatus::kInfeasible) {
        ++result_->boxes_discarded;  // no omega > 0 in the box
        result_->gev_seconds += timer.ElapsedSeconds();
        return false;
      }
      // Solved: the proven-infeasible end bounds the GEV maximum. Otherwise
      // no bound (LMI (11) of this view is left out: only less pruning).
      if (r.status == GevStatus::kSolved) {
        out->gev[v].solved = true;
        out->gev[v].lo = r.lambda;
        out->gev[v].hi = r.lambda_upper;
        out->gev[v].x = r.x;
      }
    }
    result_->gev_seconds += timer.ElapsedSeconds();
    timer.Restart();
    const int nv = options_.use_chirality ? 9 : 8;
    SdpModel m(nv);
    m.AddLmi(omega_);
    for (size_t v = 0; v < out->gev.size(); ++v) {
      const double lambda = out->gev[v].hi;
      if (!std::isfinite(lambda)) continue;
      // (11): [omega, [omega n] P_i'; P_i [omega; n'], lambda_i omega] >= 0.
      AffineMatrix L(6);
      for (int r = 0; r < 3; ++r) {
        for (int s = r; s < 3; ++s) {
          L.Set(r, s, omega_(r, s));
          L.Set(3 + r, 3 + s, lambda * omega_(r, s));
        }
        for (int s = 0; s < 3; ++s) L.Set(r, 3 + s, lmi11_offdiag_[v][3 * r + s]);
      }
      m.AddLmi(L);
    }
    if (options_.use_chirality) {
      m.AddLmi(daq_);  // Omega >= 0
      for (const AffineMatrix& c : chirality_) m.AddLmi(c);
    }
    AddBoxBounds(box, &m);
    const FeasibilityOptions feasibility_options;  // the solver's defaults
    const FeasibilityResult f = IsStrictlyFeasible(m, feasibility_options);
    ++result_->feasibility_problems;
    if (f.status == FeasibilityStatus::kNotStrictlyFeasible) ++result_->feasibility_not_feasible;
    if (f.status == FeasibilityStatus::kUndetermined) ++result_->feasibility_undetermined;
    if (f.sdp.iterations >= feasibility_options.sdp.max_iterations) {
      ++result_->feasibility_iteration_limit;  // whatever status the SDP then reported
    }
    result_->sdp_iterations += f.sdp.iterations;
    result_->feasibility_seconds += timer.ElapsedSeconds();
    out->margin = f.margin;
    out->feasibility = f.status;
    out->sdp_status = f.sdp.status;
    out->margin_upper = -f.sdp.dual_objective;  // the margin problem minimises -t
    if (Infeasible(f)) {
      ++result_->boxes_discarded;
      return false;
    }
    out->witness = f.x;
    out->cost = WitnessCost(f.x);
    return true;
  }

  // Whether the feasibility problem proves the box's LMIs infeasible: solved,
  // with an optimal margin below -prune_margin. (A margin problem that ends
  // at reduced accuracy is undetermined and keeps the box, even with a
  // clearly negative margin; see the header's "Left".)
  bool Infeasible(const FeasibilityResult& f) const {
    return f.status == FeasibilityStatus::kNotStrictlyFeasible && f.margin < -options_.prune_margin;
  }

  // The cost (14) of the witness's rank-3 DAQ (inf if its omega is not
  // positive definite).
  double WitnessCost(const Eigen::VectorXd& x) const {
    Eigen::Matrix3d w;
    Eigen::Vector3d pi;
    if (!WitnessOmegaAndPlane(x, &w, &pi)) return kInf;
    return DaqProjectionCost(P_, RankThreeDaq(w, pi));
  }

 private:
  const std::vector<Matrix34d>& P_;
  const DaqBranchAndPruneOptions& options_;
  DaqBranchAndPruneResult* result_;
  AffineMatrix omega_, daq_;
  std::vector<AffineMatrix> gev_A_, gev_B_, chirality_;
  std::vector<std::vector<AffineExpr>> lmi11_offdiag_;
};

// The search's stopping rules (each names why it stopped).
bool ReachedCostTolerance(double cost, const DaqBranchAndPruneOptions& o) {
  return cost <= o.cost_tolerance;
}
bool ReachedResolution(const EvaluatedBox& best, const DaqBranchAndPruneOptions& o) {
  return MaxWidth(best.box) <= o.min_box_width;
}
bool ReachedBudget(const DaqBranchAndPruneResult& r, const DaqBranchAndPruneOptions& o) {
  return r.boxes_evaluated + 2 > o.max_boxes;
}
bool ReachedStall(const DaqBranchAndPruneResult& r, bool have_result,
                  const DaqBranchAndPruneOptions& o) {
  return have_result && !o.exhaustive && o.max_boxes_without_improvement > 0 &&
         r.boxes_evaluated - r.boxes_at_result >= o.max_boxes_without_improvement;
}

// LM on the DAQ projection error from (omega, pi), in place (unchanged if the
// solve is unusable or its omega is not positive definite).
void Refine(const std::vector<Matrix34d>& P, Eigen::Matrix3d* omega, Eigen::Vector3d* pi) {
  double w[5] = {(*omega)(0, 0), (*omega)(0, 1), (*omega)(0, 2), (*omega)(1, 1), (*omega)(1, 2)};
  double p[3] = {(*pi)(0), (*pi)(1), (*pi)(2)};
  ceres::Problem problem;
  for (size_t i = 1; i < P.size(); ++i) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<DaqProjectionResidual, 6, 5, 3>(
            new DaqProjectionResidual(P[i])),
        nullptr, w, p);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 100;
  so.function_tolerance = 1e-15;
  so.gradient_tolerance = 1e-15;
  so.parameter_tolerance = 1e-15;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  Eigen::Matrix3d wr;
  wr << w[0], w[1], w[2], w[1], w[3], w[4], w[2], w[4], 1.0;
  Eigen::LLT<Eigen::Matrix3d> llt(wr);
  if (summary.IsSolutionUsable() && llt.info() == Eigen::Success) {
    *omega = wr;
    *pi << p[0], p[1], p[2];
  }
}

}  // namespace

bool IntrinsicsBounds::Check() const {
  return focal_min > 0 && focal_max > focal_min && skew_max >= 0 && principal_point_max >= 0 &&
         std::isfinite(focal_max) && std::isfinite(skew_max) && std::isfinite(principal_point_max);
}

bool DiacBox::Contains(const Eigen::Matrix3d& omega) const {
  return InBox(*this, OmegaEntries(omega));
}

DiacBox DiacBoxFromIntrinsics(const IntrinsicsBounds& b) {
  THROW_CHECK(b.Check()) << "invalid IntrinsicsBounds";
  // omega = K K' = [fx^2 + s^2 + u^2, s fy + u v, u; ., fy^2 + v^2, v; ., ., 1],
  // bounded entry by entry (interval arithmetic).
  const double f0 = b.focal_min, f1 = b.focal_max, s = b.skew_max, p = b.principal_point_max;
  DiacBox box;
  box.lo << f0 * f0, -(s * f1 + p * p), -p, f0 * f0, -p;
  box.hi << f1 * f1 + s * s + p * p, s * f1 + p * p, p, f1 * f1 + p * p, p;
  return box;
}

bool DaqBranchAndPruneOptions::Check() const {
  return bounds.Check() && cost_tolerance >= 0 && min_box_width > 0 && max_boxes >= 1 &&
         gev_tolerance > 0 && prune_margin >= 0 && max_boxes_without_improvement >= 0;
}

const char* DaqBranchAndPruneStatusToString(DaqBranchAndPruneStatus status) {
  switch (status) {
    case DaqBranchAndPruneStatus::kConverged: return "CONVERGED";
    case DaqBranchAndPruneStatus::kResolved: return "RESOLVED";
    case DaqBranchAndPruneStatus::kExhausted: return "EXHAUSTED";
    case DaqBranchAndPruneStatus::kBudgetExhausted: return "BUDGET_EXHAUSTED";
    case DaqBranchAndPruneStatus::kStalled: return "STALLED";
    case DaqBranchAndPruneStatus::kNoFeasibleBox: return "NO_FEASIBLE_BOX";
    case DaqBranchAndPruneStatus::kInvalidInput: return "INVALID_INPUT";
  }
  return "UNKNOWN";
}

double DaqProjectionCost(const std::vector<Matrix34d>& P, const Eigen::Matrix4d& daq) {
  const Eigen::Matrix3d omega = daq.topLeftCorner<3, 3>();
  const double nw = omega.norm();
  double cost = 0.0;
  for (size_t i = 1; i < P.size(); ++i) {
    const Eigen::Matrix3d A = P[i] * daq * P[i].transpose();
    const double na = A.norm();
    if (!(na > 0) || !(nw > 0)) return kInf;
    cost = std::max(cost, (A / na - omega / nw).norm());
  }
  return cost;
}

namespace {

// The result's DAQ, plane, omega and K from (omega, pi) in the search's frame
// (P, H from DaqFrame), after the refinement if `refine`.
void FinishDaqResult(const std::vector<Matrix34d>& P, const Eigen::Matrix4d& H,
                     Eigen::Matrix3d omega, Eigen::Vector3d pi, bool refine,
                     DaqBranchAndPruneResult* result) {
  if (refine) {
    Timer refine_timer;
    Refine(P, &omega, &pi);
    result->refine_seconds = refine_timer.ElapsedSeconds();
  }
  const Eigen::Matrix4d daq_frame = RankThreeDaq(omega, pi);
  result->cost = DaqProjectionCost(P, daq_frame);
  // Back to the input frame: Omega = H Omega~ H', plane = H^-T (pi; 1).
  result->daq = H * daq_frame * H.transpose();
  result->plane_at_infinity =
      (H.inverse().transpose() * Eigen::Vector4d(pi(0), pi(1), pi(2), 1.0)).normalized();
  result->omega = omega;
  result->has_K = UpperCholesky(omega, &result->K);
}

}  // namespace

bool DaqFrame(const std::vector<Matrix34d>& P_in, std::vector<Matrix34d>* P, Eigen::Matrix4d* H,
              std::string* message) {
  const int n = static_cast<int>(P_in.size());
  if (n < 1) {
    if (message) *message = "no cameras";
    return false;
  }
  // H = [P_1^+ | C_1]: P_1 H = [I | 0] (P_1^+ = P_1'(P_1 P_1')^-1, C_1 its centre).
  const Matrix34d& P1 = P_in[0];
  const Eigen::Matrix3d G = P1 * P1.transpose();
  if (!P1.allFinite() || !(std::abs(G.determinant()) > 1e-14 * std::pow(G.norm(), 3))) {
    if (message) *message = "the first camera is rank-deficient";
    return false;
  }
  Eigen::JacobiSVD<Eigen::Matrix4d> svd(P1.transpose() * P1, Eigen::ComputeFullV);
  H->leftCols<3>() = P1.transpose() * G.inverse();
  H->col(3) = svd.matrixV().col(3);
  P->assign(n, Matrix34d::Zero());
  (*P)[0].leftCols<3>().setIdentity();
  for (int i = 1; i < n; ++i) {
    (*P)[i] = P_in[i] * (*H);
    const double s = (*P)[i].norm();
    if (!(s > 0) || !std::isfinite(s)) {
      if (message) *message = StrCat("camera ", i, " is zero or not finite");
      return false;
    }
    (*P)[i] *= std::sqrt(3.0) / s;
  }
  // Conditioning: every H [I 0; v' alpha] (alpha != 0) also has P_1 H =
  // [I | 0], and the search's problems are the same in it (omega is
  // unchanged, n and s are mapped linearly, and LMIs (10), (11), (13) and
  // Omega >= 0 are invariant under the congruence), but their conditioning
  // is not. [P_1^+ | C_1] alone depends on the input's projective frame:
  // after a projective bundle adjustment (the DAQ paper's protocol, 1 px)
  // the true DAQ there had n ~ 1e5 and s ~ 3e10, the cameras' left blocks
  // H_i were nearly the rank-1 q_i n' / s, and most chirality feasibility
  // SDPs ran to the iteration limit at reduced accuracy, some with the
  // wrong sign of the margin. So v is the plane (v, 1) whose homographies
  // H_i + q_i v' have the least sum of squared norms (a linear least
  // squares: v = -sum_i H_i' q_i / sum_i |q_i|^2 over views 2..n), and
  // alpha makes the last column's mean squared entry that of the left
  // block. (No q_i, i.e. every centre at C_1: the frame is kept.)
  Eigen::Vector3d hq = Eigen::Vector3d::Zero();
  double qq = 0.0;
  for (int i = 1; i < n; ++i) {
    hq += (*P)[i].leftCols<3>().transpose() * (*P)[i].col(3);
    qq += (*P)[i].col(3).squaredNorm();
  }
  if (qq > 0.0 && std::isfinite(qq)) {
    const Eigen::Vector3d v = -hq / qq;
    double hh = 0.0;
    for (int i = 1; i < n; ++i) {
      hh += ((*P)[i].leftCols<3>() + (*P)[i].col(3) * v.transpose()).squaredNorm();
    }
    const double alpha = std::sqrt(hh / (3.0 * qq));
    if (v.allFinite() && alpha > 0.0 && std::isfinite(alpha)) {
      Eigen::Matrix4d C = Eigen::Matrix4d::Identity();
      C.block<1, 3>(3, 0) = v.transpose();
      C(3, 3) = alpha;
      *H = *H * C;
      for (int i = 1; i < n; ++i) {
        (*P)[i] = (*P)[i] * C;
        (*P)[i] *= std::sqrt(3.0) / (*P)[i].norm();
      }
    }
  }
  return true;
}

namespace {

// DaqFrame for a search or a refinement: at least 3 views; otherwise
// kInvalidInput in *result.
bool SearchFrame(const std::vector<Matrix34d>& P_in, std::vector<Matrix34d>* P,
                 Eigen::Matrix4d* H, DaqBranchAndPruneResult* result) {
  if (P_in.size() < 3) {
    result->status = DaqBranchAndPruneStatus::kInvalidInput;
    result->message = StrCat("need at least 3 views, got ", P_in.size());
    return false;
  }
  if (!DaqFrame(P_in, P, H, &result->message)) {
    result->status = DaqBranchAndPruneStatus::kInvalidInput;
    return false;
  }
  return true;
}

}  // namespace

DaqBoxTest TestDaqBox(const std::vector<Matrix34d>& P, const DiacBox& box,
                      const DaqBranchAndPruneOptions& options) {
  THROW_CHECK(options.Check()) << "invalid DaqBranchAndPruneOptions";
  THROW_CHECK_GE(P.size(), 2u);
  DaqBranchAndPruneResult counts;
  BranchAndPrune bp(P, options, &counts);
  EvaluatedBox e;
  DaqBoxTest out;
  out.alive = bp.Evaluate(box, nullptr, &e);
  for (const GevBracket& g : e.gev) out.lambda_bounds.push_back(g.hi);
  out.witness = e.witness;
  out.cost = e.cost;
  out.margin = e.margin;
  out.margin_upper = e.margin_upper;
  out.feasibility = FeasibilityStatusToString(e.feasibility);
  out.sdp_status = SdpStatusToString(e.sdp_status);
  return out;
}

DaqBranchAndPruneResult BranchAndPruneDaq(const std::vector<Matrix34d>& P_in,
                                          const DaqBranchAndPruneOptions& options) {
  THROW_CHECK(options.Check()) << "invalid DaqBranchAndPruneOptions";
  Timer timer;
  DaqBranchAndPruneResult result;
  std::vector<Matrix34d> P;
  Eigen::Matrix4d H;
  if (!SearchFrame(P_in, &P, &H, &result)) return result;
  BranchAndPrune bp(P, options, &result);
  std::priority_queue<EvaluatedBox, std::vector<EvaluatedBox>, ByCost> alive;
  // The lowest cost (14) of a witness, and the best candidate after the
  // refinement: each new best witness is refined (with refine_every_witness
  // every alive box's), and a refined cost at most cost_tolerance ends the
  // search (the cost is >= 0, so that is a global optimum within the
  // tolerance).
  double best_witness_cost = kInf;
  struct Candidate {
    Eigen::Matrix3d omega = Eigen::Matrix3d::Zero();
    Eigen::Vector3d pi = Eigen::Vector3d::Zero();
    double cost = kInf;
    DiacBox box;
    // Within the initial box, at least min_box_width from its faces.
    bool inside = false;
  } candidate;
  // Which refined candidate to keep: one within cost_tolerance (a global
  // optimum wherever it lies), then one within the bounds over one the
  // refinement took to (or beyond) them, then the lower cost.
  auto Preferred = [&options](const Candidate& a, const Candidate& b) {
    const bool a0 = ReachedCostTolerance(a.cost, options), b0 = ReachedCostTolerance(b.cost, options);
    if (a0 != b0) return a0;
    if (a.inside != b.inside) return a.inside;
    return a.cost < b.cost;
  };
  const DiacBox initial = DiacBoxFromIntrinsics(options.bounds);
  DiacBox inner = initial;
  inner.lo.array() += options.min_box_width;
  inner.hi.array() -= options.min_box_width;
  auto keep = [&](EvaluatedBox&& b) {
    const bool new_best = b.cost < best_witness_cost;
    if (new_best || (options.refine && options.refine_every_witness && std::isfinite(b.cost))) {
      if (new_best) best_witness_cost = b.cost;
      Candidate c;
      if (WitnessOmegaAndPlane(b.witness, &c.omega, &c.pi)) {
        c.box = b.box;
        if (options.refine) {
          Timer refine_timer;
          Refine(P, &c.omega, &c.pi);
          result.refine_seconds += refine_timer.ElapsedSeconds();
        }
        c.cost = DaqProjectionCost(P, RankThreeDaq(c.omega, c.pi));
        c.inside = inner.Contains(c.omega);
        ++result.refined_candidates;
        result.candidates_at_bounds += !c.inside;
        if (Preferred(c, candidate)) {
          // An improvement for the stall stop: a cost lower by more than
          // 1e-6 relative, or a result now inside the bounds.
          if (!(c.cost >= candidate.cost * (1 - 1e-6)) || c.inside != candidate.inside) {
            result.boxes_at_result = result.boxes_evaluated;
          }
          candidate = c;
        }
      }
    }
    alive.push(std::move(b));
  };
  EvaluatedBox root;
  if (!bp.Evaluate(initial, nullptr, &root)) {
    result.status = DaqBranchAndPruneStatus::kNoFeasibleBox;
    const IntrinsicsBounds& b = options.bounds;
    result.message = StrCat("the LMIs are infeasible over the whole initial box: no camera within "
                            "the bounds (fx, fy ", b.focal_min, "-", b.focal_max, ", |skew| <= ",
                            b.skew_max, ", |cx|, |cy| <= ", b.principal_point_max,
                            ", normalised); the camera may lie outside them (widen them)");
    result.time_s = timer.ElapsedSeconds();
    return result;
  }
  keep(std::move(root));
  int leaves = 0;
  bool stopped = false;
  while (!alive.empty()) {
    if (ReachedCostTolerance(candidate.cost, options)) {
      result.status = DaqBranchAndPruneStatus::kConverged;
      result.message = StrCat("cost ", candidate.cost, " <= ", options.cost_tolerance);
      stopped = true;
      break;
    }
    if (ReachedBudget(result, options)) {
      result.status = DaqBranchAndPruneStatus::kBudgetExhausted;
      result.message = StrCat(result.boxes_evaluated, " boxes evaluated (max_boxes ",
                              options.max_boxes, "), ", alive.size(), " still alive");
      stopped = true;
      break;
    }
    if (ReachedStall(result, std::isfinite(candidate.cost), options)) {
      result.status = DaqBranchAndPruneStatus::kStalled;
      result.message = StrCat("the result has not improved over the last ",
                              result.boxes_evaluated - result.boxes_at_result,
                              " boxes evaluated (max_boxes_without_improvement ",
                              options.max_boxes_without_improvement, "), ", alive.size(),
                              " still alive");
      stopped = true;
      break;
    }
    const EvaluatedBox top = alive.top();
    alive.pop();
    if (ReachedResolution(top, options)) {
      ++leaves;  // not split again; its witness was a candidate
      if (!options.exhaustive) {
        result.status = DaqBranchAndPruneStatus::kResolved;
        result.message = StrCat("the lowest-cost alive box is narrower than ",
                                options.min_box_width, " (", alive.size(), " others alive)");
        stopped = true;
        break;
      }
      continue;
    }
    // Split across the widest entry (Sec. 4).
    int k = 0;
    (top.box.hi - top.box.lo).maxCoeff(&k);
    const double mid = 0.5 * (top.box.lo(k) + top.box.hi(k));
    DiacBox a = top.box, b = top.box;
    a.hi(k) = mid;
    b.lo(k) = mid;
    for (const DiacBox& child : {a, b}) {
      EvaluatedBox e;
      if (bp.Evaluate(child, &top, &e)) keep(std::move(e));
    }
  }
  result.boxes_at_resolution = leaves;
  if (!stopped) {
    result.status =
        leaves > 0 ? DaqBranchAndPruneStatus::kResolved : DaqBranchAndPruneStatus::kExhausted;
    result.message = leaves > 0 ? StrCat("every box discarded or narrower than ",
                                         options.min_box_width, " (", leaves, " of those)")
                                : "every box was discarded; the best witness of an earlier box";
  }
  result.search_cost = best_witness_cost;
  if (!std::isfinite(candidate.cost)) {
    // No witness had a positive-definite omega (only its closure): no DAQ.
    result.status = DaqBranchAndPruneStatus::kNoFeasibleBox;
    result.message = "no witness with a positive-definite DIAC";
    result.time_s = timer.ElapsedSeconds();
    return result;
  }
  result.box = candidate.box;
  const Eigen::Matrix3d omega = candidate.omega;
  const Eigen::Vector3d pi = candidate.pi;
  FinishDaqResult(P, H, omega, pi, /*refine=*/false, &result);
  result.at_bounds = !inner.Contains(result.omega);
  if (result.at_bounds) {
    result.message += "; the DIAC found is at the bounds of the search (widen them)";
  }
  result.time_s = timer.ElapsedSeconds();
  return result;
}

DaqBranchAndPruneResult RefineDaqFrom(const std::vector<Matrix34d>& P_in,
                                      const Eigen::Vector4d& plane,
                                      const Eigen::Matrix3d& omega_first_view) {
  Timer timer;
  DaqBranchAndPruneResult result;
  std::vector<Matrix34d> P;
  Eigen::Matrix4d H;
  if (!SearchFrame(P_in, &P, &H, &result)) return result;
  // The plane in the search's frame is H' plane; omega is an image-0 conic.
  const Eigen::Vector4d q = H.transpose() * plane;
  Eigen::Matrix3d omega = omega_first_view;
  if (!(std::abs(q(3)) > 1e-12 * q.norm()) || !(std::abs(omega(2, 2)) > 0)) {
    result.status = DaqBranchAndPruneStatus::kInvalidInput;
    result.message = "the start plane passes through the first centre, or omega_33 = 0";
    return result;
  }
  omega /= omega(2, 2);
  const Eigen::Vector3d pi = q.head<3>() / q(3);
  result.search_cost = DaqProjectionCost(P, RankThreeDaq(omega, pi));
  FinishDaqResult(P, H, omega, pi, /*refine=*/true, &result);
  result.status = DaqBranchAndPruneStatus::kConverged;
  result.message = "refined from the given plane and DIAC (no search)";
  result.time_s = timer.ElapsedSeconds();
  return result;
}

}  // namespace quarch

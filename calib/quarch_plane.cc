#include "calib/quarch_plane.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "calib/util/check.h"

namespace quarch {
namespace {

AffineMatrix LmiMatrix(const Lmi2& lmi) {
  AffineMatrix M(2);
  M.Set(0, 0, AffineExpr::Dot(lmi.va, 0));
  M.Set(0, 1, AffineExpr::Dot(lmi.vb, 0));
  M.Set(1, 1, AffineExpr::Dot(lmi.vc, 0));
  return M;
}

// The centre inequality C~_l' Pi / ||C~_l|| >= 0 of (17) / (19) for camera P
// (its algebraic null space C~_l, normalised).
AffineExpr CentreInequality(const Matrix34d& P) {
  const Eigen::Vector4d C = AlgebraicNullSpace(P);
  THROW_CHECK_GT(C.norm(), 0.0);
  return AffineExpr::Dot(C / C.norm(), 0);
}

void Finish(const std::vector<Matrix34d>& P, const std::vector<OrientedPair>& pairs,
            const QuarchPlaneOptions& options, const SdpResult& sdp, const char* name,
            QuarchPlaneResult* result) {
  result->sdp_iterations = sdp.iterations;
  if (sdp.status == SdpStatus::kPrimalInfeasible) {
    result->status = QuarchPlaneStatus::kInfeasible;
    result->message = StrCat(name, ": infeasible (", sdp.message, ")");
    return;
  }
  const bool stalled = (sdp.status == SdpStatus::kNumericalError ||
                        sdp.status == SdpStatus::kIterationLimit) &&
                       sdp.x.size() >= 4 && sdp.x.allFinite();
  if (stalled) {
    // The plane is only an initialisation: the solver's last iterate is used
    // if it is a QUARCH plane (strictly inside the LMIs, centres on its
    // positive side).
    const Eigen::Vector4d plane = sdp.x.head<4>();
    const double eig = MinLmiEigenvalue(QuarchLmis(P, pairs), plane);
    const double margin = MinCentreMargin(P, plane);
    if (eig > 0 && margin > 0) {
      result->plane = plane;
      result->objective = sdp.objective;
      result->min_lmi_eigenvalue = eig;
      result->min_centre_margin = margin;
      result->status = QuarchPlaneStatus::kSuccess;
      result->message = StrCat(name, ": QUARCH plane from the solver's last iterate (",
                               SdpStatusToString(sdp.status), ": ", sdp.message, ")");
      return;
    }
  }
  if (!sdp.ok()) {
    result->status = QuarchPlaneStatus::kSolverFailure;
    result->message = StrCat(name, ": SDP solver ", SdpStatusToString(sdp.status), ": ",
                             sdp.message);
    return;
  }
  result->plane = sdp.x.head<4>();
  result->objective = sdp.objective;
  result->min_lmi_eigenvalue = MinLmiEigenvalue(QuarchLmis(P, pairs), result->plane);
  result->min_centre_margin = MinCentreMargin(P, result->plane);
  if (!(result->min_lmi_eigenvalue >= -options.lmi_tolerance) ||
      !(result->min_centre_margin > 0)) {
    result->status = QuarchPlaneStatus::kInfeasible;
    result->message = StrCat(name, ": no QUARCH plane (smallest LMI eigenvalue ",
                             result->min_lmi_eigenvalue, ", centre margin ",
                             result->min_centre_margin, ")");
    return;
  }
  result->status = QuarchPlaneStatus::kSuccess;
  result->message = StrCat(name, ": QUARCH plane, objective ", result->objective, " (",
                           sdp.iterations, " iterations)");
}

}  // namespace

SdpResult SolveSdpWith(const SdpSolverFunction& solver, const SdpModel& model,
                       const SdpOptions& options) {
  return solver ? solver(model, options) : SolveSdp(model, options);
}

bool QuarchPlaneOptions::Check() const { return sdp.Check() && lmi_tolerance >= 0; }

const char* QuarchPlaneStatusToString(QuarchPlaneStatus status) {
  switch (status) {
    case QuarchPlaneStatus::kSuccess:
      return "SUCCESS";
    case QuarchPlaneStatus::kInfeasible:
      return "INFEASIBLE";
    case QuarchPlaneStatus::kSolverFailure:
      return "SOLVER_FAILURE";
  }
  return "UNKNOWN";
}

std::vector<Matrix34d> NormalizeCamerasFrobenius(const std::vector<Matrix34d>& P) {
  std::vector<Matrix34d> out;
  for (const auto& Pi : P) {
    THROW_CHECK_GT(Pi.norm(), 0.0);
    out.push_back(Pi / Pi.norm());
  }
  return out;
}

QuarchPlaneResult SolveQuarchMaxMarginSdp(const std::vector<Matrix34d>& P_corrected,
                                          const std::vector<OrientedPair>& pairs,
                                          const QuarchPlaneOptions& options) {
  THROW_CHECK(options.Check()) << "invalid QuarchPlaneOptions";
  SdpModel model(5);  // Pi (0..3), delta (4)
  for (const auto& P : P_corrected) {
    model.AddLinearInequality(CentreInequality(P) - AffineExpr::Var(4));
  }
  for (int k = 0; k < 4; ++k) model.AddBounds(k, -1.0, 1.0);
  for (const auto& lmi : QuarchLmis(P_corrected, pairs)) model.AddLmi(LmiMatrix(lmi));
  model.SetObjective(-AffineExpr::Var(4));  // maximise delta
  const SdpResult sdp = SolveSdpWith(options.sdp_solver, model, options.sdp);
  QuarchPlaneResult result;
  Finish(P_corrected, pairs, options, sdp, "QUARCH SDP (17)", &result);
  if (result.success()) {
    result.objective = sdp.x(4);
    result.message = StrCat("QUARCH SDP (17): QUARCH plane, delta ", result.objective, " (",
                            sdp.iterations, " iterations)");
    if (!(result.objective > 0)) {
      result.status = QuarchPlaneStatus::kInfeasible;
      result.message = StrCat("QUARCH SDP (17): no QUARCH plane, delta = ", result.objective);
    }
  }
  return result;
}

QuarchPlaneResult MoveIntoQuarchSet(const std::vector<Matrix34d>& P,
                                    const std::vector<OrientedPair>& pairs,
                                    const Eigen::Vector4d& plane,
                                    const QuarchPlaneOptions& options) {
  THROW_CHECK(options.Check()) << "invalid QuarchPlaneOptions";
  THROW_CHECK_GT(plane.norm(), 0.0);
  // The LMIs and every view's centre inequality are homogeneous in the
  // plane: when they are strictly feasible, with witness W, every Pi + t W
  // (t > 0, Pi in their closure) is strictly inside (a point of a closed
  // convex cone plus an interior point is interior); the smallest t of a
  // few that passes the check keeps the plane next to Pi.
  SdpModel feasibility(4);
  const std::vector<Lmi2> lmis = QuarchLmis(P, pairs);
  for (const auto& lmi : lmis) feasibility.AddLmi(LmiMatrix(lmi));
  for (const auto& Pi : P) feasibility.AddLinearInequality(CentreInequality(Pi));
  FeasibilityOptions fo;
  fo.sdp = options.sdp;
  const FeasibilityResult f = IsStrictlyFeasible(feasibility, fo);
  QuarchPlaneResult result;
  result.plane = plane;
  result.min_lmi_eigenvalue = MinLmiEigenvalue(lmis, plane);
  result.min_centre_margin = MinCentreMargin(P, plane);
  if (f.status == FeasibilityStatus::kNotStrictlyFeasible) {
    result.status = QuarchPlaneStatus::kInfeasible;
    result.message = StrCat("the LMIs and the camera centres' inequalities are not strictly "
                            "feasible, margin ", f.margin);
    return result;
  }
  if (f.status != FeasibilityStatus::kStrictlyFeasible) {
    result.status = QuarchPlaneStatus::kSolverFailure;
    result.message = StrCat("strict feasibility of the LMIs and the centres ", f.message);
    return result;
  }
  const Eigen::Vector4d w = f.x.normalized();
  const Eigen::Vector4d p0 = plane.normalized();
  for (double t : {1e-3, 1e-2, 1e-1, 1.0, 1e3}) {
    Eigen::Vector4d p = p0 + t * w;
    p /= p.cwiseAbs().maxCoeff();  // in the box of (19)
    const double eig = MinLmiEigenvalue(lmis, p);
    const double margin = MinCentreMargin(P, p);
    if (eig > 0 && margin > 0) {
      result.plane = p;
      result.min_lmi_eigenvalue = eig;
      result.min_centre_margin = margin;
      result.status = QuarchPlaneStatus::kSuccess;
      result.message = StrCat("moved by ", t, " towards a strictly feasible plane (centre margin ",
                              result.min_centre_margin, " from ", MinCentreMargin(P, p0), ")");
      return result;
    }
  }
  result.status = QuarchPlaneStatus::kSolverFailure;
  result.message = StrCat("no step towards the strictly feasible witness (",
                          f.message, ") passed the check");
  return result;
}

QuarchPlaneResult SolveQuarchLogDetSdp(const std::vector<Matrix34d>& P_corrected,
                                       const std::vector<OrientedPair>& pairs,
                                       const QuarchPlaneOptions& options) {
  THROW_CHECK(options.Check()) << "invalid QuarchPlaneOptions";
  std::vector<Matrix34d> P = P_corrected;
  switch (options.log_det_camera_scale) {
    case QuarchPlaneOptions::CameraScale::kFrobenius:
      P = NormalizeCamerasFrobenius(P_corrected);
      break;
    case QuarchPlaneOptions::CameraScale::kCentre:
      for (auto& Pi : P) Pi /= std::cbrt(AlgebraicNullSpace(Pi).norm());
      break;
    case QuarchPlaneOptions::CameraScale::kNone:
      break;
  }
  SdpModel model(4);  // Pi (0..3), then Z (3 variables)
  const AffineMatrix Z = model.AddSymmetricMatrixVariable(2);
  for (int k = 0; k < 4; ++k) model.AddBounds(k, -1.0, 1.0);
  std::set<int> covered;
  std::vector<Lmi2> lmis = QuarchLmis(P, pairs, /*normalize=*/options.log_det_per_lmi_scale);
  // One common positive factor for all the LMIs (so that the largest entry
  // vector has unit norm): it scales the optimal Z by the same factor and
  // shifts log det Z by a constant, so the optimal plane is unchanged, but the
  // SDP data become O(1) (the raw entries of Frobenius-normalised cameras are
  // ~1e-3).
  double scale = 0.0;
  for (const auto& lmi : lmis)
    scale = std::max({scale, lmi.va.norm(), lmi.vb.norm(), lmi.vc.norm()});
  THROW_CHECK_GT(scale, 0.0);
  for (auto& lmi : lmis) {
    lmi.va /= scale;
    lmi.vb /= scale;
    lmi.vc /= scale;
  }
  for (const auto& lmi : lmis) {
    model.AddLmi(LmiMatrix(lmi) - Z);
    covered.insert(lmi.i);
    covered.insert(lmi.j);
  }
  for (int l = 0; l < static_cast<int>(P.size()); ++l) {
    if (!covered.count(l)) model.AddLinearInequality(CentreInequality(P[l]));
  }
  model.AddLmi(Z);
  model.MaximizeLogDet(Z);
  const SdpResult sdp = SolveSdpWith(options.sdp_solver, model, options.sdp);
  QuarchPlaneResult result;
  Finish(P_corrected, pairs, options, sdp, "QUARCH log-det SDP (19)", &result);
  // Takes the plane MoveIntoQuarchSet found.
  auto take = [&result](const QuarchPlaneResult& moved) {
    result.plane = moved.plane;
    result.min_lmi_eigenvalue = moved.min_lmi_eigenvalue;
    result.min_centre_margin = moved.min_centre_margin;
    result.status = QuarchPlaneStatus::kSuccess;
  };
  if (result.status == QuarchPlaneStatus::kInfeasible &&
      result.min_lmi_eigenvalue >= -options.lmi_tolerance && !(result.min_centre_margin > 0)) {
    // log det Z keeps the optimum strictly inside the LMIs but not inside the
    // centre inequalities C_l'Pi >= 0 (those of the views no pair covers are
    // linear constraints outside the objective): the optimum can have a
    // camera centre on it (margin 0) although QUARCH planes exist (seen on a
    // 6-view retry window of a 150-view sequence: smallest LMI eigenvalue
    // 1e-5, centre margin -8e-17). See MoveIntoQuarchSet.
    const QuarchPlaneResult moved = MoveIntoQuarchSet(P, pairs, result.plane, options);
    if (moved.success()) {
      take(moved);
      result.message = StrCat("QUARCH log-det SDP (19): QUARCH plane, objective ", result.objective,
                              " (", sdp.iterations, " iterations); ", moved.message);
    } else if (moved.status == QuarchPlaneStatus::kInfeasible) {
      result.message = StrCat("QUARCH log-det SDP (19): no QUARCH plane (", moved.message, ")");
    }
  }
  // log det Z of the unscaled problem (Z = scale * Z_scaled).
  if (result.success()) result.objective += 2.0 * std::log(scale);
  if (result.status == QuarchPlaneStatus::kSolverFailure) {
    // Without a strictly feasible plane, log det Z is -inf on the whole
    // feasible set and the solver cannot converge: tell the two apart.
    // The LMIs are linear in the plane, so a strictly feasible plane exists
    // exactly when one exists in the box of (19) (scale it down), and without
    // the box the question is homogeneous, which IsStrictlyFeasible answers on
    // a normalised slice when the plain margin problem is degenerate (no
    // strictly feasible plane: every LMI vanishes at the optimum Pi = 0).
    // When there is one (with the centres strictly on its positive side too),
    // it is a QUARCH plane to start from although (19) did not converge
    // (MoveIntoQuarchSet from the solver's last iterate, which ends at the
    // strictly feasible witness if no nearer plane passes).
    Eigen::Vector4d last = Eigen::Vector4d::UnitW();
    if (sdp.x.size() >= 4 && sdp.x.head<4>().allFinite() && sdp.x.head<4>().norm() > 0) {
      last = sdp.x.head<4>();
    }
    const QuarchPlaneResult moved = MoveIntoQuarchSet(P, pairs, last, options);
    if (moved.status == QuarchPlaneStatus::kInfeasible) {
      result.status = QuarchPlaneStatus::kInfeasible;
      result.message = StrCat("QUARCH log-det SDP (19): no QUARCH plane (", moved.message, ")");
    } else if (moved.success()) {
      take(moved);
      result.objective = 0.0;  // (19) not solved
      result.message = StrCat(result.message, "; a QUARCH plane from its last iterate ",
                              moved.message);
    } else {
      result.message = StrCat(result.message, "; ", moved.message);
    }
  }
  return result;
}

}  // namespace quarch

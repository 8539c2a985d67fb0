// Per-trial diagnostics of the QUARCH self-calibration methods on the seeded
// instances of the paper's synthetic protocol (the instances of
// quarch_benchmark, tests/bench/synthetic_projective_instance.h). One line per
// trial and variant: "same minimum" (metric cloud within 1e-3 of the one the
// unconstrained LM on (18) reaches from the true plane), the final cost and the
// reference's, the initial and final planes as inverse distances from the
// scene's centre in the true metric frame (plane (a, 1): |a| = 1 / distance;
// the plane at infinity is 0), the smallest QUARCH LMI eigenvalue at the true
// plane, at the reference minimum and at the method's plane, a_ij = 1 +
// 2 cos(theta_ij) of each consecutive pair as the plane implies it (true
// values on the trial line; at the method's start and end plane; a wrong
// minimum typically has some a_ij at 3, the theta = 0 boundary of LMI (11)),
// and (--verbose 1) the optimiser's message.
//
//   build/bin/quarch_trials_benchmark --views 4 --noise 1 --trials 20 [--seed 1]
//       [--variants quarc_m,quarch_m,quarch_star_m,quarch_m:17,quarch_star_m:paper,quarch_m:lam=1]
//       [--first T] [--verbose 1] [--quiet 1 (summary only)]
//       [--candidates 1 (the multistart's minima: cost, K, points behind)]
//       [--frame none|orth|points (reconstruction's frame changed first)]
//       [--translation_perturbation R (the cameras' random translation, as
//        quarch_benchmark's; default 0.1)]
//       [--ref2_lambda L (count trials where the reference LM with initial
//        lambda L reaches another minimum)]
// Variant modifiers (':'-separated after the method): 17 (SDP (17) start),
// paper (constrained LM with the paper's mu rule only), lam=V (LM initial
// lambda), mu=V (constrained LM mu), lmdamp / paperdamp (constrained LM
// damping kLevenbergMarquardt / kPaper with its deviations), skipsdp (no SDP
// for feasible LM steps), centre / noscale / perlmi (SDP (19)
// camera or LMI scaling), pixel (no image-coordinate normalisation), span=K
// (the orientation prior on every pair of views at most K apart, each under
// 120 degrees, instead of consecutive pairs only: the protocol's consecutive
// rotations of at most 60 degrees put every pair two apart under 120).
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "calib/quarch_lmi.h"
#include "calib/self_calibration.h"
#include "projective/normalization.h"
#include "tests/bench/bench_util.h"
#include "tests/bench/synthetic_projective_instance.h"

namespace quarch {
namespace {

using bench::AlignedRms;
using bench::Split;

// A plane of the reconstruction's frame in the true metric frame, as (a, 1):
// returns |a| (1 / its distance from the origin; 0 for the plane at infinity).
double InverseDistance(const Eigen::Matrix4d& H, const Eigen::Vector4d& plane) {
  const Eigen::Vector4d m = H.transpose() * plane;
  return m.head<3>().norm() / std::abs(m(3));
}

// A variant: a method name, then optional modifiers separated by ':':
// 17 (start at the SDP (17) plane), paper (the constrained LM with the
// paper's mu rule only), lam=V (unconstrained LM initial_lambda), mu=V
// (constrained LM mu).
// a_ij = 1 + 2 cos(theta_ij) at a plane, from (2): Pi'T_ij / ((Pi'C_i)^2/3
// (Pi'C_j)^1/3) and Pi'T_ji / ((Pi'C_i)^1/3 (Pi'C_j)^2/3) (equal at a zero of
// the pair's modulus constraint), for the consecutive pairs.
std::string ConsecutiveA(const std::vector<Matrix34d>& Pc, const Eigen::Vector4d& plane) {
  std::string out;
  char buf[64];
  for (size_t i = 0; i + 1 < Pc.size(); ++i) {
    const HoropterPoints h = ComputeHoropterPoints(Pc[i], Pc[i + 1]);
    const double ci = plane.dot(h.Ci), cj = plane.dot(h.Cj);
    const double a1 = plane.dot(h.Tij) / (std::cbrt(ci * ci) * std::cbrt(cj));
    const double a2 = plane.dot(h.Tji) / (std::cbrt(ci) * std::cbrt(cj * cj));
    std::snprintf(buf, sizeof(buf), " %.2f/%.2f", a1, a2);
    out += buf;
  }
  return out;
}

// The fraction of observations whose point is in front of its metric camera
// (depth > 0; the metric cameras are K [R | t] with det R = 1), NAN without a
// metric reconstruction.
double FrontFraction(const ProjectiveReconstruction& rec, const SelfCalibrationResult& r) {
  if (!r.success() || r.metric_points.empty()) return NAN;
  long long front = 0;
  for (const auto& obs : rec.observations)
    front += (r.metric_cameras[obs.view] * r.metric_points[obs.point].homogeneous())(2) > 0;
  return rec.observations.empty() ? NAN : double(front) / rec.observations.size();
}

// "fx F fy/fx A skew/fx S" of a result's K (or "no K").
std::string DescribeK(const SelfCalibrationResult& r) {
  if (!r.success()) return "no K";
  char buf[96];
  std::snprintf(buf, sizeof(buf), "fx %.4g fy/fx %.3f skew/fx %.3f", r.K(0, 0),
                r.K(1, 1) / r.K(0, 0), r.K(0, 1) / r.K(0, 0));
  return buf;
}

// *span: the variant's span=K (1 without it: consecutive pairs, the default).
bool MakeVariant(const std::string& name, SelfCalibrationOptions* o, int* span) {
  *o = SelfCalibrationOptions();
  *span = 1;
  std::vector<std::string> parts;
  std::stringstream ss(name);
  std::string item;
  while (std::getline(ss, item, ':')) parts.push_back(item);
  if (parts.empty()) return false;
  for (size_t k = 1; k < parts.size(); ++k) {
    const std::string& m = parts[k];
    if (m == "17") {
      o->quarch_sdp = QuarchPlaneSdp::kMaxMargin;
    } else if (m == "paper") {
      o->constrained_lm.damping = ConstrainedLmDamping::kPaper;
      o->constrained_lm.gain_ratio_update = false;
      o->constrained_lm.scale_aware_mu = false;
    } else if (m == "centre") {
      o->quarch_plane.log_det_camera_scale = QuarchPlaneOptions::CameraScale::kCentre;
    } else if (m == "noscale") {
      o->quarch_plane.log_det_camera_scale = QuarchPlaneOptions::CameraScale::kNone;
    } else if (m == "perlmi") {
      o->quarch_plane.log_det_per_lmi_scale = true;
    } else if (m == "pixel") {
      o->normalize_image_coordinates = false;
    } else if (m.rfind("lam=", 0) == 0) {
      o->lm.initial_lambda = std::stod(m.substr(4));
    } else if (m == "lmdamp") {
      o->constrained_lm.damping = ConstrainedLmDamping::kLevenbergMarquardt;
    } else if (m == "paperdamp") {
      o->constrained_lm.damping = ConstrainedLmDamping::kPaper;
    } else if (m == "skipsdp") {
      o->constrained_lm.skip_sdp_for_feasible_steps = true;
    } else if (m.rfind("mu=", 0) == 0) {
      o->constrained_lm.mu = std::stod(m.substr(3));
    } else if (m.rfind("span=", 0) == 0) {
      *span = std::stoi(m.substr(5));
      if (*span < 1) return false;
    } else {
      return false;
    }
  }
  return SelfCalibrationMethodFromString(parts[0], &o->method);
}

int Run(int argc, char** argv) {
  int views = 4, trials = 20, first = 0;
  double sigma = 1.0;
  uint64_t seed = 1;
  std::vector<std::string> variants = {"quarc_m", "quarch_m", "quarch_star_m", "quarch_m:17",
                                       "quarch_star_m:17"};
  bool verbose = false, quiet = false, candidates = false;
  // Frame change applied to every reconstruction first: none, orth (stacked
  // image-normalised unit-norm cameras with orthonormal columns), points
  // (the points' second moment whitened).
  std::string frame = "none";
  // A second reference: the same LM from the true plane with this initial
  // lambda (0: none); trials where the two references differ are counted.
  double ref2_lambda = 0.0;
  double translation_perturbation = SyntheticSceneOptions().translation_perturbation;
  for (int a = 1; a + 1 < argc; a += 2) {
    const std::string k = argv[a], v = argv[a + 1];
    if (k == "--views") views = std::stoi(v);
    else if (k == "--noise") sigma = std::stod(v);
    else if (k == "--trials") trials = std::stoi(v);
    else if (k == "--first") first = std::stoi(v);
    else if (k == "--seed") seed = std::stoull(v);
    else if (k == "--variants") variants = Split(v);
    else if (k == "--verbose") verbose = std::stoi(v) != 0;
    else if (k == "--frame") frame = v;
    else if (k == "--ref2_lambda") ref2_lambda = std::stod(v);
    else if (k == "--translation_perturbation") translation_perturbation = std::stod(v);
    else if (k == "--quiet") quiet = std::stoi(v) != 0;
    else if (k == "--candidates") candidates = std::stoi(v) != 0;
    else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      return 1;
    }
  }
  std::vector<int> same_count(variants.size(), 0);
  int n = 0, ref_disagree = 0;
  for (int t = first; t < first + trials; ++t) {
    SyntheticProjectiveInstance inst =
        MakeSyntheticProjectiveInstance(views, sigma, seed, t, translation_perturbation);
    if (!inst.ok) continue;
    if (frame != "none") {
      Eigen::Matrix4d G = Eigen::Matrix4d::Identity();
      if (frame == "orth") {
        const Eigen::Matrix3d T0 = ImageSizeNormalization(inst.rec.width, inst.rec.height);
        Eigen::MatrixXd A(3 * views, 4);
        for (int i = 0; i < views; ++i) {
          const Matrix34d P = T0 * inst.rec.views[i].P;
          A.middleRows<3>(3 * i) = P / P.norm();
        }
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
        G = svd.singularValues().asDiagonal() * svd.matrixV().transpose();
      } else if (frame == "points") {
        G = HomogeneousPointNormalization(inst.rec.points);
      } else {
        std::fprintf(stderr, "unknown frame %s\n", frame.c_str());
        return 1;
      }
      if (G.determinant() < 0) G.row(3) *= -1.0;
      const Eigen::Matrix4d Ginv = G.inverse();
      for (auto& v : inst.rec.views) v.P = v.P * Ginv;
      for (auto& X : inst.rec.points) X = G * X;
      inst.H = G * inst.H;
    }
    ++n;
    SelfCalibrationOptions ro;
    ro.method = SelfCalibrationMethod::kQuarchM;
    ro.start_plane = inst.TruePlaneAtInfinity();
    const SelfCalibrationResult ref = SelfCalibrate(inst.rec, ro);
    if (ref2_lambda > 0) {
      SelfCalibrationOptions ro2 = ro;
      ro2.lm.initial_lambda = ref2_lambda;
      ro2.lm.max_iterations = 2000;
      const SelfCalibrationResult ref2 = SelfCalibrate(inst.rec, ro2);
      const bool agree = ref.success() && ref2.success() &&
                         AlignedRms(ref.metric_points, ref2.metric_points) < 1e-3;
      ref_disagree += !agree;
      if (!agree)
        std::printf("trial %d: references differ: cost %.4g (invdist %.3g) vs %.4g (invdist %.3g, %s)\n",
                    t, ref.final_cost, InverseDistance(inst.H, ref.plane_at_infinity),
                    ref2.final_cost, InverseDistance(inst.H, ref2.plane_at_infinity),
                    SelfCalibrationStatusToString(ref2.status));
    }
    // The true plane's LMI eigenvalue (sign-corrected, normalised cameras).
    std::vector<Matrix34d> Pc;
    const Eigen::Matrix3d T = ImageSizeNormalization(inst.rec.width, inst.rec.height);
    for (int i = 0; i < views; ++i)
      Pc.push_back((ref.camera_signs.empty() ? 1 : ref.camera_signs[i]) * T * inst.rec.views[i].P);
    const std::vector<Lmi2> lmis = QuarchLmis(Pc, ConsecutivePairsUnder120(views));
    const double eig_true = MinLmiEigenvalue(lmis, inst.TruePlaneAtInfinity());
    const double eig_ref = ref.success() ? MinLmiEigenvalue(lmis, ref.plane_at_infinity) : NAN;
    std::string true_a;
    for (double th : inst.scene.consecutive_rotation_deg) {
      char buf[32];
      std::snprintf(buf, sizeof(buf), " %.2f", 1.0 + 2.0 * std::cos(th * M_PI / 180.0));
      true_a += buf;
    }
    if (!quiet)
      std::printf("trial %d: true eig %.3g a%s; ref %s cost %.4g %s front %.4f eig %.3g invdist %.3g a%s\n", t,
                  eig_true, true_a.c_str(), SelfCalibrationStatusToString(ref.status),
                  ref.final_cost, DescribeK(ref).c_str(), FrontFraction(inst.rec, ref), eig_ref,
                  ref.success() ? InverseDistance(inst.H, ref.plane_at_infinity) : NAN,
                  ref.success() ? ConsecutiveA(Pc, ref.plane_at_infinity).c_str() : "");
    for (size_t v = 0; v < variants.size(); ++v) {
      SelfCalibrationOptions o;
      int span = 1;
      if (!MakeVariant(variants[v], &o, &span)) {
        std::fprintf(stderr, "unknown variant %s\n", variants[v].c_str());
        return 1;
      }
      if (span > 1) {
        const int nv = static_cast<int>(inst.rec.views.size());
        std::vector<std::pair<int, int>> pairs;
        for (int i = 0; i < nv; ++i) {
          for (int j = i + 1; j < nv && j - i <= span; ++j) pairs.emplace_back(i, j);
        }
        o.orientation_pairs = PairsUnder120(pairs);
      }
      const SelfCalibrationResult r = SelfCalibrate(inst.rec, o);
      const bool same = r.success() && ref.success() &&
                        AlignedRms(r.metric_points, ref.metric_points) < 1e-3;
      same_count[v] += same;
      if (!quiet) std::printf("  %-18s %s %-4s cost %.4g %s front %.4f  init invdist %.3g eig %.3g  final invdist %.3g eig %.3g"
                  "  it %d a%s (init a%s) %s\n",
                  variants[v].c_str(), same ? "SAME" : "diff", SelfCalibrationStatusToString(r.status),
                  r.final_cost, DescribeK(r).c_str(), FrontFraction(inst.rec, r),
                  InverseDistance(inst.H, r.initial_plane),
                  r.min_lmi_eigenvalue_initial,
                  r.plane_at_infinity.norm() > 0 ? InverseDistance(inst.H, r.plane_at_infinity)
                                                 : NAN,
                  r.min_lmi_eigenvalue_final, r.iterations,
                  r.plane_at_infinity.norm() > 0 ? ConsecutiveA(Pc, r.plane_at_infinity).c_str()
                                                 : "",
                  r.initial_plane.norm() > 0 ? ConsecutiveA(Pc, r.initial_plane).c_str() : "",
                  verbose ? r.message.c_str() : "");
      // The multistart's candidates (--candidates 1): start, cost, K, the
      // fraction of points behind the cameras, distance of the plane (unit,
      // input frame) to the reference's.
      if (!quiet && candidates) {
        for (const auto& c : r.multistart_candidates) {
          std::printf("      start %2d cost %.4g %s fx %.4g fy/fx %.3f skew/fx %.3f %s behind %.4f"
                      " |plane - ref| %.2g\n",
                      c.start, c.cost, c.diac_positive_definite ? "PD" : "notPD", c.K(0, 0),
                      c.K(1, 1) / c.K(0, 0), c.K(0, 1) / c.K(0, 0),
                      c.plausible ? "plausible" : "implausible", c.behind_fraction,
                      ref.success() ? (c.plane - ref.plane_at_infinity).norm() : NAN);
        }
      }
    }
  }
  std::printf("same minimum over %d trials:", n);
  for (size_t v = 0; v < variants.size(); ++v)
    std::printf(" %s %.2f", variants[v].c_str(), n ? double(same_count[v]) / n : 0.0);
  std::printf("\n");
  if (ref2_lambda > 0) std::printf("references differ in %d trials\n", ref_disagree);
  return 0;
}

}  // namespace
}  // namespace quarch

int main(int argc, char** argv) { return quarch::Run(argc, argv); }

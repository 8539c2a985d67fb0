// Synthetic benchmark of QUARCH self-calibration (the paper's Section 5.1
// protocol, issue 4; instances from tests/bench/synthetic_projective_instance.h): 500 points in the unit sphere, cameras 2.75-3.45 units
// away facing it, consecutive rotation in [20, 60] deg, f = 300, pp (128, 128),
// Gaussian pixel noise; the projective reconstruction comes from a projective
// bundle adjustment (trivial loss, no outlier removal) started from the true
// cameras under a random projective transform (magnitude 0.5).
//
// Per trial and method: success (3D RMS < 0.02 after the best similarity
// alignment, both clouds scaled to mean distance 1 from their centroid),
// "same minimum" (the metric cloud within 1e-3 of the one the unconstrained LM
// on (18) reaches when started at the true plane, same alignment; for
// daq_branch_and_prune[_chirality], of the one its refinement on the DAQ
// projection error reaches from the true plane and its linear DIAC), the 3D
// error against the best projective fit of the reconstruction to the truth,
// focal and principal point errors, per-stage times; and "same minimum or
// nearer" (the same minimum, or a 3D error to the truth below the
// reference's: with noise LM from the true plane can end at a worse minimum,
// e.g. at an implausible K, or fail; the JSON's same_minimum_or_nearer_rate).
// The text table is unchanged.
//
// quarch_benchmark --views 4,5,6 --noise 0,1,2 --trials 50
//   --methods quarc_m,quarch_m,quarch_star_m,quarch_multistart --seed 1
//   (also daq_branch_and_prune, daq_branch_and_prune_chirality)
//   [--json PATH] [--samples PATH]   (samples: one row per trial and method,
//   with each stage's name, seconds and message)
//   [--translation_perturbation R] (generator's, default 0.1)
//   [--transform_magnitude M] (random projective transform, default 0.5)
//   [--daq_min_box_width W] (the DAQ search's resolution, default the
//   library's)
//   [--daq_prune_margin M] (the DAQ search discards a box whose normalised
//   feasibility margin is below -M; default the library's)
//   [--daq_max_boxes_without_improvement N] (the DAQ search's stall stop;
//   default the library's)
//   [--daq_retry_focal_max F] (the DAQ search's second search when the first
//   finds no DAQ or one at its bounds; default the library's, 0: none)
//   [--protocol quarch|daq] (daq: the DAQ paper's scenes, UseDaqPaperProtocol;
//   the JSON's daq_success_rate is that paper's criterion, focal lengths and
//   principal point within 20 % and |skew| < 20 px, for every protocol)
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calib/self_calibration.h"
#include "calib/util/timer.h"
#include "tests/bench/bench_util.h"
#include "tests/bench/synthetic_projective_instance.h"

namespace quarch {
namespace {

using bench::AlignedRms;
using bench::Cloud;
using bench::Median;
using bench::Split;

// The best projective fit of homogeneous points X to Euclidean points Y
// (linear DLT, then the fitted points).
Eigen::Matrix3Xd ProjectiveFit(const std::vector<Eigen::Vector4d>& X, const Eigen::Matrix3Xd& Y) {
  const int n = static_cast<int>(X.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * n, 16);
  for (int p = 0; p < n; ++p) {
    const Eigen::RowVector4d x = X[p].normalized().transpose();
    for (int r = 0; r < 3; ++r) {
      A.block<1, 4>(3 * p + r, 4 * r) = x;
      A.block<1, 4>(3 * p + r, 12) = -Y(r, p) * x;
    }
  }
  const Eigen::VectorXd h = A.jacobiSvd(Eigen::ComputeFullV).matrixV().col(15);
  Eigen::Matrix4d H;
  for (int r = 0; r < 4; ++r) H.row(r) = h.segment<4>(4 * r).transpose();
  Eigen::Matrix3Xd out(3, n);
  for (int p = 0; p < n; ++p) out.col(p) = (H * X[p]).hnormalized();
  return out;
}

std::string Num(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream o;
  o.precision(10);
  o << v;
  return o.str();
}

// A JSON string literal (nlohmann's escaping; invalid UTF-8 replaced).
std::string JsonString(const std::string& text) {
  return nlohmann::json(text).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

struct Sample {
  bool ok = false, success = false, same = false, daq_success = false;
  // The same minimum, or a cloud nearer the truth than the reference's (the
  // reference failed, or LM from the true plane ended at a worse minimum:
  // with noise it can, e.g. at an implausible K that the multistart refuses).
  bool same_or_nearer = false;
  double err3d = 0, err3d_vs_fit = 0, df = 0, dpp = 0, seconds = 0;
  // RMS distance to the "same minimum" reference's cloud after the best
  // similarity alignment (NaN when the method or the reference failed).
  double err3d_vs_reference = std::numeric_limits<double>::quiet_NaN();
  std::map<std::string, double> stage_seconds;
};

int Run(int argc, char** argv) {
  std::vector<int> views = {4, 5, 6};
  std::vector<double> noise = {0, 1, 2};
  int trials = 30;
  std::vector<std::string> methods = {"quarc_m", "quarch_m", "quarch_star_m",
                                      "quarch_multistart"};
  uint64_t seed = 1;
  double translation_perturbation = SyntheticSceneOptions().translation_perturbation;
  double transform_magnitude = 0.5;
  std::string json_path, samples_path;
  bool daq_protocol = false;
  double daq_min_box_width = DaqBranchAndPruneOptions().min_box_width;
  double daq_prune_margin = DaqBranchAndPruneOptions().prune_margin;
  int daq_max_boxes_without_improvement = DaqBranchAndPruneOptions().max_boxes_without_improvement;
  double daq_retry_focal_max = SelfCalibrationOptions().daq_retry_focal_max;
  for (int a = 1; a + 1 < argc; a += 2) {
    const std::string k = argv[a], v = argv[a + 1];
    if (k == "--views") {
      views.clear();
      for (const auto& s : Split(v)) views.push_back(std::stoi(s));
    } else if (k == "--noise") {
      noise.clear();
      for (const auto& s : Split(v)) noise.push_back(std::stod(s));
    } else if (k == "--trials") {
      trials = std::stoi(v);
    } else if (k == "--methods") {
      methods = Split(v);
    } else if (k == "--seed") {
      seed = std::stoull(v);
    } else if (k == "--json") {
      json_path = v;
    } else if (k == "--translation_perturbation") {
      translation_perturbation = std::stod(v);
    } else if (k == "--transform_magnitude") {
      transform_magnitude = std::stod(v);
    } else if (k == "--protocol") {
      if (v != "quarch" && v != "daq") {
        std::fprintf(stderr, "--protocol: quarch or daq, not %s\n", v.c_str());
        return 1;
      }
      daq_protocol = v == "daq";
    } else if (k == "--samples") {
      samples_path = v;
    } else if (k == "--daq_min_box_width") {
      daq_min_box_width = std::stod(v);
    } else if (k == "--daq_prune_margin") {
      daq_prune_margin = std::stod(v);
    } else if (k == "--daq_max_boxes_without_improvement") {
      daq_max_boxes_without_improvement = std::stoi(v);
    } else if (k == "--daq_retry_focal_max") {
      daq_retry_focal_max = std::stod(v);
    } else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      return 1;
    }
  }
  // Methods by name; daq_branch_and_prune is the second paper's search with
  // the library's defaults (the rank-3 test alone, its variant A),
  // daq_branch_and_prune_chirality adds the chirality LMIs (variant B).
  std::vector<SelfCalibrationOptions> ms;
  for (const auto& m : methods) {
    SelfCalibrationOptions o;
    const bool chirality = m == "daq_branch_and_prune_chirality";
    if (!SelfCalibrationMethodFromString(chirality ? "daq_branch_and_prune" : m, &o.method)) {
      std::fprintf(stderr, "unknown method %s\n", m.c_str());
      return 1;
    }
    if (chirality) o.daq_branch_and_prune.use_chirality = true;
    o.daq_branch_and_prune.min_box_width = daq_min_box_width;
    o.daq_branch_and_prune.prune_margin = daq_prune_margin;
    o.daq_branch_and_prune.max_boxes_without_improvement = daq_max_boxes_without_improvement;
    o.daq_retry_focal_max = daq_retry_focal_max;
    ms.push_back(o);
  }
  const bool any_daq = std::any_of(ms.begin(), ms.end(), [](const SelfCalibrationOptions& o) {
    return o.method == SelfCalibrationMethod::kDaqBranchAndPrune;
  });
  std::ostringstream json, samples;
  json << "[\n";
  samples << "[\n";
  bool first_row = true, first_sample = true;
  int name_width = 18;
  for (const auto& m : methods) name_width = std::max(name_width, static_cast<int>(m.size()));
  std::printf("%-*s %5s %5s %6s %8s %9s %12s %12s %10s %8s\n", name_width, "method", "views",
              "noise", "trials", "success", "same_min", "med_err3d", "med_vs_fit", "med_time_s",
              "daq_succ");
  for (const int nv : views) {
    for (const double sigma : noise) {
      std::vector<std::vector<Sample>> all(ms.size());
      for (int t = 0; t < trials; ++t) {
        const SyntheticProjectiveInstance inst = MakeSyntheticProjectiveInstance(
            nv, sigma, seed, t, translation_perturbation, transform_magnitude, daq_protocol);
        if (!inst.ok) continue;
        const SyntheticScene& scene = inst.scene;
        const ProjectiveReconstruction& rec = inst.rec;
        const Eigen::Matrix3Xd truth = Cloud(scene.points);
        const Eigen::Matrix3Xd fit = ProjectiveFit(rec.points, truth);
        // The "same minimum" reference: unconstrained LM on (18) from the
        // true plane at infinity of the reconstruction's frame; for the DAQ
        // search, its refinement (LM on the DAQ projection error) from the
        // true plane and the linear DIAC there.
        SelfCalibrationOptions ref_options;
        ref_options.method = SelfCalibrationMethod::kQuarchM;
        ref_options.start_plane = inst.TruePlaneAtInfinity();
        const SelfCalibrationResult ref_modulus = SelfCalibrate(rec, ref_options);
        ref_options.method = SelfCalibrationMethod::kDaqBranchAndPrune;
        const SelfCalibrationResult ref_daq =
            any_daq ? SelfCalibrate(rec, ref_options) : SelfCalibrationResult();
        auto err3d_of = [&](const SelfCalibrationResult& x) {
          return x.success() ? AlignedRms(Cloud(x.metric_points), truth)
                             : std::numeric_limits<double>::infinity();
        };
        const double ref_modulus_err3d = err3d_of(ref_modulus);
        const double ref_daq_err3d = err3d_of(ref_daq);  // inf when not run
        for (size_t m = 0; m < ms.size(); ++m) {
          const SelfCalibrationOptions& o = ms[m];
          const bool daq = o.method == SelfCalibrationMethod::kDaqBranchAndPrune;
          const SelfCalibrationResult& ref = daq ? ref_daq : ref_modulus;
          const double ref_err3d = daq ? ref_daq_err3d : ref_modulus_err3d;
          const SelfCalibrationResult r = SelfCalibrate(rec, o);
          Sample s;
          s.seconds = r.total_seconds;
          for (const auto& st : r.stages) s.stage_seconds[st.name] = st.seconds;
          s.ok = r.success();
          if (s.ok) {
            const Eigen::Matrix3Xd X = Cloud(r.metric_points);
            s.err3d = AlignedRms(X, truth);
            s.err3d_vs_fit = AlignedRms(X, fit);
            s.success = s.err3d < 0.02;
            // The DAQ paper's criterion: focal lengths and principal point
            // within 20 %, |skew| < 20 px.
            const Eigen::Matrix3d& Kt = scene.K;
            s.daq_success = std::abs(r.K(0, 0) / Kt(0, 0) - 1) < 0.2 &&
                            std::abs(r.K(1, 1) / Kt(1, 1) - 1) < 0.2 &&
                            std::abs(r.K(0, 2) / Kt(0, 2) - 1) < 0.2 &&
                            std::abs(r.K(1, 2) / Kt(1, 2) - 1) < 0.2 && std::abs(r.K(0, 1)) < 20;
            if (ref.success()) s.err3d_vs_reference = AlignedRms(X, Cloud(ref.metric_points));
            s.same = ref.success() && s.err3d_vs_reference < 1e-3;
            s.same_or_nearer = s.same || s.err3d < ref_err3d;
            s.df = std::abs(r.K(0, 0) - scene.K(0, 0)) + std::abs(r.K(1, 1) - scene.K(1, 1));
            s.dpp = std::abs(r.K(0, 2) - scene.K(0, 2)) + std::abs(r.K(1, 2) - scene.K(1, 2));
          } else {
            s.err3d = s.err3d_vs_fit = s.df = s.dpp = std::numeric_limits<double>::infinity();
          }
          all[m].push_back(s);
          if (!first_sample) samples << ",\n";
          first_sample = false;
          samples << "{\"method\": \"" << methods[m] << "\", \"views\": " << nv
                  << ", \"noise\": " << sigma << ", \"trial\": " << t
                  << ", \"ok\": " << (s.ok ? "true" : "false")
                  << ", \"same_minimum\": " << (s.same ? "true" : "false")
                  << ", \"same_minimum_or_nearer\": " << (s.same_or_nearer ? "true" : "false")
                  << ", \"reference_err3d\": " << Num(ref_err3d)
                  << ", \"err3d\": " << (s.ok ? s.err3d : -1)
                  << ", \"err3d_vs_fit\": " << (s.ok ? s.err3d_vs_fit : -1)
                  << ", \"err3d_vs_reference\": " << Num(s.err3d_vs_reference)
                  << ", \"final_cost\": " << Num(r.final_cost)
                  << ", \"reference_cost\": " << Num(ref.success() ? ref.final_cost : NAN)
                  << ", \"min_lmi_eigenvalue\": " << Num(r.min_lmi_eigenvalue_final)
                  << ", \"reference_min_lmi_eigenvalue\": "
                  << Num(ref.success() ? ref.min_lmi_eigenvalue_final : NAN)
                  << ", \"diac_null_space_ratio\": " << Num(r.diac_null_space_ratio)
                  << ", \"status\": \"" << SelfCalibrationStatusToString(r.status) << "\""
                  << ", \"time_s\": " << s.seconds << ", \"stages\": [";
          for (size_t k = 0; k < r.stages.size(); ++k) {
            samples << (k > 0 ? ", " : "") << "{\"name\": " << JsonString(r.stages[k].name)
                    << ", \"seconds\": " << Num(r.stages[k].seconds)
                    << ", \"message\": " << JsonString(r.stages[k].message) << "}";
          }
          samples << "]}";
        }
      }
      for (size_t m = 0; m < ms.size(); ++m) {
        const auto& v = all[m];
        const int n = static_cast<int>(v.size());
        int succ = 0, same = 0, same_or_nearer = 0, daq_succ = 0;
        std::vector<double> e3, ef, df, dpp, tm;
        std::map<std::string, std::vector<double>> stages;
        for (const auto& s : v) {
          succ += s.success;
          same += s.same;
          same_or_nearer += s.same_or_nearer;
          daq_succ += s.daq_success;
          e3.push_back(s.err3d);
          ef.push_back(s.err3d_vs_fit);
          df.push_back(s.df);
          dpp.push_back(s.dpp);
          tm.push_back(s.seconds);
          for (const auto& [k, sec] : s.stage_seconds) stages[k].push_back(sec);
        }
        const double sr = n ? double(succ) / n : 0, smr = n ? double(same) / n : 0;
        std::printf("%-*s %5d %5.2f %6d %8.3f %9.3f %12.3g %12.3g %10.4f %8.3f\n", name_width,
                    methods[m].c_str(), nv, sigma, n, sr, smr, Median(e3), Median(ef), Median(tm),
                    n ? double(daq_succ) / n : 0.0);
        if (!first_row) json << ",\n";
        first_row = false;
        json << "{\"method\": \"" << methods[m] << "\", \"views\": " << nv
             << ", \"noise\": " << sigma << ", \"trials\": " << n << ", \"success_rate\": " << sr
             << ", \"same_minimum_rate\": " << smr
             << ", \"same_minimum_or_nearer_rate\": " << (n ? double(same_or_nearer) / n : 0)
             << ", \"daq_success_rate\": " << (n ? double(daq_succ) / n : 0)
             << ", \"median_err3d\": " << Num(Median(e3))
             << ", \"median_err3d_vs_fit\": " << Num(Median(ef))
             << ", \"median_focal_err\": " << Num(Median(df))
             << ", \"median_pp_err\": " << Num(Median(dpp)) << ", \"median_time_s\": " << Num(Median(tm))
             << ", \"median_stage_s\": {";
        bool fs = true;
        for (const auto& [k, sec] : stages) {
          json << (fs ? "" : ", ") << "\"" << k << "\": " << Num(Median(sec));
          fs = false;
        }
        json << "}}";
      }
      std::fflush(stdout);
    }
  }
  json << "\n]\n";
  samples << "\n]\n";
  if (!json_path.empty()) std::ofstream(json_path) << json.str();
  if (!samples_path.empty()) std::ofstream(samples_path) << samples.str();
  return 0;
}

}  // namespace
}  // namespace quarch

int main(int argc, char** argv) { return quarch::Run(argc, argv); }

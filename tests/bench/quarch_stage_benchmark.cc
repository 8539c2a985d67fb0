// The whole QUARCH*M self-calibration stage (SelfCalibrate with method
// quarch_star_m: normalisation and sign correction, QUARCH plane (19),
// constrained LM (22), DIAC and upgrade) on the bundled SDP solver against the
// same stage with SDPA (the reference solver of the SDP issue,
// tests/bench/sdpa_sdp_solver.h) swapped in through
// SelfCalibrationOptions::sdp_solver; everything else is the same code. One
// run, the same seeded instances of the paper's synthetic protocol
// (tests/bench/synthetic_projective_instance.h, as quarch_benchmark), both
// solvers single-threaded, in alternating order per instance.
//
// Prints per view count: per-stage medians (wall seconds) for both, the
// median whole-stage wall and process CPU time, and the median per-instance
// speedups (SDPA time / bundled time), by wall time and by CPU time (SDPA 7
// runs its Schur complement in a worker thread it waits for, so on a loaded
// machine its wall time includes scheduling latency: the CPU ratio is the
// steadier one; both are printed; sdp_spd: wall-time speedup of the stages
// that solve SDPs, quarch_plane + affine), status agreement and the largest relative difference of K
// (||K_sdpa - K_bundled||_F / ||K_bundled||_F, over the instances where both
// succeed); then one final JSON line.
//
//   OPENBLAS_NUM_THREADS=1 build/bin/quarch_stage_benchmark
//       [--views 4,8,16,32,64] [--trials 10] [--noise 1] [--seed 1]
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "calib/self_calibration.h"
#include "tests/bench/bench_util.h"
#include "tests/bench/sdpa_sdp_solver.h"
#include "tests/bench/synthetic_projective_instance.h"

namespace quarch {
namespace {

using bench::Median;
using bench::Split;

const char* kStages[] = {"sign_correction", "quarch_plane", "affine", "metric"};

struct Timings {
  std::map<std::string, std::vector<double>> stage;
  std::vector<double> total;
  std::vector<double> cpu;        // process CPU time of the whole stage
  std::vector<double> sdp_count;  // SDPs of the constrained LM
};

// CPU time of the process (all threads), in seconds.
double ProcessCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// SelfCalibrate, also measuring its process CPU time.
SelfCalibrationResult TimedSelfCalibrate(const ProjectiveReconstruction& rec,
                                         const SelfCalibrationOptions& options, Timings* t) {
  const double cpu0 = ProcessCpuSeconds();
  SelfCalibrationResult r = SelfCalibrate(rec, options);
  t->cpu.push_back(ProcessCpuSeconds() - cpu0);
  for (const auto& st : r.stages) t->stage[st.name].push_back(st.seconds);
  t->total.push_back(r.total_seconds);
  t->sdp_count.push_back(r.iterations);
  return r;
}

int Run(int argc, char** argv) {
  std::vector<int> views = {4, 8, 16, 32, 64};
  int trials = 10;
  double sigma = 1.0;
  uint64_t seed = 1;
  for (int a = 1; a + 1 < argc; a += 2) {
    const std::string k = argv[a], v = argv[a + 1];
    if (k == "--views") {
      views.clear();
      for (const auto& s : Split(v)) views.push_back(std::stoi(s));
    } else if (k == "--trials") {
      trials = std::max(1, std::stoi(v));
    } else if (k == "--noise") {
      sigma = std::stod(v);
    } else if (k == "--seed") {
      seed = std::stoull(v);
    } else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      return 1;
    }
  }
  std::printf("QUARCH*M whole stage, bundled SDP solver vs SDPA swapped in; noise %.2f px, "
              "%d trials per row\n",
              sigma, trials);
  std::printf("%-7s %5s %4s %9s %9s %9s %9s %9s %9s %6s %8s %8s %8s %8s %8s %10s\n", "solver",
              "views", "n", "sign_s", "plane_s", "affine_s", "metric_s", "total_s", "cpu_s", "SDPs",
              "speedup", "cpu_spd", "sdp_spd", "success", "agree", "max_dK");
  std::ostringstream json;
  json << "{\"noise\": " << sigma << ", \"trials\": " << trials << ", \"rows\": [";
  double overall_max_dk = 0.0;
  for (size_t vi = 0; vi < views.size(); ++vi) {
    const int nv = views[vi];
    Timings ours, ref;
    std::vector<double> speedup, cpu_speedup, sdp_stage_speedup;
    int n = 0, ours_ok = 0, ref_ok = 0, agree = 0;
    double max_dk = 0.0;
    for (int t = 0; t < trials; ++t) {
      const SyntheticProjectiveInstance inst = MakeSyntheticProjectiveInstance(nv, sigma, seed, t);
      if (!inst.ok) continue;
      ++n;
      SelfCalibrationOptions o;
      o.method = SelfCalibrationMethod::kQuarchStarM;
      SelfCalibrationOptions os = o;
      os.sdp_solver = sdp_test::SdpaSdpSolver();
      SelfCalibrationResult a, b;
      if (t % 2 == 0) {
        a = TimedSelfCalibrate(inst.rec, o, &ours);
        b = TimedSelfCalibrate(inst.rec, os, &ref);
      } else {
        b = TimedSelfCalibrate(inst.rec, os, &ref);
        a = TimedSelfCalibrate(inst.rec, o, &ours);
      }
      speedup.push_back(b.total_seconds / std::max(a.total_seconds, 1e-9));
      cpu_speedup.push_back(ref.cpu.back() / std::max(ours.cpu.back(), 1e-9));
      // The stages that solve SDPs (quarch_plane, affine), wall time.
      auto sdp_stages = [](const SelfCalibrationResult& r) {
        double sec = 0.0;
        for (const auto& st : r.stages) {
          if (st.name == "quarch_plane" || st.name == "affine") sec += st.seconds;
        }
        return sec;
      };
      sdp_stage_speedup.push_back(sdp_stages(b) / std::max(sdp_stages(a), 1e-9));
      ours_ok += a.success();
      ref_ok += b.success();
      agree += a.status == b.status;
      if (a.success() && b.success()) {
        max_dk = std::max(max_dk, (b.K - a.K).norm() / a.K.norm());
      }
    }
    overall_max_dk = std::max(overall_max_dk, max_dk);
    auto print = [&](const char* name, const Timings& tm, int ok, bool with_ratio) {
      std::printf("%-7s %5d %4d", name, nv, n);
      for (const char* s : kStages) {
        const auto it = tm.stage.find(s);
        std::printf(" %9.5f", it == tm.stage.end() ? 0.0 : Median(it->second));
      }
      std::printf(" %9.5f %9.5f %6.1f", Median(tm.total), Median(tm.cpu), Median(tm.sdp_count));
      if (with_ratio) {
        std::printf(" %8.1f %8.1f %8.1f %5d/%-3d %4d/%-3d %10.2e\n", Median(speedup),
                    Median(cpu_speedup), Median(sdp_stage_speedup), ok, n, agree, n, max_dk);
      } else {
        std::printf(" %8s %8s %8s %5d/%-3d\n", "", "", "", ok, n);
      }
    };
    print("bundled", ours, ours_ok, false);
    print("sdpa", ref, ref_ok, true);
    std::fflush(stdout);
    auto stage_json = [&](const Timings& tm) {
      std::ostringstream o;
      o << "{";
      bool first = true;
      for (const char* s : kStages) {
        const auto it = tm.stage.find(s);
        if (it == tm.stage.end()) continue;
        o << (first ? "" : ", ") << "\"" << s << "\": " << Median(it->second);
        first = false;
      }
      o << ", \"total\": " << Median(tm.total) << ", \"total_cpu\": " << Median(tm.cpu) << "}";
      return o.str();
    };
    json << (vi ? ", " : "") << "{\"views\": " << nv << ", \"instances\": " << n
         << ", \"median_stage_s_bundled\": " << stage_json(ours)
         << ", \"median_stage_s_sdpa\": " << stage_json(ref)
         << ", \"median_speedup\": " << Median(speedup)
         << ", \"speedup_of_medians\": " << Median(ref.total) / Median(ours.total)
         << ", \"median_cpu_speedup\": " << Median(cpu_speedup)
         << ", \"median_sdp_stages_speedup\": " << Median(sdp_stage_speedup)
         << ", \"median_sdps\": " << Median(ours.sdp_count)
         << ", \"success_bundled\": " << ours_ok << ", \"success_sdpa\": " << ref_ok
         << ", \"status_agree\": " << agree << ", \"max_rel_K_diff\": " << max_dk << "}";
  }
  json << "], \"max_rel_K_diff\": " << overall_max_dk << "}";
  std::printf("%s\n", json.str().c_str());
  return 0;
}

}  // namespace
}  // namespace quarch

int main(int argc, char** argv) { return quarch::Run(argc, argv); }

// The whole QUARCH*M self-calibration stage (SelfCalibrate with method
// quarch_star_m: normalisation and sign correction, QUARCH plane (19),
// constrained LM (22), DIAC and upgrade) on the bundled SDP solver against the
// same stage with a reference SDP solver swapped in through
// SelfCalibrationOptions::sdp_solver; everything else is the same code.
// References (--reference sdpa|dsdp|both, default both): SDPA 7.3
// (tests/bench/sdpa_sdp_solver.h, the reference of the SDP issue) and DSDP
// 5.8 (tests/bench/dsdp_sdp_solver.h, single-threaded). One run, the same
// seeded instances of the paper's synthetic protocol
// (tests/bench/synthetic_projective_instance.h, as quarch_benchmark), all
// solvers single-threaded, in alternating order per instance (bundled first,
// then the references; reversed on odd trials), each instance first
// calibrated once untimed (--warmup 1, the default): the instance's
// generation (a projective bundle adjustment, Ceres) leaves its freed memory
// in the allocator's fast bins, which the next large allocation consolidates
// (glibc's malloc_consolidate: ~90 us measured at 4 views, a fifth of a
// bundled 4-view stage), and leaves the caches cold; without the warm-up run
// whichever solver ran first paid for that, the bundled one on even trials.
// --warmup 0 measures as before (each instance's first run cold).
//
// Prints per view count: per-stage medians (wall seconds) for each solver,
// the median whole-stage wall and process CPU time, and the median
// per-instance speedups (reference time / bundled time), by wall time and by
// CPU time (SDPA 7 runs its Schur complement in a worker thread it waits for,
// so on a loaded machine its wall time includes scheduling latency: the CPU
// ratio is the steadier one; DSDP runs in the calling thread, CPU ~ wall;
// both are printed; sdp_spd: wall-time speedup of the stages that solve SDPs,
// quarch_plane + affine), status agreement with the bundled run and the
// largest relative difference of K (||K_ref - K_bundled||_F / ||K_bundled||_F,
// over the instances where both succeed); then one final JSON line: per row
// the SDPA keys as before (median_stage_s_sdpa, median_speedup,
// speedup_of_medians, median_cpu_speedup, median_sdp_stages_speedup,
// success_sdpa, status_agree, max_rel_K_diff) and the same with a _dsdp
// suffix for DSDP (median_stage_s_dsdp, median_speedup_dsdp, ...,
// success_dsdp); top level max_rel_K_diff (SDPA), max_rel_K_diff_dsdp and
// "references".
//
//   OPENBLAS_NUM_THREADS=1 build/bin/quarch_stage_benchmark
//       [--views 4,8,16,32,64] [--trials 10] [--noise 1] [--seed 1]
//       [--reference sdpa|dsdp|both] [--warmup 1]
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
#ifdef QUARCH_HAVE_DSDP
#include "tests/bench/dsdp_sdp_solver.h"
#endif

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

// A reference solver run in place of the bundled one, and its statistics
// for one view count.
struct Reference {
  std::string name;  // "sdpa", "dsdp"
  SdpSolverFunction solver;
};

struct RefStats {
  Timings t;
  std::vector<double> speedup, cpu_speedup, sdp_stage_speedup;
  int ok = 0, agree = 0;
  double max_dk = 0.0;
};

// The stages that solve SDPs (quarch_plane, affine), wall time.
double SdpStageSeconds(const SelfCalibrationResult& r) {
  double sec = 0.0;
  for (const auto& st : r.stages) {
    if (st.name == "quarch_plane" || st.name == "affine") sec += st.seconds;
  }
  return sec;
}

int Run(int argc, char** argv) {
  std::vector<int> views = {4, 8, 16, 32, 64};
  int trials = 10;
  double sigma = 1.0;
  uint64_t seed = 1;
  bool warmup = true;
#ifdef QUARCH_HAVE_DSDP
  std::string reference = "both";
#else
  std::string reference = "sdpa";
#endif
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
    } else if (k == "--reference") {
      reference = v;
    } else if (k == "--warmup") {
      if (v != "0" && v != "1") {
        std::fprintf(stderr, "--warmup must be 0 or 1 (got %s)\n", v.c_str());
        return 1;
      }
      warmup = v == "1";
    } else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      return 1;
    }
  }
  if (argc % 2 == 0) {
    std::fprintf(stderr, "flag %s without a value\n", argv[argc - 1]);
    return 1;
  }
  if (reference != "sdpa" && reference != "dsdp" && reference != "both") {
    std::fprintf(stderr, "--reference must be sdpa, dsdp or both (got %s)\n", reference.c_str());
    return 1;
  }
  std::vector<Reference> refs;
  if (reference == "sdpa" || reference == "both") refs.push_back({"sdpa", sdp_test::SdpaSdpSolver()});
  if (reference == "dsdp" || reference == "both") {
#ifdef QUARCH_HAVE_DSDP
    refs.push_back({"dsdp", sdp_test::DsdpSdpSolver()});
#else
    std::fprintf(stderr, "built without DSDP (libdsdp-dev not found): use --reference sdpa\n");
    return 1;
#endif
  }
  std::string names;
  for (const Reference& r : refs) names += (names.empty() ? "" : ", ") + r.name;
  std::printf("QUARCH*M whole stage, bundled SDP solver vs %s swapped in; noise %.2f px, "
              "%d trials per row, %s\n",
              names.c_str(), sigma, trials,
              warmup ? "each instance calibrated once untimed first" : "no warm-up run");
  std::printf("%-7s %5s %4s %9s %9s %9s %9s %9s %9s %6s %8s %8s %8s %8s %8s %10s\n", "solver",
              "views", "n", "sign_s", "plane_s", "affine_s", "metric_s", "total_s", "cpu_s", "SDPs",
              "speedup", "cpu_spd", "sdp_spd", "success", "agree", "max_dK");
  std::ostringstream json;
  json << "{\"noise\": " << sigma << ", \"trials\": " << trials
       << ", \"warmup\": " << (warmup ? 1 : 0) << ", \"references\": [";
  for (size_t k = 0; k < refs.size(); ++k) json << (k ? ", " : "") << "\"" << refs[k].name << "\"";
  json << "], \"rows\": [";
  std::vector<double> overall_max_dk(refs.size(), 0.0);
  for (size_t vi = 0; vi < views.size(); ++vi) {
    const int nv = views[vi];
    Timings ours;
    std::vector<RefStats> rs(refs.size());
    int n = 0, ours_ok = 0;
    for (int t = 0; t < trials; ++t) {
      const SyntheticProjectiveInstance inst = MakeSyntheticProjectiveInstance(nv, sigma, seed, t);
      if (!inst.ok) continue;
      ++n;
      SelfCalibrationOptions o;
      o.method = SelfCalibrationMethod::kQuarchStarM;
      if (warmup) (void)SelfCalibrate(inst.rec, o);  // untimed (see the top)
      // Order: bundled, then the references (reversed on odd trials).
      SelfCalibrationResult a;
      std::vector<SelfCalibrationResult> b(refs.size());
      auto run_ref = [&](size_t k) {
        SelfCalibrationOptions os = o;
        os.sdp_solver = refs[k].solver;
        b[k] = TimedSelfCalibrate(inst.rec, os, &rs[k].t);
      };
      if (t % 2 == 0) {
        a = TimedSelfCalibrate(inst.rec, o, &ours);
        for (size_t k = 0; k < refs.size(); ++k) run_ref(k);
      } else {
        for (size_t k = refs.size(); k-- > 0;) run_ref(k);
        a = TimedSelfCalibrate(inst.rec, o, &ours);
      }
      ours_ok += a.success();
      for (size_t k = 0; k < refs.size(); ++k) {
        RefStats& r = rs[k];
        r.speedup.push_back(b[k].total_seconds / std::max(a.total_seconds, 1e-9));
        r.cpu_speedup.push_back(r.t.cpu.back() / std::max(ours.cpu.back(), 1e-9));
        r.sdp_stage_speedup.push_back(SdpStageSeconds(b[k]) /
                                      std::max(SdpStageSeconds(a), 1e-9));
        r.ok += b[k].success();
        r.agree += a.status == b[k].status;
        if (a.success() && b[k].success()) {
          r.max_dk = std::max(r.max_dk, (b[k].K - a.K).norm() / a.K.norm());
        }
      }
    }
    auto print = [&](const char* name, const Timings& tm, int ok, const RefStats* r) {
      std::printf("%-7s %5d %4d", name, nv, n);
      for (const char* s : kStages) {
        const auto it = tm.stage.find(s);
        std::printf(" %9.5f", it == tm.stage.end() ? 0.0 : Median(it->second));
      }
      std::printf(" %9.5f %9.5f %6.1f", Median(tm.total), Median(tm.cpu), Median(tm.sdp_count));
      if (r != nullptr) {
        std::printf(" %8.1f %8.1f %8.1f %5d/%-3d %4d/%-3d %10.2e\n", Median(r->speedup),
                    Median(r->cpu_speedup), Median(r->sdp_stage_speedup), ok, n, r->agree, n,
                    r->max_dk);
      } else {
        std::printf(" %8s %8s %8s %5d/%-3d\n", "", "", "", ok, n);
      }
    };
    print("bundled", ours, ours_ok, nullptr);
    for (size_t k = 0; k < refs.size(); ++k) {
      print(refs[k].name.c_str(), rs[k].t, rs[k].ok, &rs[k]);
      overall_max_dk[k] = std::max(overall_max_dk[k], rs[k].max_dk);
    }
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
      o << (first ? "" : ", ") << "\"total\": " << Median(tm.total)
        << ", \"total_cpu\": " << Median(tm.cpu) << "}";
      return o.str();
    };
    json << (vi ? ", " : "") << "{\"views\": " << nv << ", \"instances\": " << n
         << ", \"median_stage_s_bundled\": " << stage_json(ours);
    for (size_t k = 0; k < refs.size(); ++k) {
      const RefStats& r = rs[k];
      // SDPA keeps the keys of the SDPA-only benchmark; DSDP's get a suffix.
      const std::string sfx = refs[k].name == "sdpa" ? "" : "_" + refs[k].name;
      json << ", \"median_stage_s_" << refs[k].name << "\": " << stage_json(r.t)
           << ", \"median_speedup" << sfx << "\": " << Median(r.speedup)
           << ", \"speedup_of_medians" << sfx << "\": " << Median(r.t.total) / Median(ours.total)
           << ", \"median_cpu_speedup" << sfx << "\": " << Median(r.cpu_speedup)
           << ", \"median_sdp_stages_speedup" << sfx << "\": " << Median(r.sdp_stage_speedup);
    }
    json << ", \"median_sdps\": " << Median(ours.sdp_count) << ", \"success_bundled\": " << ours_ok;
    for (size_t k = 0; k < refs.size(); ++k) {
      const RefStats& r = rs[k];
      const std::string sfx = refs[k].name == "sdpa" ? "" : "_" + refs[k].name;
      json << ", \"success_" << refs[k].name << "\": " << r.ok << ", \"status_agree" << sfx
           << "\": " << r.agree << ", \"max_rel_K_diff" << sfx << "\": " << r.max_dk;
    }
    json << "}";
  }
  json << "]";
  for (size_t k = 0; k < refs.size(); ++k) {
    const std::string sfx = refs[k].name == "sdpa" ? "" : "_" + refs[k].name;
    json << ", \"max_rel_K_diff" << sfx << "\": " << overall_max_dk[k];
  }
  json << "}";
  std::printf("%s\n", json.str().c_str());
  return 0;
}

}  // namespace
}  // namespace quarch

int main(int argc, char** argv) { return quarch::Run(argc, argv); }

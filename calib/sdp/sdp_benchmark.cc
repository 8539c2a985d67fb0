// Benchmark of the bundled SDP solver against SDPA on the papers' problem
// shapes: QUARCH (19) and the LM step (22) at 4, 8, 16, 32, 64 views, and the
// DAQ pruning margin problem (11)+(13) at 8 views. The same seeded instances
// are solved by both in one run, SDPA single-threaded (setNumThreads(1); run
// with OPENBLAS_NUM_THREADS=1 so that its BLAS is single-threaded too).
//
// What is timed (no I/O on either side; SDPA's warnings to std::cout are
// discarded, see ReferenceOptions::quiet):
//  - ours: SolveSdp(model), i.e. from the SdpModel to the answer, including
//    our model conversion (log-det reformulation, cone form, equilibration);
//  - SDPA: its own work only (initializeUpperTriangle, initializeSolve,
//    solve), from the already linearised model; the data entry (SDPA object,
//    block structure, inputElement calls) is timed apart (sdpa_in) and not
//    counted.
// Both as wall-clock time (ours_ms, sdpa_ms) and as CPU time of the process
// (ours_cpu, sdpa_cpu; all threads). The headline speedup is by CPU time,
// sdpa_cpu / ours_cpu: SDPA 7 hands its Schur complement to pthreads even with
// one thread and waits for them (hundreds of context switches per solve), so
// its wall-clock time on a shared, loaded machine is mostly scheduling
// latency and swings 2-4x between runs; CPU time counts its work (including
// the threads' creation) and not the wait. sp_wall is the wall-clock ratio.
// Tolerances: ours the defaults (relative gap and feasibility 1e-8); SDPA
// epsilonStar = epsilonDash = --sdpa_epsilon (default 1e-7, SDPA's own
// default; 1e-8 matches our tolerance but SDPA then often ends "pdFEAS"
// instead of "pdOPT" on the LM step). Prints a table and one final JSON line.
//
//   build/bin/sdp_benchmark [--instances N] [--class quarch19,lm22,daq]
//                           [--sdpa_epsilon E] [--ours_only] [--repeat R]
// (default N = 40 per row, R = 3.) Each solver solves each instance R times
// in a row and its time for the instance is the median of those R (both
// sides alike: a single cold solve right after the other solver ran measures
// mostly cache misses, ~2x on our side for the 4-view problems). The table
// shows medians over the instances. --ours_only skips SDPA (profiling).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "calib/sdp/sdp.h"
#include "calib/util/timer.h"
#include "tests/sdp/sdp_instances.h"
#include "tests/sdp/sdpa_reference.h"

namespace quarch {
namespace {

using sdp_test::Rng;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Row {
  std::string cls;
  int views = 0;
  // Wall-clock and process CPU times (ms), speedups by CPU time (headline)
  // and by wall-clock time.
  std::vector<double> ours_iters;
  std::vector<double> ours_ms, ours_cpu_ms, ref_ms, ref_cpu_ms, ref_in_ms, speedup, speedup_wall;
  int agree = 0, confident = 0, ours_ok = 0;
  double max_rel_diff = 0.0;
};

int Main(int argc, char** argv) {
  int instances = 40;
  int repeat = 3;
  bool ours_only = false;
  std::string classes = "quarch19,lm22,daq";
  sdp_test::ReferenceOptions ref_options;
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (std::strcmp(argv[i], "--instances") == 0 && has_value) {
      instances = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--repeat") == 0 && has_value) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--class") == 0 && has_value) {
      classes = argv[++i];
    } else if (std::strcmp(argv[i], "--sdpa_epsilon") == 0 && has_value) {
      ref_options.epsilon = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--ours_only") == 0) {
      ours_only = true;
    } else {
      std::fprintf(stderr, "unknown or incomplete option %s\n", argv[i]);
      return 1;
    }
  }
  auto wanted = [&](const std::string& cls) {
    return ("," + classes + ",").find("," + cls + ",") != std::string::npos;
  };
  std::vector<Row> rows;
  std::map<std::string, std::vector<double>> pooled, pooled_wall;
  double max_rel_diff = 0.0;
  auto run = [&](const std::string& cls, int views, auto make, auto to_obj, auto scale_of) {
    if (!wanted(cls)) return;
    Row row;
    row.cls = cls;
    row.views = views;
    Rng rng(1000 + views + 7 * cls.size());
    for (int t = 0; t < instances; ++t) {
      const SdpModel model = make(rng, views, t);
      const SdpModel lin = LinearizeLogDet(model);
      // Each solver solves the instance `repeat` times in a row; its time is
      // the median of those solves (both sides alike).
      SdpResult ours;
      std::vector<double> wall_r, cpu_r;
      for (int r = 0; r < repeat; ++r) {
        const double cpu0 = sdp_test::ProcessCpuMs();
        Timer timer;
        ours = SolveSdp(model);
        wall_r.push_back(1e3 * timer.ElapsedSeconds());
        cpu_r.push_back(sdp_test::ProcessCpuMs() - cpu0);
      }
      const double t_ours = Median(wall_r), cpu_ours = Median(cpu_r);
      row.ours_ms.push_back(t_ours);
      row.ours_cpu_ms.push_back(cpu_ours);
      row.ours_iters.push_back(ours.iterations);
      if (ours.usable()) ++row.ours_ok;
      if (ours_only) continue;
      sdp_test::ReferenceResult ref;
      std::vector<double> ref_in_r, ref_wall_r, ref_cpu_r;
      for (int r = 0; r < repeat; ++r) {
        ref = sdp_test::SolveWithSdpa(lin, ref_options);
        ref_in_r.push_back(ref.input_ms);
        ref_wall_r.push_back(ref.solve_ms);
        ref_cpu_r.push_back(ref.solve_cpu_ms);
      }
      const double ref_wall = Median(ref_wall_r), ref_cpu = Median(ref_cpu_r);
      row.ref_in_ms.push_back(Median(ref_in_r));
      row.ref_ms.push_back(ref_wall);
      row.ref_cpu_ms.push_back(ref_cpu);
      row.speedup.push_back(ref_cpu / std::max(cpu_ours, 1e-6));
      row.speedup_wall.push_back(ref_wall / std::max(t_ours, 1e-6));
      pooled[cls].push_back(row.speedup.back());
      pooled_wall[cls].push_back(row.speedup_wall.back());
      if (ref.confident) {
        ++row.confident;
        const SdpStatus os = ours.usable() ? SdpStatus::kSolved : ours.status;
        if (os == ref.status) ++row.agree;
        if (os == SdpStatus::kSolved && ref.status == SdpStatus::kSolved) {
          const double a = ours.objective, b = to_obj(ref.objective);
          const double d = std::abs(a - b) / std::max({std::abs(a), std::abs(b), scale_of(model)});
          row.max_rel_diff = std::max(row.max_rel_diff, d);
        }
      }
    }
    max_rel_diff = std::max(max_rel_diff, row.max_rel_diff);
    double mean_iters = 0.0;
    for (double v : row.ours_iters) mean_iters += v / row.ours_iters.size();
    std::printf("%-9s %5d %4d %5.1f %8.3f %8.3f %8.3f %8.3f %7.3f %8.1f %8.1f %6d/%-4d %6d/%-4d %10.2e\n",
                cls.c_str(), views, instances, mean_iters, Median(row.ours_ms), Median(row.ours_cpu_ms),
                Median(row.ref_ms), Median(row.ref_cpu_ms), Median(row.ref_in_ms),
                Median(row.speedup), Median(row.speedup_wall), row.ours_ok, instances, row.agree,
                row.confident, row.max_rel_diff);
    std::fflush(stdout);
    rows.push_back(row);
  };
  std::printf("%-9s %5s %4s %5s %8s %8s %8s %8s %7s %8s %8s %11s %11s %10s\n", "class", "views", "n",
              "iters", "ours_ms", "ours_cpu", "sdpa_ms", "sdpa_cpu", "sdpa_in", "speedup", "sp_wall",
              "ours_solved", "status_agr", "max_relobj");
  auto log2det = [](double v) { return 2.0 * std::log(-v); };
  auto ident = [](double v) { return v; };
  auto floor_scale = [](const SdpModel&) { return 1e-3; };
  auto ftf_scale = [](const SdpModel& m) { return -m.lmi(0)(3, 3).constant(); };
  for (int views : {4, 8, 16, 32, 64}) {
    run("quarch19", views,
        [](Rng& rng, int v, int) { return sdp_test::QuarchModel(sdp_test::RandomQuarchData(rng, v)); },
        log2det, floor_scale);
  }
  for (int views : {4, 8, 16, 32, 64}) {
    run("lm22", views,
        [](Rng& rng, int v, int) {
          const sdp_test::QuarchData d = sdp_test::RandomQuarchData(rng, v);
          return sdp_test::LmStepModel(rng, d, sdp_test::QuarchPlane(d));
        },
        ident, ftf_scale);
  }
  run("daq", 8,
      [](Rng& rng, int v, int t) { return MarginModel(sdp_test::DaqModel(rng, v, t % 2 == 0)); },
      ident, floor_scale);

  std::printf("{\"median_speedup_vs_reference\": {");
  bool first = true;
  for (const auto& kv : pooled) {
    std::printf("%s\"%s\": %.2f", first ? "" : ", ", kv.first.c_str(), Median(kv.second));
    first = false;
  }
  std::printf("}, \"median_speedup_wall_vs_reference\": {");
  first = true;
  for (const auto& kv : pooled_wall) {
    std::printf("%s\"%s\": %.2f", first ? "" : ", ", kv.first.c_str(), Median(kv.second));
    first = false;
  }
  std::printf("}, \"median_speedup_by_views\": {");
  first = true;
  for (const Row& r : rows) {
    std::printf("%s\"%s_%d\": %.2f", first ? "" : ", ", r.cls.c_str(), r.views, Median(r.speedup));
    first = false;
  }
  std::printf("}, \"median_ms_ours\": {");
  first = true;
  for (const Row& r : rows) {
    std::printf("%s\"%s_%d\": %.4f", first ? "" : ", ", r.cls.c_str(), r.views, Median(r.ours_ms));
    first = false;
  }
  std::printf("}, \"max_rel_objective_diff\": %.3e, \"reference\": \"SDPA 7.3 (epsilon %g, 1 thread, "
              "solve only)\"}\n", max_rel_diff, ref_options.epsilon);
  return 0;
}

}  // namespace
}  // namespace quarch

int main(int argc, char** argv) { return quarch::Main(argc, argv); }

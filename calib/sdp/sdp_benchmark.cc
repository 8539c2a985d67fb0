// Benchmark of the bundled SDP solver against reference solvers on the
// papers' problem shapes: QUARCH (19) and the LM step (22) at 4, 8, 16, 32, 64
// views, and the DAQ pruning margin problem (11)+(13) at 8 views. The same
// seeded instances are solved by every solver in one run. References
// (--reference sdpa|dsdp|both, default both):
//  - SDPA 7.3 (tests/sdp/sdpa_reference.h), single-threaded
//    (setNumThreads(1)), epsilonStar = epsilonDash = --sdpa_epsilon;
//  - DSDP 5.8 (tests/sdp/dsdp_reference.h), which runs in the calling thread
//    (no worker threads), relative gap tolerance --dsdp_epsilon (comparable
//    to SDPA's epsilonStar, see dsdp_reference.h).
// Run with OPENBLAS_NUM_THREADS=1 so that their BLAS is single-threaded too.
//
// What is timed (no I/O on any side; SDPA's warnings to std::cout are
// discarded, see ReferenceOptions::quiet; DSDP prints nothing):
//  - ours: SolveSdp(model), i.e. from the SdpModel to the answer, including
//    our model conversion (log-det reformulation, cone form, equilibration);
//  - SDPA: its own work only (initializeUpperTriangle, initializeSolve,
//    solve), from the already linearised model; the data entry (SDPA object,
//    block structure, inputElement calls) is timed apart (sdpa_in) and not
//    counted;
//  - DSDP: its own work only (DSDPSetup: its data analysis, scaling and
//    Schur structure; DSDPSolve; DSDPComputeX: the X of its (P), from which
//    it decides the solution type), from the already linearised model; the
//    data entry (DSDPCreate, cones, objective, parameters, the packed data
//    arrays) is timed apart (dsdp_in) and not counted; DSDPDestroy is not
//    timed.
// All as wall-clock time (ours_ms, sdpa_ms, dsdp_ms) and as CPU time of the
// process (ours_cpu, sdpa_cpu, dsdp_cpu; all threads). The headline speedup
// is by CPU time (ref_cpu / ours_cpu): SDPA 7 hands its Schur complement to
// pthreads even with one thread and waits for them (hundreds of context
// switches per solve), so its wall-clock time on a shared, loaded machine is
// mostly scheduling latency and swings 2-4x between runs; CPU time counts its
// work (including the threads' creation) and not the wait. DSDP is single-
// threaded, so for it CPU ~ wall and both ratios are steady. sp_wall is the
// wall-clock ratio. Tolerances: ours the defaults (relative gap and
// feasibility 1e-8); SDPA epsilonStar = epsilonDash = --sdpa_epsilon (default
// 1e-7, SDPA's own default; 1e-8 matches our tolerance but SDPA then often
// ends "pdFEAS" instead of "pdOPT" on the LM step); DSDP --dsdp_epsilon
// (default 1e-7, DSDP's own default below 100 variables) and its own
// iteration limit (500). Prints a table
// (per reference: time, cpu, data entry, speedup by CPU and by wall, status
// agreement where the reference is confident, max relative objective
// difference) and one final JSON line: the SDPA keys as before
// (median_speedup_vs_reference, median_speedup_wall_vs_reference,
// median_speedup_by_views, max_rel_objective_diff, reference; present when
// SDPA is run), median_ms_ours, the DSDP keys (median_speedup_vs_dsdp,
// median_speedup_wall_vs_dsdp, median_speedup_by_views_dsdp,
// max_rel_objective_diff_dsdp; when DSDP is run) and "references" (the list
// of references run).
//
//   build/bin/sdp_benchmark [--instances N] [--class quarch19,lm22,daq]
//                           [--reference sdpa|dsdp|both] [--sdpa_epsilon E]
//                           [--dsdp_epsilon E] [--ours_only] [--repeat R]
//                           [--scaling_passes P] [--views 4,8,16,32,64]
//                           [--export_json PATH]
// (default N = 40 per row, R = 3.) Each solver solves each instance R times
// in a row and its time for the instance is the median of those R (every
// solver alike: a single cold solve right after another solver ran measures
// mostly cache misses, ~2x on our side for the 4-view problems). The table
// shows medians over the instances. --ours_only skips the references
// (profiling). --export_json PATH also writes every instance (its linear
// model: LinearizeLogDet's for QUARCH (19)) with our status, iterations,
// objective and CPU time, for solvers that are not linked in:
// scripts/sdp_clarabel_check.py solves them with Clarabel. Format: {"format":
// "quarch.sdp_instances", "version": 1, "instances": [{"class", "views",
// "instance", "num_vars", "c", "c0" (minimise c'x + c0), "lmis": [{"size",
// "upper": one row [constant, coefficients...] per entry (i, j), i <= j,
// column by column}], "inequalities" (rows a'x + b >= 0 as [b, a...]),
// "equalities" (= 0, same rows), "objective_map" ("identity", or "log2det":
// our objective is 2 log(-v) of the linear model's v), "objective_scale"
// (the floor of the relative objective difference), "ours": {"status",
// "iterations", "objective", "cpu_ms"}}]}.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "calib/sdp/sdp.h"
#include "calib/util/timer.h"
#include "tests/sdp/sdp_instances.h"
#include "tests/sdp/sdpa_reference.h"
#ifdef QUARCH_HAVE_DSDP
#include "tests/sdp/dsdp_reference.h"
#endif

namespace quarch {
namespace {

using sdp_test::Rng;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// A reference solver: its name in the table / JSON and how it is called.
struct Reference {
  std::string name;         // "sdpa", "dsdp"
  std::string description;  // for the JSON line
  std::function<sdp_test::ReferenceResult(const SdpModel&)> solve;
};

// One row of the table, for one reference.
struct RefRow {
  // Wall-clock and process CPU times (ms) of the solve span, the data entry
  // (wall), speedups by CPU time (headline) and by wall-clock time.
  std::vector<double> ms, cpu_ms, in_ms, speedup, speedup_wall;
  int agree = 0, confident = 0;
  double max_rel_diff = 0.0;
};

struct Row {
  std::string cls;
  int views = 0;
  std::vector<double> ours_iters, ours_ms, ours_cpu_ms;
  int ours_ok = 0;
  std::vector<RefRow> refs;  // parallel to the references run
};

// A double for JSON: round-trip precision, null if not finite (JSON has no
// inf or nan).
void WriteNumber(std::FILE* f, double v) {
  if (std::isfinite(v)) {
    std::fprintf(f, "%.17g", v);
  } else {
    std::fprintf(f, "null");
  }
}

// One affine expression as [constant, coefficients of x_0 .. x_{n-1}].
void WriteExpr(std::FILE* f, const AffineExpr& e, int n) {
  std::fprintf(f, "[");
  WriteNumber(f, e.constant());
  for (int v = 0; v < n; ++v) {
    std::fprintf(f, ",");
    WriteNumber(f, e.coeff(v));
  }
  std::fprintf(f, "]");
}

// One instance of --export_json (the format is in the header comment).
void WriteInstanceJson(std::FILE* f, bool first, const std::string& cls, int views, int t,
                       const SdpModel& lin, const char* objective_map, double objective_scale,
                       const SdpResult& ours, double ours_cpu_ms) {
  const int n = lin.num_vars();
  std::fprintf(f, "%s\n{\"class\": \"%s\", \"views\": %d, \"instance\": %d, ",
               first ? "" : ",", cls.c_str(), views, t);
  std::fprintf(f, "\"num_vars\": %d, \"c\": [", n);
  const Eigen::VectorXd c = lin.objective_coeffs();
  for (int v = 0; v < n; ++v) {
    if (v > 0) std::fprintf(f, ",");
    WriteNumber(f, c(v));
  }
  std::fprintf(f, "], \"c0\": ");
  WriteNumber(f, lin.objective_constant());
  std::fprintf(f, ", \"lmis\": [");
  for (int k = 0; k < lin.num_lmis(); ++k) {
    const AffineMatrix& L = lin.lmi(k);
    std::fprintf(f, "%s{\"size\": %d, \"upper\": [", k ? ", " : "", L.rows());
    for (int j = 0, e = 0; j < L.rows(); ++j) {
      for (int i = 0; i <= j; ++i, ++e) {
        if (e > 0) std::fprintf(f, ",");
        WriteExpr(f, L(i, j), n);
      }
    }
    std::fprintf(f, "]}");
  }
  std::fprintf(f, "], \"inequalities\": [");
  for (int l = 0; l < lin.num_inequalities(); ++l) {
    if (l > 0) std::fprintf(f, ",");
    WriteExpr(f, lin.inequality(l), n);
  }
  std::fprintf(f, "], \"equalities\": [");
  for (int j = 0; j < lin.num_equalities(); ++j) {
    if (j > 0) std::fprintf(f, ",");
    WriteExpr(f, lin.equality(j), n);
  }
  std::fprintf(f, "], \"objective_map\": \"%s\", \"objective_scale\": ", objective_map);
  WriteNumber(f, objective_scale);
  std::fprintf(f, ", \"ours\": {\"status\": \"%s\", \"iterations\": %d, \"objective\": ",
               SdpStatusToString(ours.status), ours.iterations);
  WriteNumber(f, ours.objective);
  std::fprintf(f, ", \"cpu_ms\": %.6g}}", ours_cpu_ms);
}

int Main(int argc, char** argv) {
  int instances = 40;
  int repeat = 3;
  bool ours_only = false;
  // Ours with SdpOptions' defaults; --scaling_passes P compares equilibration
  // settings (e.g. 10 vs the default 1) on the same instances.
  SdpOptions ours_options;
  std::string classes = "quarch19,lm22,daq";
  // The view counts of the QUARCH (19) and LM-step (22) rows (profiling one
  // size); the DAQ row is at 8 views.
  std::vector<int> view_list = {4, 8, 16, 32, 64};
#ifdef QUARCH_HAVE_DSDP
  std::string reference = "both";
#else
  std::string reference = "sdpa";
#endif
  sdp_test::ReferenceOptions sdpa_options, dsdp_options;
  std::string export_path;  // --export_json
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (std::strcmp(argv[i], "--instances") == 0 && has_value) {
      instances = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--repeat") == 0 && has_value) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--class") == 0 && has_value) {
      classes = argv[++i];
    } else if (std::strcmp(argv[i], "--reference") == 0 && has_value) {
      reference = argv[++i];
    } else if (std::strcmp(argv[i], "--sdpa_epsilon") == 0 && has_value) {
      sdpa_options.epsilon = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--dsdp_epsilon") == 0 && has_value) {
      dsdp_options.epsilon = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--scaling_passes") == 0 && has_value) {
      ours_options.scaling_passes = std::max(0, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--views") == 0 && has_value) {
      view_list.clear();
      for (const char* p = argv[++i]; *p;) {
        char* end = nullptr;
        const long v = std::strtol(p, &end, 10);
        if (end == p || v < 3) {
          std::fprintf(stderr, "--views takes a comma-separated list of view counts >= 3\n");
          return 1;
        }
        view_list.push_back(static_cast<int>(v));
        p = *end == ',' ? end + 1 : end;
      }
    } else if (std::strcmp(argv[i], "--export_json") == 0 && has_value) {
      export_path = argv[++i];
    } else if (std::strcmp(argv[i], "--ours_only") == 0) {
      ours_only = true;
    } else {
      std::fprintf(stderr, "unknown or incomplete option %s\n", argv[i]);
      return 1;
    }
  }
  if (reference != "sdpa" && reference != "dsdp" && reference != "both") {
    std::fprintf(stderr, "--reference must be sdpa, dsdp or both (got %s)\n", reference.c_str());
    return 1;
  }
  std::vector<Reference> refs;
  if (!ours_only && (reference == "sdpa" || reference == "both")) {
    char desc[128];
    std::snprintf(desc, sizeof(desc), "SDPA 7.3 (epsilon %g, 1 thread, solve only)",
                  sdpa_options.epsilon);
    refs.push_back({"sdpa", desc, [sdpa_options](const SdpModel& m) {
                      return sdp_test::SolveWithSdpa(m, sdpa_options);
                    }});
  }
  if (!ours_only && (reference == "dsdp" || reference == "both")) {
#ifdef QUARCH_HAVE_DSDP
    char desc[160];
    std::snprintf(desc, sizeof(desc),
                  "DSDP 5.8 (gap tolerance %g, single-threaded, setup + solve + X only)",
                  dsdp_options.epsilon);
    refs.push_back({"dsdp", desc, [dsdp_options](const SdpModel& m) {
                      sdp_test::ReferenceOptions o = sdp_test::DsdpDefaultOptions();
                      o.epsilon = dsdp_options.epsilon;
                      return sdp_test::SolveWithDsdp(m, o);
                    }});
#else
    std::fprintf(stderr, "built without DSDP (libdsdp-dev not found): use --reference sdpa\n");
    return 1;
#endif
  }
  std::FILE* export_file = nullptr;
  bool export_first = true;
  if (!export_path.empty()) {
    export_file = std::fopen(export_path.c_str(), "w");
    if (export_file == nullptr) {
      std::fprintf(stderr, "cannot write %s\n", export_path.c_str());
      return 1;
    }
    std::fprintf(export_file,
                 "{\"format\": \"quarch.sdp_instances\", \"version\": 1, \"instances\": [");
  }
  auto wanted = [&](const std::string& cls) {
    return ("," + classes + ",").find("," + cls + ",") != std::string::npos;
  };
  std::vector<Row> rows;
  // Per reference, per class: the per-instance speedups pooled over views.
  std::vector<std::map<std::string, std::vector<double>>> pooled(refs.size()),
      pooled_wall(refs.size());
  std::vector<double> max_rel_diff(refs.size(), 0.0);
  auto run = [&](const std::string& cls, int views, auto make, auto to_obj, auto scale_of) {
    if (!wanted(cls)) return;
    Row row;
    row.cls = cls;
    row.views = views;
    row.refs.resize(refs.size());
    Rng rng(1000 + views + 7 * cls.size());
    for (int t = 0; t < instances; ++t) {
      const SdpModel model = make(rng, views, t);
      const SdpModel lin = LinearizeLogDet(model);
      // Each solver solves the instance `repeat` times in a row; its time is
      // the median of those solves (every solver alike).
      SdpResult ours;
      std::vector<double> wall_r, cpu_r;
      for (int r = 0; r < repeat; ++r) {
        const double cpu0 = sdp_test::ProcessCpuMs();
        Timer timer;
        ours = SolveSdp(model, ours_options);
        wall_r.push_back(1e3 * timer.ElapsedSeconds());
        cpu_r.push_back(sdp_test::ProcessCpuMs() - cpu0);
      }
      const double t_ours = Median(wall_r), cpu_ours = Median(cpu_r);
      row.ours_ms.push_back(t_ours);
      row.ours_cpu_ms.push_back(cpu_ours);
      row.ours_iters.push_back(ours.iterations);
      if (ours.usable()) ++row.ours_ok;
      if (export_file != nullptr) {
        WriteInstanceJson(export_file, export_first, cls, views, t, lin,
                          model.has_log_det() ? "log2det" : "identity", scale_of(model), ours,
                          cpu_ours);
        export_first = false;
      }
      for (size_t k = 0; k < refs.size(); ++k) {
        RefRow& rr = row.refs[k];
        sdp_test::ReferenceResult ref;
        std::vector<double> ref_in_r, ref_wall_r, ref_cpu_r;
        for (int r = 0; r < repeat; ++r) {
          ref = refs[k].solve(lin);
          ref_in_r.push_back(ref.input_ms);
          ref_wall_r.push_back(ref.solve_ms);
          ref_cpu_r.push_back(ref.solve_cpu_ms);
        }
        const double ref_wall = Median(ref_wall_r), ref_cpu = Median(ref_cpu_r);
        rr.in_ms.push_back(Median(ref_in_r));
        rr.ms.push_back(ref_wall);
        rr.cpu_ms.push_back(ref_cpu);
        rr.speedup.push_back(ref_cpu / std::max(cpu_ours, 1e-6));
        rr.speedup_wall.push_back(ref_wall / std::max(t_ours, 1e-6));
        pooled[k][cls].push_back(rr.speedup.back());
        pooled_wall[k][cls].push_back(rr.speedup_wall.back());
        if (ref.confident) {
          ++rr.confident;
          const SdpStatus os = ours.usable() ? SdpStatus::kSolved : ours.status;
          if (os == ref.status) ++rr.agree;
          if (os == SdpStatus::kSolved && ref.status == SdpStatus::kSolved) {
            const double a = ours.objective, b = to_obj(ref.objective);
            const double d =
                std::abs(a - b) / std::max({std::abs(a), std::abs(b), scale_of(model)});
            rr.max_rel_diff = std::max(rr.max_rel_diff, d);
          }
        }
      }
    }
    double mean_iters = 0.0;
    for (double v : row.ours_iters) mean_iters += v / row.ours_iters.size();
    std::printf("%-9s %5d %4d %5.1f %8.3f %8.3f %6d/%-4d", cls.c_str(), views, instances,
                mean_iters, Median(row.ours_ms), Median(row.ours_cpu_ms), row.ours_ok, instances);
    for (size_t k = 0; k < refs.size(); ++k) {
      const RefRow& rr = row.refs[k];
      max_rel_diff[k] = std::max(max_rel_diff[k], rr.max_rel_diff);
      std::printf(" | %8.3f %8.3f %7.3f %8.1f %8.1f %6d/%-4d %10.2e", Median(rr.ms),
                  Median(rr.cpu_ms), Median(rr.in_ms), Median(rr.speedup), Median(rr.speedup_wall),
                  rr.agree, rr.confident, rr.max_rel_diff);
    }
    std::printf("\n");
    std::fflush(stdout);
    rows.push_back(row);
  };
  std::printf("%-9s %5s %4s %5s %8s %8s %11s", "class", "views", "n", "iters", "ours_ms",
              "ours_cpu", "ours_solved");
  for (const Reference& ref : refs) {
    const std::string& n = ref.name;
    std::printf(" | %8s %8s %7s %8s %8s %11s %10s", (n + "_ms").c_str(), (n + "_cpu").c_str(),
                (n + "_in").c_str(), ("sp_" + n).c_str(), ("spw_" + n).c_str(),
                ("agr_" + n).c_str(), ("relobj_" + n).c_str());
  }
  std::printf("\n");
  auto log2det = [](double v) { return 2.0 * std::log(-v); };
  auto ident = [](double v) { return v; };
  auto floor_scale = [](const SdpModel&) { return 1e-3; };
  auto ftf_scale = [](const SdpModel& m) { return -m.lmi(0)(3, 3).constant(); };
  for (int views : view_list) {
    run("quarch19", views,
        [](Rng& rng, int v, int) { return sdp_test::QuarchModel(sdp_test::RandomQuarchData(rng, v)); },
        log2det, floor_scale);
  }
  for (int views : view_list) {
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

  // The final JSON line.
  auto by_class = [](const std::map<std::string, std::vector<double>>& m) {
    std::string out = "{";
    bool first = true;
    char buf[96];
    for (const auto& kv : m) {
      std::snprintf(buf, sizeof(buf), "%s\"%s\": %.2f", first ? "" : ", ", kv.first.c_str(),
                    Median(kv.second));
      out += buf;
      first = false;
    }
    return out + "}";
  };
  auto by_views = [&](size_t k) {
    std::string out = "{";
    char buf[96];
    for (size_t i = 0; i < rows.size(); ++i) {
      std::snprintf(buf, sizeof(buf), "%s\"%s_%d\": %.2f", i ? ", " : "", rows[i].cls.c_str(),
                    rows[i].views, Median(rows[i].refs[k].speedup));
      out += buf;
    }
    return out + "}";
  };
  std::string json = "{";
  for (size_t k = 0; k < refs.size(); ++k) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.3e", max_rel_diff[k]);
    if (refs[k].name == "sdpa") {
      // The keys of the SDPA-only benchmark, unchanged.
      json += "\"median_speedup_vs_reference\": " + by_class(pooled[k]) +
              ", \"median_speedup_wall_vs_reference\": " + by_class(pooled_wall[k]) +
              ", \"median_speedup_by_views\": " + by_views(k) + ", ";
    } else {
      json += "\"median_speedup_vs_" + refs[k].name + "\": " + by_class(pooled[k]) +
              ", \"median_speedup_wall_vs_" + refs[k].name + "\": " + by_class(pooled_wall[k]) +
              ", \"median_speedup_by_views_" + refs[k].name + "\": " + by_views(k) +
              ", \"max_rel_objective_diff_" + refs[k].name + "\": " + buf + ", ";
    }
  }
  json += "\"median_ms_ours\": {";
  for (size_t i = 0; i < rows.size(); ++i) {
    char buf[96];
    std::snprintf(buf, sizeof(buf), "%s\"%s_%d\": %.4f", i ? ", " : "", rows[i].cls.c_str(),
                  rows[i].views, Median(rows[i].ours_ms));
    json += buf;
  }
  json += "}";
  for (size_t k = 0; k < refs.size(); ++k) {
    if (refs[k].name != "sdpa") continue;
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.3e", max_rel_diff[k]);
    json += std::string(", \"max_rel_objective_diff\": ") + buf + ", \"reference\": \"" +
            refs[k].description + "\"";
  }
  json += ", \"references\": [";
  for (size_t k = 0; k < refs.size(); ++k) {
    json += (k ? ", \"" : "\"") + refs[k].description + "\"";
  }
  json += "]}";
  std::printf("%s\n", json.c_str());
  if (export_file != nullptr) {
    std::fprintf(export_file, "\n]}\n");
    if (std::fclose(export_file) != 0) {
      std::fprintf(stderr, "cannot write %s\n", export_path.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace
}  // namespace quarch

int main(int argc, char** argv) { return quarch::Main(argc, argv); }

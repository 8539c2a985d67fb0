// Benchmark of the projective front end on synthetic sequences
// (tests/synthetic/synthetic_scene.h): time and peak memory per stage.
//
//   build/bin/projective_benchmark [--views 50,200,500] [--points_per_view 200]
//       [--visibility 5] [--missing 0.3] [--window 5] [--noise 1] [--outliers 0.05]
//       [--threads 2] [--database_dir DIR]
//
// --database_dir DIR: also write each sequence as a COLMAP database
// DIR/synthetic_<views>.db (tests/synthetic/synthetic_database.h; camera 1
// with COLMAP's default guess, pairs sharing >= 15 points, true F), for
// scripts/bench_projective_vs_mapper.py to time `colmap mapper` and
// `quarch projective_reconstructor` on the same database.
//
// The generator sees every point from every view; to get a sequence's
// locality, point j (of P) is kept only in the views i with
// |i - home(j)| <= visibility, home(j) = floor(j m / P), then the generator's
// missing data and outliers apply. Each view is matched with the next `window`
// views; F is left to the front end (USAC/MAGSAC++), as for pairs without
// geometry. 500 views x 200 points per view = 100k points.
#include <sys/resource.h>

#include <cstdio>
#include <fstream>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "calib/util/timer.h"
#include "projective/normalization.h"
#include "projective/projective_reconstructor.h"
#include "tests/projective/synthetic_input.h"
#include "tests/synthetic/synthetic_database.h"

using namespace quarch;

static double PeakRssMb() {
  struct rusage usage;
  return getrusage(RUSAGE_SELF, &usage) == 0 ? usage.ru_maxrss / 1024.0 : 0.0;
}

int main(int argc, char** argv) {
  std::vector<int> views = {50, 200, 500};
  int points_per_view = 200, visibility = 5;
  double missing = 0.3, noise = 1.0, outliers = 0.05;
  int window = 5, threads = 2;
  bool verbose = false;
  std::string database_dir;
  for (int a = 1; a + 1 < argc; a += 2) {
    const std::string k = argv[a], v = argv[a + 1];
    if (k == "--views") {
      views.clear();
      std::stringstream ss(v);
      std::string item;
      while (std::getline(ss, item, ',')) views.push_back(std::stoi(item));
    } else if (k == "--points_per_view") {
      points_per_view = std::stoi(v);
    } else if (k == "--visibility") {
      visibility = std::stoi(v);
    } else if (k == "--missing") {
      missing = std::stod(v);
    } else if (k == "--window") {
      window = std::stoi(v);
    } else if (k == "--noise") {
      noise = std::stod(v);
    } else if (k == "--outliers") {
      outliers = std::stod(v);
    } else if (k == "--verbose") {
      verbose = std::stoi(v) != 0;
    } else if (k == "--database_dir") {
      database_dir = v;
    } else if (k == "--threads") {
      threads = std::stoi(v);
    } else {
      std::fprintf(stderr, "unknown option %s\n", k.c_str());
      return EXIT_FAILURE;
    }
  }
  std::printf("views points observations | stage seconds rms_before rms_after views points observations peak_rss_mb\n");
  for (int m : views) {
    SyntheticSceneOptions so;
    so.num_views = m;
    so.num_points = points_per_view * m;
    so.pixel_noise = noise;
    so.missing_fraction = missing;
    so.outlier_fraction = outliers;
    so.seed = 1;
    Timer gen;
    SyntheticScene scene = GenerateSyntheticScene(so);
    {
      std::vector<SyntheticObservation> kept;
      for (const auto& o : scene.observations) {
        const int home = static_cast<int>(static_cast<int64_t>(o.point) * m / so.num_points);
        if (std::abs(o.view - home) <= visibility) kept.push_back(o);
      }
      scene.observations = std::move(kept);
    }
    if (!database_dir.empty()) {
      SyntheticDatabaseOptions dbo;
      dbo.camera_from_truth = false;
      dbo.min_num_matches = 15;
      dbo.min_num_inliers = 15;
      dbo.seed = 1;
      const std::string path = database_dir + "/synthetic_" + std::to_string(m) + ".db";
      std::remove(path.c_str());
      WriteSyntheticDatabase(scene, path, dbo);
      std::printf("# wrote %s\n", path.c_str());
    }
    const test::SyntheticInput in = test::MakeSyntheticInput(scene, window, false);
    const int num_points = scene.num_points();
    const size_t num_observations = scene.observations.size();
    std::printf("# %d views, %d points, %zu observations, %zu pairs (generated in %.2f s, peak RSS %.1f MB)\n",
                m, num_points, num_observations, in.input.pairs.size(), gen.ElapsedSeconds(),
                PeakRssMb());
    // The generator draws every (view, point) pair before the visibility
    // filter: free it and reset the peak RSS (Linux: clear_refs 5) so that the
    // stages' peaks are the front end's own (plus the input arrays).
    scene = SyntheticScene();
    {
      std::ofstream clear("/proc/self/clear_refs");
      clear << "5";
    }
    std::printf("# peak RSS after reset, before the front end: %.1f MB\n", PeakRssMb());
    ProjectiveReconstructorOptions options;
    options.bundle_adjustment.num_threads = threads;
    options.bundle_adjustment.verbose = verbose;
    ProjectiveReconstruction rec;
    ProjectiveReconstructorReport report;
    const auto status = ReconstructProjective(in.input, options, &rec, &report);
    for (const auto& st : report.stages) {
      std::printf("%d %d %zu | %-18s %8.3f %9.4f %9.4f %5d %7d %8d %8.1f\n", m, num_points,
                  num_observations, st.name.c_str(), st.seconds, st.rms_before_px,
                  st.rms_after_px, st.num_views, st.num_points, st.num_observations,
                  st.peak_rss_mb);
    }
    std::printf("%d total %.3f s, status %s, %d / %d views registered, %d points, %d observations, final RMS %.4f px, BA %d iterations\n",
                m, report.total_seconds, ToString(status), report.num_views_registered, m,
                report.num_tracks_kept, report.num_observations, ReprojectionRMS(rec),
                report.bundle_adjustment.num_iterations);
    std::fflush(stdout);
  }
  return EXIT_SUCCESS;
}

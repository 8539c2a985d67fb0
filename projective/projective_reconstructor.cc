#include "projective/projective_reconstructor.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <sstream>

#include <sys/resource.h>

#include "calib/util/check.h"
#include "calib/util/timer.h"
#include "projective/initial_pair.h"
#include "projective/normalization.h"

namespace quarch {

bool ProjectiveReconstructorOptions::Check() const {
  return two_view.Check() && min_num_matches >= 8 && initial_pair.Check() &&
         num_initial_pair_candidates >= 1 && min_initial_pair_parallax >= 0 && tracks.Check() && min_num_tracks >= 1 &&
         min_factorization_views >= 3 && max_factorization_views >= min_factorization_views &&
         min_factorization_tracks >= 8 && factorization.Check() && resection.Check() &&
         triangulation.Check() && bundle_adjustment.Check() && resection_retry_growth >= 1 &&
         intermediate_ba_max_iterations >= 0 && intermediate_ba_function_tolerance >= 0;
}

const char* ToString(ProjectiveReconstructorStatus status) {
  switch (status) {
    case ProjectiveReconstructorStatus::kSuccess: return "SUCCESS";
    case ProjectiveReconstructorStatus::kInvalidInput: return "INVALID_INPUT";
    case ProjectiveReconstructorStatus::kTooFewViews: return "TOO_FEW_VIEWS";
    case ProjectiveReconstructorStatus::kTooFewTracks: return "TOO_FEW_TRACKS";
    case ProjectiveReconstructorStatus::kInitializationFailed: return "INITIALIZATION_FAILED";
    case ProjectiveReconstructorStatus::kBundleAdjustmentFailed: return "BUNDLE_ADJUSTMENT_FAILED";
  }
  return "UNKNOWN";
}

std::string ProjectiveReconstructorReport::Summary() const {
  std::ostringstream s;
  s << "status: " << ToString(status) << (message.empty() ? "" : ": ") << message << "\n";
  s << "input: " << num_input_images << " images, " << num_input_pairs << " pairs ("
    << num_pairs_estimated << " F estimated, " << num_pairs_rejected << " rejected, "
    << num_verified_pairs << " kept)\n";
  s << "view graph: " << left_out_images.size() << " images left out of the largest component\n";
  s << tracks.Summary() << "\n";
  if (initial_pair_num_matches > 0) {
    s << "initial pair: " << factorization_images.size() << " views, " << factorization_tracks
      << " tracks; " << initial_pair_num_parallax << " of its " << initial_pair_num_matches
      << " matches off the dominant homography\n";
  } else {
    s << "factorization: " << factorization_images.size() << " views x " << factorization_tracks
      << " tracks; " << factorization.message << "\n";
  }
  s << "registration: " << num_resections << " resections, " << num_failed_resections
    << " failed attempts, " << unregistered_images.size() << " images unregistered\n";
  s << bundle_adjustment.Summary() << "\n";
  s << "result: " << num_views_registered << " views, " << num_tracks_kept << " points, "
    << num_observations << " observations, " << num_negative_depths << " negative depths, "
    << total_seconds << " s\n";
  for (const auto& st : stages) {
    s << "  stage " << st.name << ": " << st.seconds << " s, RMS " << st.rms_before_px << " -> "
      << st.rms_after_px << " px, " << st.num_views << " views, " << st.num_points << " points, "
      << st.num_observations << " observations, peak RSS " << st.peak_rss_mb << " MB\n";
  }
  return s.str();
}

namespace {

// The state of the incremental reconstruction.
struct State {
  const ProjectiveInput* input = nullptr;
  std::vector<Track> tracks;
  // image -> (track, element index) of its track elements.
  std::vector<std::vector<std::pair<int, int>>> image_tracks;
  std::vector<int> image_view;   // image -> view index or -1
  std::vector<int> track_point;  // track -> point index or -1
  std::vector<int> point_track;  // point -> track
  ProjectiveReconstruction rec;
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
  std::vector<int> registration_order;  // images, in the order they were registered

  Eigen::Vector2d Keypoint(int image, int keypoint) const {
    return input->images[image].keypoints.row(keypoint).transpose();
  }
  void AddObservation(int view, int point, int image, int keypoint) {
    ProjectiveObservation o;
    o.view = view;
    o.point = point;
    o.xy = Keypoint(image, keypoint);
    o.point2D_idx = keypoint;
    rec.observations.push_back(o);
  }
  int AddView(int image, const Matrix34d& P) {
    ProjectiveView v;
    v.image_id = input->images[image].image_id;
    v.name = input->images[image].name;
    v.P = P;
    image_view[image] = rec.num_views();
    rec.views.push_back(v);
    registration_order.push_back(image);
    return rec.num_views() - 1;
  }
  int AddPoint(int track, const Eigen::Vector4d& X) {
    track_point[track] = rec.num_points();
    point_track.push_back(track);
    rec.points.push_back(X);
    return rec.num_points() - 1;
  }
  // After FilterObservations re-indexed the points.
  void Reindex(const std::vector<int>& new_index) {
    std::vector<int> new_point_track(rec.num_points(), -1);
    for (size_t j = 0; j < new_index.size(); ++j) {
      const int t = point_track[j];
      track_point[t] = new_index[j];
      if (new_index[j] >= 0) new_point_track[new_index[j]] = t;
    }
    point_track = std::move(new_point_track);
  }
};

ProjectiveReconstructorStage MakeStage(const std::string& name, double seconds, double before,
                                       const ProjectiveReconstruction& rec) {
  ProjectiveReconstructorStage st;
  st.name = name;
  st.seconds = seconds;
  st.rms_before_px = before;
  st.rms_after_px = ReprojectionRMS(rec);
  st.num_views = rec.num_views();
  st.num_points = rec.num_points();
  st.num_observations = static_cast<int>(rec.observations.size());
  struct rusage usage;
  if (getrusage(RUSAGE_SELF, &usage) == 0) st.peak_rss_mb = usage.ru_maxrss / 1024.0;  // KiB on Linux
  return st;
}

// Triangulates the track from its registered elements if it has no point yet
// and >= min_num_observations of them. Returns whether it has a point after.
bool UpdateTrack(State* s, int t, const ProjectiveReconstructorOptions& options) {
  const Track& track = s->tracks[t];
  if (s->track_point[t] >= 0) return true;
  std::vector<Matrix34d> Ps;
  std::vector<Eigen::Vector2d> xs;
  std::vector<int> which;
  for (size_t k = 0; k < track.elements.size(); ++k) {
    const TrackElement& e = track.elements[k];
    const int view = s->image_view[e.image];
    if (view < 0) continue;
    Ps.push_back(s->rec.views[view].P);
    xs.push_back(s->Keypoint(e.image, e.keypoint));
    which.push_back(static_cast<int>(k));
  }
  if (static_cast<int>(Ps.size()) < options.triangulation.min_num_observations) return false;
  const TriangulationResult tr = TriangulateRobust(Ps, xs, options.triangulation, s->T);
  if (!tr.success) return false;
  const int point = s->AddPoint(t, tr.X);
  for (size_t k = 0; k < which.size(); ++k) {
    if (!tr.inlier_mask[k]) continue;
    const TrackElement& e = track.elements[which[k]];
    s->AddObservation(s->image_view[e.image], point, e.image, e.keypoint);
  }
  return true;
}

// Robust BA pass + removal of the observations above the threshold.
void IntermediateBundleAdjustment(State* s, const ProjectiveReconstructorOptions& options) {
  ProjectiveBundleAdjustmentOptions ba = options.bundle_adjustment;
  ba.max_num_iterations = options.intermediate_ba_max_iterations;
  ba.function_tolerance = options.intermediate_ba_function_tolerance;
  int iterations = 0;
  std::string message;
  RunProjectiveBundleAdjustmentPass(ba, false, &s->rec, &iterations, &message);
  if (ba.outlier_threshold_px > 0) {
    std::vector<int> new_index;
    FilterObservations(ba.outlier_threshold_px, 2, &s->rec, nullptr, &new_index);
    s->Reindex(new_index);
  }
}

// Initial pair (initial_pair.h): among the num_initial_pair_candidates pairs
// with most verified matches, the one with most matches off the dominant
// homography; its canonical cameras, its tracks triangulated, signs made
// chirality-consistent.
bool InitializeFromPair(State* s, const std::vector<ProjectiveImagePair>& pairs,
                        const std::vector<char>& in_component,
                        const ProjectiveReconstructorOptions& options,
                        ProjectiveReconstructorReport* report, std::string* why_not) {
  std::vector<int> order;
  for (size_t p = 0; p < pairs.size(); ++p) {
    if (in_component[pairs[p].image1] && in_component[pairs[p].image2] && pairs[p].has_F) {
      order.push_back(static_cast<int>(p));
    }
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return pairs[a].matches.rows() > pairs[b].matches.rows();
  });
  if (static_cast<int>(order.size()) > options.num_initial_pair_candidates) {
    order.resize(options.num_initial_pair_candidates);
  }
  int best = -1;
  InitialPairScore best_score;
  for (int p : order) {
    const ProjectiveImagePair& pair = pairs[p];
    std::vector<Eigen::Vector2d> x1(pair.matches.rows()), x2(pair.matches.rows());
    for (int k = 0; k < pair.matches.rows(); ++k) {
      x1[k] = s->Keypoint(pair.image1, pair.matches(k, 0));
      x2[k] = s->Keypoint(pair.image2, pair.matches(k, 1));
    }
    const InitialPairScore score = ScoreInitialPair(x1, x2, options.initial_pair);
    if (best < 0 || score.num_parallax > best_score.num_parallax) {
      best = p;
      best_score = score;
    }
  }
  if (best < 0 || best_score.num_parallax < options.min_initial_pair_parallax) {
    *why_not = StrCat("no initial pair: the best of ", order.size(), " candidate pairs has ",
                      best < 0 ? 0 : best_score.num_parallax,
                      " matches off its dominant homography (at least ",
                      options.min_initial_pair_parallax,
                      " needed; planar scene or pure rotation?)");
    return false;
  }
  const ProjectiveImagePair& pair = pairs[best];
  Matrix34d P1, P2;
  CanonicalCameras(pair.F, s->T, &P1, &P2);
  // The canonical P2's sign is arbitrary; with the wrong one every point is
  // behind one camera (triangulation drops such observations). Choose it so
  // that most matches have depths of one sign in both views (the product of
  // the depths does not depend on the sign of X).
  {
    int agree = 0;
    for (int k = 0; k < pair.matches.rows(); ++k) {
      const Eigen::Vector2d x1 = s->Keypoint(pair.image1, pair.matches(k, 0));
      const Eigen::Vector2d x2 = s->Keypoint(pair.image2, pair.matches(k, 1));
      const Eigen::Vector4d X = TriangulateDLT({P1, P2}, {x1, x2}, s->T);
      agree += ProjectiveDepth(P1, X) * ProjectiveDepth(P2, X) > 0 ? 1 : -1;
    }
    if (agree < 0) P2 = -P2;
  }
  s->AddView(pair.image1, P1);
  s->AddView(pair.image2, P2);
  report->factorization_images = {pair.image1, pair.image2};
  report->initial_pair_num_matches = best_score.num_matches;
  report->initial_pair_num_parallax = best_score.num_parallax;
  for (const auto& te : s->image_tracks[pair.image1]) UpdateTrack(s, te.first, options);
  report->factorization_tracks = s->rec.num_points();
  MakeChiralityConsistent(&s->rec);
  if (s->rec.num_points() < options.min_factorization_tracks / 2) {
    *why_not = StrCat("initial pair: only ", s->rec.num_points(), " tracks triangulated");
    return false;
  }
  return true;
}

// Views in the input's image order (not the order of registration), so that
// the output reads like the database and "consecutive views" means
// consecutive image ids.
void SortViewsByImageId(ProjectiveReconstruction* r) {
  std::vector<int> order(r->num_views());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return r->views[a].image_id < r->views[b].image_id;
  });
  std::vector<int> new_index(order.size());
  std::vector<ProjectiveView> views(order.size());
  for (size_t k = 0; k < order.size(); ++k) {
    new_index[order[k]] = static_cast<int>(k);
    views[k] = r->views[order[k]];
  }
  r->views = std::move(views);
  for (auto& o : r->observations) o.view = new_index[o.view];
}

}  // namespace

ProjectiveReconstructorStatus ReconstructProjective(const ProjectiveInput& input,
                                                    const ProjectiveReconstructorOptions& options,
                                                    ProjectiveReconstruction* reconstruction,
                                                    ProjectiveReconstructorReport* report_out) {
  THROW_CHECK(options.Check()) << "invalid ProjectiveReconstructorOptions";
  THROW_CHECK(reconstruction && report_out);
  ProjectiveReconstructorReport report;
  Timer total_timer;
  *reconstruction = ProjectiveReconstruction();
  auto finish = [&](ProjectiveReconstructorStatus status, const std::string& message) {
    report.status = status;
    report.message = message;
    report.total_seconds = total_timer.ElapsedSeconds();
    *report_out = report;
    return status;
  };
  const int num_images = static_cast<int>(input.images.size());
  report.num_input_images = num_images;
  report.num_input_pairs = static_cast<int>(input.pairs.size());
  std::string why;
  if (!input.Check(&why)) return finish(ProjectiveReconstructorStatus::kInvalidInput, why);

  // 1. Two-view geometry.
  Timer timer;
  std::vector<ProjectiveImagePair> pairs;
  for (size_t p = 0; p < input.pairs.size(); ++p) {
    const ProjectiveImagePair& in = input.pairs[p];
    ProjectiveImagePair out;
    out.image1 = in.image1;
    out.image2 = in.image2;
    if (in.has_F) {
      out = in;
    } else {
      ++report.num_pairs_estimated;
      const int n = static_cast<int>(in.matches.rows());
      std::vector<Eigen::Vector2d> x1(n), x2(n);
      for (int k = 0; k < n; ++k) {
        x1[k] = input.images[in.image1].keypoints.row(in.matches(k, 0)).transpose();
        x2[k] = input.images[in.image2].keypoints.row(in.matches(k, 1)).transpose();
      }
      TwoViewGeometryOptions tv = options.two_view;
      tv.random_seed = options.two_view.random_seed + static_cast<int>(p);
      const TwoViewGeometryResult g = EstimateFundamentalMatrix(x1, x2, tv);
      if (!g.success) {
        ++report.num_pairs_rejected;
        continue;
      }
      out.has_F = true;
      out.F = g.F;
      out.matches.resize(g.num_inliers, 2);
      int r = 0;
      for (int k = 0; k < n; ++k) {
        if (g.inlier_mask[k]) out.matches.row(r++) = in.matches.row(k);
      }
    }
    if (out.matches.rows() < options.min_num_matches) {
      ++report.num_pairs_rejected;
      continue;
    }
    pairs.push_back(std::move(out));
  }
  report.num_verified_pairs = static_cast<int>(pairs.size());
  report.stages.push_back(MakeStage("two_view_geometry", timer.ElapsedSeconds(), 0, ProjectiveReconstruction()));

  // 2. View graph: the largest connected component.
  timer.Restart();
  UnionFind graph(num_images);
  for (const auto& pair : pairs) graph.Union(pair.image1, pair.image2);
  int best_root = -1;
  for (int i = 0; i < num_images; ++i) {
    const int root = graph.Find(i);
    if (best_root < 0 || graph.Size(root) > graph.Size(best_root)) best_root = root;
  }
  std::vector<char> in_component(num_images, 0);
  int component_size = 0;
  for (int i = 0; i < num_images; ++i) {
    if (best_root >= 0 && graph.Find(i) == best_root && graph.Size(best_root) > 1) {
      in_component[i] = 1;
      ++component_size;
    } else {
      report.left_out_images.push_back(i);
    }
  }
  report.stages.push_back(MakeStage("view_graph", timer.ElapsedSeconds(), 0, ProjectiveReconstruction()));
  if (component_size < 3) {
    return finish(ProjectiveReconstructorStatus::kTooFewViews,
                  StrCat("the largest connected component of the view graph has ", component_size,
                         " views (at least 3 needed)"));
  }
  std::string left_out_message;
  if (!report.left_out_images.empty()) {
    left_out_message = StrCat("view graph has several components: kept the largest (",
                              component_size, " views), left out ", report.left_out_images.size(),
                              " images:");
    for (int i : report.left_out_images) {
      left_out_message += StrCat(" ", input.images[i].name.empty() ? StrCat("#", i)
                                                                   : input.images[i].name);
    }
  }

  // 3. Tracks (edges all lie in the kept component or in others; keep ours).
  timer.Restart();
  State s;
  s.input = &input;
  s.T = ImageNormalization(input.width, input.height);
  std::vector<ProjectiveImagePair> component_pairs;
  {
    for (auto& pair : pairs) {
      if (in_component[pair.image1]) component_pairs.push_back(std::move(pair));
    }
    pairs.clear();
    std::vector<int> num_keypoints(num_images);
    for (int i = 0; i < num_images; ++i) num_keypoints[i] = static_cast<int>(input.images[i].keypoints.rows());
    s.tracks = BuildTracks(num_keypoints, component_pairs, options.tracks, &report.tracks);
  }
  report.stages.push_back(MakeStage("tracks", timer.ElapsedSeconds(), 0, ProjectiveReconstruction()));
  const int num_tracks = static_cast<int>(s.tracks.size());
  if (num_tracks < options.min_num_tracks) {
    return finish(ProjectiveReconstructorStatus::kTooFewTracks,
                  StrCat(num_tracks, " tracks (at least ", options.min_num_tracks, " needed)"));
  }
  s.image_tracks.resize(num_images);
  for (int t = 0; t < num_tracks; ++t) {
    for (size_t k = 0; k < s.tracks[t].elements.size(); ++k) {
      s.image_tracks[s.tracks[t].elements[k].image].push_back({t, static_cast<int>(k)});
    }
  }
  s.image_view.assign(num_images, -1);
  s.track_point.assign(num_tracks, -1);
  s.rec.width = input.width;
  s.rec.height = input.height;

  // 4. Initialization: the initial pair, or a complete block and factorization.
  timer.Restart();
  if (options.initialization == ProjectiveReconstructorOptions::Initialization::kPair) {
    std::string why_not;
    if (!InitializeFromPair(&s, component_pairs, in_component, options, &report, &why_not)) {
      return finish(ProjectiveReconstructorStatus::kInitializationFailed, why_not);
    }
    const double pair_rms = ReprojectionRMS(s.rec);
    IntermediateBundleAdjustment(&s, options);
    report.stages.push_back(MakeStage("initial_pair", timer.ElapsedSeconds(), pair_rms, s.rec));
  } else {
  std::vector<int> block_images;
  std::vector<int> block_tracks;
  {
    int seed = -1;
    for (int i = 0; i < num_images; ++i) {
      if (in_component[i] && (seed < 0 || s.image_tracks[i].size() > s.image_tracks[seed].size())) seed = i;
    }
    std::vector<int> current;
    for (const auto& te : s.image_tracks[seed]) current.push_back(te.first);
    std::vector<int> images = {seed};
    std::vector<char> in_block(num_images, 0);
    in_block[seed] = 1;
    // Greedy prefixes: images[0..k), tracks seen by all of them.
    std::vector<std::vector<int>> prefix_tracks = {current};
    while (static_cast<int>(images.size()) < options.max_factorization_views) {
      std::map<int, int> count;
      for (int t : current) {
        for (const auto& e : s.tracks[t].elements) {
          if (!in_block[e.image]) ++count[e.image];
        }
      }
      int best = -1, best_count = 0;
      for (const auto& [image, c] : count) {
        if (c > best_count) {
          best = image;
          best_count = c;
        }
      }
      if (best < 0 || best_count < options.min_factorization_tracks) break;
      std::vector<int> next;
      for (int t : current) {
        for (const auto& e : s.tracks[t].elements) {
          if (e.image == best) {
            next.push_back(t);
            break;
          }
        }
      }
      images.push_back(best);
      in_block[best] = 1;
      current = std::move(next);
      prefix_tracks.push_back(current);
    }
    if (static_cast<int>(images.size()) < options.min_factorization_views) {
      return finish(ProjectiveReconstructorStatus::kInitializationFailed,
                    StrCat("no complete block of ", options.min_factorization_views, " views with ",
                           options.min_factorization_tracks, " common tracks"));
    }
    block_images = images;
    block_tracks = prefix_tracks.back();
  }
  std::sort(block_images.begin(), block_images.end());
  report.factorization_images = block_images;
  report.factorization_tracks = static_cast<int>(block_tracks.size());
  {
    const int m = static_cast<int>(block_images.size());
    const int n = static_cast<int>(block_tracks.size());
    std::vector<Eigen::Matrix2Xd> x(m, Eigen::Matrix2Xd(2, n));
    std::vector<std::vector<int>> keypoint(m, std::vector<int>(n, -1));
    for (int j = 0; j < n; ++j) {
      for (const auto& e : s.tracks[block_tracks[j]].elements) {
        const auto it = std::find(block_images.begin(), block_images.end(), e.image);
        if (it == block_images.end()) continue;
        const int i = static_cast<int>(it - block_images.begin());
        x[i].col(j) = s.Keypoint(e.image, e.keypoint);
        keypoint[i][j] = e.keypoint;
      }
    }
    std::vector<Matrix34d> P;
    std::vector<Eigen::Vector4d> X;
    // Outliers that survived the two-view checks may sit in the block. Refactorize
    // without the tracks whose largest error exceeds max(threshold, 3 x the
    // median of the tracks' largest errors), a few rounds.
    std::vector<int> kept(n);
    std::iota(kept.begin(), kept.end(), 0);
    const double threshold = options.bundle_adjustment.outlier_threshold_px > 0
                                 ? options.bundle_adjustment.outlier_threshold_px
                                 : options.triangulation.max_error_px;
    for (int round = 0;; ++round) {
      std::vector<Eigen::Matrix2Xd> xk(m, Eigen::Matrix2Xd(2, kept.size()));
      for (int i = 0; i < m; ++i)
        for (size_t k = 0; k < kept.size(); ++k) xk[i].col(k) = x[i].col(kept[k]);
      if (!FactorizeProjective(xk, options.factorization, &P, &X, &report.factorization)) {
        return finish(ProjectiveReconstructorStatus::kInitializationFailed,
                      "factorization failed: " + report.factorization.message);
      }
      if (round == 3) break;
      std::vector<double> worst(kept.size(), 0);
      for (size_t k = 0; k < kept.size(); ++k)
        for (int i = 0; i < m; ++i)
          worst[k] = std::max(worst[k], ReprojectionError(P[i], X[k], xk[i].col(k)));
      std::vector<double> sorted = worst;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      const double cut = std::max(threshold, 3.0 * sorted[sorted.size() / 2]);
      std::vector<int> next;
      for (size_t k = 0; k < kept.size(); ++k) {
        if (worst[k] <= cut) next.push_back(kept[k]);
      }
      if (next.size() == kept.size() ||
          static_cast<int>(next.size()) < options.min_factorization_tracks / 2) {
        break;
      }
      kept = std::move(next);
    }
    report.factorization_tracks = static_cast<int>(kept.size());
    for (int i = 0; i < m; ++i) s.AddView(block_images[i], P[i]);
    for (size_t k = 0; k < kept.size(); ++k) {
      const int point = s.AddPoint(block_tracks[kept[k]], X[k]);
      for (int i = 0; i < m; ++i) s.AddObservation(i, point, block_images[i], keypoint[i][kept[k]]);
    }
  }
  const double factorization_rms = ReprojectionRMS(s.rec);
  IntermediateBundleAdjustment(&s, options);
  report.stages.push_back(MakeStage("factorization", timer.ElapsedSeconds(), factorization_rms, s.rec));
  if (s.rec.num_points() < options.min_factorization_tracks / 2) {
    return finish(ProjectiveReconstructorStatus::kInitializationFailed,
                  StrCat("only ", s.rec.num_points(), " of the factorization's ",
                         block_tracks.size(), " tracks are inliers after its refinement"));
  }
  }  // factorization

  // 5. Registration: resection and triangulation.
  timer.Restart();
  const double registration_rms_before = ReprojectionRMS(s.rec);
  // Triangulate / extend every track with the block's views.
  for (int t = 0; t < num_tracks; ++t) {
    if (s.track_point[t] < 0) UpdateTrack(&s, t, options);
  }
  std::vector<int> correspondences(num_images, 0);
  auto recount = [&]() {
    std::fill(correspondences.begin(), correspondences.end(), 0);
    for (int i = 0; i < num_images; ++i) {
      if (!in_component[i] || s.image_view[i] >= 0) continue;
      for (const auto& te : s.image_tracks[i]) {
        if (s.track_point[te.first] >= 0) ++correspondences[i];
      }
    }
  };
  recount();
  std::vector<int> failed_at(num_images, 0);  // correspondences at the last failure
  int views_at_last_ba = s.rec.num_views();
  while (true) {
    int best = -1;
    for (int i = 0; i < num_images; ++i) {
      if (!in_component[i] || s.image_view[i] >= 0) continue;
      if (correspondences[i] < options.resection.min_num_inliers) continue;
      if (failed_at[i] > 0 && correspondences[i] < options.resection_retry_growth * failed_at[i] + 1) continue;
      if (best < 0 || correspondences[i] > correspondences[best]) best = i;
    }
    if (best < 0) break;
    std::vector<Eigen::Vector2d> x;
    std::vector<Eigen::Vector4d> X;
    std::vector<std::pair<int, int>> used;  // (track, element)
    for (const auto& te : s.image_tracks[best]) {
      const int point = s.track_point[te.first];
      if (point < 0) continue;
      const TrackElement& e = s.tracks[te.first].elements[te.second];
      x.push_back(s.Keypoint(e.image, e.keypoint));
      X.push_back(s.rec.points[point]);
      used.push_back(te);
    }
    ResectionOptions ro = options.resection;
    ro.random_seed = options.resection.random_seed + static_cast<uint64_t>(best);
    Matrix34d P;
    ResectionSummary rs;
    if (!ResectProjectiveCamera(x, X, ro, &P, &rs)) {
      ++report.num_failed_resections;
      failed_at[best] = correspondences[best];
      continue;
    }
    ++report.num_resections;
    const int view = s.AddView(best, P);
    correspondences[best] = 0;
    // Observations of existing points (the resection inliers) and new points.
    for (size_t k = 0; k < used.size(); ++k) {
      if (rs.inlier_mask[k]) {
        const TrackElement& e = s.tracks[used[k].first].elements[used[k].second];
        s.AddObservation(view, s.track_point[used[k].first], e.image, e.keypoint);
      }
    }
    for (const auto& te : s.image_tracks[best]) {
      if (s.track_point[te.first] >= 0) continue;  // existing point: handled above
      if (UpdateTrack(&s, te.first, options)) {
        for (const auto& e : s.tracks[te.first].elements) {
          if (s.image_view[e.image] < 0 && in_component[e.image]) ++correspondences[e.image];
        }
      }
    }
    if (options.intermediate_ba_growth > 1 &&
        s.rec.num_views() >= options.intermediate_ba_growth * views_at_last_ba) {
      IntermediateBundleAdjustment(&s, options);
      views_at_last_ba = s.rec.num_views();
      recount();
    }
  }
  report.stages.push_back(MakeStage("registration", timer.ElapsedSeconds(), registration_rms_before, s.rec));

  // 6. Final bundle adjustment.
  timer.Restart();
  const double ba_rms_before = ReprojectionRMS(s.rec);
  std::vector<int> final_index;
  const bool ba_ok = ProjectiveBundleAdjust(options.bundle_adjustment, &s.rec,
                                            &report.bundle_adjustment, &final_index);
  s.Reindex(final_index);
  report.stages.push_back(MakeStage("bundle_adjustment", timer.ElapsedSeconds(), ba_rms_before, s.rec));

  for (int i = 0; i < num_images; ++i) {
    if (!in_component[i] || s.image_view[i] >= 0) continue;
    report.unregistered_images.push_back(i);
    for (const auto& [t, k] : s.image_tracks[i]) {
      const int point = s.track_point[t];
      if (point < 0) continue;
      const TrackElement& e = s.tracks[t].elements[k];
      UnregisteredObservation u;
      u.image = i;
      u.point = point;
      u.xy = s.Keypoint(e.image, e.keypoint);
      u.point2D_idx = e.keypoint;
      report.unregistered_observations.push_back(u);
    }
  }
  report.num_views_registered = s.rec.num_views();
  report.num_tracks_kept = s.rec.num_points();
  report.num_observations = static_cast<int>(s.rec.observations.size());
  report.num_negative_depths = CountNegativeDepths(s.rec);
  report.registration_order = s.registration_order;
  SortViewsByImageId(&s.rec);
  *reconstruction = std::move(s.rec);
  if (!ba_ok) {
    return finish(ProjectiveReconstructorStatus::kBundleAdjustmentFailed,
                  report.bundle_adjustment.message);
  }
  std::string message = left_out_message;
  if (!report.unregistered_images.empty()) {
    if (!message.empty()) message += "; ";
    message += StrCat(report.unregistered_images.size(), " views of the component not registered");
  }
  return finish(ProjectiveReconstructorStatus::kSuccess, message);
}

}  // namespace quarch

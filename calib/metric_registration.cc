#include "calib/metric_registration.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "calib/util/check.h"

namespace quarch {
namespace {


double Error(const Eigen::Matrix3d& K, const MetricView& v, const Eigen::Vector3d& X,
             const Eigen::Vector2d& x, double* depth) {
  const Eigen::Vector3d c = v.R * X + v.t;
  *depth = c.z();
  return (K * c).hnormalized().operator-(x).norm();
}

}  // namespace

double ViewKDiscrepancy(const Eigen::Matrix3d& K_in, const Eigen::Matrix3d& Ki,
                        const MetricRegistrationOptions& o) {
  if (!(std::abs(Ki(2, 2)) > 0) || !Ki.allFinite()) {
    return std::numeric_limits<double>::infinity();  // no upgraded camera
  }
  const Eigen::Matrix3d K = K_in / K_in(2, 2);
  const Eigen::Matrix3d k = Ki / Ki(2, 2);
  const double fx = K(0, 0), fy = K(1, 1);
  const double e = std::max(
      {std::abs(k(0, 0) / fx - 1) / o.max_focal_deviation,
       std::abs(k(1, 1) / fy - 1) / o.max_focal_deviation,
       std::abs(k(0, 2) - K(0, 2)) / (o.max_principal_point_deviation * std::abs(fx)),
       std::abs(k(1, 2) - K(1, 2)) / (o.max_principal_point_deviation * std::abs(fy))});
  return std::isnan(e) ? std::numeric_limits<double>::infinity() : e;
}

bool ViewAgreesWithK(const Eigen::Matrix3d& K, const Eigen::Matrix3d& Ki,
                     const MetricRegistrationOptions& o) {
  return ViewKDiscrepancy(K, Ki, o) <= 1.0;
}

int NumViewsAgreeingWithK(const Eigen::Matrix3d& K, const std::vector<Eigen::Matrix3d>& view_K,
                          const MetricRegistrationOptions& options) {
  int n = 0;
  for (const auto& Ki : view_K) n += ViewAgreesWithK(K, Ki, options) ? 1 : 0;
  return n;
}

double ViewAgreementCost(const Eigen::Matrix3d& K, const std::vector<Eigen::Matrix3d>& view_K,
                         const MetricRegistrationOptions& options) {
  double cost = 0.0;
  for (const auto& Ki : view_K) {
    const double e = ViewKDiscrepancy(K, Ki, options);
    cost += e < 1.0 ? e * e : 1.0;
  }
  return cost;
}

MetricRegistrationSummary RegisterInconsistentViews(const Eigen::Matrix3d& K_in,
                                                    const std::vector<Eigen::Matrix3d>& view_K,
                                                    const MetricRegistrationOptions& options,
                                                    int width, int height,
                                                    MetricReconstruction* r,
                                                    Eigen::Matrix3d* K_out) {
  THROW_CHECK(options.Check());
  THROW_CHECK(r && K_out);
  THROW_CHECK_EQ(static_cast<int>(view_K.size()), r->num_views());
  Eigen::Matrix3d K = K_in / K_in(2, 2);
  *K_out = K;
  MetricRegistrationSummary summary;
  const int n = r->num_views();
  std::vector<char> registered(n, 0);
  for (int i = 0; i < n; ++i) registered[i] = ViewAgreesWithK(K, view_K[i], options);
  summary.num_seed_views = static_cast<int>(std::count(registered.begin(), registered.end(), 1));
  if (summary.num_seed_views == n) {
    summary.message = StrCat("every view agrees with K: ", n, " views kept");
    return summary;
  }
  if (summary.num_seed_views < options.min_num_seed_views) {
    summary.message = StrCat("only ", summary.num_seed_views,
                             " views agree with K: nothing re-registered");
    return summary;
  }
  // The seeds' poses come from their own K_i: a bundle adjustment of the
  // seeds alone with the shared camera first (COLMAP's mapper adjusts its
  // initial pair the same way), then their points are the known ones.
  std::vector<char> known(r->num_points(), 0);
  {
    MetricReconstruction seeds = *r;
    seeds.observations.clear();
    for (const auto& o : r->observations) {
      if (registered[o.view]) seeds.observations.push_back(o);
    }
    // Only the camera and the seeds' poses are needed from this adjustment:
    // the longest tracks suffice, the other points are triangulated below.
    if (options.seed_max_num_points > 0) {
      std::vector<int> track(r->num_points(), 0);
      for (const auto& o : seeds.observations) ++track[o.point];
      const auto tracks = std::count_if(track.begin(), track.end(), [](int t) { return t >= 2; });
      if (tracks > options.seed_max_num_points) {
        const std::vector<char> keep = LongestTrackPoints(seeds, options.seed_max_num_points, 0);
        std::vector<ProjectiveObservation> kept;
        for (const auto& o : seeds.observations) {
          if (keep[o.point]) kept.push_back(o);
        }
        seeds.observations = std::move(kept);
      }
    }
    MetricCamera camera;
    MetricBundleAdjustmentSummary ba;
    std::vector<int> new_index;
    if (!MetricBundleAdjust(options.seed_bundle_adjustment, K, width, height, &seeds, &camera, &ba,
                            &new_index)) {
      summary.message = StrCat("the bundle adjustment of the ", summary.num_seed_views,
                               " views that agree with K failed (", ba.message,
                               "): nothing re-registered");
      return summary;
    }
    for (int i = 0; i < n; ++i) {
      if (registered[i]) r->views[i] = seeds.views[i];
    }
    for (int j = 0; j < r->num_points(); ++j) {
      if (new_index[j] >= 0) {
        r->points[j] = seeds.points[new_index[j]];
        known[j] = 1;
      }
    }
    K = camera.K();
    *K_out = K;
    summary.seed_bundle_adjustment = ba.Summary();
  }
  // Observations per point and per view.
  std::vector<std::vector<int>> point_obs(r->num_points()), view_obs(n);
  for (size_t k = 0; k < r->observations.size(); ++k) {
    point_obs[r->observations[k].point].push_back(static_cast<int>(k));
    view_obs[r->observations[k].view].push_back(static_cast<int>(k));
  }
  // Known points a view saw when its resection last failed (-1: not tried): a
  // failed view is tried again once more of its points are known.
  std::vector<int> tried_with(n, -1);
  auto triangulate = [&](int j) {
    std::vector<int> obs;
    for (int k : point_obs[j]) {
      if (registered[r->observations[k].view]) obs.push_back(k);
    }
    Eigen::Vector3d X;
    if (!TriangulateMetricDlt(*r, K, obs, &X)) return false;
    int good = 0;
    for (int k : obs) {
      const auto& o = r->observations[k];
      double depth = 0;
      const double e = Error(K, r->views[o.view], X, o.xy, &depth);
      if (depth > 0 && e <= options.max_reprojection_error_px) ++good;
    }
    if (good < 2) return false;
    r->points[j] = X;
    known[j] = 1;
    ++summary.num_points_triangulated;
    return true;
  };
  for (int j = 0; j < r->num_points(); ++j) {
    if (!known[j]) triangulate(j);
  }

  cv::Mat Kcv;
  cv::eigen2cv(K, Kcv);
  while (true) {
    int best = -1, best_count = 0;
    for (int i = 0; i < n; ++i) {
      if (registered[i]) continue;
      int count = 0;
      for (int k : view_obs[i]) count += known[r->observations[k].point];
      if (count <= tried_with[i]) continue;
      if (count > best_count) {
        best = i;
        best_count = count;
      }
    }
    if (best < 0 || best_count < options.min_num_inliers) break;
    tried_with[best] = best_count;
    // OpenCV's PnP has absolute tolerances: the points are centred and
    // scaled to unit RMS distance first (X = s X' + c, so t = s t' - R c).
    std::vector<Eigen::Vector3d> Xs;
    std::vector<cv::Point2d> image;
    for (int k : view_obs[best]) {
      const auto& o = r->observations[k];
      if (!known[o.point]) continue;
      Xs.push_back(r->points[o.point]);
      image.emplace_back(o.xy.x(), o.xy.y());
    }
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& X : Xs) c += X;
    c /= static_cast<double>(Xs.size());
    double scale = 0;
    for (const auto& X : Xs) scale += (X - c).squaredNorm();
    scale = std::sqrt(scale / Xs.size());
    if (!(scale > 0)) scale = 1;
    std::vector<cv::Point3d> object;
    for (const auto& X : Xs) {
      const Eigen::Vector3d Y = (X - c) / scale;
      object.emplace_back(Y.x(), Y.y(), Y.z());
    }
    cv::theRNG().state = 0x9e3779b97f4a7c15ULL + static_cast<uint64_t>(best);
    cv::Mat rvec, tvec, inliers;
    const bool ok = cv::solvePnPRansac(object, image, Kcv, cv::noArray(), rvec, tvec, false,
                                       options.ransac_iterations,
                                       static_cast<float>(options.max_reprojection_error_px),
                                       0.999, inliers, cv::SOLVEPNP_ITERATIVE);
    if (!ok || inliers.rows < options.min_num_inliers) continue;
    cv::Mat Rcv;
    cv::Rodrigues(rvec, Rcv);
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    cv::cv2eigen(Rcv, R);
    cv::cv2eigen(tvec, t);
    t = scale * t - R * c;
    r->views[best].R = R;
    r->views[best].t = t;
    registered[best] = 1;
    summary.resected_views.push_back(best);
    for (int k : view_obs[best]) {
      const int j = r->observations[k].point;
      if (!known[j]) triangulate(j);
    }
  }
  // The resected views' observations that disagree with their pose (never
  // verified: e.g. the keypoints of an image the projective front end left
  // out) would only slow the bundle adjustment's robust pass down. So would
  // the points that no two registered views triangulate: they keep their
  // upgraded position, which on a reconstruction that drifts along a chain is
  // off by up to thousands of pixels far from the anchor (seen on a 150-view
  // sequence: ~2000 such observations > 1000 px, the robust pass then ran to
  // its iteration limit pulling them in); their observations are dropped,
  // unless a view that could not be resected sees the point (its decomposed
  // pose is left to the bundle adjustment, with all its observations).
  {
    std::vector<char> resected(n, 0);
    for (int v : summary.resected_views) resected[v] = 1;
    std::vector<char> seen_by_unregistered(r->num_points(), 0);
    for (const auto& o : r->observations) {
      if (!registered[o.view]) seen_by_unregistered[o.point] = 1;
    }
    std::vector<ProjectiveObservation> kept;
    kept.reserve(r->observations.size());
    for (const auto& o : r->observations) {
      if (!known[o.point] && !seen_by_unregistered[o.point]) {
        ++summary.num_untriangulated_observations_removed;
        continue;
      }
      if (resected[o.view]) {
        double depth = 0;
        const double e = Error(K, r->views[o.view], r->points[o.point], o.xy, &depth);
        if (!(depth > 0) || !(e <= options.max_reprojection_error_px)) {
          ++summary.num_observations_removed;
          continue;
        }
      }
      kept.push_back(o);
    }
    r->observations = std::move(kept);
  }
  for (int i = 0; i < n; ++i) {
    if (!registered[i] && std::find(summary.failed_views.begin(), summary.failed_views.end(), i) ==
                              summary.failed_views.end()) {
      summary.failed_views.push_back(i);
    }
  }
  std::sort(summary.failed_views.begin(), summary.failed_views.end());
  summary.message = StrCat(summary.num_seed_views, " of ", n, " views agree with K; ",
                           summary.resected_views.size(), " re-registered by PnP, ",
                           summary.failed_views.size(), " kept as decomposed; ",
                           summary.num_points_triangulated, " points triangulated, ",
                           summary.num_observations_removed,
                           " observations of the re-registered views removed (off their pose), ",
                           summary.num_untriangulated_observations_removed,
                           " observations of points no two registered views triangulate removed");
  return summary;
}

}  // namespace quarch

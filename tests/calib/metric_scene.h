// Test helpers: the true metric reconstruction of a synthetic scene (poses,
// points, the measured observations), as calib/metric_bundle_adjustment.h
// takes it, and its observations through a camera with distortion.
#pragma once

#include <Eigen/Core>
#include <random>
#include <vector>

#include "calib/metric_bundle_adjustment.h"
#include "tests/synthetic/projective_observations.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace test {

inline MetricReconstruction TrueMetricReconstruction(const SyntheticScene& scene) {
  MetricReconstruction r;
  for (int i = 0; i < scene.num_views(); ++i) {
    MetricView v;
    v.image_id = i + 1;
    v.R = scene.R[i];
    v.t = scene.t[i];
    r.views.push_back(v);
  }
  r.points = scene.points;
  r.observations = ProjectiveObservations(scene);
  return r;
}

// COLMAP's distortion, written out independently of the library (expanded
// polynomials): (u, v) -> distorted normalised coordinates, then pixels.
inline Eigen::Vector2d HandProject(MetricCameraModel model, const std::vector<double>& p, double u,
                            double v) {
  const double r2 = u * u + v * v;
  switch (model) {
    case MetricCameraModel::kPinhole:
      return {p[0] * u + p[2], p[1] * v + p[3]};
    case MetricCameraModel::kSimpleRadial:
      return {p[0] * (u + p[3] * u * r2) + p[1], p[0] * (v + p[3] * v * r2) + p[2]};
    case MetricCameraModel::kRadial: {
      const double s = 1 + p[3] * r2 + p[4] * r2 * r2;
      return {p[0] * u * s + p[1], p[0] * v * s + p[2]};
    }
    case MetricCameraModel::kOpenCV: {
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      const double s = 1 + k1 * r2 + k2 * r2 * r2;
      const double xd = u * s + 2 * p1 * u * v + p2 * (3 * u * u + v * v);
      const double yd = v * s + 2 * p2 * u * v + p1 * (u * u + 3 * v * v);
      return {p[0] * xd + p[2], p[1] * yd + p[3]};
    }
  }
  return {0, 0};
}

// Replaces the observations by the projections through a camera with
// distortion (HandProject) plus Gaussian noise; outliers of the scene stay.
inline void Reproject(const SyntheticScene& scene, MetricCameraModel model,
               const std::vector<double>& params, double noise, uint64_t seed,
               MetricReconstruction* r) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (size_t k = 0; k < r->observations.size(); ++k) {
    auto& o = r->observations[k];
    if (scene.observations[k].outlier) continue;
    const Eigen::Vector3d x = scene.R[o.view] * scene.points[o.point] + scene.t[o.view];
    o.xy = HandProject(model, params, x(0) / x(2), x(1) / x(2));
    const double nx = normal(rng), ny = normal(rng);
    o.xy += noise * Eigen::Vector2d(nx, ny);
  }
}

}  // namespace test
}  // namespace quarch

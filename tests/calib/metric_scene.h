// Test helper: the true metric reconstruction of a synthetic scene (poses,
// points, the measured observations), as calib/metric_bundle_adjustment.h
// takes it.
#pragma once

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

}  // namespace test
}  // namespace quarch

// A synthetic scene's measurements as a projective reconstruction's
// observations (the same view and point indices), shared by the tests and
// benchmarks that build a ProjectiveReconstruction from a SyntheticScene.
#pragma once

#include <cstdint>
#include <vector>

#include "projective/projective_reconstruction.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {

// One ProjectiveObservation per scene observation: view, point and the
// measured xy (noise and outliers included); point2D_idx = point +
// first_point2D_idx when first_point2D_idx >= 0, else -1 (no keypoint).
inline std::vector<ProjectiveObservation> ProjectiveObservations(const SyntheticScene& scene,
                                                                 int64_t first_point2D_idx = -1) {
  std::vector<ProjectiveObservation> out;
  out.reserve(scene.observations.size());
  for (const SyntheticObservation& so : scene.observations) {
    ProjectiveObservation o;
    o.view = so.view;
    o.point = so.point;
    o.xy = so.xy;
    o.point2D_idx = first_point2D_idx >= 0 ? first_point2D_idx + so.point : -1;
    out.push_back(o);
  }
  return out;
}

}  // namespace quarch

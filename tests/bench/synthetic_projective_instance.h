// One trial of the QUARCH paper's synthetic protocol (Section 5.1; issue 4),
// shared by quarch_benchmark and quarch_stage_benchmark so that both run the
// same seeded instances: the scene of tests/synthetic/synthetic_scene.h (500
// points in the unit sphere, cameras 2.75-3.45 units away facing it,
// consecutive rotation in [20, 60] deg, f = 300, pp (128, 128), Gaussian
// pixel noise), seen through a random projective transform (magnitude 0.5)
// and, with noise, refined by a projective bundle adjustment (trivial loss, no
// outlier removal, one thread) started from those true projective cameras.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <random>

#include "projective/bundle_adjustment.h"
#include "projective/projective_reconstruction.h"
#include "tests/synthetic/projective_observations.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {

struct SyntheticProjectiveInstance {
  SyntheticScene scene;
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();  // projective frame = H * metric
  ProjectiveReconstruction rec;
  // false: the bundle adjustment failed or dropped points (skip the trial).
  bool ok = false;
  // The true plane at infinity in the reconstruction's frame.
  Eigen::Vector4d TruePlaneAtInfinity() const {
    return H.inverse().transpose() * Eigen::Vector4d::UnitW();
  }
};

// The seed of trial t (the formula quarch_benchmark has always used).
inline uint64_t SyntheticTrialSeed(uint64_t seed, int views, double sigma, int trial) {
  return seed * 1000003ULL + views * 10007ULL + static_cast<uint64_t>(sigma * 100) * 101ULL +
         trial;
}

// The DAQ branch-and-prune paper's protocol (Habed et al., CVPR 2014, Sec.
// 5): 120 points in a sphere of radius 100, cameras 280 +- 75 units away
// facing it, consecutive rotations of at most 90 degrees about an axis near
// the centre (sampled in [0, 90]; centres moved by up to 10 units), f = 300,
// principal point (128, 128) in 256 x 256 images. Applied to the QUARCH
// protocol's options (the rest: noise, seed, views).
inline void UseDaqPaperProtocol(SyntheticSceneOptions* so) {
  so->num_points = 120;
  so->sphere_radius = 100.0;
  so->min_distance = 205.0;
  so->max_distance = 355.0;
  so->min_rotation_deg = 0.0;
  so->max_rotation_deg = 90.0;
  so->translation_perturbation = 10.0;
}

inline SyntheticProjectiveInstance MakeSyntheticProjectiveInstance(
    int views, double sigma, uint64_t seed, int trial, double translation_perturbation = 0.1,
    double transform_magnitude = 0.5, bool daq_paper_protocol = false) {
  SyntheticProjectiveInstance inst;
  SyntheticSceneOptions so;
  so.num_views = views;
  so.num_points = 500;
  so.pixel_noise = sigma;
  so.translation_perturbation = translation_perturbation;
  if (daq_paper_protocol) UseDaqPaperProtocol(&so);
  so.seed = SyntheticTrialSeed(seed, views, sigma, trial);
  inst.scene = GenerateSyntheticScene(so);
  const SyntheticScene& scene = inst.scene;
  std::mt19937_64 rng(so.seed + 777);
  inst.H = RandomProjectiveTransform(&rng, transform_magnitude);
  const Eigen::Matrix4d Hinv = inst.H.inverse();
  ProjectiveReconstruction& rec = inst.rec;
  rec.width = scene.width;
  rec.height = scene.height;
  for (int i = 0; i < views; ++i) {
    ProjectiveView v;
    v.P = scene.P(i) * Hinv;
    rec.views.push_back(v);
  }
  for (const auto& X : scene.points) rec.points.push_back(inst.H * X.homogeneous());
  rec.observations = ProjectiveObservations(scene);
  ProjectiveBundleAdjustmentOptions ba;
  ba.loss = ProjectiveBundleAdjustmentOptions::Loss::kTrivial;
  ba.outlier_threshold_px = 0;  // keep every point: indices stay the truth's
  ba.num_threads = 1;
  ba.slow_progress_tolerance = 0;  // to convergence, as the protocol's instances always were
  ProjectiveBundleAdjustmentSummary bs;
  if (sigma > 0 && !ProjectiveBundleAdjust(ba, &rec, &bs)) return inst;
  inst.ok = rec.num_points() == scene.num_points();
  return inst;
}

}  // namespace quarch

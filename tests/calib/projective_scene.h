// Test helper: a synthetic scene seen through a random projective transform,
// with random signs and scales of the cameras and points.
#pragma once

#include <Eigen/Dense>
#include <random>
#include <vector>

#include "projective/projective_reconstruction.h"
#include "tests/synthetic/projective_observations.h"
#include "tests/synthetic/synthetic_scene.h"

namespace quarch {
namespace test {

struct ProjectiveScene {
  SyntheticScene scene;
  Eigen::Matrix4d H;  // projective frame = H * metric frame
  ProjectiveReconstruction reconstruction;
  Eigen::Vector4d plane_at_infinity;  // H^-T e4
  std::vector<int> true_camera_signs;  // sign of P_i relative to K [R | t]
};

inline ProjectiveScene MakeProjectiveScene(const SyntheticSceneOptions& options,
                                           double transform_magnitude = 0.5,
                                           bool random_signs = true) {
  ProjectiveScene out;
  out.scene = GenerateSyntheticScene(options);
  std::mt19937_64 rng(options.seed + 12345);
  out.H = RandomProjectiveTransform(&rng, transform_magnitude);
  const Eigen::Matrix4d Hinv = out.H.inverse();
  std::uniform_real_distribution<double> scale(0.5, 2.0);
  std::uniform_int_distribution<int> coin(0, 1);
  auto& rec = out.reconstruction;
  rec.width = out.scene.width;
  rec.height = out.scene.height;
  for (int i = 0; i < out.scene.num_views(); ++i) {
    const int s = random_signs && coin(rng) ? -1 : 1;
    ProjectiveView view;
    view.P = s * scale(rng) * out.scene.P(i) * Hinv;
    rec.views.push_back(view);
    out.true_camera_signs.push_back(s);
  }
  for (const auto& X : out.scene.points) {
    const int s = random_signs && coin(rng) ? -1 : 1;
    rec.points.push_back(s * scale(rng) * out.H * X.homogeneous());
  }
  rec.observations = ProjectiveObservations(out.scene);
  out.plane_at_infinity = Hinv.transpose() * Eigen::Vector4d::UnitW();
  return out;
}

inline std::vector<Matrix34d> Cameras(const ProjectiveReconstruction& rec) {
  std::vector<Matrix34d> P;
  for (const auto& v : rec.views) P.push_back(v.P);
  return P;
}

}  // namespace test
}  // namespace quarch

// Seeded synthetic scenes following the protocols of both papers:
//  - QUARCH (ICCV 2021), Section 5.1: 500 points in the unit sphere, cameras
//    2.75-3.45 units from its centre facing it, a small random translation,
//    consecutive rotation angle in [20, 60] degrees, f = 300, zero skew,
//    principal point (128, 128), Gaussian pixel noise 0-2 px.
//  - DAQ branch-and-prune, Section 5: 120 points in a sphere of radius 100,
//    cameras 280 +- 75 units away, consecutive rotation at most 90 degrees.
// The generator knows no file format; synthetic_database.h writes a scene as a
// COLMAP database.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <vector>

namespace quarch {

struct SyntheticSceneOptions {
  int num_views = 6;
  int num_points = 500;
  // Points are uniform inside a sphere of this radius centred at the origin.
  double sphere_radius = 1.0;
  // Camera centres are at a distance in [min, max] from the origin, on the
  // optical axis through the origin, before the random translation.
  double min_distance = 2.75;
  double max_distance = 3.45;
  // Each camera centre is then moved by a uniform random vector in a ball of
  // this radius ("perturbed by a small random translation"), in world units.
  double translation_perturbation = 0.1;
  // Rotation angle between consecutive views, degrees, sampled uniformly.
  double min_rotation_deg = 20.0;
  double max_rotation_deg = 60.0;
  // Intrinsics: K = [fx s cx; 0 fx*aspect cy; 0 0 1].
  double focal_length = 300.0;
  double aspect_ratio = 1.0;
  double skew = 0.0;
  double principal_point_x = 128.0;
  double principal_point_y = 128.0;
  int width = 256;
  int height = 256;
  // Zero-mean Gaussian noise added to the pixel coordinates (std. dev., px).
  double pixel_noise = 0.0;
  // Fraction of observations dropped at random (missing data).
  double missing_fraction = 0.0;
  // Fraction of the remaining observations replaced by a uniform random
  // position in the image (outliers).
  double outlier_fraction = 0.0;
  // Camera path: kRandom, the protocol above; kOrbit, a level orbit: centres
  // on a horizontal circle (world z up) of radius (min_distance +
  // max_distance) / 2 around the origin, azimuth over orbit_sweep_deg, each
  // view looking at the origin with no roll from orbit_elevation_deg above
  // the horizon. Every relative rotation is then about z: planar motion,
  // critical for self-calibration with constant intrinsics (Sturm 1997).
  // orbit_wobble_deg > 0 makes the elevation and the roll oscillate by that
  // much (a hand-held orbit). The rotation and translation options above are
  // not used by kOrbit.
  enum class Path { kRandom, kOrbit };
  Path path = Path::kRandom;
  double orbit_sweep_deg = 140.0;
  double orbit_elevation_deg = 25.0;
  double orbit_wobble_deg = 0.0;
  // Drop observations whose true projection falls outside the image.
  bool clip_to_image = true;
  uint64_t seed = 0;

  bool Check() const;
};

struct SyntheticObservation {
  int view = -1;
  int point = -1;
  Eigen::Vector2d xy;       // what the camera measured (noise, outliers)
  Eigen::Vector2d xy_true;  // exact projection
  bool outlier = false;
};

struct SyntheticScene {
  Eigen::Matrix3d K;
  int width = 0;
  int height = 0;
  // World-to-camera rotations and translations: x_cam = R X + t.
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> t;
  std::vector<Eigen::Vector3d> points;
  // Sorted by view, then point.
  std::vector<SyntheticObservation> observations;
  // The rotation angle of each consecutive pair (i, i + 1), degrees.
  std::vector<double> consecutive_rotation_deg;

  int num_views() const { return static_cast<int>(R.size()); }
  int num_points() const { return static_cast<int>(points.size()); }
  // P_i = K [R_i | t_i].
  Eigen::Matrix<double, 3, 4> P(int i) const;
  Eigen::Vector3d Center(int i) const;
  // Relative rotation angle between views i and j, degrees.
  double RelativeRotationDeg(int i, int j) const;
};

SyntheticScene GenerateSyntheticScene(const SyntheticSceneOptions& options);

// A random, well-conditioned projective transform H (4x4, det > 0): the
// identity plus a random perturbation of the given magnitude, so that
// P H^-1, H X is a projective reconstruction of the scene.
Eigen::Matrix4d RandomProjectiveTransform(std::mt19937_64* rng, double magnitude = 0.5);

// Rotation matrix of angle (radians) about a unit axis.
Eigen::Matrix3d AxisAngleRotation(const Eigen::Vector3d& axis, double angle);

}  // namespace quarch

#include "tests/synthetic/synthetic_scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "calib/util/check.h"

namespace quarch {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d RandomUnitVector(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng));
  } while (v.norm() < 1e-8);
  return v.normalized();
}

// Uniform in the ball of the given radius.
Eigen::Vector3d RandomInBall(std::mt19937_64* rng, double radius) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  return RandomUnitVector(rng) * radius * std::cbrt(u(*rng));
}

}  // namespace

bool SyntheticSceneOptions::Check() const {
  return num_views >= 1 && num_points >= 1 && sphere_radius > 0 && min_distance > 0 &&
         max_distance >= min_distance && translation_perturbation >= 0 &&
         min_rotation_deg >= 0 && max_rotation_deg >= min_rotation_deg &&
         max_rotation_deg <= 180 && focal_length > 0 && aspect_ratio > 0 && width > 0 &&
         height > 0 && pixel_noise >= 0 && missing_fraction >= 0 && missing_fraction < 1 &&
         outlier_fraction >= 0 && outlier_fraction < 1 && orbit_sweep_deg >= 0 &&
         std::abs(orbit_elevation_deg) < 90;
}

Eigen::Matrix3d AxisAngleRotation(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

Eigen::Matrix<double, 3, 4> SyntheticScene::P(int i) const {
  Eigen::Matrix<double, 3, 4> Rt;
  Rt.leftCols<3>() = R[i];
  Rt.col(3) = t[i];
  return K * Rt;
}

Eigen::Vector3d SyntheticScene::Center(int i) const { return -R[i].transpose() * t[i]; }

double SyntheticScene::RelativeRotationDeg(int i, int j) const {
  const Eigen::Matrix3d Rij = R[j] * R[i].transpose();
  const double c = std::clamp((Rij.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / kPi;
}

SyntheticScene GenerateSyntheticScene(const SyntheticSceneOptions& options) {
  THROW_CHECK(options.Check()) << "invalid SyntheticSceneOptions";
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);

  SyntheticScene scene;
  scene.width = options.width;
  scene.height = options.height;
  scene.K << options.focal_length, options.skew, options.principal_point_x, 0,
      options.focal_length * options.aspect_ratio, options.principal_point_y, 0, 0, 1;

  scene.points.resize(options.num_points);
  for (auto& X : scene.points) X = RandomInBall(&rng, options.sphere_radius);

  if (options.path == SyntheticSceneOptions::Path::kOrbit) {
    const double radius = 0.5 * (options.min_distance + options.max_distance);
    for (int i = 0; i < options.num_views; ++i) {
      const double a = options.num_views > 1 ? i / double(options.num_views - 1) : 0.0;
      const double az = (a - 0.5) * options.orbit_sweep_deg * kPi / 180.0;
      const double el =
          (options.orbit_elevation_deg + options.orbit_wobble_deg * std::sin(2.3 * kPi * a)) * kPi /
          180.0;
      const double roll = options.orbit_wobble_deg * std::sin(2.0 * kPi * a + 0.5) * kPi / 180.0;
      const Eigen::Vector3d center =
          radius * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                   std::sin(el));
      const Eigen::Vector3d z = -center.normalized();
      const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
      const Eigen::Vector3d y = z.cross(x);
      Eigen::Matrix3d R;
      R.row(0) = std::cos(roll) * x + std::sin(roll) * y;
      R.row(1) = -std::sin(roll) * x + std::cos(roll) * y;
      R.row(2) = z;
      scene.R.push_back(R);
      scene.t.push_back(-R * center);
    }
  } else {
    // Camera orientations: a random first one, then each next one rotated by
    // an angle in [min, max] about a random axis, so that the relative
    // rotation of consecutive views has exactly that angle. Each camera
    // faces the origin: its centre is placed on its optical axis, at a random
    // distance, then perturbed.
    Eigen::Matrix3d R = AxisAngleRotation(RandomUnitVector(&rng), kPi * uniform(rng));
    for (int i = 0; i < options.num_views; ++i) {
      if (i > 0) {
        const double angle_deg =
            options.min_rotation_deg +
            (options.max_rotation_deg - options.min_rotation_deg) * uniform(rng);
        R = AxisAngleRotation(RandomUnitVector(&rng), angle_deg * kPi / 180.0) * R;
      }
      const double distance =
          options.min_distance + (options.max_distance - options.min_distance) * uniform(rng);
      const Eigen::Vector3d axis = R.transpose() * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d center =
          -distance * axis + RandomInBall(&rng, options.translation_perturbation);
      scene.R.push_back(R);
      scene.t.push_back(-R * center);
    }
  }
  for (int i = 0; i + 1 < options.num_views; ++i) {
    scene.consecutive_rotation_deg.push_back(scene.RelativeRotationDeg(i, i + 1));
  }

  for (int i = 0; i < options.num_views; ++i) {
    const Eigen::Matrix<double, 3, 4> P = scene.P(i);
    for (int j = 0; j < options.num_points; ++j) {
      const Eigen::Vector3d x = P * scene.points[j].homogeneous();
      // Draw every random number for every (view, point) pair in the same
      // order, whatever is kept, so that changing one rate does not reshuffle
      // the rest of the scene.
      const double r_missing = uniform(rng);
      const double r_outlier = uniform(rng);
      const Eigen::Vector2d noise(normal(rng), normal(rng));
      const Eigen::Vector2d random_xy(uniform(rng) * options.width,
                                      uniform(rng) * options.height);
      if (x.z() <= 0) continue;  // behind the camera
      SyntheticObservation obs;
      obs.view = i;
      obs.point = j;
      obs.xy_true = x.hnormalized();
      if (options.clip_to_image &&
          (obs.xy_true.x() < 0 || obs.xy_true.y() < 0 || obs.xy_true.x() >= options.width ||
           obs.xy_true.y() >= options.height)) {
        continue;
      }
      if (r_missing < options.missing_fraction) continue;
      if (r_outlier < options.outlier_fraction) {
        obs.outlier = true;
        obs.xy = random_xy;
      } else {
        obs.xy = obs.xy_true + options.pixel_noise * noise;
      }
      scene.observations.push_back(obs);
    }
  }
  return scene;
}

Eigen::Matrix4d RandomProjectiveTransform(std::mt19937_64* rng, double magnitude) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix4d H;
  do {
    H = Eigen::Matrix4d::Identity();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) H(r, c) += magnitude * u(*rng);
  } while (H.determinant() <= 0.1 || H.jacobiSvd().singularValues()(3) < 0.1);
  return H;
}

}  // namespace quarch

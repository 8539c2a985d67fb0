// Small helpers shared by the self-calibration benchmarks (quarch_benchmark,
// quarch_stage_benchmark, quarch_trials_benchmark): comma lists, medians, and
// the 3D error after the best similarity alignment of the paper's Section 5.1.
#pragma once

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace quarch {
namespace bench {

// "a,b,,c" -> {"a", "b", "c"}.
inline std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// NaN for an empty list.
inline double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// Columns: points, centred and scaled to mean distance 1 from the centroid.
inline Eigen::Matrix3Xd NormalizeCloud(const Eigen::Matrix3Xd& X) {
  const Eigen::Vector3d c = X.rowwise().mean();
  Eigen::Matrix3Xd Y = X.colwise() - c;
  const double mean = Y.colwise().norm().mean();
  return Y / mean;
}

inline Eigen::Matrix3Xd Cloud(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Matrix3Xd X(3, points.size());
  for (size_t i = 0; i < points.size(); ++i) X.col(i) = points[i];
  return X;
}

// 3D RMS error of `a` against `b` after both are normalised and `a` is
// aligned to `b` by the best similarity (Umeyama); infinity if either is
// degenerate.
inline double AlignedRms(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b) {
  const Eigen::Matrix3Xd A = NormalizeCloud(a), B = NormalizeCloud(b);
  if (!A.allFinite() || !B.allFinite()) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix4d S = Eigen::umeyama(A, B, true);
  const Eigen::Matrix3Xd AA = (S.topLeftCorner<3, 3>() * A).colwise() + S.topRightCorner<3, 1>();
  return std::sqrt((AA - B).colwise().squaredNorm().mean());
}

inline double AlignedRms(const std::vector<Eigen::Vector3d>& a,
                         const std::vector<Eigen::Vector3d>& b) {
  return AlignedRms(Cloud(a), Cloud(b));
}

}  // namespace bench
}  // namespace quarch

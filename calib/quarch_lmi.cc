#include "calib/quarch_lmi.h"

#include <Eigen/Dense>
#include <algorithm>
#include <limits>

#include "calib/util/check.h"

namespace quarch {

std::vector<OrientedPair> ConsecutivePairsUnder120(int num_views) {
  std::vector<OrientedPair> pairs;
  for (int i = 0; i + 1 < num_views; ++i) pairs.push_back({i, i + 1, false});
  return pairs;
}

std::vector<OrientedPair> PairsUnder120(const std::vector<std::pair<int, int>>& pairs) {
  std::vector<OrientedPair> out;
  for (const auto& [i, j] : pairs) out.push_back({i, j, false});
  return out;
}

Eigen::Matrix2d Lmi2::Evaluate(const Eigen::Vector4d& plane) const {
  Eigen::Matrix2d M;
  M << plane.dot(va), plane.dot(vb), plane.dot(vb), plane.dot(vc);
  return M;
}

double Lmi2::MinEigenvalue(const Eigen::Vector4d& plane) const {
  const Eigen::Matrix2d M = Evaluate(plane);
  const double mean = 0.5 * (M(0, 0) + M(1, 1));
  const double half = 0.5 * (M(0, 0) - M(1, 1));
  return mean - std::sqrt(half * half + M(0, 1) * M(0, 1));
}

std::vector<Lmi2> QuarchLmis(const std::vector<Matrix34d>& P_corrected,
                             const std::vector<OrientedPair>& pairs, bool normalize) {
  std::vector<Lmi2> lmis;
  const int n = static_cast<int>(P_corrected.size());
  for (const auto& pair : pairs) {
    THROW_CHECK(pair.i >= 0 && pair.j >= 0 && pair.i < n && pair.j < n && pair.i != pair.j)
        << "bad pair (" << pair.i << ", " << pair.j << ")";
    const HoropterPoints h = ComputeHoropterPoints(P_corrected[pair.i], P_corrected[pair.j]);
    const double f = pair.over_120 ? -1.0 : 3.0;
    for (int k = 0; k < 2; ++k) {
      Lmi2 lmi;
      lmi.i = pair.i;
      lmi.j = pair.j;
      lmi.over_120 = pair.over_120;
      lmi.va = k == 0 ? h.Ci : h.Cj;
      lmi.vb = k == 0 ? h.Tij : h.Tji;
      lmi.vc = f * (k == 0 ? h.Tji : h.Tij);
      const double scale =
          normalize ? std::max({lmi.va.norm(), lmi.vb.norm(), lmi.vc.norm()}) : 1.0;
      THROW_CHECK_GT(scale, 0.0) << "degenerate camera pair";
      lmi.va /= scale;
      lmi.vb /= scale;
      lmi.vc /= scale;
      lmis.push_back(lmi);
    }
  }
  return lmis;
}

double MinLmiEigenvalue(const std::vector<Lmi2>& lmis, const Eigen::Vector4d& plane) {
  const Eigen::Vector4d p = plane.normalized();
  double m = std::numeric_limits<double>::infinity();
  for (const auto& lmi : lmis) m = std::min(m, lmi.MinEigenvalue(p));
  return m;
}

double MinCentreMargin(const std::vector<Matrix34d>& P_corrected, const Eigen::Vector4d& plane) {
  const Eigen::Vector4d p = plane.normalized();
  double m = std::numeric_limits<double>::infinity();
  for (const auto& P : P_corrected) {
    const Eigen::Vector4d C = AlgebraicNullSpace(P);
    m = std::min(m, p.dot(C) / C.norm());
  }
  return m;
}

}  // namespace quarch

#include "calib/sign_correction.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <queue>
#include <tuple>

#include "calib/util/check.h"

namespace quarch {
namespace {

int Sign(double v) { return v > 0 ? 1 : (v < 0 ? -1 : 0); }

}  // namespace

bool SignCorrectionOptions::Check() const { return min_points_per_pair >= 1; }

SignCorrectionResult CorrectSigns(const std::vector<Matrix34d>& P,
                                  const std::vector<Eigen::Vector4d>& points,
                                  const std::vector<ProjectiveObservation>& observations,
                                  const SignCorrectionOptions& options) {
  THROW_CHECK(options.Check()) << "invalid SignCorrectionOptions";
  const int n = static_cast<int>(P.size());
  const int m = static_cast<int>(points.size());
  SignCorrectionResult result;
  result.camera_signs.assign(n, 1);
  result.point_signs.assign(m, 0);
  if (n == 0) {
    result.message = "no views";
    return result;
  }

  // Depth signs sgn(w) of every observation, grouped by point (one flat
  // array, point p's (view, sgn w) in [start[p], start[p + 1]), each point's
  // views in increasing order): w = (P X)_3 needs only the third row. Two
  // passes over the observations (count, then fill) with the signs kept in
  // between.
  std::vector<Eigen::Vector4d> third_rows(n);
  for (int i = 0; i < n; ++i) third_rows[i] = P[i].row(2).transpose();
  std::vector<int> start(m + 1, 0);
  std::vector<std::pair<int, int>> flat;
  {
    std::vector<signed char> obs_sign(observations.size());
    size_t num_signed = 0;
    for (size_t o = 0; o < observations.size(); ++o) {
      const ProjectiveObservation& obs = observations[o];
      THROW_CHECK(obs.view >= 0 && obs.view < n && obs.point >= 0 && obs.point < m)
          << "observation out of range: view " << obs.view << ", point " << obs.point;
      const int sg = Sign(third_rows[obs.view].dot(points[obs.point]));
      obs_sign[o] = static_cast<signed char>(sg);
      if (sg == 0) continue;
      ++start[obs.point + 1];
      ++num_signed;
    }
    for (int p = 0; p < m; ++p) start[p + 1] += start[p];
    flat.resize(num_signed);
    std::vector<int> next(start.begin(), start.end() - 1);
    for (size_t o = 0; o < observations.size(); ++o) {
      if (obs_sign[o] == 0) continue;
      flat[next[observations[o].point]++] = {observations[o].view, obs_sign[o]};
    }
    // Each point's views in increasing order (observations usually come
    // sorted by view, so the check is all that runs).
    for (int p = 0; p < m; ++p) {
      const auto first = flat.begin() + start[p], last = flat.begin() + start[p + 1];
      if (!std::is_sorted(first, last)) std::sort(first, last);
    }
  }

  // Votes per pair (i < j): agree - disagree, and the number of points. A
  // track of k views casts k (k - 1) / 2 votes; they are summed in a dense
  // n x n table (row pointers, views sorted: i < j) up to kMaxDenseViews
  // views, in a map beyond.
  constexpr int kMaxDenseViews = 1024;
  const bool dense = n <= kMaxDenseViews;
  struct Votes {
    int balance = 0;  // agree - disagree
    int count = 0;    // points
  };
  std::vector<Votes> table(dense ? static_cast<size_t>(n) * n : 0);
  std::map<std::pair<int, int>, Votes> votes;  // sparse
  for (int p = 0; p < m; ++p) {
    const std::pair<int, int>* views = flat.data() + start[p];
    const int k = start[p + 1] - start[p];
    for (int a = 0; a < k; ++a) {
      const int i = views[a].first, sa = views[a].second;
      Votes* row = dense ? table.data() + static_cast<size_t>(i) * n : nullptr;
      for (int b = a + 1; b < k; ++b) {
        const int j = views[b].first;
        if (j == i) continue;  // the same view twice
        Votes& v = dense ? row[j] : votes[{i, j}];
        v.balance += sa * views[b].second;
        v.count += 1;
      }
    }
  }
  std::vector<std::tuple<int, int, int, int>> pairs;  // (i, j, balance, count), i < j
  if (dense) {
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const Votes& v = table[static_cast<size_t>(i) * n + j];
        if (v.count > 0) pairs.emplace_back(i, j, v.balance, v.count);
      }
    }
  } else {
    for (const auto& [pair, v] : votes) pairs.emplace_back(pair.first, pair.second, v.balance, v.count);
  }

  // Maximum spanning tree (Prim) over the pairs, weighted by the margin.
  std::vector<std::vector<std::pair<int, int>>> adjacency(n);  // (other, balance)
  for (const auto& [i, j, pair_balance, pair_count] : pairs) {
    if (pair_count < options.min_points_per_pair || pair_balance == 0) continue;
    adjacency[i].emplace_back(j, pair_balance);
    adjacency[j].emplace_back(i, pair_balance);
    ++result.num_voting_pairs;
  }
  std::vector<bool> in_tree(n, false);
  // (margin, view, parent, relative sign)
  std::priority_queue<std::tuple<int, int, int, int>> queue;
  queue.emplace(0, 0, -1, 1);
  int reached = 0;
  while (!queue.empty()) {
    const auto [margin, v, parent, rel] = queue.top();
    queue.pop();
    if (in_tree[v]) continue;
    in_tree[v] = true;
    ++reached;
    if (parent >= 0) {
      result.camera_signs[v] = result.camera_signs[parent] * rel;
      ++result.num_tree_edges;
    }
    for (const auto& [w, balance] : adjacency[v]) {
      if (!in_tree[w]) queue.emplace(std::abs(balance), w, v, Sign(balance));
    }
  }
  if (reached < n) {
    result.message = StrCat("the views are not connected by shared points: ", reached, " of ",
                            n, " views reached from view 0");
    return result;
  }

  // Point signs by majority, and the votes the final signs contradict.
  for (int p = 0; p < m; ++p) {
    // The corrected depth signs zeta_a s_a: k+ of them positive, k- negative.
    int plus = 0, minus = 0;
    for (int k = start[p]; k < start[p + 1]; ++k) {
      const int t = result.camera_signs[flat[k].first] * flat[k].second;
      (t > 0 ? plus : minus) += 1;
    }
    const int balance = plus - minus, total = plus + minus;
    result.point_signs[p] = balance >= 0 ? (total == 0 ? 0 : 1) : -1;
    // A pair's vote s_a s_b contradicts the signs iff the corrected depth
    // signs differ: k+ k- of the k (k - 1) / 2 votes.
    result.num_votes += total * (total - 1) / 2;
    result.num_inconsistent_votes += plus * minus;
  }
  result.success = true;
  result.message = StrCat("sign-corrected ", n, " views from ", result.num_voting_pairs,
                          " voting pairs; ", result.num_inconsistent_votes, " of ",
                          result.num_votes, " pair votes inconsistent");
  return result;
}

SignCorrectionResult CorrectSigns(const ProjectiveReconstruction& reconstruction,
                                  const SignCorrectionOptions& options) {
  std::vector<Matrix34d> P;
  for (const auto& view : reconstruction.views) P.push_back(view.P);
  return CorrectSigns(P, reconstruction.points, reconstruction.observations, options);
}

}  // namespace quarch

#include "calib/intrinsics_covariance.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <memory>

#include "calib/util/check.h"

namespace quarch {

bool IntrinsicsCovarianceOptions::Check() const {
  return min_sigma_px >= 0 && min_point_rcond >= 0 && singular_eigenvalue >= 0 &&
         min_pose_rcond >= 0 && max_rounds_leaving_out_views >= 0;
}

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct ObservationJacobian {
  int view = -1;
  Eigen::Vector2d residual;
  Eigen::MatrixXd Jk;                    // 2 x free intrinsics
  Eigen::Matrix<double, 2, 6> Jpose;     // rotation tangent (3), translation (3)
  Eigen::Matrix<double, 2, 3> Jx;        // point
};

// Is the symmetric PSD block (scaled to unit diagonal) singular to rcond?
bool IsSingularBlock(const Mat6& M, double rcond) {
  const Eigen::Matrix<double, 6, 1> d = M.diagonal();
  if (!(d.minCoeff() > 0)) return true;
  const Eigen::Matrix<double, 6, 1> isd = d.cwiseSqrt().cwiseInverse();
  const Mat6 S = isd.asDiagonal() * M * isd.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Mat6> es(S, Eigen::EigenvaluesOnly);
  return !(es.eigenvalues()(0) > rcond * es.eigenvalues()(5));
}

// One estimate without the observations of the views marked in left_out.
// When the reduced camera matrix has a singular diagonal block (a view whose
// pose its remaining points do not determine) it fails and lists those
// views in *undetermined.
IntrinsicsCovariance EstimateWithoutViews(const MetricReconstruction& r,
                                          const MetricCamera& camera,
                                          const std::vector<int>& held_params,
                                          const IntrinsicsCovarianceOptions& options,
                                          const std::vector<char>& left_out,
                                          std::vector<int>* undetermined) {
  undetermined->clear();
  IntrinsicsCovariance out;
  const int P = static_cast<int>(camera.params.size());
  std::vector<int> free_index(P, -1);  // param -> column among the free intrinsics
  int Pf = 0;
  for (int i = 0; i < P; ++i) {
    if (std::find(held_params.begin(), held_params.end(), i) == held_params.end()) {
      free_index[i] = Pf++;
    }
  }
  out.covariance = Eigen::MatrixXd::Zero(P, P);
  out.stddev.assign(P, 0.0);
  out.weakest_direction = Eigen::VectorXd::Zero(P);
  if (Pf == 0) {
    out.success = true;
    out.message = "every camera parameter is held";
    return out;
  }

  const int m = r.num_views();
  std::vector<Eigen::Vector4d> qvec(m);
  for (int i = 0; i < m; ++i) {
    Eigen::Quaterniond q(r.views[i].R);
    q.normalize();
    qvec[i] << q.w(), q.x(), q.y(), q.z();
  }
  std::vector<int> view_count(m, 0);
  std::vector<std::vector<int>> track(r.num_points());
  for (size_t k = 0; k < r.observations.size(); ++k) {
    const auto& o = r.observations[k];
    THROW_CHECK(o.view >= 0 && o.view < m && o.point >= 0 && o.point < r.num_points());
    if (left_out[o.view]) continue;
    if ((r.views[o.view].R * r.points[o.point] + r.views[o.view].t)(2) <= 0) continue;
    track[o.point].push_back(static_cast<int>(k));
  }
  for (const auto& t : track) {
    if (t.size() < 2) continue;
    for (int k : t) ++view_count[r.observations[k].view];
  }

  // The gauge of MetricBundleAdjust: the first view with observations held,
  // one translation coordinate of the view farthest from it held.
  MetricGauge gauge;
  if (!ChooseMetricGauge(r, view_count, &gauge)) {
    out.message = "fewer than 2 views with observations";
    return out;
  }
  const int ref = gauge.reference_view, sv = gauge.scale_view, sc = gauge.scale_coordinate;
  // Pose columns: 6 per view (rotation tangent, translation), -1 where held.
  std::vector<std::array<int, 6>> pose_col(m);
  int Np = 0;
  for (int i = 0; i < m; ++i) {
    for (int c = 0; c < 6; ++c) {
      const bool held = view_count[i] == 0 || i == ref || (i == sv && c == 3 + sc);
      pose_col[i][c] = held ? -1 : Np++;
    }
  }

  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(Pf, Pf);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(Pf, Np);
  std::map<std::pair<int, int>, Mat6> C;  // (view a, view b), a <= b
  auto add_c = [&C](int a, int b, const Mat6& M) {
    if (a <= b) {
      auto it = C.emplace(std::make_pair(a, b), Mat6::Zero()).first;
      it->second += M;
    } else {
      auto it = C.emplace(std::make_pair(b, a), Mat6::Zero()).first;
      it->second += M.transpose();
    }
  };
  auto add_b = [&](int v, const Eigen::Matrix<double, Eigen::Dynamic, 6>& M) {
    for (int c = 0; c < 6; ++c) {
      if (pose_col[v][c] >= 0) B.col(pose_col[v][c]) += M.col(c);
    }
  };

  const ceres::QuaternionManifold quaternion_manifold;
  double rss = 0.0;
  int num_points = 0;
  std::vector<double> jq(8), jt(6), jx(6), jk(2 * P);
  std::vector<ObservationJacobian> obs;
  for (int j = 0; j < r.num_points(); ++j) {
    if (track[j].size() < 2) continue;
    obs.clear();
    Eigen::Matrix3d W = Eigen::Matrix3d::Zero();
    bool ok = true;
    for (int k : track[j]) {
      const auto& o = r.observations[k];
      std::unique_ptr<ceres::CostFunction> cost(CreateMetricReprojectionCost(camera.model, o.xy));
      const double* parameters[4] = {qvec[o.view].data(), r.views[o.view].t.data(),
                                     r.points[j].data(), camera.params.data()};
      double* jacobians[4] = {jq.data(), jt.data(), jx.data(), jk.data()};
      ObservationJacobian oj;
      oj.view = o.view;
      if (!cost->Evaluate(parameters, oj.residual.data(), jacobians) ||
          !oj.residual.allFinite()) {
        ok = false;
        break;
      }
      double plus[12];
      quaternion_manifold.PlusJacobian(qvec[o.view].data(), plus);
      const Eigen::Map<const Eigen::Matrix<double, 2, 4, Eigen::RowMajor>> Jq(jq.data());
      const Eigen::Map<const Eigen::Matrix<double, 4, 3, Eigen::RowMajor>> Pq(plus);
      oj.Jpose.leftCols<3>() = Jq * Pq;
      oj.Jpose.rightCols<3>() = Eigen::Map<const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(jt.data());
      oj.Jx = Eigen::Map<const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(jx.data());
      oj.Jk.resize(2, Pf);
      for (int i = 0; i < P; ++i) {
        if (free_index[i] >= 0) {
          oj.Jk(0, free_index[i]) = jk[i];
          oj.Jk(1, free_index[i]) = jk[P + i];
        }
      }
      if (!oj.Jk.allFinite() || !oj.Jpose.allFinite() || !oj.Jx.allFinite()) {
        ok = false;
        break;
      }
      W += oj.Jx.transpose() * oj.Jx;
      obs.push_back(std::move(oj));
    }
    if (!ok) continue;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(W, Eigen::EigenvaluesOnly);
    const Eigen::Vector3d ev = es.eigenvalues();
    if (!(ev(0) > options.min_point_rcond * ev(2))) {
      ++out.num_points_left_out;
      continue;
    }
    const Eigen::Matrix3d Winv = W.inverse();
    ++num_points;
    // Direct terms and the point's Schur complement.
    Eigen::MatrixXd Ek = Eigen::MatrixXd::Zero(Pf, 3);
    std::vector<Eigen::Matrix<double, 6, 3>> Ep(obs.size());
    for (size_t a = 0; a < obs.size(); ++a) {
      const ObservationJacobian& oa = obs[a];
      rss += oa.residual.squaredNorm();
      A += oa.Jk.transpose() * oa.Jk;
      add_b(oa.view, oa.Jk.transpose() * oa.Jpose);
      add_c(oa.view, oa.view, oa.Jpose.transpose() * oa.Jpose);
      Ek += oa.Jk.transpose() * oa.Jx;
      Ep[a] = oa.Jpose.transpose() * oa.Jx;
    }
    const Eigen::MatrixXd EkW = Ek * Winv;
    A -= EkW * Ek.transpose();
    for (size_t a = 0; a < obs.size(); ++a) {
      add_b(obs[a].view, -EkW * Ep[a].transpose());
      const Eigen::Matrix<double, 6, 3> EpW = Ep[a] * Winv;
      for (size_t b = a; b < obs.size(); ++b) {
        const Mat6 M = EpW * Ep[b].transpose();
        if (b == a) {
          add_c(obs[a].view, obs[a].view, -M);
        } else {
          // Both (a, b) and (b, a) of the symmetric double sum.
          add_c(obs[a].view, obs[b].view, -M);
          if (obs[a].view == obs[b].view) add_c(obs[a].view, obs[a].view, -M.transpose());
        }
      }
    }
    out.num_residuals += 2 * static_cast<int>(obs.size());
  }
  out.num_parameters = Pf + Np + 3 * num_points;
  if (out.num_residuals <= out.num_parameters) {
    out.message = StrCat("too few observations (", out.num_residuals, " residuals for ",
                         out.num_parameters, " parameters)");
    return out;
  }
  out.sigma_px = std::sqrt(rss / (out.num_residuals - out.num_parameters));
  const double s = std::max(out.sigma_px, options.min_sigma_px);

  // A singular diagonal block makes the (PSD) reduced camera matrix
  // singular: the views whose poses their points do not determine.
  for (const auto& kv : C) {
    const int v = kv.first.first;
    if (v != kv.first.second || v == ref) continue;
    Mat6 M = kv.second;
    for (int c = 0; c < 6; ++c) {
      if (pose_col[v][c] < 0) {  // a held coordinate: not estimated
        M.row(c).setZero();
        M.col(c).setZero();
        M(c, c) = 1.0;
      }
    }
    if (IsSingularBlock(M, options.min_pose_rcond)) undetermined->push_back(v);
  }
  if (!undetermined->empty()) {
    out.message = StrCat(undetermined->size(),
                         " view(s) not determined by their points (the reduced camera matrix is "
                         "singular)");
    return out;
  }

  // Eliminate the poses: R = A - B C^-1 B'.
  Eigen::MatrixXd R = A;
  if (Np > 0) {
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(C.size() * 72);
    for (const auto& kv : C) {
      const int a = kv.first.first, b = kv.first.second;
      for (int u = 0; u < 6; ++u) {
        for (int w = 0; w < 6; ++w) {
          const int ru = pose_col[a][u], cw = pose_col[b][w];
          if (ru < 0 || cw < 0) continue;
          triplets.emplace_back(ru, cw, kv.second(u, w));
          if (a != b) triplets.emplace_back(cw, ru, kv.second(u, w));
        }
      }
    }
    Eigen::SparseMatrix<double> Cs(Np, Np);
    Cs.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(Cs);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) {
      out.message = "the poses are not determined by the points (the reduced camera matrix is singular)";
      return out;
    }
    const Eigen::MatrixXd X = ldlt.solve(Eigen::MatrixXd(B.transpose()));
    if (ldlt.info() != Eigen::Success || !X.allFinite()) {
      out.message = "the reduced camera system could not be solved";
      return out;
    }
    R.noalias() -= B * X;
  }
  R = 0.5 * (R + R.transpose()).eval();

  // Cov = s^2 R^-1, by the eigendecomposition of R scaled to unit diagonal.
  const Eigen::VectorXd d = R.diagonal();
  const bool positive_diagonal = d.minCoeff() > 0;
  Eigen::MatrixXd cov_free = Eigen::MatrixXd::Constant(Pf, Pf, std::numeric_limits<double>::infinity());
  bool singular = !positive_diagonal;
  if (positive_diagonal) {
    const Eigen::VectorXd isd = d.cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd Rs = isd.asDiagonal() * R * isd.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Rs);
    const Eigen::VectorXd lam = es.eigenvalues();
    singular = !(lam(0) > options.singular_eigenvalue * lam(Pf - 1));
    if (!singular) {
      cov_free = (s * s) * isd.asDiagonal() * es.eigenvectors() * lam.cwiseInverse().asDiagonal() *
                 es.eigenvectors().transpose() * isd.asDiagonal();
    }
  }
  for (int i = 0; i < P; ++i) {
    for (int k = 0; k < P; ++k) {
      if (free_index[i] >= 0 && free_index[k] >= 0) {
        out.covariance(i, k) = cov_free(free_index[i], free_index[k]);
      }
    }
    out.stddev[i] = free_index[i] >= 0 ? std::sqrt(out.covariance(i, i)) : 0.0;
  }

  // Relative to the focal length: focal lengths and principal point / f,
  // distortion (dimensionless) as is.
  double f = 0.0;
  const std::vector<int> focal = MetricCameraModelFocalIdxs(camera.model);
  for (int i : focal) f += camera.params[i] / focal.size();
  std::vector<int> relative = focal;
  for (int i : MetricCameraModelPrincipalPointIdxs(camera.model)) relative.push_back(i);
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(P);
  for (int i : relative) scale(i) = 1.0 / f;
  for (int i : relative) {
    if (free_index[i] < 0) continue;
    const double rel = out.stddev[i] / f;
    if (!(rel <= out.max_relative_stddev)) {
      out.max_relative_stddev = rel;
      out.max_relative_stddev_param = i;
    }
  }
  if (singular) {
    // The direction of R's null space, in relative units.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(R);
    Eigen::VectorXd v = Eigen::VectorXd::Zero(P);
    for (int i = 0; i < P; ++i) {
      if (free_index[i] >= 0) v(i) = es.eigenvectors()(free_index[i], 0) * scale(i);
    }
    out.weakest_direction = v.normalized();
  } else {
    Eigen::MatrixXd rel = Eigen::MatrixXd::Zero(P, P);
    for (int i = 0; i < P; ++i) {
      for (int k = 0; k < P; ++k) rel(i, k) = scale(i) * out.covariance(i, k) * scale(k);
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(rel);
    out.weakest_direction = es.eigenvectors().col(P - 1);
  }
  out.success = true;
  out.message = StrCat(singular ? "singular: the camera is not determined by the images"
                                : "camera parameters' standard deviations computed",
                       " (", num_points, " points, ", out.num_residuals, " residuals, s ",
                       out.sigma_px, " px; largest relative standard deviation ",
                       out.max_relative_stddev, ")");
  return out;
}

}  // namespace

IntrinsicsCovariance EstimateIntrinsicsCovariance(const MetricReconstruction& r,
                                                  const MetricCamera& camera,
                                                  const std::vector<int>& held_params,
                                                  const IntrinsicsCovarianceOptions& options) {
  THROW_CHECK(options.Check()) << "invalid IntrinsicsCovarianceOptions";
  THROW_CHECK(camera.Check()) << "invalid camera " << camera.ToString();
  // Views whose poses their points do not determine (e.g. a view left with
  // a couple of inlier observations after the BA) carry no information on
  // the camera that their poses do not absorb; they are left out with their
  // observations, which can only enlarge the covariance, and the estimate
  // repeated (leaving a view out may leave another one's points with
  // shorter tracks).
  std::vector<char> left_out(r.num_views(), 0);
  std::vector<int> undetermined;
  for (int round = 0;; ++round) {
    IntrinsicsCovariance out =
        EstimateWithoutViews(r, camera, held_params, options, left_out, &undetermined);
    if (undetermined.empty() || round == options.max_rounds_leaving_out_views) {
      for (int v = 0; v < r.num_views(); ++v) {
        if (left_out[v]) out.views_left_out.push_back(v);
      }
      if (out.success && !out.views_left_out.empty()) {
        out.message += StrCat("; ", out.views_left_out.size(),
                              " view(s) left out: their poses are not determined by their points");
      }
      return out;
    }
    for (int v : undetermined) left_out[v] = 1;
  }
}

}  // namespace quarch

#include "projective/bundle_adjustment.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <iostream>
#include <string>
#include <vector>

#include "calib/util/bundle_adjustment_solver_options.h"
#include "calib/util/check.h"
#include "calib/util/timer.h"
#include "projective/normalization.h"
#include "projective/reprojection_error.h"

namespace quarch {

bool ProjectiveBundleAdjustmentOptions::Check() const {
  return loss_scale_px > 0 && max_num_iterations >= 0 && function_tolerance >= 0 &&
         gradient_tolerance >= 0 && parameter_tolerance >= 0 && max_views_sparse_schur >= 0 &&
         slow_progress_iterations >= 1;
}

namespace {

// The slow-progress stopping rule (ProjectiveBundleAdjustmentOptions): the
// cost has fallen by less than `tolerance`, relative to it, over the last
// `window` accepted steps (rejected steps leave the iterate unchanged and do
// not count, so a run of them while the trust region shrinks cannot stop the
// solve; Ceres reports their trial cost). Records why it stopped.
class SlowProgressStop : public ceres::IterationCallback {
 public:
  SlowProgressStop(int window, double tolerance) : window_(window), tolerance_(tolerance) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration != 0 && !s.step_is_successful) return ceres::SOLVER_CONTINUE;
    costs_.push_back(s.cost);
    const int k = static_cast<int>(costs_.size()) - 1;
    if (tolerance_ > 0 && k >= window_) {
      const double decrease = (costs_[k - window_] - s.cost) / std::max(s.cost, 1e-300);
      if (decrease < tolerance_) {
        message_ = StrCat("Slow progress: the cost fell by ", decrease, " (relative) over the last ",
                          window_, " accepted steps < ", tolerance_, ".");
        return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
      }
    }
    return ceres::SOLVER_CONTINUE;
  }
  // Empty unless the rule stopped the solve.
  const std::string& message() const { return message_; }

 private:
  const int window_;
  const double tolerance_;
  std::vector<double> costs_;  // after iteration 0 and each accepted step
  std::string message_;
};

}  // namespace

std::string ProjectiveBundleAdjustmentSummary::Summary() const {
  return StrCat("projective BA: RMS ", initial_rms_px, " -> ", first_pass_rms_px, " -> ",
                final_rms_px, " px; ", num_observations_removed, " observations (threshold ",
                outlier_threshold_px, " px) and ", num_points_removed, " points removed; ",
                num_iterations, " iterations; ", num_negative_depths, " negative depths; ",
                seconds, " s; ", message);
}

bool RunProjectiveBundleAdjustmentPass(const ProjectiveBundleAdjustmentOptions& options,
                                       bool trivial_loss, ProjectiveReconstruction* r,
                                       int* iterations, std::string* message) {
  THROW_CHECK(options.Check());
  const int m = r->num_views(), n = r->num_points();
  if (r->observations.empty()) {
    if (iterations) *iterations = 0;
    if (message) *message = "no observations";
    return true;
  }
  // Conditioning. In pixel coordinates a camera's rows differ in scale by the
  // focal length (~1e3) and an arbitrary projective frame may put the points
  // near its plane at infinity; LM then crawls (it stopped at its iteration
  // limit on real sequences far from the minimum). The problem is solved in
  // normalised coordinates instead, which changes no projection:
  //   x' = T x (T the image's similarity, scale s), P' = T P S^{-1}, X' = S X
  // (S whitens the points' second moment), and the residual in x' divided by
  // s is exactly the pixel residual, so the cost, the loss and the thresholds
  // stay in pixels.
  const Eigen::Matrix3d T = (r->width > 0 && r->height > 0) ? ImageNormalization(r->width, r->height)
                                                            : Eigen::Matrix3d::Identity();
  const double s = T(0, 0);
  const Eigen::Matrix4d S = HomogeneousPointNormalization(r->points);
  const Eigen::Matrix4d S_inv = S.inverse();
  const Eigen::Matrix3d T_inv = T.inverse();
  // Row-major copies of the cameras (the residual reads P row-major).
  std::vector<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> cameras(m);
  for (int i = 0; i < m; ++i) {
    const Matrix34d P = T * r->views[i].P * S_inv;
    cameras[i] = P / P.norm();
  }
  for (auto& X : r->points) {
    X = S * X;
    X /= X.norm();
  }
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::unique_ptr<ceres::LossFunction> loss;
  if (!trivial_loss) {
    if (options.loss == ProjectiveBundleAdjustmentOptions::Loss::kHuber) {
      loss.reset(new ceres::HuberLoss(options.loss_scale_px));
    } else if (options.loss == ProjectiveBundleAdjustmentOptions::Loss::kCauchy) {
      loss.reset(new ceres::CauchyLoss(options.loss_scale_px));
    }
  }
  std::vector<char> camera_used(m, 0), point_used(n, 0);
  for (const auto& o : r->observations) {
    const Eigen::Vector2d xy = (T * o.xy.homogeneous()).head<2>();
    problem.AddResidualBlock(ProjectiveReprojectionCost::Create(xy, 1.0 / s), loss.get(),
                             cameras[o.view].data(), r->points[o.point].data());
    camera_used[o.view] = 1;
    point_used[o.point] = 1;
  }
  ceres::ParameterBlockOrdering* ordering = new ceres::ParameterBlockOrdering;
  for (int j = 0; j < n; ++j) {
    if (!point_used[j]) continue;
    problem.SetManifold(r->points[j].data(), new ceres::SphereManifold<4>());
    ordering->AddElementToGroup(r->points[j].data(), 0);
  }
  for (int i = 0; i < m; ++i) {
    if (!camera_used[i]) continue;
    problem.SetManifold(cameras[i].data(), new ceres::SphereManifold<12>());
    ordering->AddElementToGroup(cameras[i].data(), 1);
  }
  BundleAdjustmentSolverSettings settings;
  settings.num_views = m;
  settings.max_views_sparse_schur = options.max_views_sparse_schur;
  settings.max_num_iterations = options.max_num_iterations;
  settings.function_tolerance = options.function_tolerance;
  settings.gradient_tolerance = options.gradient_tolerance;
  settings.parameter_tolerance = options.parameter_tolerance;
  settings.num_threads = options.num_threads;
  settings.verbose = options.verbose;
  ceres::Solver::Options so = BundleAdjustmentSolverOptions(settings, ordering);
  SlowProgressStop slow_progress(options.slow_progress_iterations, options.slow_progress_tolerance);
  so.callbacks.push_back(&slow_progress);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (options.verbose) std::cout << summary.FullReport() << std::endl;
  if (iterations) *iterations = static_cast<int>(summary.iterations.size());
  if (message) {
    *message = summary.termination_type == ceres::USER_SUCCESS && !slow_progress.message().empty()
                   ? slow_progress.message()
                   : summary.message;
  }
  const bool usable = summary.IsSolutionUsable();
  for (int i = 0; i < m; ++i) {
    // Back to pixels and the input frame (the initial cameras if unusable).
    const Matrix34d P = usable ? Matrix34d(T_inv * Matrix34d(cameras[i]) * S)
                               : r->views[i].P;
    r->views[i].P = P / P.norm();
  }
  for (auto& X : r->points) {
    X = S_inv * X;
    X /= X.norm();
  }
  return usable;
}

int FilterObservations(double max_error_px, int min_observations, ProjectiveReconstruction* r,
                       int* num_points_removed, std::vector<int>* new_point_index_out) {
  std::vector<ProjectiveObservation> kept;
  kept.reserve(r->observations.size());
  for (const auto& o : r->observations) {
    const Matrix34d& P = r->views[o.view].P;
    const Eigen::Vector4d& X = r->points[o.point];
    if (ProjectiveDepth(P, X) > 0 && ReprojectionError(P, X, o.xy) <= max_error_px) {
      kept.push_back(o);
    }
  }
  const int removed = static_cast<int>(r->observations.size() - kept.size());
  std::vector<int> count(r->num_points(), 0);
  for (const auto& o : kept) ++count[o.point];
  std::vector<int> new_index(r->num_points(), -1);
  std::vector<Eigen::Vector4d> points;
  for (int j = 0; j < r->num_points(); ++j) {
    if (count[j] >= min_observations) {
      new_index[j] = static_cast<int>(points.size());
      points.push_back(r->points[j]);
    }
  }
  if (num_points_removed) *num_points_removed = r->num_points() - static_cast<int>(points.size());
  r->observations.clear();
  for (auto& o : kept) {
    if (new_index[o.point] >= 0) {
      o.point = new_index[o.point];
      r->observations.push_back(o);
    }
  }
  r->points = std::move(points);
  if (new_point_index_out) *new_point_index_out = std::move(new_index);
  return removed;
}

bool ProjectiveBundleAdjust(const ProjectiveBundleAdjustmentOptions& options,
                            ProjectiveReconstruction* r,
                            ProjectiveBundleAdjustmentSummary* summary,
                            std::vector<int>* new_point_index) {
  THROW_CHECK(options.Check());
  THROW_CHECK(r && summary);
  *summary = ProjectiveBundleAdjustmentSummary();
  if (new_point_index) {
    new_point_index->resize(r->num_points());
    for (int j = 0; j < r->num_points(); ++j) (*new_point_index)[j] = j;
  }
  Timer timer;
  NormalizeScales(r);
  summary->initial_rms_px = ReprojectionRMS(*r);
  summary->outlier_threshold_px = options.outlier_threshold_px;
  int it1 = 0;
  std::string m1;
  ProjectiveBundleAdjustmentOptions first = options;
  if (options.outlier_threshold_px > 0 && options.first_pass_function_tolerance > 0) {
    first.function_tolerance = options.first_pass_function_tolerance;
  }
  bool ok = RunProjectiveBundleAdjustmentPass(first, false, r, &it1, &m1);
  summary->first_pass_rms_px = ReprojectionRMS(*r);
  summary->num_iterations = it1;
  summary->message = StrCat("pass 1: ", m1);
  if (ok && options.outlier_threshold_px > 0) {
    summary->num_observations_removed = FilterObservations(
        options.outlier_threshold_px, 2, r, &summary->num_points_removed, new_point_index);
    int it2 = 0;
    std::string m2;
    ok = RunProjectiveBundleAdjustmentPass(options, options.final_pass_trivial_loss, r, &it2, &m2);
    summary->num_iterations += it2;
    summary->message += StrCat("; pass 2: ", m2);
  }
  NormalizeScales(r);
  summary->final_rms_px = ReprojectionRMS(*r);
  summary->num_negative_depths = CountNegativeDepths(*r);
  summary->success = ok;
  summary->seconds = timer.ElapsedSeconds();
  return ok;
}

}  // namespace quarch

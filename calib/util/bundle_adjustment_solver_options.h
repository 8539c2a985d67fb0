// The Ceres solver options shared by the projective and the metric bundle
// adjustment: the points eliminated by the Schur complement (ordering group
// 0 first), sparse Schur up to max_views_sparse_schur views, else iterative
// Schur with the Schur-Jacobi preconditioner (its memory stays linear in the
// views), the stopping tolerances, the threads (0: all cores) and logging.
#pragma once

#include <algorithm>
#include <thread>

#include <ceres/ceres.h>

namespace quarch {

struct BundleAdjustmentSolverSettings {
  int num_views = 0;
  int max_views_sparse_schur = 0;
  int max_num_iterations = 0;
  double function_tolerance = 0.0;
  double gradient_tolerance = 0.0;
  double parameter_tolerance = 0.0;
  int num_threads = 0;  // 0: std::thread::hardware_concurrency()
  bool verbose = false;
};

// Takes ownership of `ordering`.
inline ceres::Solver::Options BundleAdjustmentSolverOptions(const BundleAdjustmentSolverSettings& s,
                                                            ceres::ParameterBlockOrdering* ordering) {
  ceres::Solver::Options so;
  so.linear_solver_ordering.reset(ordering);
  if (s.num_views <= s.max_views_sparse_schur) {
    so.linear_solver_type = ceres::SPARSE_SCHUR;
  } else {
    so.linear_solver_type = ceres::ITERATIVE_SCHUR;
    so.preconditioner_type = ceres::SCHUR_JACOBI;
  }
  so.max_num_iterations = s.max_num_iterations;
  so.function_tolerance = s.function_tolerance;
  so.gradient_tolerance = s.gradient_tolerance;
  so.parameter_tolerance = s.parameter_tolerance;
  so.num_threads = s.num_threads > 0
                       ? s.num_threads
                       : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  so.minimizer_progress_to_stdout = s.verbose;
  so.logging_type = s.verbose ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  return so;
}

}  // namespace quarch

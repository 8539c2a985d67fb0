#include "calib/levenberg_marquardt.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "calib/util/check.h"

namespace quarch {

const char* TerminationTypeToString(TerminationType type) {
  switch (type) {
    case TerminationType::kConvergence:
      return "CONVERGENCE";
    case TerminationType::kNoConvergence:
      return "NO_CONVERGENCE";
    case TerminationType::kFailure:
      return "FAILURE";
  }
  return "UNKNOWN";
}

bool LevenbergMarquardtOptions::Check() const {
  return max_iterations >= 0 && function_tolerance >= 0 && gradient_tolerance >= 0 &&
         parameter_tolerance >= 0 && absolute_cost_tolerance >= 0 && initial_lambda > 0 &&
         max_consecutive_rejections >= 1;
}

bool CostBelowTolerance(double cost, double tolerance, std::string* why) {
  if (!(cost <= tolerance)) return false;
  *why = StrCat("Cost tolerance reached: cost ", cost, " <= ", tolerance);
  return true;
}

bool GradientToleranceReached(const Eigen::VectorXd& gradient, double tolerance,
                              std::string* why) {
  const double g = gradient.size() ? gradient.cwiseAbs().maxCoeff() : 0.0;
  if (!(g <= tolerance)) return false;
  *why = StrCat("Gradient tolerance reached: max |J'F| ", g, " <= ", tolerance);
  return true;
}

bool FunctionToleranceReached(double cost_old, double cost_new, double tolerance,
                              std::string* why) {
  const double change = std::abs(cost_old - cost_new);
  if (!(change <= tolerance * cost_old)) return false;
  *why = StrCat("Function tolerance reached: |cost change| / cost ", change / cost_old,
                " <= ", tolerance);
  return true;
}

bool ModelDecreaseToleranceReached(double cost, double predicted, double tolerance,
                                   std::string* why) {
  if (!(predicted <= tolerance * cost)) return false;
  *why = StrCat("Function tolerance reached: predicted decrease / cost ", predicted / cost,
                " <= ", tolerance, " on a rejected step");
  return true;
}

bool ParameterToleranceReached(const Eigen::VectorXd& step, const Eigen::VectorXd& x,
                               double tolerance, std::string* why) {
  const double s = step.norm();
  if (!(s <= tolerance * (x.norm() + tolerance))) return false;
  *why = StrCat("Parameter tolerance reached: ||dx|| ", s, " <= ", tolerance,
                " * (||x|| + tol)");
  return true;
}

bool IterationLimitReached(int iterations, int max_iterations, std::string* why) {
  if (iterations < max_iterations) return false;
  *why = StrCat("Maximum number of iterations reached: ", max_iterations);
  return true;
}

LevenbergMarquardtSummary MinimizeLevenbergMarquardt(const ResidualFunction& function,
                                                     Eigen::VectorXd* x,
                                                     const LevenbergMarquardtOptions& options) {
  THROW_CHECK(options.Check()) << "invalid LevenbergMarquardtOptions";
  THROW_CHECK(x != nullptr);
  LevenbergMarquardtSummary summary;
  Eigen::VectorXd r, r_new;
  Eigen::MatrixXd J;
  if (!function(*x, &r, &J) || !r.allFinite() || !J.allFinite()) {
    summary.termination_type = TerminationType::kFailure;
    summary.message = "The residuals are undefined at the initial point";
    return summary;
  }
  double cost = r.squaredNorm();
  summary.initial_cost = summary.final_cost = cost;
  summary.cost_history.push_back(cost);
  const int n = static_cast<int>(x->size());
  Eigen::MatrixXd JtJ = J.transpose() * J;
  Eigen::VectorXd g = J.transpose() * r;
  double lambda = options.initial_lambda * std::max(JtJ.diagonal().maxCoeff(), 1e-300);
  double nu = 2.0;
  int rejections = 0;
  std::string why;
  while (true) {
    if (CostBelowTolerance(cost, options.absolute_cost_tolerance, &why) ||
        GradientToleranceReached(g, options.gradient_tolerance, &why)) {
      summary.termination_type = TerminationType::kConvergence;
      break;
    }
    if (IterationLimitReached(summary.iterations, options.max_iterations, &why)) {
      summary.termination_type = TerminationType::kNoConvergence;
      break;
    }
    if (rejections >= options.max_consecutive_rejections) {
      summary.termination_type = TerminationType::kFailure;
      why = StrCat(rejections, " consecutive steps were rejected (lambda ", lambda, ")");
      break;
    }
    ++summary.iterations;
    const Eigen::MatrixXd A = JtJ + lambda * Eigen::MatrixXd::Identity(n, n);
    const Eigen::VectorXd dx = A.ldlt().solve(-g);
    if (ParameterToleranceReached(dx, *x, options.parameter_tolerance, &why)) {
      summary.termination_type = TerminationType::kConvergence;
      break;
    }
    const Eigen::VectorXd x_new = *x + dx;
    Eigen::MatrixXd J_new;
    const bool defined = function(x_new, &r_new, &J_new) && r_new.allFinite() && J_new.allFinite();
    const double cost_new = defined ? r_new.squaredNorm() : 0.0;
    // Predicted decrease of ||F + J dx||^2: -(2 g'dx + dx'J'J dx) = dx'(lambda dx - g).
    const double predicted = dx.dot(lambda * dx - g);
    if (defined && cost_new < cost) {
      const double rho = predicted > 0 ? (cost - cost_new) / predicted : 1.0;
      const bool small_change = FunctionToleranceReached(cost, cost_new, options.function_tolerance, &why);
      *x = x_new;
      r = r_new;
      J = J_new;
      JtJ = J.transpose() * J;
      g = J.transpose() * r;
      const double cost_old = cost;
      cost = cost_new;
      summary.cost_history.push_back(cost);
      ++summary.accepted_steps;
      rejections = 0;
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      nu = 2.0;
      (void)cost_old;
      if (small_change) {
        summary.termination_type = TerminationType::kConvergence;
        break;
      }
    } else {
      ++rejections;
      lambda *= nu;
      nu *= 2.0;
    }
  }
  summary.final_cost = cost;
  summary.message = why;
  return summary;
}

}  // namespace quarch

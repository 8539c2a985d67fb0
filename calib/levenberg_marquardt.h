// A small dense Levenberg-Marquardt solver for min ||F(x)||^2 (the QUARC-M and
// QUARCH-M steps: unconstrained minimisation of the modulus cost (18)).
//
// Step: (J'J + lambda I) dx = -J'F (Levenberg's damping, as in (20) of the
// QUARCH paper); lambda starts at initial_lambda * max diag(J'J) and follows
// Nielsen's gain-ratio rule (accepted: lambda *= max(1/3, 1 - (2 rho - 1)^3);
// rejected or undefined cost: lambda *= nu, nu *= 2). Termination is reported
// Ceres-style (type + message); each stopping rule is a small named function
// that records why it fired.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

namespace quarch {

enum class TerminationType {
  kConvergence,    // a tolerance was met
  kNoConvergence,  // iteration limit
  kFailure,        // the cost is undefined at the start, or no step is possible
};

const char* TerminationTypeToString(TerminationType type);

// Residuals r (and the Jacobian J if non-null) at x; false if undefined there.
using ResidualFunction =
    std::function<bool(const Eigen::VectorXd& x, Eigen::VectorXd* r, Eigen::MatrixXd* J)>;

struct LevenbergMarquardtOptions {
  int max_iterations = 200;              // default 200
  // |cost_old - cost_new| <= function_tolerance * cost_old (accepted step).
  double function_tolerance = 1e-12;     // default 1e-12
  // max |J'F| <= gradient_tolerance.
  double gradient_tolerance = 1e-16;     // default 1e-16
  // ||dx|| <= parameter_tolerance * (||x|| + parameter_tolerance).
  double parameter_tolerance = 1e-12;    // default 1e-12
  // cost <= absolute_cost_tolerance.
  double absolute_cost_tolerance = 1e-30;  // default 1e-30
  double initial_lambda = 1e-3;          // default 1e-3, times max diag(J'J)
  // Stop after this many consecutive rejected steps.
  int max_consecutive_rejections = 40;   // default 40
  bool Check() const;
};

struct LevenbergMarquardtSummary {
  TerminationType termination_type = TerminationType::kFailure;
  std::string message;
  int iterations = 0;        // evaluations of a trial step
  int accepted_steps = 0;
  double initial_cost = 0.0;  // ||F(x0)||^2
  double final_cost = 0.0;
  std::vector<double> cost_history;  // after each accepted step (first: initial)
  bool converged() const { return termination_type == TerminationType::kConvergence; }
};

// The stopping rules. Each returns true and writes the reason if it fires.
bool CostBelowTolerance(double cost, double tolerance, std::string* why);
bool GradientToleranceReached(const Eigen::VectorXd& gradient, double tolerance,
                              std::string* why);
bool FunctionToleranceReached(double cost_old, double cost_new, double tolerance,
                              std::string* why);
// The decrease the local (Gauss-Newton) model predicts for a step, relative
// to the cost, is at most `tolerance` (it may be negative): checked on a
// rejected step, it says that no step the model can offer lowers the cost
// measurably. (The model half of MINPACK's ftol test, lmder's info = 1, More,
// Garbow & Hillstrom, "User Guide for MINPACK-1", 1980; the actual half,
// |cost change| / cost <= tolerance, is FunctionToleranceReached, on
// accepted steps.) For an exact damped step d != 0 the prediction is
// >= mu ||d||^2 > 0, so this fires only at a stationary point to the step
// solver's accuracy.
bool ModelDecreaseToleranceReached(double cost, double predicted, double tolerance,
                                   std::string* why);
bool ParameterToleranceReached(const Eigen::VectorXd& step, const Eigen::VectorXd& x,
                               double tolerance, std::string* why);
bool IterationLimitReached(int iterations, int max_iterations, std::string* why);

LevenbergMarquardtSummary MinimizeLevenbergMarquardt(const ResidualFunction& function,
                                                     Eigen::VectorXd* x,
                                                     const LevenbergMarquardtOptions& options = {});

}  // namespace quarch

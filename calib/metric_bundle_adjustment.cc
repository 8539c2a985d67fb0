#include "calib/metric_bundle_adjustment.h"

#include <ceres/ceres.h>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <sstream>

#include "calib/self_calibration.h"
#include "calib/util/bundle_adjustment_solver_options.h"
#include "calib/util/check.h"
#include "calib/util/timer.h"

namespace quarch {

// ---------------------------------------------------------------------------
// Camera models.

const char* MetricCameraModelName(MetricCameraModel model) {
  switch (model) {
    case MetricCameraModel::kPinhole:
      return "PINHOLE";
    case MetricCameraModel::kSimpleRadial:
      return "SIMPLE_RADIAL";
    case MetricCameraModel::kRadial:
      return "RADIAL";
    case MetricCameraModel::kOpenCV:
      return "OPENCV";
  }
  return "UNKNOWN";
}

bool MetricCameraModelFromName(const std::string& name, MetricCameraModel* model) {
  for (MetricCameraModel m : {MetricCameraModel::kPinhole, MetricCameraModel::kSimpleRadial,
                              MetricCameraModel::kRadial, MetricCameraModel::kOpenCV}) {
    if (name == MetricCameraModelName(m)) {
      *model = m;
      return true;
    }
  }
  return false;
}

bool MetricCameraModelFromId(int model_id, MetricCameraModel* model) {
  if (model_id < 1 || model_id > 4) return false;
  *model = static_cast<MetricCameraModel>(model_id);
  return true;
}

int MetricCameraModelNumParams(MetricCameraModel model) {
  switch (model) {
    case MetricCameraModel::kPinhole:
      return PinholeModel::kNumParams;
    case MetricCameraModel::kSimpleRadial:
      return SimpleRadialModel::kNumParams;
    case MetricCameraModel::kRadial:
      return RadialModel::kNumParams;
    case MetricCameraModel::kOpenCV:
      return OpenCVModel::kNumParams;
  }
  return 0;
}

const char* MetricCameraModelParamsInfo(MetricCameraModel model) {
  switch (model) {
    case MetricCameraModel::kPinhole:
      return "fx, fy, cx, cy";
    case MetricCameraModel::kSimpleRadial:
      return "f, cx, cy, k";
    case MetricCameraModel::kRadial:
      return "f, cx, cy, k1, k2";
    case MetricCameraModel::kOpenCV:
      return "fx, fy, cx, cy, k1, k2, p1, p2";
  }
  return "";
}

std::vector<int> MetricCameraModelFocalIdxs(MetricCameraModel model) {
  if (model == MetricCameraModel::kPinhole || model == MetricCameraModel::kOpenCV) return {0, 1};
  return {0};
}

std::vector<int> MetricCameraModelPrincipalPointIdxs(MetricCameraModel model) {
  if (model == MetricCameraModel::kPinhole || model == MetricCameraModel::kOpenCV) return {2, 3};
  return {1, 2};
}

std::vector<int> MetricCameraModelExtraIdxs(MetricCameraModel model) {
  switch (model) {
    case MetricCameraModel::kPinhole:
      return {};
    case MetricCameraModel::kSimpleRadial:
      return {3};
    case MetricCameraModel::kRadial:
      return {3, 4};
    case MetricCameraModel::kOpenCV:
      return {4, 5, 6, 7};
  }
  return {};
}

namespace {

template <typename Model>
ceres::CostFunction* CreateCost(const Eigen::Vector2d& xy) {
  return new ceres::AutoDiffCostFunction<MetricReprojectionError<Model>, 2, 4, 3, 3,
                                         Model::kNumParams>(
      new MetricReprojectionError<Model>(xy));
}

}  // namespace

ceres::CostFunction* CreateMetricReprojectionCost(MetricCameraModel model,
                                                  const Eigen::Vector2d& xy) {
  switch (model) {
    case MetricCameraModel::kPinhole:
      return CreateCost<PinholeModel>(xy);
    case MetricCameraModel::kSimpleRadial:
      return CreateCost<SimpleRadialModel>(xy);
    case MetricCameraModel::kRadial:
      return CreateCost<RadialModel>(xy);
    case MetricCameraModel::kOpenCV:
      return CreateCost<OpenCVModel>(xy);
  }
  THROW_CHECK(false) << "unknown camera model " << static_cast<int>(model);
  return nullptr;
}

// ---------------------------------------------------------------------------
// MetricCamera.

Eigen::Vector2d MetricCamera::WorldToImage(const Eigen::Vector2d& uv) const {
  THROW_CHECK_EQ(static_cast<int>(params.size()), MetricCameraModelNumParams(model));
  Eigen::Vector2d xy;
  const double u = uv(0), v = uv(1);
  switch (model) {
    case MetricCameraModel::kPinhole:
      PinholeModel::WorldToImage(params.data(), u, v, &xy(0), &xy(1));
      break;
    case MetricCameraModel::kSimpleRadial:
      SimpleRadialModel::WorldToImage(params.data(), u, v, &xy(0), &xy(1));
      break;
    case MetricCameraModel::kRadial:
      RadialModel::WorldToImage(params.data(), u, v, &xy(0), &xy(1));
      break;
    case MetricCameraModel::kOpenCV:
      OpenCVModel::WorldToImage(params.data(), u, v, &xy(0), &xy(1));
      break;
  }
  return xy;
}

Eigen::Vector2d MetricCamera::CamToImage(const Eigen::Vector3d& x_cam) const {
  return WorldToImage(x_cam.hnormalized());
}

double MetricCamera::FocalLengthX() const { return params.at(0); }
double MetricCamera::FocalLengthY() const {
  return params.at(MetricCameraModelFocalIdxs(model).back());
}
double MetricCamera::PrincipalPointX() const {
  return params.at(MetricCameraModelPrincipalPointIdxs(model)[0]);
}
double MetricCamera::PrincipalPointY() const {
  return params.at(MetricCameraModelPrincipalPointIdxs(model)[1]);
}

std::vector<double> MetricCamera::ExtraParams() const {
  std::vector<double> extra;
  for (int i : MetricCameraModelExtraIdxs(model)) extra.push_back(params.at(i));
  return extra;
}

Eigen::Matrix3d MetricCamera::K() const {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = FocalLengthX();
  K(1, 1) = FocalLengthY();
  K(0, 2) = PrincipalPointX();
  K(1, 2) = PrincipalPointY();
  return K;
}

std::string MetricCamera::ToString() const {
  std::ostringstream s;
  s.precision(10);
  s << MetricCameraModelName(model) << " " << static_cast<int>(model) << " "
    << width << "x" << height << " [" << MetricCameraModelParamsInfo(model) << "] = [";
  for (size_t i = 0; i < params.size(); ++i) s << (i ? ", " : "") << params[i];
  s << "]";
  return s.str();
}

bool MetricCamera::Check() const {
  if (static_cast<int>(params.size()) != MetricCameraModelNumParams(model)) return false;
  for (double p : params) {
    if (!std::isfinite(p)) return false;
  }
  return FocalLengthX() > 0 && FocalLengthY() > 0;
}

MetricCamera MetricCameraFromK(MetricCameraModel model, const Eigen::Matrix3d& K_in, int width,
                               int height, double* dropped_skew) {
  THROW_CHECK(K_in(2, 2) != 0) << "K(2,2) = 0";
  const Eigen::Matrix3d K = K_in / K_in(2, 2);
  MetricCamera camera;
  camera.model = model;
  camera.width = width;
  camera.height = height;
  camera.params.assign(MetricCameraModelNumParams(model), 0.0);
  const std::vector<int> focal = MetricCameraModelFocalIdxs(model);
  const std::vector<int> pp = MetricCameraModelPrincipalPointIdxs(model);
  if (focal.size() == 2) {
    camera.params[focal[0]] = K(0, 0);
    camera.params[focal[1]] = K(1, 1);
  } else {
    camera.params[focal[0]] = 0.5 * (K(0, 0) + K(1, 1));
  }
  camera.params[pp[0]] = K(0, 2);
  camera.params[pp[1]] = K(1, 2);
  if (dropped_skew) *dropped_skew = K(0, 1);
  return camera;
}

void MetricCameraToColmap(const MetricCamera& camera, int* model_id,
                          std::vector<double>* params) {
  THROW_CHECK(camera.Check()) << camera.ToString();
  *model_id = static_cast<int>(camera.model);
  *params = camera.params;
}

bool MetricCameraFromColmap(int model_id, const std::vector<double>& params, int width,
                            int height, MetricCamera* camera) {
  MetricCameraModel model;
  if (!MetricCameraModelFromId(model_id, &model)) return false;
  if (static_cast<int>(params.size()) != MetricCameraModelNumParams(model)) return false;
  camera->model = model;
  camera->width = width;
  camera->height = height;
  camera->params = params;
  return true;
}

// ---------------------------------------------------------------------------
// Reprojection errors.

MetricReconstruction MetricReconstructionFromSelfCalibration(
    const ProjectiveReconstruction& projective, const SelfCalibrationResult& result) {
  THROW_CHECK_EQ(static_cast<int>(result.metric_decompositions.size()), projective.num_views());
  MetricReconstruction r;
  for (int i = 0; i < projective.num_views(); ++i) {
    MetricView v;
    v.image_id = projective.views[i].image_id;
    v.name = projective.views[i].name;
    v.R = result.metric_decompositions[i].R;
    v.t = result.metric_decompositions[i].t;
    r.views.push_back(v);
  }
  r.points = result.metric_points;
  if (!projective.observations.empty()) {
    THROW_CHECK_EQ(static_cast<int>(r.points.size()), projective.num_points());
  }
  r.observations = projective.observations;
  return r;
}

std::vector<double> MetricReprojectionErrors(const MetricReconstruction& r,
                                             const MetricCamera& camera) {
  std::vector<double> errors(r.observations.size());
  for (size_t k = 0; k < r.observations.size(); ++k) {
    const auto& o = r.observations[k];
    const MetricView& view = r.views.at(o.view);
    const Eigen::Vector3d x = view.R * r.points.at(o.point) + view.t;
    errors[k] = x(2) > 0 ? (camera.CamToImage(x) - o.xy).norm()
                         : std::numeric_limits<double>::infinity();
  }
  return errors;
}

std::vector<double> MetricReprojectionErrors(const MetricReconstruction& r,
                                             const Eigen::Matrix3d& K) {
  std::vector<double> errors(r.observations.size());
  for (size_t k = 0; k < r.observations.size(); ++k) {
    const auto& o = r.observations[k];
    const MetricView& view = r.views.at(o.view);
    const Eigen::Vector3d x = view.R * r.points.at(o.point) + view.t;
    // Depth is x(2) (K(2,:) = [0 0 K(2,2)]).
    errors[k] = x(2) > 0 ? ((K * x).hnormalized() - o.xy).norm()
                         : std::numeric_limits<double>::infinity();
  }
  return errors;
}

bool TriangulateMetricDlt(const MetricReconstruction& r, const Eigen::Matrix3d& K,
                          const std::vector<int>& observations, Eigen::Vector3d* X) {
  THROW_CHECK(X != nullptr);
  if (observations.size() < 2) return false;
  Eigen::MatrixXd A(2 * observations.size(), 4);
  for (size_t a = 0; a < observations.size(); ++a) {
    const auto& o = r.observations.at(observations[a]);
    const MetricView& v = r.views.at(o.view);
    Eigen::Matrix<double, 3, 4> P;
    P << v.R, v.t;
    P = K * P;
    A.row(2 * a) = o.xy.x() * P.row(2) - P.row(0);
    A.row(2 * a + 1) = o.xy.y() * P.row(2) - P.row(1);
    A.row(2 * a).normalize();
    A.row(2 * a + 1).normalize();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d Xh = svd.matrixV().col(3);
  if (!(std::abs(Xh(3)) >= 1e-12 * Xh.norm()) || !Xh.allFinite()) return false;
  *X = Xh.head<3>() / Xh(3);
  return true;
}

std::vector<char> LongestTrackPoints(const MetricReconstruction& r, int num_points,
                                     int min_observations_per_view) {
  const int n = r.num_points();
  std::vector<int> track(n, 0);
  std::vector<std::vector<int>> seen_by(r.num_views());
  for (const auto& o : r.observations) {
    ++track[o.point];
    seen_by[o.view].push_back(o.point);
  }
  std::vector<int> order(n);
  for (int j = 0; j < n; ++j) order[j] = j;
  auto longer = [&track](int a, int b) { return track[a] != track[b] ? track[a] > track[b] : a < b; };
  std::sort(order.begin(), order.end(), longer);
  std::vector<char> chosen(n, 0);
  for (int k = 0; k < std::min(num_points, n); ++k) chosen[order[k]] = 1;
  for (auto& pts : seen_by) {
    int have = 0;
    for (int j : pts) have += chosen[j];
    if (have >= min_observations_per_view) continue;
    std::sort(pts.begin(), pts.end(), longer);
    for (int j : pts) {
      if (have >= min_observations_per_view) break;
      if (!chosen[j]) {
        chosen[j] = 1;
        ++have;
      }
    }
  }
  return chosen;
}

// ---------------------------------------------------------------------------
// Options and summary.

bool ChooseMetricGauge(const MetricReconstruction& r, const std::vector<int>& view_count,
                       MetricGauge* gauge) {
  THROW_CHECK(gauge != nullptr);
  THROW_CHECK_EQ(static_cast<int>(view_count.size()), r.num_views());
  *gauge = MetricGauge();
  int ref = -1, sv = -1;
  for (int i = 0; i < r.num_views() && ref < 0; ++i) {
    if (view_count[i] > 0) ref = i;
  }
  if (ref < 0) return false;
  const Eigen::Vector3d c_ref = r.views[ref].Center();
  double best = -1.0;
  for (int i = 0; i < r.num_views(); ++i) {
    if (i == ref || view_count[i] == 0) continue;
    const double d = (r.views[i].Center() - c_ref).norm();
    if (d > best) {
      best = d;
      sv = i;
    }
  }
  if (sv < 0) return false;
  gauge->reference_view = ref;
  gauge->scale_view = sv;
  (r.views[sv].R * (c_ref - r.views[sv].Center())).cwiseAbs().maxCoeff(&gauge->scale_coordinate);
  return true;
}

std::vector<int> MetricBundleAdjustmentHeldParams(const MetricBundleAdjustmentOptions& options,
                                                  MetricCameraModel model) {
  std::vector<int> held;
  if (!options.refine_focal) {
    for (int i : MetricCameraModelFocalIdxs(model)) held.push_back(i);
  }
  if (!options.refine_principal_point) {
    for (int i : MetricCameraModelPrincipalPointIdxs(model)) held.push_back(i);
  }
  const std::vector<int> extra = MetricCameraModelExtraIdxs(model);
  if (!options.refine_distortion) {
    held.insert(held.end(), extra.begin(), extra.end());
  } else {
    for (int k : options.fixed_distortion_params) {
      THROW_CHECK(k >= 0 && k < static_cast<int>(extra.size()));
      held.push_back(extra[k]);
    }
  }
  std::sort(held.begin(), held.end());
  held.erase(std::unique(held.begin(), held.end()), held.end());
  return held;
}

bool MetricBundleAdjustmentOptions::Check() const {
  MetricCameraModel m;
  return MetricCameraModelFromId(static_cast<int>(camera_model), &m) && loss_scale_px > 0 &&
         min_track_length >= 2 && max_num_iterations >= 0 && function_tolerance >= 0 &&
         first_pass_function_tolerance >= 0 && warmup_num_points >= 0 &&
         warmup_min_rms_px >= 0 && warmup_min_observations_per_view >= 0 &&
         gradient_tolerance >= 0 && parameter_tolerance >= 0 && max_views_sparse_schur >= 0;
}

std::string MetricBundleAdjustmentSummary::Summary() const {
  std::ostringstream s;
  s << "metric BA: " << (success ? "success" : "failure") << " (" << termination_type
    << "); RMS " << input_rms_px << " px with skew " << dropped_skew << " -> "
    << initial_rms_px << " px without (median " << initial_median_px << ") -> "
    << first_pass_rms_px
    << (first_pass_num_behind > 0 ? StrCat(" (", first_pass_num_behind, " behind their camera)")
                                  : std::string())
    << " -> " << final_rms_px << " px (median " << final_median_px
    << "); " << num_views << " views, " << num_observations_kept << "/"
    << num_observations_input << " observations and " << num_points_kept << "/"
    << num_points_input << " points kept; " << num_iterations << " iterations ("
    << (num_iterations_warmup > 0
            ? StrCat("warm-up ", num_iterations_warmup, " on ", num_points_warmup, " points + ")
            : std::string())
    << num_iterations_first_pass << " + " << num_iterations_final_pass << "); " << seconds
    << " s; params [";
  for (size_t i = 0; i < final_params.size(); ++i) s << (i ? ", " : "") << final_params[i];
  s << "]";
  if (!success) s << "; " << message;
  return s.str();
}

// ---------------------------------------------------------------------------
// The BA.

namespace {

double Rms(const std::vector<double>& e) {
  if (e.empty()) return 0.0;
  double s = 0.0;
  for (double x : e) s += x * x;
  return std::sqrt(s / e.size());
}

double Median(std::vector<double> e) {
  if (e.empty()) return 0.0;
  const size_t mid = e.size() / 2;
  std::nth_element(e.begin(), e.begin() + mid, e.end());
  double m = e[mid];
  if (e.size() % 2 == 0) m = 0.5 * (m + *std::max_element(e.begin(), e.begin() + mid));
  return m;
}

// Keeps the observations with keep[k], then drops the points with fewer than
// min_track observations; re-indexes. *index maps current -> new point index
// (-1 removed). Returns the number of points removed.
int Compact(const std::vector<char>& keep, int min_track, MetricReconstruction* r,
            std::vector<int>* index) {
  std::vector<int> count(r->num_points(), 0);
  for (size_t k = 0; k < r->observations.size(); ++k) {
    if (keep[k]) ++count[r->observations[k].point];
  }
  index->assign(r->num_points(), -1);
  std::vector<Eigen::Vector3d> points;
  for (int j = 0; j < r->num_points(); ++j) {
    if (count[j] >= min_track) {
      (*index)[j] = static_cast<int>(points.size());
      points.push_back(r->points[j]);
    }
  }
  const int removed = r->num_points() - static_cast<int>(points.size());
  std::vector<ProjectiveObservation> observations;
  observations.reserve(r->observations.size());
  for (size_t k = 0; k < r->observations.size(); ++k) {
    if (!keep[k] || (*index)[r->observations[k].point] < 0) continue;
    ProjectiveObservation o = r->observations[k];
    o.point = (*index)[o.point];
    observations.push_back(o);
  }
  r->points = std::move(points);
  r->observations = std::move(observations);
  return removed;
}

struct Poses {
  std::vector<Eigen::Vector4d> qvec;  // w, x, y, z
  std::vector<Eigen::Vector3d> tvec;
};

Poses ToPoses(const MetricReconstruction& r) {
  Poses p;
  for (const MetricView& v : r.views) {
    Eigen::Quaterniond q(v.R);
    q.normalize();
    p.qvec.emplace_back(q.w(), q.x(), q.y(), q.z());
    p.tvec.push_back(v.t);
  }
  return p;
}

void FromPoses(const Poses& p, MetricReconstruction* r) {
  for (int i = 0; i < r->num_views(); ++i) {
    const Eigen::Vector4d& q = p.qvec[i];
    r->views[i].R = Eigen::Quaterniond(q(0), q(1), q(2), q(3)).normalized().toRotationMatrix();
    r->views[i].t = p.tvec[i];
  }
}

struct PassResult {
  bool usable = false;
  int iterations = 0;
  std::string termination_type;
  std::string message;
  int reference_view = -1, scale_view = -1, scale_coordinate = -1;
};

PassResult RunPass(const MetricBundleAdjustmentOptions& options, bool robust,
                   double function_tolerance, MetricReconstruction* r, Poses* poses,
                   MetricCamera* camera) {
  PassResult result;
  const int m = r->num_views(), n = r->num_points();
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::unique_ptr<ceres::LossFunction> loss;
  if (robust) {
    if (options.loss == MetricBundleAdjustmentOptions::Loss::kHuber) {
      loss.reset(new ceres::HuberLoss(options.loss_scale_px));
    } else if (options.loss == MetricBundleAdjustmentOptions::Loss::kCauchy) {
      loss.reset(new ceres::CauchyLoss(options.loss_scale_px));
    }
  }
  std::vector<int> view_count(m, 0);
  std::vector<char> point_used(n, 0);
  double* params = camera->params.data();
  for (const auto& o : r->observations) {
    problem.AddResidualBlock(CreateMetricReprojectionCost(camera->model, o.xy), loss.get(),
                             poses->qvec[o.view].data(), poses->tvec[o.view].data(),
                             r->points[o.point].data(), params);
    ++view_count[o.view];
    point_used[o.point] = 1;
  }

  // Gauge (see the header): reference pose constant, one tvec coordinate of the
  // view farthest from it constant.
  MetricGauge gauge;
  THROW_CHECK(ChooseMetricGauge(*r, view_count, &gauge));
  result.reference_view = gauge.reference_view;
  result.scale_view = gauge.scale_view;
  result.scale_coordinate = gauge.scale_coordinate;
  const int ref = result.reference_view;
  const int sv = result.scale_view;

  ceres::ParameterBlockOrdering* ordering = new ceres::ParameterBlockOrdering;
  for (int j = 0; j < n; ++j) {
    if (point_used[j]) ordering->AddElementToGroup(r->points[j].data(), 0);
  }
  for (int i = 0; i < m; ++i) {
    if (view_count[i] == 0) continue;
    ordering->AddElementToGroup(poses->qvec[i].data(), 1);
    ordering->AddElementToGroup(poses->tvec[i].data(), 1);
    if (i == ref) {
      problem.SetParameterBlockConstant(poses->qvec[i].data());
      problem.SetParameterBlockConstant(poses->tvec[i].data());
    } else {
      problem.SetManifold(poses->qvec[i].data(), new ceres::QuaternionManifold());
      if (i == sv) {
        problem.SetManifold(poses->tvec[i].data(),
                            new ceres::SubsetManifold(3, {result.scale_coordinate}));
      }
    }
  }
  ordering->AddElementToGroup(params, 1);

  const std::vector<int> constant = MetricBundleAdjustmentHeldParams(options, camera->model);
  const int num_params = static_cast<int>(camera->params.size());
  if (static_cast<int>(constant.size()) == num_params) {
    problem.SetParameterBlockConstant(params);
  } else if (!constant.empty()) {
    problem.SetManifold(params, new ceres::SubsetManifold(num_params, constant));
  }

  BundleAdjustmentSolverSettings settings;
  settings.num_views = m;
  settings.max_views_sparse_schur = options.max_views_sparse_schur;
  settings.max_num_iterations = options.max_num_iterations;
  settings.function_tolerance = function_tolerance;
  settings.gradient_tolerance = options.gradient_tolerance;
  settings.parameter_tolerance = options.parameter_tolerance;
  settings.num_threads = options.num_threads;
  settings.verbose = options.verbose;
  ceres::Solver::Options so = BundleAdjustmentSolverOptions(settings, ordering);
  std::string error;
  if (!so.IsValid(&error)) {
    result.message = "invalid Ceres options: " + error;
    result.termination_type = "FAILURE";
    return result;
  }
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  result.usable = summary.IsSolutionUsable();
  result.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  result.termination_type = ceres::TerminationTypeToString(summary.termination_type);
  result.message = summary.message;
  return result;
}

// One point re-estimated with the poses and the camera held: the start is
// the one of *X (its position before the warm-up) and `dlt` (if given) of
// lower robust cost, then iteratively reweighted Gauss-Newton with
// Levenberg-Marquardt damping on the Cauchy loss of scale `scale_px` (the
// weights 1 / (1 + r^2 / scale^2); a step is taken only if it lowers the
// robust cost with the point in front of every camera; the camera's full
// model, central-difference Jacobian), at most 10 steps.
void RefineMetricPoint(const MetricReconstruction& r, const MetricCamera& cam,
                       const std::vector<int>& obs, double scale_px, const Eigen::Vector3d* dlt,
                       Eigen::Vector3d* X) {
  const int k = static_cast<int>(obs.size());
  const double s2 = scale_px * scale_px;
  auto residuals = [&](const Eigen::Vector3d& Y, Eigen::VectorXd* e) {
    e->resize(2 * k);
    for (int i = 0; i < k; ++i) {
      const auto& o = r.observations[obs[i]];
      const MetricView& v = r.views[o.view];
      const Eigen::Vector3d x = v.R * Y + v.t;
      if (!(x(2) > 0)) return false;
      e->segment<2>(2 * i) = cam.CamToImage(x) - o.xy;
    }
    return e->allFinite();
  };
  auto robust_cost = [&](const Eigen::VectorXd& e) {
    double c = 0.0;
    for (int i = 0; i < k; ++i) c += s2 * std::log1p(e.segment<2>(2 * i).squaredNorm() / s2);
    return c;
  };
  Eigen::VectorXd e, ep, em;
  double cost = residuals(*X, &e) ? robust_cost(e) : std::numeric_limits<double>::infinity();
  if (dlt != nullptr && residuals(*dlt, &ep)) {
    const double c = robust_cost(ep);
    if (c < cost) {
      *X = *dlt;
      e = ep;
      cost = c;
    }
  }
  if (!std::isfinite(cost)) return;
  double lambda = 1e-4;
  Eigen::MatrixXd J(2 * k, 3);
  Eigen::VectorXd w(2 * k);
  for (int it = 0; it < 10; ++it) {
    for (int c = 0; c < 3; ++c) {
      const double h = 1e-6 * (1.0 + std::abs((*X)(c)));
      Eigen::Vector3d Xp = *X, Xm = *X;
      Xp(c) += h;
      Xm(c) -= h;
      if (!residuals(Xp, &ep) || !residuals(Xm, &em)) return;
      J.col(c) = (ep - em) / (2.0 * h);
    }
    for (int i = 0; i < k; ++i) {
      w.segment<2>(2 * i).setConstant(1.0 / (1.0 + e.segment<2>(2 * i).squaredNorm() / s2));
    }
    const Eigen::Matrix3d JtJ = J.transpose() * w.asDiagonal() * J;
    const Eigen::Vector3d g = J.transpose() * w.cwiseProduct(e);
    bool improved = false;
    for (int tries = 0; tries < 5 && !improved; ++tries, lambda *= 10.0) {
      Eigen::Matrix3d A = JtJ;
      A.diagonal() *= 1.0 + lambda;
      const Eigen::Vector3d d = A.ldlt().solve(-g);
      const Eigen::Vector3d Y = *X + d;
      if (!d.allFinite() || !residuals(Y, &ep)) continue;
      const double c1 = robust_cost(ep);
      if (c1 < cost) {
        improved = true;
        const bool small = cost - c1 <= 1e-10 * cost;
        *X = Y;
        e = ep;
        cost = c1;
        lambda = std::max(1e-8, lambda * 0.1);
        if (small) return;
      }
    }
    if (!improved) return;
  }
}

// The warm-up (MetricBundleAdjustmentOptions::warmup_num_points): the robust
// pass on the longest tracks, then the other points re-estimated from its
// poses (RefineMetricPoint). *r and *camera are left as they were when the
// subset has no gauge or its pass fails (then summary->num_iterations_warmup
// stays 0).
void WarmUp(const MetricBundleAdjustmentOptions& options, bool robust, MetricReconstruction* r,
            MetricCamera* camera, MetricBundleAdjustmentSummary* summary, std::string* report) {
  const std::vector<char> chosen = LongestTrackPoints(*r, options.warmup_num_points,
                                                      options.warmup_min_observations_per_view);
  std::vector<char> keep(r->observations.size());
  for (size_t k = 0; k < keep.size(); ++k) keep[k] = chosen[r->observations[k].point];
  MetricReconstruction sub = *r;
  std::vector<int> sub_index;
  Compact(keep, 1, &sub, &sub_index);
  std::vector<int> sub_views(sub.num_views(), 0);
  for (const auto& o : sub.observations) ++sub_views[o.view];
  MetricGauge gauge;
  if (!ChooseMetricGauge(sub, sub_views, &gauge)) return;
  Poses poses = ToPoses(sub);
  MetricCamera cam = *camera;
  const PassResult w =
      RunPass(options, robust, options.first_pass_function_tolerance, &sub, &poses, &cam);
  if (!w.usable || !cam.Check()) return;
  FromPoses(poses, &sub);
  summary->num_iterations_warmup = w.iterations;
  summary->num_points_warmup = sub.num_points();
  *report = StrCat("warm-up on ", sub.num_points(), " points: ", w.termination_type, ": ",
                   w.message, "; ");
  r->views = sub.views;
  *camera = cam;
  std::vector<std::vector<int>> obs_of(r->num_points());
  for (size_t k = 0; k < r->observations.size(); ++k) {
    obs_of[r->observations[k].point].push_back(static_cast<int>(k));
  }
  const Eigen::Matrix3d K = cam.K();
  for (int j = 0; j < r->num_points(); ++j) {
    if (sub_index[j] >= 0) {
      r->points[j] = sub.points[sub_index[j]];
      continue;
    }
    Eigen::Vector3d X;
    const bool dlt = TriangulateMetricDlt(*r, K, obs_of[j], &X);
    RefineMetricPoint(*r, cam, obs_of[j], options.loss_scale_px, dlt ? &X : nullptr, &r->points[j]);
  }
}

// The BA from *camera; input errors with *K_input when given (the self-calibrated
// K with skew), else with *camera.
bool BundleAdjustImpl(const MetricBundleAdjustmentOptions& options,
                      const Eigen::Matrix3d* K_input, MetricReconstruction* reconstruction,
                      MetricCamera* camera, MetricBundleAdjustmentSummary* summary,
                      std::vector<int>* new_point_index) {
  THROW_CHECK(options.Check());
  THROW_CHECK(reconstruction != nullptr && camera != nullptr && summary != nullptr);
  Timer timer;
  MetricBundleAdjustmentSummary& s = *summary;
  s.termination_type = "FAILURE";
  s.initial_params = camera->params;
  s.num_observations_input = static_cast<int>(reconstruction->observations.size());
  s.num_points_input = reconstruction->num_points();
  auto fail = [&](const std::string& message) {
    s.success = false;
    s.message = message;
    s.seconds = timer.ElapsedSeconds();
    return false;
  };
  if (!camera->Check()) return fail("invalid camera: " + camera->ToString());
  const MetricReconstruction& in = *reconstruction;
  for (const auto& o : in.observations) {
    THROW_CHECK(o.view >= 0 && o.view < in.num_views()) << "observation view " << o.view;
    THROW_CHECK(o.point >= 0 && o.point < in.num_points()) << "observation point " << o.point;
    if (!o.xy.allFinite()) return fail("non-finite observation");
  }
  for (const auto& v : in.views) {
    if (!v.R.allFinite() || !v.t.allFinite()) return fail("non-finite pose");
  }
  for (const auto& X : in.points) {
    if (!X.allFinite()) return fail("non-finite point");
  }

  // Work on a copy: the input is untouched on failure.
  MetricReconstruction r = in;
  MetricCamera cam = *camera;
  std::vector<int> index(in.num_points());
  for (int j = 0; j < in.num_points(); ++j) index[j] = j;
  auto compose = [&index](const std::vector<int>& step) {
    for (int& j : index) j = j < 0 ? -1 : step[j];
  };

  // Observations behind their camera cannot be used; short tracks neither.
  {
    const std::vector<double> e = MetricReprojectionErrors(r, cam);
    std::vector<char> keep(e.size());
    for (size_t k = 0; k < e.size(); ++k) keep[k] = std::isfinite(e[k]);
    const int before = static_cast<int>(r.observations.size());
    std::vector<int> step;
    s.num_points_removed += Compact(keep, options.min_track_length, &r, &step);
    compose(step);
    s.num_observations_removed += before - static_cast<int>(r.observations.size());
  }
  std::vector<int> view_count(r.num_views(), 0);
  for (const auto& o : r.observations) ++view_count[o.view];
  s.num_views = static_cast<int>(std::count_if(view_count.begin(), view_count.end(),
                                               [](int c) { return c > 0; }));
  if (s.num_views < 2) {
    return fail(StrCat("fewer than 2 views with observations in front of them and tracks of >= ",
                       options.min_track_length, " (", s.num_views, ")"));
  }

  {
    const std::vector<double> e0 =
        K_input ? MetricReprojectionErrors(r, *K_input) : MetricReprojectionErrors(r, cam);
    s.input_rms_px = Rms(e0);
    s.input_median_px = Median(e0);
    const std::vector<double> e1 = MetricReprojectionErrors(r, cam);
    s.initial_rms_px = Rms(e1);
    s.initial_median_px = Median(e1);
  }

  std::string report;
  const bool robust_first = options.loss != MetricBundleAdjustmentOptions::Loss::kTrivial;
  if (options.warmup_num_points > 0 && r.num_points() > 2 * options.warmup_num_points &&
      s.initial_rms_px > options.warmup_min_rms_px) {
    WarmUp(options, robust_first, &r, &cam, &s, &report);
  }

  Poses poses = ToPoses(r);
  const bool two_passes = options.outlier_threshold_px > 0;
  // After a warm-up, the robust first pass on all points is not run: its
  // task (bringing the inliers within outlier_threshold_px for the removal)
  // is done, and on a flat valley of the cost (a K poorly determined by the
  // data) it crawled for tens of iterations at its tolerance (strecha
  // entry-P10: 48 iterations on 16k points after a 32-iteration warm-up) to
  // move K by ~1 px, which the final pass does as well.
  const bool skip_first_pass = two_passes && s.num_iterations_warmup > 0;
  PassResult pass;
  if (skip_first_pass) {
    pass.usable = true;
    pass.termination_type = "SKIPPED";
    pass.message = "after the warm-up";
  } else {
    pass = RunPass(options, robust_first,
                   two_passes ? options.first_pass_function_tolerance : options.function_tolerance,
                   &r, &poses, &cam);
  }
  s.num_iterations_first_pass = pass.iterations;
  report += StrCat("pass 1: ", pass.termination_type, ": ", pass.message);
  if (!pass.usable) {
    s.termination_type = pass.termination_type;
    return fail(report);
  }
  FromPoses(poses, &r);
  {
    const std::vector<double> e = MetricReprojectionErrors(r, cam);
    std::vector<double> in_front;  // the errors behind the camera are +inf
    std::copy_if(e.begin(), e.end(), std::back_inserter(in_front),
                 [](double x) { return std::isfinite(x); });
    s.first_pass_rms_px = Rms(in_front);
    s.first_pass_num_behind = static_cast<int>(e.size() - in_front.size());
    if (two_passes) {
      std::vector<char> keep(e.size());
      for (size_t k = 0; k < e.size(); ++k) keep[k] = e[k] <= options.outlier_threshold_px;
      const int before = static_cast<int>(r.observations.size());
      std::vector<int> step;
      s.num_points_removed += Compact(keep, options.min_track_length, &r, &step);
      compose(step);
      s.num_observations_removed += before - static_cast<int>(r.observations.size());
    }
  }
  if (two_passes) {
    std::fill(view_count.begin(), view_count.end(), 0);
    for (const auto& o : r.observations) ++view_count[o.view];
    s.num_views = static_cast<int>(std::count_if(view_count.begin(), view_count.end(),
                                                 [](int c) { return c > 0; }));
    if (s.num_views < 2) {
      return fail(StrCat("fewer than 2 views left after removing the observations above ",
                         options.outlier_threshold_px, " px"));
    }
    poses = ToPoses(r);
    const bool robust = !options.final_pass_trivial_loss &&
                        options.loss != MetricBundleAdjustmentOptions::Loss::kTrivial;
    pass = RunPass(options, robust, options.function_tolerance, &r, &poses, &cam);
    s.num_iterations_final_pass = pass.iterations;
    report += StrCat("; pass 2: ", pass.termination_type, ": ", pass.message);
    if (!pass.usable) {
      s.termination_type = pass.termination_type;
      return fail(report);
    }
    FromPoses(poses, &r);
  }
  s.termination_type = pass.termination_type;
  s.gauge_reference_view = pass.reference_view;
  s.gauge_scale_view = pass.scale_view;
  s.gauge_scale_coordinate = pass.scale_coordinate;
  s.num_iterations =
      s.num_iterations_warmup + s.num_iterations_first_pass + s.num_iterations_final_pass;
  {
    const std::vector<double> e = MetricReprojectionErrors(r, cam);
    s.final_rms_px = Rms(e);
    s.final_median_px = Median(e);
  }
  if (!cam.Check()) return fail("the refined camera is invalid: " + cam.ToString());
  s.num_observations_kept = static_cast<int>(r.observations.size());
  s.num_points_kept = r.num_points();
  s.final_params = cam.params;
  s.message = report;
  s.success = true;
  *reconstruction = std::move(r);
  *camera = cam;
  if (new_point_index) *new_point_index = index;
  s.seconds = timer.ElapsedSeconds();
  return true;
}

}  // namespace

bool MetricBundleAdjustCamera(const MetricBundleAdjustmentOptions& options,
                              MetricReconstruction* reconstruction, MetricCamera* camera,
                              MetricBundleAdjustmentSummary* summary,
                              std::vector<int>* new_point_index) {
  THROW_CHECK(summary != nullptr);
  *summary = MetricBundleAdjustmentSummary();
  return BundleAdjustImpl(options, nullptr, reconstruction, camera, summary, new_point_index);
}

bool MetricBundleAdjust(const MetricBundleAdjustmentOptions& options, const Eigen::Matrix3d& K,
                        int width, int height, MetricReconstruction* reconstruction,
                        MetricCamera* camera, MetricBundleAdjustmentSummary* summary,
                        std::vector<int>* new_point_index) {
  THROW_CHECK(options.Check());
  THROW_CHECK(summary != nullptr && camera != nullptr);
  *summary = MetricBundleAdjustmentSummary();
  if (!K.allFinite() || K(2, 2) == 0 || K(0, 0) / K(2, 2) <= 0 || K(1, 1) / K(2, 2) <= 0) {
    summary->message = "invalid K (non-finite or non-positive focal lengths)";
    summary->termination_type = "FAILURE";
    return false;
  }
  const Eigen::Matrix3d Kn = K / K(2, 2);
  MetricCamera start = MetricCameraFromK(options.camera_model, Kn, width, height,
                                         &summary->dropped_skew);
  if (MetricCameraModelFocalIdxs(options.camera_model).size() == 1) {
    summary->dropped_focal_difference = Kn(0, 0) - Kn(1, 1);
  }
  const bool ok =
      BundleAdjustImpl(options, &Kn, reconstruction, &start, summary, new_point_index);
  if (ok) *camera = start;
  return ok;
}

}  // namespace quarch

// Metric bundle adjustment (Ceres) of the self-calibrated reconstruction, with
// one camera shared by every view in one of COLMAP's camera models, exactly as
// COLMAP 3.8 defines them (src/base/camera_models.h):
//
//   PINHOLE        (id 1)  fx, fy, cx, cy
//   SIMPLE_RADIAL  (id 2)  f, cx, cy, k
//   RADIAL         (id 3)  f, cx, cy, k1, k2
//   OPENCV         (id 4)  fx, fy, cx, cy, k1, k2, p1, p2
//
// World to image (COLMAP's BundleAdjustmentCostFunction + WorldToImage):
// x_cam = R X + t, u = x_cam(0) / x_cam(2), v = x_cam(1) / x_cam(2),
// (du, dv) = Distortion(u, v), x = fx (u + du) + cx, y = fy (v + dv) + cy, with
//   SIMPLE_RADIAL: du = u k r2,  dv = v k r2,  r2 = u^2 + v^2
//   RADIAL:        radial = k1 r2 + k2 r2^2, du = u radial, dv = v radial
//   OPENCV:        du = u radial + 2 p1 u v + p2 (r2 + 2 u^2),
//                  dv = v radial + 2 p2 u v + p1 (r2 + 2 v^2).
// Pixel convention: COLMAP's (the centre of the top-left pixel is (0.5, 0.5));
// the observations and the principal point must use the same one.
//
// COLMAP's models have no skew. The camera is initialised from the
// self-calibrated K = [fx s cx; 0 fy cy; 0 0 1] by dropping s (reported, with
// the reprojection error before and after dropping it), with
// f = (fx + fy) / 2 for the one-focal models (SIMPLE_RADIAL, RADIAL) and zero
// distortion.
//
// Parametrisation: per view a unit quaternion (w, x, y, z), COLMAP's qvec order,
// on ceres::QuaternionManifold, and a translation; per point a Euclidean
// 3-vector; one intrinsics block (subsets held constant by the refine_* flags).
//
// Gauge (7-dof similarity): the pose of a reference view is held constant
// (6 dof), and for the scale one coordinate of the translation of a second view
// is held constant: with the reference pose fixed, the remaining gauge is a
// scaling s about the reference centre C_r, under which
//   t_j -> s t_j + (1 - s) (-R_j C_r),
// so fixing coordinate k of t_j fixes s whenever (R_j (C_r - C_j))_k != 0; k is
// the coordinate of largest magnitude of that baseline in view j's frame, and
// j the view (with observations) farthest from C_r. The reference is the first
// view with observations. (COLMAP's incremental mapper does the same with the
// first two registered images.)
//
// Passes (COLMAP's manner): a robust pass (Huber or Cauchy of scale
// loss_scale_px), then removal of the observations whose reprojection error
// exceeds outlier_threshold_px or whose depth is not positive, and of the points
// left with fewer than min_track_length observations, then a final pass.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <ceres/rotation.h>

#include <cstdint>
#include <string>
#include <vector>

#include "projective/projective_reconstruction.h"

namespace ceres {
class CostFunction;
}

namespace quarch {

struct SelfCalibrationResult;

// The camera models of the metric BA, with COLMAP's model ids.
enum class MetricCameraModel : int {
  kPinhole = 1,
  kSimpleRadial = 2,
  kRadial = 3,
  kOpenCV = 4,
};

// COLMAP's names: "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV".
const char* MetricCameraModelName(MetricCameraModel model);
// Parses COLMAP's name (exact, upper case). False if it is not one of the four.
bool MetricCameraModelFromName(const std::string& name, MetricCameraModel* model);
// From COLMAP's model id. False for other ids (e.g. SIMPLE_PINHOLE 0).
bool MetricCameraModelFromId(int model_id, MetricCameraModel* model);
int MetricCameraModelNumParams(MetricCameraModel model);
// COLMAP's params_info, e.g. "f, cx, cy, k".
const char* MetricCameraModelParamsInfo(MetricCameraModel model);
// Indices of the focal length(s), principal point and distortion parameters in
// the params vector (COLMAP's focal_length_idxs etc.).
std::vector<int> MetricCameraModelFocalIdxs(MetricCameraModel model);
std::vector<int> MetricCameraModelPrincipalPointIdxs(MetricCameraModel model);
std::vector<int> MetricCameraModelExtraIdxs(MetricCameraModel model);

// The four models as compile-time types (for the Ceres cost functions).
// WorldToImage(params, u, v, x, y) is COLMAP's; Distortion is COLMAP's.
struct PinholeModel {
  static constexpr MetricCameraModel kModel = MetricCameraModel::kPinhole;
  static constexpr int kNumParams = 4;
  template <typename T>
  static void WorldToImage(const T* params, const T& u, const T& v, T* x, T* y) {
    *x = params[0] * u + params[2];
    *y = params[1] * v + params[3];
  }
};

struct SimpleRadialModel {
  static constexpr MetricCameraModel kModel = MetricCameraModel::kSimpleRadial;
  static constexpr int kNumParams = 4;
  template <typename T>
  static void Distortion(const T* extra, const T& u, const T& v, T* du, T* dv) {
    const T r2 = u * u + v * v;
    const T radial = extra[0] * r2;
    *du = u * radial;
    *dv = v * radial;
  }
  template <typename T>
  static void WorldToImage(const T* params, const T& u, const T& v, T* x, T* y) {
    T du, dv;
    Distortion(params + 3, u, v, &du, &dv);
    *x = params[0] * (u + du) + params[1];
    *y = params[0] * (v + dv) + params[2];
  }
};

struct RadialModel {
  static constexpr MetricCameraModel kModel = MetricCameraModel::kRadial;
  static constexpr int kNumParams = 5;
  template <typename T>
  static void Distortion(const T* extra, const T& u, const T& v, T* du, T* dv) {
    const T r2 = u * u + v * v;
    const T radial = extra[0] * r2 + extra[1] * r2 * r2;
    *du = u * radial;
    *dv = v * radial;
  }
  template <typename T>
  static void WorldToImage(const T* params, const T& u, const T& v, T* x, T* y) {
    T du, dv;
    Distortion(params + 3, u, v, &du, &dv);
    *x = params[0] * (u + du) + params[1];
    *y = params[0] * (v + dv) + params[2];
  }
};

struct OpenCVModel {
  static constexpr MetricCameraModel kModel = MetricCameraModel::kOpenCV;
  static constexpr int kNumParams = 8;
  template <typename T>
  static void Distortion(const T* extra, const T& u, const T& v, T* du, T* dv) {
    const T& k1 = extra[0];
    const T& k2 = extra[1];
    const T& p1 = extra[2];
    const T& p2 = extra[3];
    const T u2 = u * u;
    const T uv = u * v;
    const T v2 = v * v;
    const T r2 = u2 + v2;
    const T radial = k1 * r2 + k2 * r2 * r2;
    *du = u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * u2);
    *dv = v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * v2);
  }
  template <typename T>
  static void WorldToImage(const T* params, const T& u, const T& v, T* x, T* y) {
    T du, dv;
    Distortion(params + 4, u, v, &du, &dv);
    *x = params[0] * (u + du) + params[2];
    *y = params[1] * (v + dv) + params[3];
  }
};

// The reprojection residual of one observation, in pixels:
//   r = WorldToImage(params, u, v) - xy,  (u, v) = dehomogenised R(q) X + t.
// Parameter blocks: qvec (4, unit, w x y z), tvec (3), point (3), params.
template <typename Model>
struct MetricReprojectionError {
  explicit MetricReprojectionError(const Eigen::Vector2d& xy) : x(xy(0)), y(xy(1)) {}
  template <typename T>
  bool operator()(const T* qvec, const T* tvec, const T* point, const T* params,
                  T* residuals) const {
    T p[3];
    ceres::UnitQuaternionRotatePoint(qvec, point, p);
    p[0] += tvec[0];
    p[1] += tvec[1];
    p[2] += tvec[2];
    const T u = p[0] / p[2];
    const T v = p[1] / p[2];
    Model::WorldToImage(params, u, v, &residuals[0], &residuals[1]);
    residuals[0] -= T(x);
    residuals[1] -= T(y);
    return true;
  }
  double x, y;
};

// An autodiff cost function of MetricReprojectionError<model> (caller owns it).
ceres::CostFunction* CreateMetricReprojectionCost(MetricCameraModel model,
                                                  const Eigen::Vector2d& xy);

// One camera in one of the four models: COLMAP's params vector.
struct MetricCamera {
  MetricCameraModel model = MetricCameraModel::kPinhole;
  int width = 0;
  int height = 0;
  std::vector<double> params;

  // Normalised coordinates (u, v) = (X/Z, Y/Z) to pixels (COLMAP's WorldToImage).
  Eigen::Vector2d WorldToImage(const Eigen::Vector2d& uv) const;
  // x_cam (camera frame, Z > 0 in front) to pixels.
  Eigen::Vector2d CamToImage(const Eigen::Vector3d& x_cam) const;
  // The linear part [fx 0 cx; 0 fy cy; 0 0 1] (fx = fy = f for one-focal models).
  Eigen::Matrix3d K() const;
  double FocalLengthX() const;
  double FocalLengthY() const;
  double PrincipalPointX() const;
  double PrincipalPointY() const;
  // The distortion parameters (empty for PINHOLE).
  std::vector<double> ExtraParams() const;
  // "PINHOLE 1 [fx, fy, cx, cy] = [...]".
  std::string ToString() const;
  bool Check() const;  // size of params matches the model, all finite, focal > 0
};

// The camera of `model` initialised from K = [fx s cx; 0 fy cy; 0 0 1]
// (K(2,2) need not be 1: K is divided by it): s dropped, f = (fx + fy) / 2 for
// one-focal models, distortion zero. *dropped_skew (if given) = s.
MetricCamera MetricCameraFromK(MetricCameraModel model, const Eigen::Matrix3d& K, int width,
                               int height, double* dropped_skew = nullptr);

// COLMAP's model id and params vector (for the database and the sparse model;
// identical to camera.params, in COLMAP's order).
void MetricCameraToColmap(const MetricCamera& camera, int* model_id,
                          std::vector<double>* params);
// The inverse: false if model_id is not one of the four or the params size is wrong.
bool MetricCameraFromColmap(int model_id, const std::vector<double>& params, int width,
                            int height, MetricCamera* camera);

// A metric reconstruction: x_cam = R_i X + t_i, one shared camera.
struct MetricView {
  int64_t image_id = -1;  // COLMAP image_id, or -1
  std::string name;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d Center() const { return -R.transpose() * t; }
};

struct MetricReconstruction {
  std::vector<MetricView> views;
  std::vector<Eigen::Vector3d> points;
  // view, point, xy (pixels, COLMAP's convention), point2D_idx.
  std::vector<ProjectiveObservation> observations;

  int num_views() const { return static_cast<int>(views.size()); }
  int num_points() const { return static_cast<int>(points.size()); }
};

// Linear triangulation (Hartley & Zisserman, 2nd ed., Sec. 12.2, the
// homogeneous DLT, each row normalised) of the point seen in `observations`
// (indices into r.observations, >= 2) from the views' K [R | t]; K is the
// camera's linear part (distortion is not undone). False when the solution
// is at infinity. Depths are not checked (the caller's task).
bool TriangulateMetricDlt(const MetricReconstruction& r, const Eigen::Matrix3d& K,
                          const std::vector<int>& observations, Eigen::Vector3d* X);

// A mask over r's points: the num_points with the longest tracks (ties by
// index), then, for each view with fewer than min_observations_per_view
// observations of them, its longest-track points until it has (or has none
// left). The metric BA's warm-up subset; the metric registration's seed BA
// points (min_observations_per_view 0).
std::vector<char> LongestTrackPoints(const MetricReconstruction& r, int num_points,
                                     int min_observations_per_view);

// The metric reconstruction of a successful self-calibration: per view the
// R_i, t_i of result.metric_decompositions (P_i ~ K_i [R_i | t_i]), image_id and
// name from `projective`, points result.metric_points, observations those of
// `projective` (same point indices). The shared K for MetricBundleAdjust is
// result.K. Throws CheckError if the sizes disagree (views, or points when
// there are observations).
MetricReconstruction MetricReconstructionFromSelfCalibration(
    const ProjectiveReconstruction& projective, const SelfCalibrationResult& result);

// Reprojection error (pixels) of every observation; a non-positive depth gives
// +infinity.
std::vector<double> MetricReprojectionErrors(const MetricReconstruction& reconstruction,
                                             const MetricCamera& camera);
// The same with the linear camera K (with skew): x ~ K (R X + t).
std::vector<double> MetricReprojectionErrors(const MetricReconstruction& reconstruction,
                                             const Eigen::Matrix3d& K);

struct MetricBundleAdjustmentOptions {
  // Camera model of the output (COLMAP's). PINHOLE by default.
  MetricCameraModel camera_model = MetricCameraModel::kPinhole;
  // Which intrinsics are refined (the others are held at their initial value).
  bool refine_focal = true;
  bool refine_principal_point = true;
  bool refine_distortion = true;  // ignored for PINHOLE
  // With refine_distortion: distortion parameters (indices into the model's
  // extra parameters, e.g. 1, 2, 3 = k2, p1, p2 of OPENCV) held at their
  // initial value (e.g. 0), so that a two-focal OPENCV camera can carry only
  // the database model's radial terms.
  std::vector<int> fixed_distortion_params;
  enum class Loss { kTrivial, kHuber, kCauchy };
  // Loss of the first (robust) pass and its scale (px): residual norms below
  // it count quadratically.
  Loss loss = Loss::kHuber;
  double loss_scale_px = 2.0;
  // Observations with reprojection error above this (px) after the first pass
  // are removed, then a final pass. <= 0: no removal and no final pass.
  double outlier_threshold_px = 4.0;
  // The final pass uses the trivial (least-squares) loss when true, else `loss`.
  bool final_pass_trivial_loss = true;
  // Points with fewer observations are removed (before BA and after removal).
  int min_track_length = 2;
  // Warm-up: when there are more than 2 warmup_num_points points and the
  // input's RMS reprojection error (initial camera) is above
  // warmup_min_rms_px, the robust first pass runs on a subset of the points
  // only: the warmup_num_points with the longest tracks, plus, for a view seen by
  // fewer than warmup_min_observations_per_view of their observations, its
  // longest-track points until it is (or until it has none left). The other
  // points are then re-estimated one by one with its poses and camera held
  // (from the lower-cost of their old position and a linear triangulation,
  // by reweighted Gauss-Newton on the Cauchy loss of scale loss_scale_px),
  // and the outlier removal and the final pass follow; the robust pass on
  // all points is not run. The many iterations of the robust pass (from a
  // self-calibrated K far from the data's minimum, or its slow tail on a
  // flat valley) then run on a small problem. 0: no warm-up (the robust
  // pass on all points).
  int warmup_num_points = 2000;              // default 2000
  // 0 (default): whatever the start (a start near the minimum gains too: the
  // robust pass's slow tail on all points is what the warm-up replaces; a
  // 150-view render, start 0.70 px: the final BA 55-70 s -> 15 s, K within
  // 0.25 px, more observations kept).
  double warmup_min_rms_px = 0.0;            // default 0 px
  int warmup_min_observations_per_view = 50;  // default 50
  // Ceres settings (per pass).
  int max_num_iterations = 100;
  double function_tolerance = 1e-8;  // the final pass (or the only one)
  // The robust pass only has to bring the inliers within outlier_threshold_px
  // (its slow tail under a robust loss is cut short); used when a final pass follows.
  double first_pass_function_tolerance = 1e-6;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-10;
  // Threads for the Jacobian and the linear solver; <= 0: all hardware threads.
  int num_threads = -1;
  // SPARSE_SCHUR up to this many views, ITERATIVE_SCHUR (SCHUR_JACOBI) beyond.
  int max_views_sparse_schur = 2000;
  bool verbose = false;  // Ceres progress on stdout

  bool Check() const;
};

// The BA's gauge (see the header's "Gauge"): the reference view (the first
// with view_count > 0, its pose held), the scale view (the one with
// view_count > 0 whose centre is farthest from the reference's) and the
// coordinate of the scale view's translation held (the largest of the
// baseline in its frame). False (outputs -1) with fewer than 2 such views.
struct MetricGauge {
  int reference_view = -1;
  int scale_view = -1;
  int scale_coordinate = -1;
};
bool ChooseMetricGauge(const MetricReconstruction& reconstruction,
                       const std::vector<int>& view_count, MetricGauge* gauge);

// The indices into the params of `model` that the BA holds constant under
// `options` (refine_* flags, fixed_distortion_params), sorted.
std::vector<int> MetricBundleAdjustmentHeldParams(const MetricBundleAdjustmentOptions& options,
                                                  MetricCameraModel model);

struct MetricBundleAdjustmentSummary {
  bool success = false;
  std::string message;  // why it failed, or the Ceres report of each pass
  // Ceres termination of the last pass run ("CONVERGENCE", "NO_CONVERGENCE", ...).
  std::string termination_type;

  // The skew of the input K, dropped (COLMAP's models have none), and for the
  // one-focal models fx - fy, averaged away.
  double dropped_skew = 0.0;
  double dropped_focal_difference = 0.0;
  // Reprojection error of the input, over every observation kept for BA:
  // with the input K (skew included), then with the initial camera of the model
  // (skew dropped, focal averaged); their difference is the cost of dropping them.
  double input_rms_px = 0.0;
  double input_median_px = 0.0;
  double initial_rms_px = 0.0;
  double initial_median_px = 0.0;
  // After the robust pass: the RMS of all observations in front of their
  // camera, and the number behind it (their error is undefined).
  double first_pass_rms_px = 0.0;
  int first_pass_num_behind = 0;
  double final_rms_px = 0.0;       // kept observations, at the end
  double final_median_px = 0.0;

  int num_views = 0;  // views with observations (in the problem)
  int num_observations_input = 0;
  int num_points_input = 0;
  int num_observations_kept = 0;
  int num_points_kept = 0;
  int num_observations_removed = 0;  // by outlier removal (incl. negative depth)
  int num_points_removed = 0;        // short tracks, before and after BA
  int num_iterations = 0;            // both passes
  int num_iterations_warmup = 0;  // 0: no warm-up pass
  int num_points_warmup = 0;      // the points of the warm-up pass
  int num_iterations_first_pass = 0;
  int num_iterations_final_pass = 0;
  // Gauge: reference view (pose fixed), scale view and its fixed tvec coordinate.
  int gauge_reference_view = -1;
  int gauge_scale_view = -1;
  int gauge_scale_coordinate = -1;
  double seconds = 0.0;

  std::vector<double> initial_params;  // COLMAP's params, at the start
  std::vector<double> final_params;

  std::string Summary() const;  // one paragraph
};

// Runs the metric BA. `K` is the self-calibrated calibration (with skew);
// width/height the image size. On return: *camera is the refined camera,
// *reconstruction has the refined poses and points and only the kept points and
// observations (points re-indexed; *new_point_index, if given, maps each input
// point to its new index or -1). Returns summary->success: false (with a
// message, the input untouched) on invalid input, e.g. fewer than 2 views with
// observations or no observations, or when Ceres fails.
bool MetricBundleAdjust(const MetricBundleAdjustmentOptions& options, const Eigen::Matrix3d& K,
                        int width, int height, MetricReconstruction* reconstruction,
                        MetricCamera* camera, MetricBundleAdjustmentSummary* summary,
                        std::vector<int>* new_point_index = nullptr);

// The same starting from a given camera (e.g. to refine an existing one):
// options.camera_model is ignored (camera->model is used); the input_* errors
// of the summary are those of the given camera.
bool MetricBundleAdjustCamera(const MetricBundleAdjustmentOptions& options,
                              MetricReconstruction* reconstruction, MetricCamera* camera,
                              MetricBundleAdjustmentSummary* summary,
                              std::vector<int>* new_point_index = nullptr);

}  // namespace quarch

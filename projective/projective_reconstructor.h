// The projective front end: from keypoints and pairwise matches (plain arrays,
// projective_input.h) to a refined projective reconstruction
// (projective_reconstruction.h), with no intrinsics known.
//
// Pipeline (each a stage of the report):
//  1. two_view_geometry: pairs without F get F and inliers from USAC/MAGSAC++
//     (two_view_geometry.h); pairs with too few matches are dropped.
//  2. view_graph: connected components of the pair graph; the largest is kept,
//     the other images are reported as left out.
//  3. tracks: union-find (tracks.h), inconsistent tracks dropped.
//  4. initial_pair (default, initialization = kPair): among the pairs with
//     most verified matches, the one with most matches off its dominant
//     homography (initial_pair.h); its canonical cameras from F, its tracks
//     triangulated, a robust BA pass. Plane-dominated scenes (a courtyard's
//     walls) defeat the factorization below: the tracks complete over a block
//     lie on one wall and the block's camera centres come out wrong.
//  4'. factorization (initialization = kFactorization): a complete block of views x tracks chosen greedily
//     (seed: the image with most tracks; then repeatedly the image seeing most
//     of the block's current tracks, keeping only the tracks seen by all; the
//     largest block with >= min_factorization_tracks tracks and at most
//     max_factorization_views views). Missing data are thus handled by a
//     complete sub-block, not imputed. Iterative Sturm-Triggs on it
//     (factorization.h), refactorized up to 3 times without the tracks whose
//     largest error exceeds max(outlier threshold, 3 x median) (outliers that
//     passed the two-view checks), then a robust BA pass on the block and
//     removal of the observations above the threshold.
//  5. registration: until no view can be added, the unregistered view with
//     most 2D-3D correspondences is resected (resection.h), the tracks it
//     makes triangulable (>= 2 registered views) are triangulated
//     (triangulation.h) and existing points gain its observations when they
//     reproject within the threshold. An intermediate robust BA runs whenever
//     the registered views have grown by intermediate_ba_growth.
//  6. bundle_adjustment: robust pass, outlier removal, final pass
//     (bundle_adjustment.h).
// Signs: chirality-consistent throughout ((P_i X_j)_3 > 0, normalization.h).
// The output's views are sorted by image_id.
#pragma once

#include <string>
#include <vector>

#include "projective/bundle_adjustment.h"
#include "projective/factorization.h"
#include "projective/initial_pair.h"
#include "projective/projective_input.h"
#include "projective/projective_reconstruction.h"
#include "projective/resection.h"
#include "projective/tracks.h"
#include "projective/triangulation.h"
#include "projective/two_view_geometry.h"

namespace quarch {

struct ProjectiveReconstructorOptions {
  // Robust F for the pairs that come without one.
  TwoViewGeometryOptions two_view;
  // Pairs with fewer (verified) matches are no edge of the view graph.
  int min_num_matches = 15;
  TrackBuilderOptions tracks;
  // Fewer tracks than this (in the largest component) is a failure.
  int min_num_tracks = 30;
  // How the reconstruction starts: from the initial pair with most parallax
  // (initial_pair.h; robust to plane-dominated scenes) or from a complete
  // block by factorization (step 4 above).
  enum class Initialization { kPair, kFactorization };
  Initialization initialization = Initialization::kPair;
  InitialPairOptions initial_pair;
  // Candidates for the initial pair: the pairs with most verified matches.
  int num_initial_pair_candidates = 30;
  // Fewer matches off the dominant homography than this: no initial pair.
  int min_initial_pair_parallax = 30;
  int min_factorization_views = 3;
  int max_factorization_views = 8;
  int min_factorization_tracks = 40;
  FactorizationOptions factorization;
  ResectionOptions resection;
  TriangulationOptions triangulation;
  ProjectiveBundleAdjustmentOptions bundle_adjustment;
  // Intermediate BA (robust pass + removal) when the number of registered views
  // has grown by this factor since the last one. <= 1 disables it.
  double intermediate_ba_growth = 1.5;
  // Intermediate BAs are cheaper than the final one: fewer iterations, looser
  // function tolerance.
  int intermediate_ba_max_iterations = 25;
  double intermediate_ba_function_tolerance = 1e-6;
  // A view whose resection failed is retried once its correspondences have
  // grown by this factor.
  double resection_retry_growth = 1.2;
  bool Check() const;
};

enum class ProjectiveReconstructorStatus {
  kSuccess,
  kInvalidInput,          // indices out of range, bad image size
  kTooFewViews,           // fewer than 3 connected views
  kTooFewTracks,          // fewer than min_num_tracks tracks
  kInitializationFailed,  // no complete block or the factorization failed
  kBundleAdjustmentFailed,
};

const char* ToString(ProjectiveReconstructorStatus status);

struct ProjectiveReconstructorStage {
  std::string name;
  double seconds = 0;
  double rms_before_px = 0;  // of the reconstruction entering the stage (0 if none)
  double rms_after_px = 0;
  int num_views = 0;  // after the stage
  int num_points = 0;
  int num_observations = 0;
  // Peak resident set size of the process at the end of the stage (getrusage
  // ru_maxrss; a running maximum, so the peak of this stage or an earlier one).
  double peak_rss_mb = 0;
};

// A keypoint of an image the front end could not register that belongs to
// a track with a point of the reconstruction: what a calibrated resection
// needs to register it later (plugin's self_calibrator does, once K is known).
struct UnregisteredObservation {
  int image = -1;  // index into ProjectiveInput::images
  int point = -1;  // index into ProjectiveReconstruction::points
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  int64_t point2D_idx = -1;
};

struct ProjectiveReconstructorReport {
  ProjectiveReconstructorStatus status = ProjectiveReconstructorStatus::kInvalidInput;
  std::string message;
  int num_input_images = 0;
  int num_input_pairs = 0;
  int num_pairs_estimated = 0;  // F estimated here (input had none)
  int num_pairs_rejected = 0;   // too few (verified) matches
  int num_verified_pairs = 0;
  // Indices into ProjectiveInput::images.
  std::vector<int> left_out_images;     // not in the largest component of the view graph
  std::vector<int> unregistered_images;  // in it, but not registered
  // Their keypoints on the reconstruction's points (sorted by image).
  std::vector<UnregisteredObservation> unregistered_observations;
  TrackBuilderReport tracks;
  // Initial views: the factorization's block or the initial pair.
  std::vector<int> factorization_images;
  int initial_pair_num_matches = 0;   // initialization kPair only
  int initial_pair_num_parallax = 0;
  int factorization_tracks = 0;
  FactorizationSummary factorization;
  // Images (indices into ProjectiveInput::images) in the order they were
  // registered: the initial views first. Views registered early are the best
  // determined projectively (drift grows along the order).
  std::vector<int> registration_order;
  int num_resections = 0;
  int num_failed_resections = 0;
  ProjectiveBundleAdjustmentSummary bundle_adjustment;  // the final stage
  int num_views_registered = 0;
  int num_tracks_kept = 0;  // = points of the reconstruction
  int num_observations = 0;
  int num_negative_depths = 0;
  std::vector<ProjectiveReconstructorStage> stages;
  double total_seconds = 0;
  // Multi-line, human-readable.
  std::string Summary() const;
};

// Runs the pipeline. On kSuccess *reconstruction holds the registered views
// (image_id and name from the input), the points (one per kept track) and
// their observations (point2D_idx = keypoint index). The report is filled in
// every case; report->message says why on failure.
ProjectiveReconstructorStatus ReconstructProjective(const ProjectiveInput& input,
                                                    const ProjectiveReconstructorOptions& options,
                                                    ProjectiveReconstruction* reconstruction,
                                                    ProjectiveReconstructorReport* report);

}  // namespace quarch

// Initial pair of an incremental projective reconstruction.
//
// Scenes dominated by planes (facades, a courtyard's walls) make a complete
// block of views x tracks nearly planar: the tracks seen by every view of the
// block lie mostly on one wall, the rank-4 factorization is then determined
// by noise in its fourth dimension, and the camera centres come out wrong
// (epipoles pulled into the image) while every reprojection stays small. A
// pair with many matches that no homography explains (parallax off the
// dominant plane) fixes the projective frame instead; every later view is
// resected from points of the whole scene.
//
// Score of a pair: the number of its verified (F-inlier) matches that are
// outliers of the best homography (cv::findHomography, RANSAC) at
// homography_error_px: matches that carry parallax. The cameras of the chosen
// pair are the canonical pair of its F (Hartley & Zisserman, 2nd ed.,
// Result 9.14): P1 = [I | 0], P2 = [[e']_x F | e'], e' the left null vector of
// F, computed in normalised image coordinates.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "projective/projective_reconstruction.h"

namespace quarch {

struct InitialPairOptions {
  // Homography inlier threshold (px) of the parallax count.
  double homography_error_px = 4.0;
  // RANSAC iterations of cv::findHomography.
  int max_iterations = 2000;
  double confidence = 0.999;
  bool Check() const { return homography_error_px > 0 && max_iterations > 0 && confidence > 0 && confidence < 1; }
};

struct InitialPairScore {
  int num_matches = 0;
  int num_homography_inliers = 0;
  int num_parallax = 0;  // num_matches - num_homography_inliers
};

// x1[k] <-> x2[k], pixels (the pair's verified matches). Deterministic.
InitialPairScore ScoreInitialPair(const std::vector<Eigen::Vector2d>& x1,
                                  const std::vector<Eigen::Vector2d>& x2,
                                  const InitialPairOptions& options);

// Canonical cameras (pixels) of F (x2^T F x1 = 0, pixels). T: the normalising
// transform of both images (e.g. ImageNormalization) in which the canonical
// form is taken; P1 = T^{-1} [I | 0], P2 = T^{-1} [[e']_x F_n | e'] with
// F_n = T^{-T} F T^{-1}.
void CanonicalCameras(const Eigen::Matrix3d& F, const Eigen::Matrix3d& T, Matrix34d* P1,
                      Matrix34d* P2);

}  // namespace quarch

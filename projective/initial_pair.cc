#include "projective/initial_pair.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "calib/util/check.h"

namespace quarch {

InitialPairScore ScoreInitialPair(const std::vector<Eigen::Vector2d>& x1,
                                  const std::vector<Eigen::Vector2d>& x2,
                                  const InitialPairOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK_EQ(x1.size(), x2.size());
  InitialPairScore score;
  score.num_matches = static_cast<int>(x1.size());
  if (x1.size() < 4) return score;
  std::vector<cv::Point2d> p1(x1.size()), p2(x2.size());
  for (size_t k = 0; k < x1.size(); ++k) {
    p1[k] = cv::Point2d(x1[k].x(), x1[k].y());
    p2[k] = cv::Point2d(x2[k].x(), x2[k].y());
  }
  // OpenCV's RANSAC draws from cv::theRNG(); reseed it for determinism.
  cv::theRNG().state = 0x12345678;
  cv::Mat mask;
  const cv::Mat H = cv::findHomography(p1, p2, cv::RANSAC, options.homography_error_px, mask,
                                       options.max_iterations, options.confidence);
  if (H.empty()) {
    score.num_parallax = score.num_matches;
    return score;
  }
  score.num_homography_inliers = cv::countNonZero(mask);
  score.num_parallax = score.num_matches - score.num_homography_inliers;
  return score;
}

void CanonicalCameras(const Eigen::Matrix3d& F, const Eigen::Matrix3d& T, Matrix34d* P1,
                      Matrix34d* P2) {
  THROW_CHECK(P1 && P2);
  const Eigen::Matrix3d T_inv = T.inverse();
  const Eigen::Matrix3d Fn = T_inv.transpose() * F * T_inv;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Fn, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d e2 = svd.matrixU().col(2);  // Fn^T e2 = 0
  Eigen::Matrix3d ex;
  ex << 0, -e2.z(), e2.y(), e2.z(), 0, -e2.x(), -e2.y(), e2.x(), 0;
  Matrix34d Q1, Q2;
  Q1 << Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero();
  Q2 << ex * (Fn / Fn.norm()), e2;
  *P1 = T_inv * Q1;
  *P2 = T_inv * Q2;
}

}  // namespace quarch

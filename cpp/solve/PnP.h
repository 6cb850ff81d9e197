// Relocalisation's camera pose from 2D-3D matches: OpenCV's EPnP inside RANSAC, then an
// iterative refinement on the inliers.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace sfgslam::solve {

struct PnPSolution {
  bool ok = false;
  cv::Matx33d R;  // maps the 3D points' frame into the camera frame
  cv::Vec3d t;
  int inliers = 0;
  std::vector<uint8_t> inlierMask;
};

// `seed` resets OpenCV's RNG first so results are reproducible.
PnPSolution SolvePnPRansac(const std::vector<cv::Point3f>& object,
                           const std::vector<cv::Point2f>& image, const cv::Matx33d& K,
                           int iterations, float reprojectionError, double confidence,
                           uint64_t seed);

}  // namespace sfgslam::solve

// Relocalisation's camera pose from 2D-3D matches, as ORB-SLAM2's PnPsolver: EPnP on
// random minimal sets inside RANSAC, each match judged against its own octave's
// chi-square threshold, then EPnP again on all inliers; run a few iterations at a time so
// the relocalisation candidates can be interleaved and the first good one wins.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

namespace sfgslam::solve {

struct PnPRansacParams {
  double probability = 0.99;  // of drawing one all-inlier set
  int minInliers = 10;        // raised to expectedInlierRatio x matches
  int maxIterations = 300;
  double expectedInlierRatio = 0.5;
  double chi2 = 5.991;  // 2 dof at 95%, times the match's sigma^2
};

class PnPsolver {
 public:
  // `sigma2[i]`: the scale variance of match i's keypoint octave. `seed` fixes the draws.
  PnPsolver(std::vector<cv::Point3f> object, std::vector<cv::Point2f> image,
            std::vector<float> sigma2, const cv::Matx33d& K, const PnPRansacParams& params,
            uint64_t seed);

  // Runs up to `iterations` more RANSAC iterations. True with the pose (R, t: the 3D
  // points' frame into the camera) and inlier mask once a refined model has enough
  // inliers; `exhausted` when the iteration budget is spent (or there are too few
  // matches) without one.
  bool Iterate(int iterations, bool& exhausted, cv::Matx33d& R, cv::Vec3d& t,
               std::vector<uint8_t>& inliers);

 private:
  bool Fit(const std::vector<int>& subset, cv::Matx33d& R, cv::Vec3d& t) const;
  int CountInliers(const cv::Matx33d& R, const cv::Vec3d& t, std::vector<uint8_t>& mask) const;

  std::vector<cv::Point3f> mObject;
  std::vector<cv::Point2f> mImage;
  std::vector<float> mMaxError2;
  cv::Matx33d mK;
  int mMinInliers = 0;
  int mMaxIterations = 0;
  int mIterations = 0;
  int mBestInliers = 0;
  std::mt19937_64 mRng;
};

}  // namespace sfgslam::solve

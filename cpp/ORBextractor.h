// ORB feature extraction as ORB-SLAM2 does it: a scale pyramid with a per-level budget,
// FAST on small cells with a fallback threshold, an octree that spreads the budget over
// the image, intensity-centroid orientation and a 256-bit rotated BRIEF descriptor (the
// learned pattern of cv::ORB, computed by OpenCV on our keypoints).
// The even spread (not the detector) is what makes tracking robust.
#pragma once

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

namespace sfgslam {

class ORBextractor {
 public:
  // Patch of the descriptor and orientation (ORB-SLAM2: PATCH_SIZE 31, HALF_PATCH_SIZE 15).
  static constexpr int PATCH_SIZE = 31;
  static constexpr int HALF_PATCH_SIZE = 15;
  // Keypoints closer than this to a level's border have no full patch (ORB-SLAM2: 19).
  static constexpr int EDGE_THRESHOLD = 19;
  // FAST runs on square cells of about this side so that every region gets keypoints,
  // even where contrast is low (ORB-SLAM2: W = 30); each cell's window reaches FAST's
  // own 3-pixel border into its neighbours, so no pixel is skipped.
  static constexpr int CELL_SIZE = 30;
  static constexpr int FAST_BORDER = 3;

  ORBextractor(int nfeatures, float scaleFactor, int nlevels, int iniThFAST, int minThFAST);

  // Extracts keypoints (level-0 coordinates, octave = pyramid level) and their
  // descriptors (one 32-byte row each) from a grey 8-bit image. The pyramid stays
  // available for stereo refinement until the next call.
  void operator()(const cv::Mat& image, std::vector<cv::KeyPoint>& keypoints,
                  cv::Mat& descriptors);

  // Keypoints per image from the next call on, the per-level split recomputed (Tracking
  // grows it with the motion mask, see Tracking::BudgetFeatures).
  void SetBudget(int features);
  int GetBudget() const { return nfeatures; }

  int GetLevels() const { return nlevels; }
  float GetScaleFactor() const { return scaleFactor; }
  const std::vector<float>& GetScaleFactors() const { return mvScaleFactor; }
  const std::vector<float>& GetInverseScaleFactors() const { return mvInvScaleFactor; }
  const std::vector<float>& GetScaleSigmaSquares() const { return mvLevelSigma2; }
  const std::vector<float>& GetInverseScaleSigmaSquares() const { return mvInvLevelSigma2; }

  std::vector<cv::Mat> mvImagePyramid;

  // The FAST candidates of one pyramid level, ORB-SLAM2's way: FAST with non-maximum
  // suppression cell by cell (~30 px cells inside the level's border) at iniThFAST, and
  // at minThFAST in a cell that found none. Raster order within a cell, cells in raster
  // order; response = cv::FAST's score.
  static std::vector<cv::KeyPoint> CellCorners(const cv::Mat& level, int iniThFAST, int minThFAST);

 private:
  // mnFeaturesPerLevel from nfeatures.
  void AllocateLevels();
  // Level `level` (>= 1) of mvImagePyramid from the level above it.
  void ComputePyramidLevel(int level);
  void DetectLevel(int level, std::vector<cv::KeyPoint>& keypoints) const;
  std::vector<cv::KeyPoint> DistributeOctTree(const std::vector<cv::KeyPoint>& candidates,
                                              int minX, int maxX, int minY, int maxY,
                                              int nFeatures) const;
  float ICAngle(const cv::Mat& image, cv::Point2f pt) const;
  // Descriptors of one level's keypoints (level coordinates); keypoints cv::ORB refuses
  // are dropped from `keypoints`, so rows and keypoints stay aligned.
  void ComputeDescriptors(int level, std::vector<cv::KeyPoint>& keypoints,
                          cv::Mat& descriptors) const;

  int nfeatures;
  float scaleFactor;
  int nlevels;
  int iniThFAST;
  int minThFAST;

  std::vector<int> mnFeaturesPerLevel;
  std::vector<int> umax;  // half-width of the circular patch per row
  std::vector<cv::Ptr<cv::ORB>> descriptorOrbs;  // per level, descriptors only
  std::vector<float> mvScaleFactor, mvInvScaleFactor, mvLevelSigma2, mvInvLevelSigma2;
};

}  // namespace sfgslam

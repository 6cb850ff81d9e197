// One input frame: its ORB keypoints (distorted and undistorted), descriptors, depth or
// stereo right coordinates, the map points matched to them, the mask flags and the pose.
// Keypoints under the motion mask are kept (for statistics and drawing) but flagged:
// nothing downstream matches them, optimises them, or builds a map point from them.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "Vocabulary.h"

namespace sfgslam {

class MapPoint;
class KeyFrame;
class ORBextractor;

// Keypoint buckets for radius search (ORB-SLAM2: 64 x 48 cells).
constexpr int FRAME_GRID_COLS = 64;
constexpr int FRAME_GRID_ROWS = 48;

// Pinhole camera, distortion and depth thresholds of one sensor set-up.
struct Camera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  cv::Mat K;         // 3x3 CV_32F
  cv::Mat distCoef;  // k1 k2 p1 p2 [k3], CV_32F
  double bf = 0;     // baseline x fx
  double b = 0;      // baseline (m)
  double thDepth = 0;  // close/far threshold in metres (bf * ThDepth / fx)
  int width = 0, height = 0;
  // Undistorted image bounds, computed once from the corners.
  float minX = 0, maxX = 0, minY = 0, maxY = 0;
  float gridWidthInv = 0, gridHeightInv = 0;

  // Fills K and the undistorted bounds; call after the plain fields are set.
  void Finalise();
};

// Whether a motion mask (CV_8U, empty: none) covers pixel (u, v); outside it, no. A
// map point projected under the mask is hidden by a mover, or carried by one. Sampled
// at the undistorted position: off the mask's registration (the raw image's) by the
// lens distortion, a pixel or two away from the corners of TUM's cameras.
bool MaskCovers(const cv::Mat& mask, double u, double v);

class Frame {
 public:
  Frame() = default;
  // Stereo: left and right rectified grey images.
  Frame(const cv::Mat& left, const cv::Mat& right, const cv::Mat& mask, double timeStamp,
        ORBextractor* extractorLeft, ORBextractor* extractorRight, const Camera& cam, long id);
  // RGB-D: grey image and registered depth in metres (CV_32F, 0 = no depth).
  Frame(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask, double timeStamp,
        ORBextractor* extractor, const Camera& cam, long id);
  // Monocular: grey image only; no keypoint has depth (mvuRight = mvDepth = -1).
  Frame(const cv::Mat& gray, const cv::Mat& mask, double timeStamp, ORBextractor* extractor,
        const Camera& cam, long id);

  void SetPose(const Eigen::Matrix4d& Tcw);
  const Eigen::Matrix4d& GetPose() const { return mTcw; }

  // Projects a map point and fills its tracking fields when it falls in the image,
  // within its scale-invariance distances and with a viewing angle under the limit.
  bool isInFrustum(MapPoint* pMP, float viewingCosLimit);
  bool PosInGrid(const cv::KeyPoint& kp, int& posX, int& posY) const;
  // Unmasked undistorted keypoints within r pixels of (x, y) and in the octave range
  // (minLevel or maxLevel < 0: unbounded).
  std::vector<size_t> GetFeaturesInArea(float x, float y, float r, int minLevel = -1,
                                        int maxLevel = -1) const;
  // Whether the frame's motion mask covers the undistorted pixel (u, v) (MaskCovers).
  bool IsMaskedAt(double u, double v) const { return MaskCovers(mMask, u, v); }
  // World coordinates of keypoint i from its depth; false without depth.
  bool UnprojectStereo(int i, Eigen::Vector3d& x3D) const;
  // BoW and feature vectors of the unmasked descriptors (once; later calls keep them).
  void ComputeBoW(const ORBVocabulary& vocabulary);

  double mTimeStamp = 0;
  long mnId = 0;
  Camera mCam;
  int N = 0;
  int nMasked = 0;
  std::vector<cv::KeyPoint> mvKeys, mvKeysUn;
  std::vector<float> mvuRight, mvDepth;
  cv::Mat mDescriptors;
  std::vector<MapPoint*> mvpMapPoints;
  std::vector<bool> mvbOutlier;
  std::vector<bool> mvbMasked;
  cv::Mat mMask;  // the frame's own copy of the motion mask (CV_8U), empty without one
  std::vector<size_t> mGrid[FRAME_GRID_COLS][FRAME_GRID_ROWS];
  BowVector mBowVec;
  FeatureVector mFeatVec;
  bool mbBowComputed = false;

  int mnScaleLevels = 0;
  float mfScaleFactor = 0, mfLogScaleFactor = 0;
  std::vector<float> mvScaleFactors, mvInvScaleFactors, mvLevelSigma2, mvInvLevelSigma2;

  KeyFrame* mpReferenceKF = nullptr;
  bool mbPoseSet = false;

 private:
  void ExtractCommon(const cv::Mat& mask, ORBextractor* extractor);
  void UndistortKeyPoints();
  void AssignFeaturesToGrid();
  void ComputeStereoMatches(ORBextractor* left, ORBextractor* right,
                            const std::vector<cv::KeyPoint>& keysRight,
                            const cv::Mat& descRight);
  void ComputeStereoFromRGBD(const cv::Mat& depth);

  Eigen::Matrix4d mTcw = Eigen::Matrix4d::Identity();
  Eigen::Matrix3d mRcw = Eigen::Matrix3d::Identity(), mRwc = Eigen::Matrix3d::Identity();
  Eigen::Vector3d mtcw = Eigen::Vector3d::Zero(), mOw = Eigen::Vector3d::Zero();
};

}  // namespace sfgslam

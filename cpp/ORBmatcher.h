// Descriptor matching between frames, keyframes and map points: projection searches by
// radius and predicted scale, the nearest-neighbour ratio test, the rotation-consistency
// histogram, epipolar search for triangulation and fusion of duplicate map points.
// Masked keypoints never match: they are left out of every frame's search grid.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace sfgslam {

class Frame;
class KeyFrame;
class MapPoint;

class ORBmatcher {
 public:
  // Hamming thresholds of ORB-SLAM2's matcher: a match needs <= TH_HIGH bits (TH_LOW
  // for triangulation and fusion, where a wrong match creates a wrong point).
  static constexpr int TH_HIGH = 100;
  static constexpr int TH_LOW = 50;
  // Bins of the rotation-consistency histogram (30 bins of 12 degrees).
  static constexpr int HISTO_LENGTH = 30;

  explicit ORBmatcher(float nnratio = 0.6f, bool checkOri = true);

  static int DescriptorDistance(const uint8_t* a, const uint8_t* b);
  static int DescriptorDistance(const cv::Mat& a, const cv::Mat& b);

  // Local map points (already checked by Frame::isInFrustum) into the frame.
  int SearchByProjection(Frame& F, const std::vector<MapPoint*>& mapPoints, float th);
  // The last frame's points into the current frame at its predicted pose.
  int SearchByProjection(Frame& current, const Frame& last, float th, bool mono);
  // A keyframe's points into the frame at its current pose, with the ratio test (stands
  // in for bag-of-words matching until the vocabulary exists).
  int SearchByProjection(Frame& F, KeyFrame* kf, float th);
  // Keypoints of F1 searched in F2 within a window around the same position, same octave
  // (ORB-SLAM2's monocular initialisation search); matches12[i1] = i2 or -1.
  int SearchForInitialization(const Frame& F1, const Frame& F2, float windowSize,
                              std::vector<int>& matches12);
  // Unmatched keypoints of two keyframes consistent with the fundamental matrix F12.
  int SearchForTriangulation(KeyFrame* kf1, KeyFrame* kf2, const Eigen::Matrix3d& F12,
                             std::vector<std::pair<size_t, size_t>>& matches, bool onlyStereo);
  // Projects map points into a keyframe; merges with or adds to what it finds there.
  int Fuse(KeyFrame* kf, const std::vector<MapPoint*>& mapPoints, float th = 3.0f);

 private:
  static float RadiusByViewingCos(float viewCos);
  static void ComputeThreeMaxima(const std::vector<int>* histo, int& ind1, int& ind2, int& ind3);
  static int RotationBin(float angle1, float angle2);

  float mfNNratio;
  bool mbCheckOrientation;
};

}  // namespace sfgslam

// Descriptor matching between frames, keyframes and map points: projection searches by
// radius and predicted scale, the nearest-neighbour ratio test, the rotation-consistency
// histogram, epipolar search for triangulation and fusion of duplicate map points.
// Masked keypoints never match: they are left out of every frame's search grid.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "Ordering.h"
#include "Sim3Solver.h"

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
  // The rotation-consistency histogram: 30 bins of 12 degrees. A deviation kept on
  // purpose: ORB-SLAM2 declares 30 bins, and wraps bin 30 to 0, but scales the angle by
  // 1/30 instead of 30/360, so its bins are in effect 30 degrees wide (13 used). The
  // 3 bins kept then span 90 degrees instead of 36 and let more wrong matches through:
  // with 30-degree bins the static RGB-D room's ATE rose by 4% over 8 seeds (6 worse).
  static constexpr int HISTO_LENGTH = 30;

  explicit ORBmatcher(float nnratio = 0.6f, bool checkOri = true);

  static int DescriptorDistance(const uint8_t* a, const uint8_t* b);
  static int DescriptorDistance(const cv::Mat& a, const cv::Mat& b);

  // Local map points (already checked by Frame::isInFrustum) into the frame.
  int SearchByProjection(Frame& F, const std::vector<MapPoint*>& mapPoints, float th);
  // The last frame's points into the current frame at its predicted pose.
  int SearchByProjection(Frame& current, const Frame& last, float th, bool mono);
  // Relocalisation: a keyframe's points not in `alreadyFound` into the frame at its
  // current pose, at most `orbDist` bits apart.
  int SearchByProjection(Frame& F, KeyFrame* kf, const MapPointSet& alreadyFound, float th,
                         int orbDist);
  // Loop closing: map points into kf through the similarity Scw (x_c = s R x_w + t);
  // `matched` (one entry per keypoint of kf) holds the matches so far and gets the new ones.
  int SearchByProjection(KeyFrame* kf, const Sim3Solver::Sim3& Scw,
                         const std::vector<MapPoint*>& points, std::vector<MapPoint*>& matched,
                         float th);
  // Bag-of-words matching: only descriptors under the same vocabulary node are compared.
  // kf's map points into the frame (matches[i] for keypoint i of F), and kf1's map points
  // against kf2's (matches12[i] for keypoint i of kf1).
  int SearchByBoW(KeyFrame* kf, Frame& F, std::vector<MapPoint*>& matches);
  int SearchByBoW(KeyFrame* kf1, KeyFrame* kf2, std::vector<MapPoint*>& matches12);
  // Loop closing: more matches between kf1 and kf2 through S12 (X1 = s R X2 + t), kept
  // only when the projection both ways agrees; matches12 is extended in place.
  int SearchBySim3(KeyFrame* kf1, KeyFrame* kf2, std::vector<MapPoint*>& matches12,
                   const Sim3Solver::Sim3& S12, float th);
  // The monocular initialisation search: F1's keypoints searched among F2's of the same
  // octave within a window around prevMatched[i1] (where the keypoint was last matched,
  // its own position at first; ORB-SLAM2's), which is updated to the new matches;
  // matches12[i1] = i2 or -1. A deviation kept on purpose: ORB-SLAM2 matches octave 0
  // alone. On our synthetic walking_xyz (seed 1) that gave about 160 matches, falling
  // under the 100 the reference needs within 6 frames before the parallax came, so the
  // map never initialised in 90 frames (all octaves: it initialises, tests/slam_mono.rs).
  // ORB-SLAM2's own late start on such scenes (about 2.5 s) is the same effect.
  int SearchForInitialization(const Frame& F1, const Frame& F2, float windowSize,
                              std::vector<cv::Point2f>& prevMatched, std::vector<int>& matches12);
  // Unmatched keypoints of two keyframes consistent with the fundamental matrix F12;
  // sameNodeOnly: only pairs under the same vocabulary node (ORB-SLAM2's; monocular).
  int SearchForTriangulation(KeyFrame* kf1, KeyFrame* kf2, const Eigen::Matrix3d& F12,
                             std::vector<std::pair<size_t, size_t>>& matches, bool onlyStereo,
                             bool sameNodeOnly);
  // Projects map points into a keyframe; merges with or adds to what it finds there.
  int Fuse(KeyFrame* kf, const std::vector<MapPoint*>& mapPoints, float th = 3.0f);
  // Loop fusion through the corrected similarity Scw: where kf already has a point,
  // replacePoint[j] (one per entry of mapPoints) gets it for the caller to replace under
  // the map lock; otherwise the point gains the observation.
  int Fuse(KeyFrame* kf, const Sim3Solver::Sim3& Scw, const std::vector<MapPoint*>& mapPoints,
           float th, std::vector<MapPoint*>& replacePoint);

 private:
  static float RadiusByViewingCos(float viewCos);
  // Drops the entries of all but the three strongest rotation bins (via drop(index));
  // returns how many it dropped.
  template <class Drop>
  static int DropRotationOutliers(const std::vector<int>* rotHist, Drop drop);
  static void ComputeThreeMaxima(const std::vector<int>* histo, int& ind1, int& ind2, int& ind3);
  static int RotationBin(float angle1, float angle2);

  float mfNNratio;
  bool mbCheckOrientation;
};

}  // namespace sfgslam

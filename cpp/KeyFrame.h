// A frame kept in the map: its features (copied from the Frame, mask flags included),
// its map point associations, its place in the covisibility graph (weighted by shared
// map points) and in the spanning tree that orders keyframes for trajectory output.
#pragma once

#include <mutex>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "Frame.h"
#include "Ordering.h"

namespace sfgslam {

class Map;
class MapPoint;

class KeyFrame {
 public:
  KeyFrame(const Frame& F, Map* map, long id);

  void SetPose(const Eigen::Matrix4d& Tcw);
  Eigen::Matrix4d GetPose();
  Eigen::Matrix4d GetPoseInverse();
  Eigen::Vector3d GetCameraCenter();

  // Covisibility graph.
  void AddConnection(KeyFrame* kf, int weight);
  void EraseConnection(KeyFrame* kf);
  void UpdateConnections();
  std::vector<KeyFrame*> GetVectorCovisibleKeyFrames();
  std::vector<KeyFrame*> GetBestCovisibilityKeyFrames(int n);
  int GetWeight(KeyFrame* kf);

  // Spanning tree.
  void AddChild(KeyFrame* kf);
  void EraseChild(KeyFrame* kf);
  void ChangeParent(KeyFrame* kf);
  KeyFrameSet GetChilds();
  KeyFrame* GetParent();
  // Pose relative to the parent, frozen when the keyframe is culled.
  Eigen::Matrix4d GetTcp();

  // Map point associations.
  void AddMapPoint(MapPoint* mp, size_t idx);
  void EraseMapPointMatch(size_t idx);
  void EraseMapPointMatch(MapPoint* mp);
  void ReplaceMapPointMatch(size_t idx, MapPoint* mp);
  std::vector<MapPoint*> GetMapPointMatches();
  MapPoint* GetMapPoint(size_t idx);
  // Map points seen by at least minObs keyframes.
  int TrackedMapPoints(int minObs);
  // The depth (camera z) of its map points at quantile 1/q (q = 2: the median);
  // -1 without map points. Monocular scale: initial map normalisation, triangulation
  // baseline test.
  float ComputeSceneMedianDepth(int q);

  std::vector<size_t> GetFeaturesInArea(float x, float y, float r) const;
  bool UnprojectStereo(int i, Eigen::Vector3d& x3D);
  bool IsInImage(float x, float y) const;

  // Loop closing pins the keyframes it works with: culling marks them and SetErase
  // carries the culling out once loop closing lets go.
  void SetNotErase();
  void SetErase();
  void AddLoopEdge(KeyFrame* kf);
  KeyFrameSet GetLoopEdges();
  KeyFrameSet GetConnectedKeyFrames();

  // Removes the keyframe from the graph, reattaching its children (never the first).
  void SetBadFlag();
  bool isBad();

  long mnId;
  const long mnFrameId;
  const double mTimeStamp;
  const Camera mCam;
  const int N;
  const std::vector<cv::KeyPoint> mvKeys, mvKeysUn;
  const std::vector<float> mvuRight, mvDepth;
  const cv::Mat mDescriptors;
  const std::vector<bool> mvbMasked;
  const int mnScaleLevels;
  const float mfScaleFactor, mfLogScaleFactor;
  const std::vector<float> mvScaleFactors, mvLevelSigma2, mvInvLevelSigma2;

  // Scratch of tracking and local mapping.
  long mnTrackReferenceForFrame = -1;
  long mnFuseTargetForKF = -1;
  long mnBALocalForKF = -1;
  long mnBAFixedForKF = -1;

  BowVector mBowVec;
  FeatureVector mFeatVec;
  // Keyframe database scratch (loop and relocalisation queries).
  long mnLoopQuery = -1, mnRelocQuery = -1;
  int mnLoopWords = 0, mnRelocWords = 0;
  double mLoopScore = 0, mRelocScore = 0;
  // Global BA: the optimised pose, and the pose before it (for propagating to new
  // keyframes made while it ran).
  Eigen::Matrix4d mTcwGBA = Eigen::Matrix4d::Identity(), mTcwBefGBA = Eigen::Matrix4d::Identity();
  long mnBAGlobalForKF = -1;

 private:
  void UpdateBestCovisibles();

  std::vector<std::vector<std::vector<size_t>>> mGrid;
  Eigen::Matrix4d mTcw, mTwc;
  Eigen::Matrix4d mTcp = Eigen::Matrix4d::Identity();
  Eigen::Vector3d mOw;
  std::vector<MapPoint*> mvpMapPoints;

  KeyFrameMap<int> mConnectedKeyFrameWeights;
  std::vector<KeyFrame*> mvpOrderedConnectedKeyFrames;
  bool mbFirstConnection = true;
  KeyFrame* mpParent = nullptr;
  KeyFrameSet mspChildrens;
  bool mbBad = false;
  bool mbNotErase = false, mbToBeErased = false;
  KeyFrameSet mspLoopEdges;
  Map* mpMap;

  std::mutex mMutexPose;
  std::mutex mMutexConnections;
  std::mutex mMutexFeatures;
};

}  // namespace sfgslam

// A 3D point of the map: its observations in keyframes, a representative descriptor,
// the mean viewing direction, the distances at which it can be seen at each scale and
// the found / visible counts that decide whether it is worth keeping.
#pragma once

#include <mutex>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "Ordering.h"

namespace sfgslam {

class KeyFrame;
class Map;

class MapPoint {
 public:
  MapPoint(const Eigen::Vector3d& pos, KeyFrame* refKF, Map* map, long id);

  void SetWorldPos(const Eigen::Vector3d& pos);
  Eigen::Vector3d GetWorldPos();
  Eigen::Vector3d GetNormal();

  KeyFrameMap<size_t> GetObservations();
  int Observations();
  void AddObservation(KeyFrame* kf, size_t idx);
  void EraseObservation(KeyFrame* kf);
  int GetIndexInKeyFrame(KeyFrame* kf);
  bool IsInKeyFrame(KeyFrame* kf);

  void SetBadFlag();
  bool isBad();
  // Moves every observation to pMP and marks this point bad.
  void Replace(MapPoint* pMP);
  MapPoint* GetReplaced();

  void IncreaseVisible(int n = 1);
  void IncreaseFound(int n = 1);
  float GetFoundRatio();
  int GetFound();

  // The observation descriptor with the least median distance to all others.
  void ComputeDistinctiveDescriptors();
  cv::Mat GetDescriptor();
  void UpdateNormalAndDepth();

  float GetMinDistanceInvariance();
  float GetMaxDistanceInvariance();
  int PredictScale(float dist, float logScaleFactor, int nLevels);

  long mnId;
  long mnFirstKFid;
  int nObs = 0;

  // Tracking scratch.
  float mTrackProjX = 0, mTrackProjY = 0, mTrackProjXR = 0;
  bool mbTrackInView = false;
  int mnTrackScaleLevel = 0;
  float mTrackViewCos = 0;
  long mnTrackReferenceForFrame = -1;
  long mnLastFrameSeen = -1;
  // The moving-mask rule (Tracking::CullMovingMapPoints): the last frame this point was
  // seen carried by a mover, and how many consecutive frames it has been.
  long mnLastMovingFrame = -1;
  int mnMovingRun = 0;
  // Local mapping scratch.
  long mnBALocalForKF = -1;
  long mnFuseCandidateForKF = -1;
  // Loop closing scratch.
  long mnLoopPointForKF = -1;
  long mnCorrectedByKF = -1;
  long mnCorrectedReference = -1;
  // Global BA: the optimised position, merged when the BA finishes.
  Eigen::Vector3d mPosGBA = Eigen::Vector3d::Zero();
  long mnBAGlobalForKF = -1;

  KeyFrame* GetReferenceKeyFrame();

 private:
  Eigen::Vector3d mWorldPos;
  KeyFrameMap<size_t> mObservations;
  Eigen::Vector3d mNormalVector = Eigen::Vector3d::Zero();
  cv::Mat mDescriptor;
  KeyFrame* mpRefKF;
  int mnVisible = 1;
  int mnFound = 1;
  bool mbBad = false;
  MapPoint* mpReplaced = nullptr;
  float mfMinDistance = 0, mfMaxDistance = 0;
  Map* mpMap;
  std::mutex mMutexPos;
  std::mutex mMutexFeatures;
};

}  // namespace sfgslam

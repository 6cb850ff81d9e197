// Local mapping, per keyframe: link its observations, cull recent map points, triangulate
// new ones with covisible keyframes, fuse duplicates, run local BA, cull redundant
// keyframes. Runs in its own thread, or in lockstep with tracking (deterministic mode).
#pragma once

#include <condition_variable>
#include <deque>
#include <list>
#include <mutex>

#include <Eigen/Core>

namespace sfgslam {

class KeyFrame;
class LoopClosing;
class Map;
class MapPoint;

class LocalMapping {
 public:
  explicit LocalMapping(Map* map);
  // Processed keyframes go on to loop closing.
  void SetLoopCloser(LoopClosing* loopCloser) { mpLoopCloser = loopCloser; }
  // Stops local mapping between keyframes (ORB-SLAM2's RequestStop / Release): aborts a
  // running local BA and holds the lock it takes per keyframe until the returned lock dies.
  std::unique_lock<std::mutex> Pause();

  // Thread body: processes keyframes until RequestFinish.
  void Run();
  // Lockstep mode: processes every queued keyframe now.
  void RunOnce();

  void InsertKeyFrame(KeyFrame* kf);
  bool AcceptKeyFrames();
  void InterruptBA();
  int KeyframesInQueue();
  void RequestFinish();
  // Drops queued keyframes and recent points (the map is being cleared); waits for the
  // thread to reach a safe point when it runs.
  void RequestReset(bool threaded);

 private:
  bool CheckNewKeyFrames();
  void ProcessKeyFrame();
  void ProcessNewKeyFrame();
  void MapPointCulling();
  void CreateNewMapPoints();
  void SearchInNeighbors();
  void KeyFrameCulling();
  Eigen::Matrix3d ComputeF12(KeyFrame* kf1, KeyFrame* kf2);
  void SetAcceptKeyFrames(bool flag);
  void ResetIfRequested();

  Map* mpMap;
  LoopClosing* mpLoopCloser = nullptr;
  std::mutex mMutexProcessing;  // held while one keyframe is processed
  KeyFrame* mpCurrentKeyFrame = nullptr;
  std::list<MapPoint*> mlpRecentAddedMapPoints;

  std::mutex mMutexNewKFs;
  std::condition_variable mCondNewKFs;
  std::deque<KeyFrame*> mlNewKeyFrames;
  bool mbAbortBA = false;
  bool mbFinishRequested = false;
  bool mbResetRequested = false;
  std::condition_variable mCondReset;

  std::mutex mMutexAccept;
  bool mbAcceptKeyFrames = true;
};

}  // namespace sfgslam

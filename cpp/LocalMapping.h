// Local mapping, per keyframe: link its observations, cull recent map points, triangulate
// new ones with covisible keyframes, fuse duplicates, run local BA, cull redundant
// keyframes. Runs in its own thread, or in lockstep with tracking (deterministic mode).
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <list>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "WorkerErrors.h"

namespace sfgslam {

class KeyFrame;
class LoopClosing;
class Map;
class MapPoint;

// What local mapping did with one keyframe: its wall time in ms (insertion, culling,
// triangulation, fusion, local BA, keyframe culling), and the map points it triangulated
// with its neighbours (a map that stops growing shows there first).
struct KeyFrameWork {
  float ms;
  int newPoints;
};

class LocalMapping {
 public:
  // `monocular`: keyframes without depth (ORB-SLAM2's mbMonocular rules).
  explicit LocalMapping(Map* map, bool monocular = false);
  // Processed keyframes go on to loop closing.
  void SetLoopCloser(LoopClosing* loopCloser) { mpLoopCloser = loopCloser; }
  // ORB-SLAM2's RequestStop / isStopped / Release, for loop closing: while a Pause lives,
  // tracking makes no keyframes and local mapping is idle with an empty queue, so every
  // keyframe is in the map (and in the spanning tree) when loop closing corrects it.
  class Pause {
   public:
    explicit Pause(LocalMapping* localMapper);
    ~Pause();
    Pause(const Pause&) = delete;
    Pause& operator=(const Pause&) = delete;

   private:
    LocalMapping* mpLocalMapper;
    std::unique_lock<std::mutex> mLock;
  };
  // Tracking asks before making a keyframe.
  bool StopRequested();
  bool FinishRequested();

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
  // What the worker caught (see WorkerErrors.h).
  std::vector<std::string> Errors() const { return mErrors.Messages(); }
  std::size_t ErrorCount() const { return mErrors.Count(); }
  // One entry per keyframe processed so far, in processing order.
  std::vector<KeyFrameWork> KeyFramesDone();

 private:
  bool CheckNewKeyFrames();
  // Run through mErrors.Guard: a failing keyframe stays in the map as far as it was
  // processed.
  void ProcessKeyFrame();
  void ProcessNewKeyFrame();
  void MapPointCulling();
  int CreateNewMapPoints();  // how many it made
  void SearchInNeighbors();
  void KeyFrameCulling();
  Eigen::Matrix3d ComputeF12(KeyFrame* kf1, KeyFrame* kf2);
  void SetAcceptKeyFrames(bool flag);
  void ResetIfRequested();

  Map* mpMap;
  LoopClosing* mpLoopCloser = nullptr;
  std::mutex mMutexProcessing;  // held while one keyframe is processed
  std::vector<KeyFrameWork> mvKeyFramesDone;  // under mMutexProcessing
  WorkerErrors mErrors{"local mapping"};
  bool mbStopRequested = false;  // under mMutexNewKFs
  const bool mbMonocular;
  KeyFrame* mpCurrentKeyFrame = nullptr;
  std::list<MapPoint*> mlpRecentAddedMapPoints;

  std::mutex mMutexNewKFs;
  std::condition_variable mCondNewKFs;
  std::deque<KeyFrame*> mlNewKeyFrames;
  std::atomic<bool> mbAbortBA{false};
  bool mbFinishRequested = false;
  bool mbResetRequested = false;
  std::condition_variable mCondReset;

  std::mutex mMutexAccept;
  bool mbAcceptKeyFrames = true;
};

}  // namespace sfgslam

// Loop closing, per keyframe (ORB-SLAM2's LoopClosing, in its own thread or in lockstep):
// detect a loop candidate with the keyframe database and check that it stays consistent
// over three keyframes; estimate the similarity between the two ends from matched map
// points (scale fixed for stereo and RGB-D); correct the keyframes around the current
// one, fuse the duplicated map points, optimise the essential graph, and run a global
// bundle adjustment whose result is merged into the map when it finishes.
//
// Masked keypoints take no part: they are in no BoW vector and no search grid, and the
// optimisers skip them, so a moving object can neither suggest nor support a loop.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "Ordering.h"
#include "Sim3Solver.h"
#include "WorkerErrors.h"

namespace sfgslam {

class KeyFrame;
class KeyFrameDatabase;
class LocalMapping;
class Map;
class MapPoint;

// A closed loop, for the run's statistics.
struct LoopEvent {
  long keyFrameId = 0, loopKeyFrameId = 0;
  double stamp = 0, loopStamp = 0;
  int matches = 0;  // map points matched between the two ends
};

class LoopClosing {
 public:
  using KeyFrameAndPose = KeyFrameMap<Sim3Solver::Sim3>;

  // `enabled` false: keyframes only enter the database (relocalisation still works).
  LoopClosing(Map* map, KeyFrameDatabase* db, bool fixScale, bool enabled, bool threaded);
  ~LoopClosing();
  LoopClosing(const LoopClosing&) = delete;
  LoopClosing& operator=(const LoopClosing&) = delete;

  void SetLocalMapper(LocalMapping* localMapper) { mpLocalMapper = localMapper; }

  // Thread body: processes keyframes until RequestFinish.
  void Run();
  // Lockstep mode: processes every queued keyframe now (global BA included).
  void RunOnce();
  void InsertKeyFrame(KeyFrame* kf);
  void RequestFinish();
  // Drops queued keyframes and the consistency state (the map is being cleared); stops a
  // running global BA first.
  void RequestReset();
  // Lets a running global BA finish and merges it (Shutdown).
  void WaitGlobalBA();

  std::vector<LoopEvent> GetLoops();
  // What the worker and its global BA caught (see WorkerErrors.h).
  std::vector<std::string> Errors() const { return mErrors.Messages(); }
  std::size_t ErrorCount() const { return mErrors.Count(); }

 private:
  bool CheckNewKeyFrames();
  // Run through mErrors.Guard: a failing keyframe just closes no loop.
  void ProcessKeyFrame();
  bool DetectLoop();
  bool ComputeSim3();
  void CorrectLoop();
  void SearchAndFuse(const KeyFrameAndPose& correctedPoses);
  void StartGlobalBA(long loopKF);
  void RunGlobalBundleAdjustment(long loopKF);
  void StopGlobalBA();
  void ResetState();

  Map* mpMap;
  KeyFrameDatabase* mpKeyFrameDB;
  LocalMapping* mpLocalMapper = nullptr;
  const bool mbFixScale, mbEnabled, mbThreaded;

  std::mutex mMutexQueue;
  std::condition_variable mCondQueue;
  std::deque<KeyFrame*> mlpLoopKeyFrameQueue;
  bool mbFinishRequested = false;
  std::mutex mMutexProcessing;  // held while one keyframe is processed
  WorkerErrors mErrors{"loop closing"};

  // The keyframe being processed and what DetectLoop / ComputeSim3 found for it.
  KeyFrame* mpCurrentKF = nullptr;
  KeyFrame* mpMatchedKF = nullptr;
  std::vector<std::pair<KeyFrameSet, int>> mvConsistentGroups;
  std::vector<KeyFrame*> mvpEnoughConsistentCandidates;
  std::vector<MapPoint*> mvpCurrentMatchedPoints;
  std::vector<MapPoint*> mvpLoopMapPoints;
  Sim3Solver::Sim3 mScw;
  long mLastLoopKFid = 0;

  // Global BA: one at a time; a new loop stops the running one.
  std::mutex mMutexGBA;
  std::thread mThreadGBA;
  std::atomic<bool> mbStopGBA{false};

  std::mutex mMutexLoops;
  std::vector<LoopEvent> mLoops;
};

}  // namespace sfgslam

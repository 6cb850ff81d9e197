// The system: owns the map, tracking and local mapping (in its own thread unless in
// deterministic lockstep mode), and hands out per-frame results and trajectories.
#pragma once

#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "LocalMapping.h"
#include "LoopClosing.h"
#include "Tracking.h"

namespace sfgslam {

class KeyFrameDatabase;
class Map;
class ORBVocabulary;

// What a Track* call reports about its frame.
struct TrackOutput {
  int state = Tracking::NO_IMAGES_YET;
  Eigen::Matrix4d Tcw = Eigen::Matrix4d::Identity();
  int keypoints = 0;
  int masked = 0;
  int inliers = 0;
  bool keyframe = false;
  int movingCulled = 0;  // map points culled as carried by a mover (Tracking.cc's rule)
};

// A camera-to-world pose with its stamp.
struct StampedPose {
  double stamp = 0;
  Eigen::Matrix4d Twc = Eigen::Matrix4d::Identity();
  bool lost = false;
};

class System {
 public:
  // The vocabulary is required: relocalisation and loop closing are part of the system.
  System(const SystemSettings& settings, std::shared_ptr<const ORBVocabulary> vocabulary);
  ~System();
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  TrackOutput TrackRGBD(const cv::Mat& gray, const cv::Mat& depthMetres, const cv::Mat& mask,
                        double stamp);
  TrackOutput TrackStereo(const cv::Mat& left, const cv::Mat& right, const cv::Mat& mask,
                          double stamp);
  // Monocular: grey image and mask (empty = none); scale is the initial map's (median
  // depth 1), so evaluate with a Sim(3) alignment.
  TrackOutput TrackMonocular(const cv::Mat& gray, const cv::Mat& mask, double stamp);
  // Stops local mapping (idempotent); call before reading trajectories for final results.
  void Shutdown();
  // Exceptions the worker threads caught, "worker: step: message" (empty on a clean run).
  std::vector<std::string> GetWorkerErrors() const;
  // How many exceptions the workers caught in all (GetWorkerErrors keeps the first).
  std::size_t GetWorkerErrorCount() const;
  // Local mapping's time and new map points per keyframe processed (LocalMapping::KeyFramesDone).
  std::vector<KeyFrameWork> GetLocalMappingWork() const;

  // Every input frame, through its reference keyframe (walking the spanning tree for
  // culled ones); lost frames repeat the last pose and are flagged.
  std::vector<StampedPose> GetCameraTrajectory();
  // The keyframes of the maps discarded by resets, then those still in the map, by id.
  std::vector<StampedPose> GetKeyFrameTrajectory();
  // The loops closed so far.
  std::vector<LoopEvent> GetLoops();

 private:
  TrackOutput Output(const Eigen::Matrix4d& Tcw);
  void AfterTrack();

  SystemSettings mSettings;
  std::shared_ptr<const ORBVocabulary> mpVocabulary;
  std::unique_ptr<KeyFrameDatabase> mpKeyFrameDB;
  std::unique_ptr<Map> mpMap;
  std::unique_ptr<LocalMapping> mpLocalMapper;
  std::unique_ptr<LoopClosing> mpLoopCloser;
  std::unique_ptr<Tracking> mpTracker;
  std::thread mLocalMappingThread, mLoopClosingThread;
  bool mbShutdown = false;
};

}  // namespace sfgslam

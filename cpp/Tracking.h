// Tracking, per frame: build the Frame, initialise the map (stereo / RGB-D), estimate the
// pose with the motion model or against the reference keyframe, refine it against the
// local map, and decide whether the frame becomes a keyframe.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "Frame.h"

namespace sfgslam {

class Initializer;
class KeyFrame;
class KeyFrameDatabase;
class LocalMapping;
class LoopClosing;
class Map;
class MapPoint;
class ORBextractor;

// ORB-SLAM2's numbering.
enum class Sensor { MONOCULAR = 0, STEREO = 1, RGBD = 2 };

// Settings of the whole system (ORB-SLAM2's YAML, parsed on the Rust side).
struct SystemSettings {
  Camera cam;
  int nFeatures = 1000;
  float scaleFactor = 1.2f;
  int nLevels = 8;
  int iniThFAST = 20;
  int minThFAST = 7;
  double fps = 30;
  Sensor sensor = Sensor::RGBD;
  bool deterministic = false;
  // Loop detection and correction (off: an ORB-SLAM2 run without its loop closer, for
  // comparisons); relocalisation works either way.
  bool loopClosing = true;
};

// One entry per input frame, for the camera trajectory.
struct FrameRecord {
  double stamp = 0;
  Eigen::Matrix4d Tcr = Eigen::Matrix4d::Identity();  // relative to the reference keyframe
  KeyFrame* ref = nullptr;  // null: Tcr holds the world pose Tcw (before init or after a reset)
  bool lost = true;
};

// A keyframe of a map that a reset discarded, frozen at its last pose.
struct FrozenKeyFrame {
  double stamp = 0;
  Eigen::Matrix4d Twc = Eigen::Matrix4d::Identity();
};

class Tracking {
 public:
  enum State { SYSTEM_NOT_READY = -1, NO_IMAGES_YET = 0, NOT_INITIALIZED = 1, OK = 2, LOST = 3 };

  Tracking(const SystemSettings& settings, const ORBVocabulary* vocabulary,
           KeyFrameDatabase* keyFrameDB, Map* map, LocalMapping* localMapper,
           LoopClosing* loopCloser);
  ~Tracking();

  // Each returns the pose Tcw of the frame (meaningful when the state is OK).
  Eigen::Matrix4d GrabImageRGBD(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                                double stamp);
  Eigen::Matrix4d GrabImageStereo(const cv::Mat& left, const cv::Mat& right, const cv::Mat& mask,
                                  double stamp);
  Eigen::Matrix4d GrabImageMonocular(const cv::Mat& gray, const cv::Mat& mask, double stamp);

  State mState = NO_IMAGES_YET;
  Frame mCurrentFrame;
  int mnMatchesInliers = 0;
  bool mbNewKeyFrame = false;  // set when the last frame created a keyframe
  // The motion mask of the last keyframe (CreateNewKeyFrame's rule for uncovered background).
  cv::Mat mLastKeyFrameMask;
  Eigen::Matrix4d mLastKeyFrameTcw = Eigen::Matrix4d::Identity();
  int mnMovingCulled = 0;      // map points the last frame culled as carried by a mover
  std::vector<FrameRecord> mRecords;
  // The keyframes of the maps before each reset, oldest first.
  std::vector<FrozenKeyFrame> mFrozenKeyFrames;

 private:
  // The extractors' budgets for a frame with this motion mask (see kMaxMaskedBudgetScale).
  void BudgetFeatures(const cv::Mat& mask);
  void Track();
  void StereoInitialization();
  // Monocular: two-view initialisation against a reference frame (Initializer), then
  // the initial map of two keyframes, globally adjusted and scaled to median depth 1.
  void MonocularInitialization();
  void CreateInitialMapMonocular(const Eigen::Matrix3d& R21, const Eigen::Vector3d& t21,
                                 const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<bool>& triangulated);
  void ResetMonocularInitializer();
  void CheckReplacedInLastFrame();
  void UpdateLastFrame();
  bool TrackReferenceKeyFrame();
  bool TrackWithMotionModel();
  bool TrackLocalMap();
  bool Relocalization();
  void UpdateLocalMap();
  void UpdateLocalKeyFrames();
  void UpdateLocalPoints();
  void SearchLocalPoints();
  // Culls the local map points a mover carries away (the rule is in Tracking.cc).
  void CullMovingMapPoints();
  bool NeedNewKeyFrame();
  void CreateNewKeyFrame();
  // A new map point at x3D from the current frame's keypoint i, observed by kf.
  void MapKeypoint(KeyFrame* kf, int i, const Eigen::Vector3d& x3D);
  int DiscardOutliers();
  void Reset();
  void AnchorInitialMap(KeyFrame* first, KeyFrame* second);
  void Record();

  SystemSettings mSettings;
  const ORBVocabulary* mpVocabulary;
  KeyFrameDatabase* mpKeyFrameDB;
  Map* mpMap;
  LocalMapping* mpLocalMapper;
  LoopClosing* mpLoopCloser;
  std::unique_ptr<ORBextractor> mpORBextractorLeft, mpORBextractorRight;
  // Monocular initialisation extracts twice the features (ORB-SLAM2's mpIniORBextractor).
  std::unique_ptr<ORBextractor> mpIniORBextractor;
  // Monocular initialisation state: the reference frame, its initialiser and matches.
  Frame mInitialFrame;
  std::unique_ptr<Initializer> mpInitializer;
  std::vector<int> mvIniMatches;
  // Where each reference keypoint was last matched: the next search window's centre.
  std::vector<cv::Point2f> mvIniPrevMatched;
  long mnNextFrameId = 0;

  Frame mLastFrame;
  KeyFrame* mpReferenceKF = nullptr;
  long mnLastKeyFrameId = 0;
  long mnLastRelocFrameId = -1;  // -1: never relocalised
  std::vector<KeyFrame*> mvpLocalKeyFrames;
  std::vector<MapPoint*> mvpLocalMapPoints;
  Eigen::Matrix4d mVelocity = Eigen::Matrix4d::Identity();
  bool mbVelocity = false;
  int mMaxFrames = 30;
  // After a reset the next map starts at the last tracked pose (and, monocular, at the
  // old map's scene depth), so the trajectory goes on in one frame instead of restarting
  // at the origin.
  bool mbAnchored = false;
  Eigen::Matrix4d mAnchorTcw = Eigen::Matrix4d::Identity();
  double mAnchorDepth = 1.0;
};

}  // namespace sfgslam

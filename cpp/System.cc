#include "System.h"

#include <stdexcept>

#include "KeyFrame.h"
#include "KeyFrameDatabase.h"
#include "LocalMapping.h"
#include "Map.h"
#include "Vocabulary.h"

namespace sfgslam {

namespace {
Eigen::Matrix4d Inverse(const Eigen::Matrix4d& T) {
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  inv.block<3, 3>(0, 0) = T.block<3, 3>(0, 0).transpose();
  inv.block<3, 1>(0, 3) = -inv.block<3, 3>(0, 0) * T.block<3, 1>(0, 3);
  return inv;
}
}  // namespace

System::System(const SystemSettings& settings, std::shared_ptr<const ORBVocabulary> vocabulary)
    : mSettings(settings), mpVocabulary(std::move(vocabulary)) {
  if (!mpVocabulary || mpVocabulary->Empty()) throw std::invalid_argument("System: an empty vocabulary");
  mpKeyFrameDB = std::make_unique<KeyFrameDatabase>(*mpVocabulary);
  mpMap = std::make_unique<Map>();
  mpMap->SetKeyFrameDatabase(mpKeyFrameDB.get());
  mpLocalMapper = std::make_unique<LocalMapping>(mpMap.get(), settings.sensor == Sensor::MONOCULAR);
  const bool threaded = !settings.deterministic;
  // Stereo and RGB-D know the scale: their loop's similarity is rigid.
  const bool fixScale = settings.sensor != Sensor::MONOCULAR;
  mpLoopCloser = std::make_unique<LoopClosing>(mpMap.get(), mpKeyFrameDB.get(), fixScale,
                                               settings.loopClosing, threaded);
  mpLocalMapper->SetLoopCloser(mpLoopCloser.get());
  mpLoopCloser->SetLocalMapper(mpLocalMapper.get());
  mpTracker = std::make_unique<Tracking>(settings, mpVocabulary.get(), mpKeyFrameDB.get(), mpMap.get(),
                                         mpLocalMapper.get(), mpLoopCloser.get());
  if (threaded) {
    mLocalMappingThread = std::thread([this] { mpLocalMapper->Run(); });
    mLoopClosingThread = std::thread([this] { mpLoopCloser->Run(); });
  }
}

System::~System() {
  // A destructor must not throw: a failed shutdown was already reported to whoever
  // called Shutdown(); here it can only be dropped.
  try {
    Shutdown();
  } catch (const std::exception&) {
  }
}

void System::Shutdown() {
  if (mbShutdown) return;
  mbShutdown = true;
  if (mLocalMappingThread.joinable()) {
    mpLocalMapper->RequestFinish();
    mLocalMappingThread.join();
  } else {
    mpLocalMapper->RunOnce();
  }
  if (mLoopClosingThread.joinable()) {
    mpLoopCloser->RequestFinish();
    mLoopClosingThread.join();
  } else {
    mpLoopCloser->RunOnce();
  }
  mpLoopCloser->WaitGlobalBA();
}

void System::AfterTrack() {
  // Lockstep: local mapping runs to completion on the keyframe just inserted.
  if (mSettings.deterministic && mpTracker->mbNewKeyFrame) {
    mpLocalMapper->RunOnce();
    mpLoopCloser->RunOnce();
  }
}

TrackOutput System::Output(const Eigen::Matrix4d& Tcw) {
  TrackOutput out;
  out.state = mpTracker->mState;
  out.Tcw = Tcw;
  out.keypoints = mpTracker->mCurrentFrame.N;
  out.masked = mpTracker->mCurrentFrame.nMasked;
  out.inliers = mpTracker->mnMatchesInliers;
  out.keyframe = mpTracker->mbNewKeyFrame;
  out.movingCulled = mpTracker->mnMovingCulled;
  return out;
}

TrackOutput System::TrackRGBD(const cv::Mat& gray, const cv::Mat& depthMetres, const cv::Mat& mask,
                              double stamp) {
  if (mbShutdown) throw std::logic_error("System: TrackRGBD after Shutdown");
  if (mSettings.sensor != Sensor::RGBD) throw std::logic_error("System: TrackRGBD on a non-RGB-D system");
  const Eigen::Matrix4d Tcw = mpTracker->GrabImageRGBD(gray, depthMetres, mask, stamp);
  AfterTrack();
  return Output(Tcw);
}

TrackOutput System::TrackStereo(const cv::Mat& left, const cv::Mat& right, const cv::Mat& mask,
                                double stamp) {
  if (mbShutdown) throw std::logic_error("System: TrackStereo after Shutdown");
  if (mSettings.sensor != Sensor::STEREO) throw std::logic_error("System: TrackStereo on a non-stereo system");
  const Eigen::Matrix4d Tcw = mpTracker->GrabImageStereo(left, right, mask, stamp);
  AfterTrack();
  return Output(Tcw);
}

TrackOutput System::TrackMonocular(const cv::Mat& gray, const cv::Mat& mask, double stamp) {
  if (mbShutdown) throw std::logic_error("System: TrackMonocular after Shutdown");
  if (mSettings.sensor != Sensor::MONOCULAR)
    throw std::logic_error("System: TrackMonocular on a stereo or RGB-D system");
  const Eigen::Matrix4d Tcw = mpTracker->GrabImageMonocular(gray, mask, stamp);
  AfterTrack();
  return Output(Tcw);
}

std::vector<StampedPose> System::GetCameraTrajectory() {
  std::lock_guard<std::mutex> lock(mpMap->mMutexMapUpdate);
  std::vector<StampedPose> out;
  out.reserve(mpTracker->mRecords.size());
  for (const FrameRecord& r : mpTracker->mRecords) {
    StampedPose p;
    p.stamp = r.stamp;
    p.lost = r.lost;
    Eigen::Matrix4d Tcw = r.Tcr;
    if (r.ref) {
      KeyFrame* kf = r.ref;
      Eigen::Matrix4d Trw = Eigen::Matrix4d::Identity();
      // A culled keyframe: chain its frozen pose relative to its parent.
      while (kf->isBad() && kf->GetParent()) {
        Trw = Trw * kf->GetTcp();
        kf = kf->GetParent();
      }
      Tcw = r.Tcr * Trw * kf->GetPose();
    }
    p.Twc = Inverse(Tcw);
    out.push_back(p);
  }
  return out;
}

std::vector<LoopEvent> System::GetLoops() { return mpLoopCloser->GetLoops(); }

std::vector<std::string> System::GetWorkerErrors() const {
  std::vector<std::string> out = mpLocalMapper->Errors();
  for (std::string& e : mpLoopCloser->Errors()) out.push_back(std::move(e));
  return out;
}

std::size_t System::GetWorkerErrorCount() const {
  return mpLocalMapper->ErrorCount() + mpLoopCloser->ErrorCount();
}

std::vector<KeyFrameWork> System::GetLocalMappingWork() const {
  return mpLocalMapper->KeyFramesDone();
}

std::vector<StampedPose> System::GetKeyFrameTrajectory() {
  std::lock_guard<std::mutex> lock(mpMap->mMutexMapUpdate);
  std::vector<StampedPose> out;
  // The maps before a reset first: their keyframes are older than every one in the map.
  for (const FrozenKeyFrame& f : mpTracker->mFrozenKeyFrames) {
    StampedPose p;
    p.stamp = f.stamp;
    p.Twc = f.Twc;
    out.push_back(p);
  }
  for (KeyFrame* kf : mpMap->GetAllKeyFrames()) {
    if (kf->isBad()) continue;
    StampedPose p;
    p.stamp = kf->mTimeStamp;
    p.Twc = kf->GetPoseInverse();
    out.push_back(p);
  }
  return out;
}

}  // namespace sfgslam

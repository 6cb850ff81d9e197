#include "LocalMapping.h"

#include <cmath>
#include <chrono>
#include <exception>
#include <thread>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "KeyFrame.h"
#include "Map.h"
#include "LoopClosing.h"
#include "MapPoint.h"
#include "ORBmatcher.h"
#include "Optimizer.h"

namespace sfgslam {

namespace {
// Map point culling (ORB-SLAM2): found/visible under 0.25, or, two keyframes after
// creation, seen by at most 3 keyframes (stereo/RGB-D; 2 monocular); checked for three
// keyframes.
constexpr float kMinFoundRatio = 0.25f;
constexpr int kMinObservationsStereo = 3;
constexpr int kMinObservationsMono = 2;
constexpr long kCullingProbation = 2;
constexpr long kCullingWindow = 3;
// Triangulation with the 10 best covisible keyframes (20 monocular), ratio 0.6.
constexpr int kTriangulationNeighbours = 10;
constexpr int kTriangulationNeighboursMono = 20;
// Monocular: a neighbour whose baseline is under 1% of its median scene depth gives
// no parallax worth triangulating.
constexpr double kMinBaselineDepthRatio = 0.01;
constexpr int kMedianQuantile = 2;
constexpr float kTriangulationRatio = 0.6f;
constexpr double kMaxParallaxCos = 0.9998;
constexpr double kChi2Mono = 5.991;
constexpr double kChi2Stereo = 7.8;
constexpr float kScaleConsistency = 1.5f;
// Fusion: 10 first-order (20 monocular) and 5 second-order neighbours.
constexpr int kFuseNeighbours = 10;
constexpr int kFuseNeighboursMono = 20;
constexpr int kFuseSecondNeighbours = 5;
// Keyframe culling: redundant when > 90% of its close points are seen by >= 3 others
// at the same or a finer scale.
constexpr int kRedundantObservers = 3;
constexpr float kRedundantShare = 0.9f;
// How often a pause checks whether local mapping has drained its queue.
constexpr int kPausePollMs = 1;
// Local BA only once the map has more than two keyframes.
constexpr long kMinKeyFramesForBA = 2;

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}
}  // namespace

LocalMapping::LocalMapping(Map* map, bool monocular) : mpMap(map), mbMonocular(monocular) {}

void LocalMapping::InsertKeyFrame(KeyFrame* kf) {
  {
    std::lock_guard<std::mutex> lock(mMutexNewKFs);
    mlNewKeyFrames.push_back(kf);
    mbAbortBA = true;
  }
  mCondNewKFs.notify_one();
}

bool LocalMapping::CheckNewKeyFrames() {
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  return !mlNewKeyFrames.empty();
}

int LocalMapping::KeyframesInQueue() {
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  return static_cast<int>(mlNewKeyFrames.size());
}

bool LocalMapping::AcceptKeyFrames() {
  std::lock_guard<std::mutex> lock(mMutexAccept);
  return mbAcceptKeyFrames;
}

void LocalMapping::SetAcceptKeyFrames(bool flag) {
  std::lock_guard<std::mutex> lock(mMutexAccept);
  mbAcceptKeyFrames = flag;
}

void LocalMapping::InterruptBA() {
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  mbAbortBA = true;
}

LocalMapping::Pause::Pause(LocalMapping* localMapper) : mpLocalMapper(localMapper) {
  {
    std::lock_guard<std::mutex> lock(localMapper->mMutexNewKFs);
    localMapper->mbStopRequested = true;
  }
  // A frame being tracked may still insert a keyframe: it holds the map for the whole
  // frame, so once the map is free no new keyframe can come.
  { std::lock_guard<std::mutex> wait(localMapper->mpMap->mMutexMapUpdate); }
  // Local mapping drains its queue, then stops between keyframes.
  while (localMapper->KeyframesInQueue() > 0 && !localMapper->FinishRequested())
    std::this_thread::sleep_for(std::chrono::milliseconds(kPausePollMs));
  localMapper->InterruptBA();
  mLock = std::unique_lock<std::mutex>(localMapper->mMutexProcessing);
}

LocalMapping::Pause::~Pause() {
  mLock.unlock();
  std::lock_guard<std::mutex> lock(mpLocalMapper->mMutexNewKFs);
  mpLocalMapper->mbStopRequested = false;
}

bool LocalMapping::StopRequested() {
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  return mbStopRequested;
}

bool LocalMapping::FinishRequested() {
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  return mbFinishRequested;
}

void LocalMapping::RequestFinish() {
  {
    std::lock_guard<std::mutex> lock(mMutexNewKFs);
    mbFinishRequested = true;
    mbAbortBA = true;
  }
  mCondNewKFs.notify_one();
}

void LocalMapping::RequestReset(bool threaded) {
  std::unique_lock<std::mutex> lock(mMutexNewKFs);
  if (!threaded) {
    mlNewKeyFrames.clear();
    mlpRecentAddedMapPoints.clear();
    return;
  }
  mbResetRequested = true;
  mbAbortBA = true;
  mCondNewKFs.notify_one();
  mCondReset.wait(lock, [&] { return !mbResetRequested || mbFinishRequested; });
}

void LocalMapping::ResetIfRequested() {
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  if (!mbResetRequested) return;
  mlNewKeyFrames.clear();
  mlpRecentAddedMapPoints.clear();
  mbResetRequested = false;
  mCondReset.notify_all();
}

void LocalMapping::Run() {
  for (;;) {
    SetAcceptKeyFrames(false);
    if (CheckNewKeyFrames()) mErrors.Guard("keyframe", [this] { ProcessKeyFrame(); });
    ResetIfRequested();
    SetAcceptKeyFrames(true);
    std::unique_lock<std::mutex> lock(mMutexNewKFs);
    if (mbFinishRequested) break;
    mCondNewKFs.wait(lock, [&] {
      return !mlNewKeyFrames.empty() || mbFinishRequested || mbResetRequested;
    });
    if (mbFinishRequested) break;
  }
  // Keyframes still queued become part of the map (so that the map owns them and the
  // trajectory can go through them), unprocessed.
  std::lock_guard<std::mutex> lock(mMutexNewKFs);
  for (KeyFrame* kf : mlNewKeyFrames) mpMap->AddKeyFrame(kf);
  mlNewKeyFrames.clear();
  mCondReset.notify_all();
}

void LocalMapping::RunOnce() {
  while (CheckNewKeyFrames()) mErrors.Guard("keyframe", [this] { ProcessKeyFrame(); });
}

// Lock scope as ORB-SLAM2's: the steps below change keyframes and map points through
// their own mutexes and take no map-wide lock, so tracking runs while a keyframe is
// processed; only local BA's write-back holds the map-update mutex (Optimizer), which
// keeps a tracked frame from seeing half of an optimisation.
void LocalMapping::ProcessKeyFrame() {
  std::lock_guard<std::mutex> processing(mMutexProcessing);
  const auto start = std::chrono::steady_clock::now();
  ProcessNewKeyFrame();
  MapPointCulling();
  const int created = CreateNewMapPoints();
  if (!CheckNewKeyFrames()) SearchInNeighbors();
  {
    std::lock_guard<std::mutex> lock(mMutexNewKFs);
    mbAbortBA = false;
  }
  if (!CheckNewKeyFrames()) {
    if (mpMap->KeyFramesInMap() > kMinKeyFramesForBA)
      Optimizer::LocalBundleAdjustment(mpCurrentKeyFrame, &mbAbortBA, mpMap);
    KeyFrameCulling();
  }
  if (mpLoopCloser) mpLoopCloser->InsertKeyFrame(mpCurrentKeyFrame);
  mvKeyFramesDone.push_back(
      {std::chrono::duration<float, std::milli>(std::chrono::steady_clock::now() - start).count(),
       created});
}

std::vector<KeyFrameWork> LocalMapping::KeyFramesDone() {
  std::lock_guard<std::mutex> processing(mMutexProcessing);
  return mvKeyFramesDone;
}

void LocalMapping::ProcessNewKeyFrame() {
  {
    std::lock_guard<std::mutex> lock(mMutexNewKFs);
    mpCurrentKeyFrame = mlNewKeyFrames.front();
    mlNewKeyFrames.pop_front();
  }
  const std::vector<MapPoint*> mps = mpCurrentKeyFrame->GetMapPointMatches();
  for (size_t i = 0; i < mps.size(); i++) {
    MapPoint* mp = mps[i];
    if (!mp || mp->isBad()) continue;
    if (!mp->IsInKeyFrame(mpCurrentKeyFrame)) {
      mp->AddObservation(mpCurrentKeyFrame, i);
      mp->UpdateNormalAndDepth();
      mp->ComputeDistinctiveDescriptors();
    } else {
      // Created by this keyframe (stereo/RGB-D close points): on probation.
      mlpRecentAddedMapPoints.push_back(mp);
    }
  }
  mpCurrentKeyFrame->UpdateConnections();
  mpMap->AddKeyFrame(mpCurrentKeyFrame);
}

void LocalMapping::MapPointCulling() {
  const long current = mpCurrentKeyFrame->mnId;
  const int minObservations = mbMonocular ? kMinObservationsMono : kMinObservationsStereo;
  for (auto it = mlpRecentAddedMapPoints.begin(); it != mlpRecentAddedMapPoints.end();) {
    MapPoint* mp = *it;
    if (mp->isBad()) {
      it = mlpRecentAddedMapPoints.erase(it);
    } else if (mp->GetFoundRatio() < kMinFoundRatio) {
      mp->SetBadFlag();
      it = mlpRecentAddedMapPoints.erase(it);
    } else if (current - mp->mnFirstKFid >= kCullingProbation &&
               mp->Observations() <= minObservations) {
      mp->SetBadFlag();
      it = mlpRecentAddedMapPoints.erase(it);
    } else if (current - mp->mnFirstKFid >= kCullingWindow) {
      it = mlpRecentAddedMapPoints.erase(it);
    } else {
      ++it;
    }
  }
}

Eigen::Matrix3d LocalMapping::ComputeF12(KeyFrame* kf1, KeyFrame* kf2) {
  const Eigen::Matrix4d T1w = kf1->GetPose(), T2w = kf2->GetPose();
  const Eigen::Matrix3d R1w = T1w.block<3, 3>(0, 0), R2w = T2w.block<3, 3>(0, 0);
  const Eigen::Vector3d t1w = T1w.block<3, 1>(0, 3), t2w = T2w.block<3, 1>(0, 3);
  const Eigen::Matrix3d R12 = R1w * R2w.transpose();
  const Eigen::Vector3d t12 = -R12 * t2w + t1w;
  Eigen::Matrix3d K1, K2;
  K1 << kf1->mCam.fx, 0, kf1->mCam.cx, 0, kf1->mCam.fy, kf1->mCam.cy, 0, 0, 1;
  K2 << kf2->mCam.fx, 0, kf2->mCam.cx, 0, kf2->mCam.fy, kf2->mCam.cy, 0, 0, 1;
  return K1.transpose().inverse() * Skew(t12) * R12 * K2.inverse();
}

int LocalMapping::CreateNewMapPoints() {
  KeyFrame* kf1 = mpCurrentKeyFrame;
  const std::vector<KeyFrame*> neighbours = kf1->GetBestCovisibilityKeyFrames(
      mbMonocular ? kTriangulationNeighboursMono : kTriangulationNeighbours);
  ORBmatcher matcher(kTriangulationRatio, false);
  const Eigen::Matrix4d T1 = kf1->GetPose();
  const Eigen::Matrix3d Rcw1 = T1.block<3, 3>(0, 0), Rwc1 = Rcw1.transpose();
  const Eigen::Vector3d tcw1 = T1.block<3, 1>(0, 3), Ow1 = kf1->GetCameraCenter();
  const Camera& c1 = kf1->mCam;
  const float ratioFactor = kScaleConsistency * kf1->mfScaleFactor;
  int created = 0;

  for (size_t n = 0; n < neighbours.size(); n++) {
    if (n > 0 && CheckNewKeyFrames()) return created;
    KeyFrame* kf2 = neighbours[n];
    const Eigen::Vector3d Ow2 = kf2->GetCameraCenter();
    const double baseline = (Ow2 - Ow1).norm();
    if (mbMonocular) {
      const float medianDepth2 = kf2->ComputeSceneMedianDepth(kMedianQuantile);
      if (medianDepth2 <= 0 || baseline / medianDepth2 < kMinBaselineDepthRatio) continue;
    } else if (baseline < kf2->mCam.b) {
      continue;  // baseline under the stereo one
    }
    const Eigen::Matrix3d F12 = ComputeF12(kf1, kf2);
    std::vector<std::pair<size_t, size_t>> matches;
    matcher.SearchForTriangulation(kf1, kf2, F12, matches, false, mbMonocular);
    const Eigen::Matrix4d T2 = kf2->GetPose();
    const Eigen::Matrix3d Rcw2 = T2.block<3, 3>(0, 0), Rwc2 = Rcw2.transpose();
    const Eigen::Vector3d tcw2 = T2.block<3, 1>(0, 3);
    const Camera& c2 = kf2->mCam;

    for (auto [i1, i2] : matches) {
      const cv::KeyPoint& kp1 = kf1->mvKeysUn[i1];
      const cv::KeyPoint& kp2 = kf2->mvKeysUn[i2];
      const float ur1 = kf1->mvuRight[i1], ur2 = kf2->mvuRight[i2];
      const bool stereo1 = ur1 >= 0, stereo2 = ur2 >= 0;
      const Eigen::Vector3d xn1((kp1.pt.x - c1.cx) / c1.fx, (kp1.pt.y - c1.cy) / c1.fy, 1.0);
      const Eigen::Vector3d xn2((kp2.pt.x - c2.cx) / c2.fx, (kp2.pt.y - c2.cy) / c2.fy, 1.0);
      const Eigen::Vector3d ray1 = Rwc1 * xn1, ray2 = Rwc2 * xn2;
      const double cosRays = ray1.dot(ray2) / (ray1.norm() * ray2.norm());
      double cosStereo1 = cosRays + 1, cosStereo2 = cosRays + 1;
      if (stereo1) cosStereo1 = std::cos(2 * std::atan2(c1.b / 2, kf1->mvDepth[i1]));
      if (stereo2) cosStereo2 = std::cos(2 * std::atan2(c2.b / 2, kf2->mvDepth[i2]));
      const double cosStereo = std::min(cosStereo1, cosStereo2);

      Eigen::Vector3d x3D;
      if (cosRays < cosStereo && cosRays > 0 && (stereo1 || stereo2 || cosRays < kMaxParallaxCos)) {
        // Linear triangulation (DLT) from the two rays.
        Eigen::Matrix4d A;
        const Eigen::Matrix<double, 3, 4> P1 = T1.topRows<3>(), P2 = T2.topRows<3>();
        A.row(0) = xn1.x() * P1.row(2) - P1.row(0);
        A.row(1) = xn1.y() * P1.row(2) - P1.row(1);
        A.row(2) = xn2.x() * P2.row(2) - P2.row(0);
        A.row(3) = xn2.y() * P2.row(2) - P2.row(1);
        Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
        const Eigen::Vector4d h = svd.matrixV().col(3);
        if (h(3) == 0) continue;
        x3D = h.head<3>() / h(3);
      } else if (stereo1 && cosStereo1 < cosStereo2) {
        if (!kf1->UnprojectStereo(static_cast<int>(i1), x3D)) continue;
      } else if (stereo2 && cosStereo2 < cosStereo1) {
        if (!kf2->UnprojectStereo(static_cast<int>(i2), x3D)) continue;
      } else {
        continue;  // no parallax
      }

      const double z1 = Rcw1.row(2).dot(x3D) + tcw1.z();
      const double z2 = Rcw2.row(2).dot(x3D) + tcw2.z();
      if (z1 <= 0 || z2 <= 0) continue;

      auto reprojectionOk = [](const Eigen::Vector3d& xc, const Camera& c, const cv::KeyPoint& kp,
                               float ur, bool stereo, float sigma2) {
        const double invz = 1.0 / xc.z();
        const double u = c.fx * xc.x() * invz + c.cx, v = c.fy * xc.y() * invz + c.cy;
        const double ex = u - kp.pt.x, ey = v - kp.pt.y;
        if (!stereo) return ex * ex + ey * ey <= kChi2Mono * sigma2;
        const double er = u - c.bf * invz - ur;
        return ex * ex + ey * ey + er * er <= kChi2Stereo * sigma2;
      };
      if (!reprojectionOk(Rcw1 * x3D + tcw1, c1, kp1, ur1, stereo1, kf1->mvLevelSigma2[kp1.octave]))
        continue;
      if (!reprojectionOk(Rcw2 * x3D + tcw2, c2, kp2, ur2, stereo2, kf2->mvLevelSigma2[kp2.octave]))
        continue;

      const double dist1 = (x3D - Ow1).norm(), dist2 = (x3D - Ow2).norm();
      if (dist1 == 0 || dist2 == 0) continue;
      const double ratioDist = dist2 / dist1;
      const double ratioOctave = kf1->mvScaleFactors[kp1.octave] / kf2->mvScaleFactors[kp2.octave];
      if (ratioDist * ratioFactor < ratioOctave || ratioDist > ratioOctave * ratioFactor) continue;

      MapPoint* mp = new MapPoint(x3D, kf1, mpMap, mpMap->NextMapPointId());
      mpMap->AddMapPoint(mp);
      mp->AddObservation(kf1, i1);
      mp->AddObservation(kf2, i2);
      kf1->AddMapPoint(mp, i1);
      kf2->AddMapPoint(mp, i2);
      mp->ComputeDistinctiveDescriptors();
      mp->UpdateNormalAndDepth();
      mlpRecentAddedMapPoints.push_back(mp);
      created++;
    }
  }
  return created;
}

void LocalMapping::SearchInNeighbors() {
  KeyFrame* cur = mpCurrentKeyFrame;
  std::vector<KeyFrame*> targets;
  for (KeyFrame* kf :
       cur->GetBestCovisibilityKeyFrames(mbMonocular ? kFuseNeighboursMono : kFuseNeighbours)) {
    if (kf->isBad() || kf->mnFuseTargetForKF == cur->mnId) continue;
    targets.push_back(kf);
    kf->mnFuseTargetForKF = cur->mnId;
  }
  const size_t first = targets.size();
  for (size_t i = 0; i < first; i++)
    for (KeyFrame* kf2 : targets[i]->GetBestCovisibilityKeyFrames(kFuseSecondNeighbours)) {
      if (kf2->isBad() || kf2->mnFuseTargetForKF == cur->mnId || kf2 == cur) continue;
      targets.push_back(kf2);
      kf2->mnFuseTargetForKF = cur->mnId;
    }

  ORBmatcher matcher;
  const std::vector<MapPoint*> curPoints = cur->GetMapPointMatches();
  for (KeyFrame* kf : targets) matcher.Fuse(kf, curPoints);

  std::vector<MapPoint*> candidates;
  for (KeyFrame* kf : targets)
    for (MapPoint* mp : kf->GetMapPointMatches()) {
      if (!mp || mp->isBad() || mp->mnFuseCandidateForKF == cur->mnId) continue;
      mp->mnFuseCandidateForKF = cur->mnId;
      candidates.push_back(mp);
    }
  matcher.Fuse(cur, candidates);

  for (MapPoint* mp : cur->GetMapPointMatches())
    if (mp && !mp->isBad()) {
      mp->ComputeDistinctiveDescriptors();
      mp->UpdateNormalAndDepth();
    }
  cur->UpdateConnections();
}

void LocalMapping::KeyFrameCulling() {
  for (KeyFrame* kf : mpCurrentKeyFrame->GetVectorCovisibleKeyFrames()) {
    if (kf->mnId == 0 || kf->isBad()) continue;
    const std::vector<MapPoint*> mps = kf->GetMapPointMatches();
    int nRedundant = 0, nPoints = 0;
    for (size_t i = 0; i < mps.size(); i++) {
      MapPoint* mp = mps[i];
      if (!mp || mp->isBad()) continue;
      // Only close points count for stereo / RGB-D keyframes; every point for monocular.
      if (!mbMonocular && (kf->mvDepth[i] > kf->mCam.thDepth || kf->mvDepth[i] < 0)) continue;
      nPoints++;
      if (mp->Observations() <= kRedundantObservers) continue;
      const int level = kf->mvKeysUn[i].octave;
      int nObs = 0;
      for (auto& [other, idx] : mp->GetObservations()) {
        if (other == kf) continue;
        if (other->mvKeysUn[idx].octave <= level + 1 && ++nObs >= kRedundantObservers) break;
      }
      if (nObs >= kRedundantObservers) nRedundant++;
    }
    if (nRedundant > kRedundantShare * nPoints) kf->SetBadFlag();
  }
}

}  // namespace sfgslam

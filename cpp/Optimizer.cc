#include "Optimizer.h"

#include <algorithm>
#include <exception>
#include <mutex>
#include <vector>

#include "Frame.h"
#include "KeyFrame.h"
#include "Map.h"
#include "MapPoint.h"
#include "optimize/Problems.h"

namespace sfgslam {

namespace {

// Motion-only BA needs a minimal set of correspondences to be meaningful.
constexpr int kMinPoseObservations = 3;

optimize::Pinhole ToPinhole(const Camera& c) {
  optimize::Pinhole p;
  p.fx = c.fx;
  p.fy = c.fy;
  p.cx = c.cx;
  p.cy = c.cy;
  p.bf = c.bf;
  return p;
}

}  // namespace

int Optimizer::PoseOptimization(Frame* F) {
  std::vector<optimize::PoseObservation> obs;
  std::vector<int> index;
  obs.reserve(F->N);
  index.reserve(F->N);
  for (int i = 0; i < F->N; i++) {
    MapPoint* mp = F->mvpMapPoints[i];
    if (!mp || F->mvbMasked[i]) continue;
    F->mvbOutlier[i] = false;
    optimize::PoseObservation o;
    o.Xw = mp->GetWorldPos();
    o.uv = Eigen::Vector2d(F->mvKeysUn[i].pt.x, F->mvKeysUn[i].pt.y);
    o.uR = F->mvuRight[i];
    o.invSigma2 = F->mvInvLevelSigma2[F->mvKeysUn[i].octave];
    obs.push_back(o);
    index.push_back(i);
  }
  if (static_cast<int>(obs.size()) < kMinPoseObservations) return 0;
  Eigen::Matrix4d Tcw = F->GetPose();
  int inliers = 0;
  try {
    inliers = optimize::OptimizePose(ToPinhole(F->mCam), Tcw, obs);
  } catch (const std::exception&) {
    // Degenerate input (non-finite point or pose): the frame counts as not tracked.
    for (int i : index) F->mvbOutlier[i] = true;
    return 0;
  }
  for (size_t k = 0; k < obs.size(); k++) F->mvbOutlier[index[k]] = obs[k].outlier;
  F->SetPose(Tcw);
  return inliers;
}

void Optimizer::LocalBundleAdjustment(KeyFrame* kf, bool* stop, Map* map) {
  const long baId = kf->mnId;
  std::vector<KeyFrame*> local{kf};
  kf->mnBALocalForKF = baId;
  for (KeyFrame* k : kf->GetVectorCovisibleKeyFrames()) {
    k->mnBALocalForKF = baId;
    if (!k->isBad()) local.push_back(k);
  }
  std::vector<MapPoint*> points;
  for (KeyFrame* k : local)
    for (MapPoint* mp : k->GetMapPointMatches())
      if (mp && !mp->isBad() && mp->mnBALocalForKF != baId) {
        points.push_back(mp);
        mp->mnBALocalForKF = baId;
      }
  std::vector<KeyFrame*> fixed;
  for (MapPoint* mp : points)
    for (auto& [k, idx] : mp->GetObservations())
      if (k->mnBALocalForKF != baId && k->mnBAFixedForKF != baId) {
        k->mnBAFixedForKF = baId;
        if (!k->isBad()) fixed.push_back(k);
      }

  // Poses: the local keyframes (the map's origin held), then the fixed ones.
  std::vector<optimize::BAPose> poses;
  std::vector<KeyFrame*> poseKF;
  KeyFrameMap<size_t> poseIndex;
  auto addPose = [&](KeyFrame* k, bool isFixed) {
    poseIndex[k] = poses.size();
    optimize::BAPose p;
    p.Tcw = k->GetPose();
    p.fixed = isFixed || k->mnId == 0;
    poses.push_back(p);
    poseKF.push_back(k);
  };
  for (KeyFrame* k : local) addPose(k, false);
  for (KeyFrame* k : fixed) addPose(k, true);

  std::vector<optimize::BAPoint> bapoints;
  std::vector<MapPoint*> pointMP;
  std::vector<optimize::BAObservation> obs;
  std::vector<std::pair<KeyFrame*, MapPoint*>> obsOwner;
  for (MapPoint* mp : points) {
    const size_t before = obs.size();
    const size_t pointIdx = bapoints.size();
    for (auto& [k, idx] : mp->GetObservations()) {
      auto it = poseIndex.find(k);
      if (it == poseIndex.end() || k->isBad()) continue;
      if (k->mvbMasked[idx]) continue;  // the mask rule: no residual from a masked keypoint
      optimize::BAObservation o;
      o.pose = it->second;
      o.point = pointIdx;
      o.uv = Eigen::Vector2d(k->mvKeysUn[idx].pt.x, k->mvKeysUn[idx].pt.y);
      o.uR = k->mvuRight[idx];
      o.invSigma2 = k->mvInvLevelSigma2[k->mvKeysUn[idx].octave];
      obs.push_back(o);
      obsOwner.emplace_back(k, mp);
    }
    if (obs.size() == before) continue;  // seen only through masked keypoints: left out
    optimize::BAPoint p;
    p.Xw = mp->GetWorldPos();
    bapoints.push_back(p);
    pointMP.push_back(mp);
  }
  if (stop && *stop) return;
  if (obs.empty()) return;

  optimize::BAOptions options;
  options.stop = stop;
  try {
    optimize::BundleAdjust(ToPinhole(kf->mCam), poses, bapoints, obs, options);
  } catch (const std::exception&) {
    return;  // degenerate input: keep the map as it is rather than write garbage back
  }

  std::lock_guard<std::mutex> lock(map->mMutexMapUpdate);
  for (size_t i = 0; i < obs.size(); i++) {
    const auto& o = obs[i];
    const Eigen::Matrix4d& T = poses[o.pose].Tcw;
    const double z = T.block<1, 3>(2, 0).dot(bapoints[o.point].Xw) + T(2, 3);
    if (o.outlier || z <= 0) {
      auto [k, mp] = obsOwner[i];
      k->EraseMapPointMatch(mp);
      mp->EraseObservation(k);
    }
  }
  for (size_t i = 0; i < local.size(); i++)
    if (!poses[i].fixed) local[i]->SetPose(poses[i].Tcw);
  for (size_t i = 0; i < pointMP.size(); i++) {
    if (pointMP[i]->isBad()) continue;
    pointMP[i]->SetWorldPos(bapoints[i].Xw);
    pointMP[i]->UpdateNormalAndDepth();
  }
}

bool Optimizer::GlobalBundleAdjustment(Map* map, int iterations, bool* stop, bool lockMap) {
  std::vector<KeyFrame*> keyframes;
  for (KeyFrame* k : map->GetAllKeyFrames())
    if (!k->isBad()) keyframes.push_back(k);
  if (keyframes.empty()) return true;
  long originId = keyframes.front()->mnId;
  for (KeyFrame* k : keyframes) originId = std::min(originId, k->mnId);

  std::vector<optimize::BAPose> poses;
  KeyFrameMap<size_t> poseIndex;
  for (KeyFrame* k : keyframes) {
    poseIndex[k] = poses.size();
    optimize::BAPose p;
    p.Tcw = k->GetPose();
    p.fixed = k->mnId == originId;
    poses.push_back(p);
  }

  std::vector<optimize::BAPoint> bapoints;
  std::vector<MapPoint*> pointMP;
  std::vector<optimize::BAObservation> obs;
  for (MapPoint* mp : map->GetAllMapPoints()) {
    if (mp->isBad()) continue;
    const size_t before = obs.size();
    const size_t pointIdx = bapoints.size();
    for (auto& [k, idx] : mp->GetObservations()) {
      auto it = poseIndex.find(k);
      if (it == poseIndex.end()) continue;
      if (k->mvbMasked[idx]) continue;  // the mask rule: no residual from a masked keypoint
      optimize::BAObservation o;
      o.pose = it->second;
      o.point = pointIdx;
      o.uv = Eigen::Vector2d(k->mvKeysUn[idx].pt.x, k->mvKeysUn[idx].pt.y);
      o.uR = k->mvuRight[idx];
      o.invSigma2 = k->mvInvLevelSigma2[k->mvKeysUn[idx].octave];
      obs.push_back(o);
    }
    if (obs.size() == before) continue;
    optimize::BAPoint p;
    p.Xw = mp->GetWorldPos();
    bapoints.push_back(p);
    pointMP.push_back(mp);
  }
  if (obs.empty()) return !(stop && *stop);

  optimize::BAOptions options;
  options.firstIterations = iterations;
  options.secondIterations = 0;  // one robust pass, no outlier round (ORB-SLAM2's global BA)
  options.stop = stop;
  bool finished = false;
  try {
    finished = optimize::BundleAdjust(ToPinhole(keyframes.front()->mCam), poses, bapoints, obs,
                                      options);
  } catch (const std::exception&) {
    return false;  // degenerate input: keep the map as it is rather than write garbage back
  }
  if (!finished) return false;

  std::unique_lock<std::mutex> lock(map->mMutexMapUpdate, std::defer_lock);
  if (lockMap) lock.lock();
  for (size_t i = 0; i < keyframes.size(); i++)
    if (!poses[i].fixed) keyframes[i]->SetPose(poses[i].Tcw);
  for (size_t i = 0; i < pointMP.size(); i++) {
    if (pointMP[i]->isBad()) continue;
    pointMP[i]->SetWorldPos(bapoints[i].Xw);
    pointMP[i]->UpdateNormalAndDepth();
  }
  return true;
}

}  // namespace sfgslam

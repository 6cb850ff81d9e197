#include "Optimizer.h"

#include <algorithm>
#include <exception>
#include <limits>
#include <mutex>
#include <set>
#include <unordered_map>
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

void Optimizer::LocalBundleAdjustment(KeyFrame* kf, const std::atomic<bool>* stop, Map* map) {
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

bool Optimizer::GlobalBundleAdjustment(Map* map, int iterations, const std::atomic<bool>* stop,
                                        long loopKF,
                                       bool lockMap) {
  std::vector<KeyFrame*> keyframes;
  std::vector<MapPoint*> pointMP;
  std::vector<optimize::BAPose> poses;
  std::vector<optimize::BAPoint> points;
  std::vector<optimize::BAObservation> obs;
  optimize::Pinhole cam;
  {
    std::unique_lock<std::mutex> lock(map->mMutexMapUpdate, std::defer_lock);
    if (lockMap) lock.lock();
    for (KeyFrame* kf : map->GetAllKeyFrames())
      if (!kf->isBad()) keyframes.push_back(kf);
    if (keyframes.empty()) return true;
    long originId = keyframes.front()->mnId;
    for (KeyFrame* kf : keyframes) originId = std::min(originId, kf->mnId);
    KeyFrameMap<size_t> poseIndex;
    for (KeyFrame* kf : keyframes) {
      poseIndex[kf] = poses.size();
      optimize::BAPose p;
      p.Tcw = kf->GetPose();
      p.fixed = kf->mnId == originId;
      poses.push_back(p);
    }
    cam = ToPinhole(keyframes.front()->mCam);
    for (MapPoint* mp : map->GetAllMapPoints()) {
      if (mp->isBad()) continue;
      const size_t before = obs.size();
      for (auto& [kf, idx] : mp->GetObservations()) {
        auto it = poseIndex.find(kf);
        if (it == poseIndex.end() || kf->mvbMasked[idx]) continue;  // the mask rule
        optimize::BAObservation o;
        o.pose = it->second;
        o.point = points.size();
        o.uv = Eigen::Vector2d(kf->mvKeysUn[idx].pt.x, kf->mvKeysUn[idx].pt.y);
        o.uR = kf->mvuRight[idx];
        o.invSigma2 = kf->mvInvLevelSigma2[kf->mvKeysUn[idx].octave];
        obs.push_back(o);
      }
      if (obs.size() == before) continue;  // seen only through masked keypoints
      optimize::BAPoint p;
      p.Xw = mp->GetWorldPos();
      points.push_back(p);
      pointMP.push_back(mp);
    }
  }
  if (obs.empty()) return !(stop && *stop);
  // ORB-SLAM2's global BA: robust kernel, `iterations` LM steps, no outlier pass.
  optimize::BAOptions options;
  options.firstIterations = iterations;
  options.secondIterations = 0;
  options.stop = stop;
  try {
    if (!optimize::BundleAdjust(cam, poses, points, obs, options)) return false;
  } catch (const std::exception&) {
    return false;  // degenerate input: keep the map as it is
  }
  if (stop && *stop) return false;
  // Loop closing merges its result itself (under its own locks).
  std::unique_lock<std::mutex> lock(map->mMutexMapUpdate, std::defer_lock);
  if (lockMap && loopKF == 0) lock.lock();
  for (size_t i = 0; i < keyframes.size(); i++) {
    if (loopKF == 0) {
      keyframes[i]->SetPose(poses[i].Tcw);
    } else {
      keyframes[i]->mTcwGBA = poses[i].Tcw;
      keyframes[i]->mnBAGlobalForKF = loopKF;
    }
  }
  for (size_t i = 0; i < pointMP.size(); i++) {
    if (loopKF == 0) {
      pointMP[i]->SetWorldPos(points[i].Xw);
      pointMP[i]->UpdateNormalAndDepth();
    } else {
      pointMP[i]->mPosGBA = points[i].Xw;
      pointMP[i]->mnBAGlobalForKF = loopKF;
    }
  }
  return true;
}

int Optimizer::OptimizeSim3(KeyFrame* kf1, KeyFrame* kf2, std::vector<MapPoint*>& matches,
                            Sim3Solver::Sim3& S12, double chi2, bool fixScale) {
  const Eigen::Matrix4d T1w = kf1->GetPose(), T2w = kf2->GetPose();
  const std::vector<MapPoint*> own = kf1->GetMapPointMatches();
  std::vector<optimize::Sim3Match> pairs;
  std::vector<size_t> at;
  for (size_t j = 0; j < matches.size(); j++) {
    MapPoint* mp2 = matches[j];
    MapPoint* mp1 = j < own.size() ? own[j] : nullptr;
    const int i2 = mp2 && !mp2->isBad() ? mp2->GetIndexInKeyFrame(kf2) : -1;
    if (!mp1 || mp1->isBad() || i2 < 0) {
      matches[j] = nullptr;
      continue;
    }
    const cv::KeyPoint& kp1 = kf1->mvKeysUn[j];
    const cv::KeyPoint& kp2 = kf2->mvKeysUn[i2];
    optimize::Sim3Match m;
    m.X1 = T1w.block<3, 3>(0, 0) * mp1->GetWorldPos() + T1w.block<3, 1>(0, 3);
    m.X2 = T2w.block<3, 3>(0, 0) * mp2->GetWorldPos() + T2w.block<3, 1>(0, 3);
    m.uv1 = Eigen::Vector2d(kp1.pt.x, kp1.pt.y);
    m.uv2 = Eigen::Vector2d(kp2.pt.x, kp2.pt.y);
    m.invSigma2_1 = kf1->mvInvLevelSigma2[kp1.octave];
    m.invSigma2_2 = kf2->mvInvLevelSigma2[kp2.octave];
    pairs.push_back(m);
    at.push_back(j);
  }
  int inliers = 0;
  try {
    inliers = optimize::OptimizeSim3(ToPinhole(kf1->mCam), ToPinhole(kf2->mCam), S12.s, S12.R,
                                     S12.t, pairs, fixScale, chi2);
  } catch (const std::exception&) {
    inliers = 0;  // a degenerate similarity or match: no loop
  }
  for (size_t k = 0; k < pairs.size(); k++)
    if (inliers == 0 || pairs[k].outlier) matches[at[k]] = nullptr;
  return inliers;
}

void Optimizer::OptimizeEssentialGraph(Map* map, KeyFrame* loopKF, KeyFrame* curKF,
                                       const KeyFrameMap<Sim3Solver::Sim3>& nonCorrected,
                                       const KeyFrameMap<Sim3Solver::Sim3>& corrected,
                                       const std::map<KeyFrame*, KeyFrameSet, ById>& loopConnections,
                                       bool fixScale) {
  // ORB-SLAM2: covisibility edges need a weight of at least 100 shared points.
  constexpr int kMinEdgeWeight = 100;
  using Sim3 = Sim3Solver::Sim3;

  std::vector<KeyFrame*> keyframes;
  for (KeyFrame* kf : map->GetAllKeyFrames())
    if (!kf->isBad()) keyframes.push_back(kf);
  KeyFrameMap<size_t> index;
  std::vector<optimize::BAPose> poses;
  std::vector<double> scales;
  std::vector<Sim3> start;  // S_iw before the optimisation (corrected if known)
  for (KeyFrame* kf : keyframes) {
    index[kf] = poses.size();
    auto c = corrected.find(kf);
    const Sim3 S = c != corrected.end() ? c->second : Sim3::FromPose(kf->GetPose());
    optimize::BAPose p;
    p.Tcw = S.ToPose();
    p.fixed = kf == loopKF;
    poses.push_back(p);
    scales.push_back(S.s);
    start.push_back(S);
  }
  // The relative measurement of an edge: from the poses before the loop correction where
  // both ends have one (the odometry the graph must keep), else from the start poses.
  auto measured = [&](KeyFrame* a, KeyFrame* b) {
    auto pose = [&](KeyFrame* k) {
      auto nc = nonCorrected.find(k);
      return nc != nonCorrected.end() ? nc->second : start[index[k]];
    };
    return (pose(a) * pose(b).Inverse()).ToMatrix();
  };
  std::vector<optimize::GraphEdge> edges;
  std::set<std::pair<long, long>> inserted;
  auto addEdge = [&](KeyFrame* a, KeyFrame* b, const Eigen::Matrix4d& Tab) {
    if (!index.count(a) || !index.count(b)) return;
    const auto key = std::minmax(a->mnId, b->mnId);
    if (!inserted.insert(key).second) return;
    optimize::GraphEdge e;
    e.i = index[a];
    e.j = index[b];
    e.Tij = Tab;
    edges.push_back(e);
  };
  // New loop links, measured at the corrected poses (they are what the loop asserts).
  for (auto& [kf, links] : loopConnections)
    for (KeyFrame* other : links) {
      if ((kf != curKF || other != loopKF) && kf->GetWeight(other) < kMinEdgeWeight) continue;
      if (!index.count(kf) || !index.count(other)) continue;
      addEdge(kf, other, (start[index[kf]] * start[index[other]].Inverse()).ToMatrix());
    }
  for (KeyFrame* kf : keyframes) {
    KeyFrame* parent = kf->GetParent();
    if (parent) addEdge(kf, parent, measured(kf, parent));
    for (KeyFrame* l : kf->GetLoopEdges())
      if (l->mnId < kf->mnId) addEdge(kf, l, measured(kf, l));
    for (KeyFrame* n : kf->GetBestCovisibilityKeyFrames(std::numeric_limits<int>::max())) {
      if (n == parent || n->GetParent() == kf || n->mnId >= kf->mnId) continue;
      if (kf->GetWeight(n) < kMinEdgeWeight) continue;
      addEdge(kf, n, measured(kf, n));
    }
  }
  try {
    optimize::OptimizeEssentialGraph(poses, edges, fixScale, &scales);
  } catch (const std::exception&) {
    return;  // a degenerate graph: keep the loop-corrected poses
  }
  // New poses, and each point moved rigidly with its correcting / reference keyframe,
  // under the map lock: a tracked frame sees the map before or after, never between.
  std::lock_guard<std::mutex> lock(map->mMutexMapUpdate);
  std::vector<Sim3> finalS(keyframes.size());
  for (size_t i = 0; i < keyframes.size(); i++) {
    // Tcw = [R | t / s] back to the similarity [s R | t].
    const Eigen::Matrix4d& T = poses[i].Tcw;
    finalS[i] = {scales[i], T.block<3, 3>(0, 0), scales[i] * T.block<3, 1>(0, 3)};
    keyframes[i]->SetPose(T);
  }
  std::unordered_map<long, KeyFrame*> byId;
  for (KeyFrame* kf : keyframes) byId[kf->mnId] = kf;
  for (MapPoint* mp : map->GetAllMapPoints()) {
    if (mp->isBad()) continue;
    KeyFrame* ref = nullptr;
    if (mp->mnCorrectedByKF == curKF->mnId) {
      auto it = byId.find(mp->mnCorrectedReference);
      if (it != byId.end()) ref = it->second;
    } else {
      ref = mp->GetReferenceKeyFrame();
    }
    if (!ref || !index.count(ref)) continue;
    const size_t r = index[ref];
    mp->SetWorldPos((finalS[r].Inverse() * start[r]).Map(mp->GetWorldPos()));
    mp->UpdateNormalAndDepth();
  }
}

}  // namespace sfgslam

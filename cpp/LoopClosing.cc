#include "LoopClosing.h"

#include <algorithm>
#include <exception>
#include <limits>
#include <optional>

#include "KeyFrame.h"
#include "KeyFrameDatabase.h"
#include "LocalMapping.h"
#include "Map.h"
#include "MapPoint.h"
#include "ORBmatcher.h"
#include "Optimizer.h"
#include "Vocabulary.h"

namespace sfgslam {

namespace {
// ORB-SLAM2's LoopClosing constants.
// No loop within 10 keyframes of the last one (nor in the first 10 of the map).
constexpr long kMinKeyFramesBetweenLoops = 10;
// A candidate group must be consistent over 3 consecutive keyframes.
constexpr int kCovisibilityConsistency = 3;
// BoW matching of candidates: ratio 0.75, at least 20 matches to try a similarity.
constexpr float kLoopBoWRatio = 0.75f;
constexpr int kMinBoWMatches = 20;
// Sim3 RANSAC: probability 0.99, 20 inliers, 300 iterations, 5 per candidate in turn.
constexpr double kSim3Probability = 0.99;
constexpr int kSim3MinInliers = 20;
constexpr int kSim3MaxIterations = 300;
constexpr int kSim3IterationsPerRound = 5;
// Guided matching with the similarity (radius 7.5), then ORB-SLAM2's OptimizeSim3 on
// the reprojection errors: chi2 10, >= 20 inliers.
constexpr float kSim3SearchRadius = 7.5f;
constexpr double kSim3RefineChi2 = 10.0;
constexpr int kMinRefinedInliers = 20;
// The loop's map points projected at radius 10: the loop is accepted with >= 40 matches.
constexpr float kLoopProjectionRadius = 10.0f;
constexpr int kMinLoopMatches = 40;
// Fusion of the loop's points into the corrected keyframes, radius 4.
constexpr float kLoopFuseRadius = 4.0f;
// Global BA after a loop: 10 iterations.
constexpr int kGlobalBAIterations = 10;

Eigen::Matrix3d CameraMatrix(const KeyFrame* kf) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = kf->mCam.fx;
  K(1, 1) = kf->mCam.fy;
  K(0, 2) = kf->mCam.cx;
  K(1, 2) = kf->mCam.cy;
  return K;
}

}  // namespace

LoopClosing::LoopClosing(Map* map, KeyFrameDatabase* db, bool fixScale, bool enabled,
                         bool threaded)
    : mpMap(map),
      mpKeyFrameDB(db),
      mbFixScale(fixScale),
      mbEnabled(enabled),
      mbThreaded(threaded) {}

LoopClosing::~LoopClosing() { StopGlobalBA(); }

void LoopClosing::InsertKeyFrame(KeyFrame* kf) {
  if (kf->mnId == 0) return;  // ORB-SLAM2 leaves the map's origin out
  {
    std::lock_guard<std::mutex> lock(mMutexQueue);
    mlpLoopKeyFrameQueue.push_back(kf);
  }
  mCondQueue.notify_one();
}

bool LoopClosing::CheckNewKeyFrames() {
  std::lock_guard<std::mutex> lock(mMutexQueue);
  return !mlpLoopKeyFrameQueue.empty();
}

void LoopClosing::Run() {
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mMutexQueue);
      mCondQueue.wait(lock, [&] { return !mlpLoopKeyFrameQueue.empty() || mbFinishRequested; });
      if (mbFinishRequested) break;
    }
    mErrors.Guard("keyframe", [this] { ProcessKeyFrame(); });
  }
}

void LoopClosing::RunOnce() {
  while (CheckNewKeyFrames()) mErrors.Guard("keyframe", [this] { ProcessKeyFrame(); });
}

void LoopClosing::RequestFinish() {
  {
    std::lock_guard<std::mutex> lock(mMutexQueue);
    mbFinishRequested = true;
  }
  mCondQueue.notify_one();
}

void LoopClosing::RequestReset() {
  StopGlobalBA();
  {
    std::lock_guard<std::mutex> lock(mMutexQueue);
    mlpLoopKeyFrameQueue.clear();
  }
  // Waits for a keyframe being processed (the map is about to be freed).
  std::lock_guard<std::mutex> processing(mMutexProcessing);
  ResetState();
}

void LoopClosing::ResetState() {
  mvConsistentGroups.clear();
  mvpEnoughConsistentCandidates.clear();
  mpCurrentKF = nullptr;
  mpMatchedKF = nullptr;
  mLastLoopKFid = 0;
}

std::vector<LoopEvent> LoopClosing::GetLoops() {
  std::lock_guard<std::mutex> lock(mMutexLoops);
  return mLoops;
}

void LoopClosing::ProcessKeyFrame() {
  {
    std::lock_guard<std::mutex> lock(mMutexQueue);
    if (mlpLoopKeyFrameQueue.empty()) return;
    mpCurrentKF = mlpLoopKeyFrameQueue.front();
    mlpLoopKeyFrameQueue.pop_front();
  }
  std::lock_guard<std::mutex> processing(mMutexProcessing);
  // Pinned while it is looked at, so that culling cannot free it half way (SetErase
  // carries out a culling that came meanwhile, database entry included).
  KeyFrame* cur = mpCurrentKF;
  cur->SetNotErase();
  if (cur->isBad()) {
    cur->SetErase();
    return;
  }
  if (!mbEnabled) {
    mpKeyFrameDB->add(cur);
    cur->SetErase();
    return;
  }
  if (DetectLoop() && ComputeSim3()) CorrectLoop();
}

bool LoopClosing::DetectLoop() {
  KeyFrame* cur = mpCurrentKF;
  if (cur->mnId < mLastLoopKFid + kMinKeyFramesBetweenLoops) {
    mpKeyFrameDB->add(cur);
    cur->SetErase();
    return false;
  }
  // The lowest score against its own neighbours is the bar a loop candidate must clear.
  double minScore = 1.0;
  for (KeyFrame* kf : cur->GetVectorCovisibleKeyFrames()) {
    if (kf->isBad()) continue;
    minScore = std::min(minScore, ORBVocabulary::Score(cur->mBowVec, kf->mBowVec));
  }
  const std::vector<KeyFrame*> candidates = mpKeyFrameDB->DetectLoopCandidates(cur, minScore);
  if (candidates.empty()) {
    mpKeyFrameDB->add(cur);
    mvConsistentGroups.clear();
    cur->SetErase();
    return false;
  }

  // A candidate counts once its group (itself and its neighbours) has overlapped the
  // groups of the previous keyframes' candidates kCovisibilityConsistency times in a row.
  mvpEnoughConsistentCandidates.clear();
  std::vector<std::pair<KeyFrameSet, int>> currentGroups;
  std::vector<bool> groupContinued(mvConsistentGroups.size(), false);
  for (KeyFrame* cand : candidates) {
    KeyFrameSet group = cand->GetConnectedKeyFrames();
    group.insert(cand);
    bool enough = false, continuesSome = false;
    for (size_t g = 0; g < mvConsistentGroups.size(); g++) {
      const KeyFrameSet& previous = mvConsistentGroups[g].first;
      const bool overlaps = std::any_of(group.begin(), group.end(),
                                        [&](KeyFrame* kf) { return previous.count(kf) > 0; });
      if (!overlaps) continue;
      continuesSome = true;
      const int consistency = mvConsistentGroups[g].second + 1;
      if (!groupContinued[g]) {
        currentGroups.emplace_back(group, consistency);
        groupContinued[g] = true;
      }
      if (consistency >= kCovisibilityConsistency && !enough) {
        mvpEnoughConsistentCandidates.push_back(cand);
        enough = true;
      }
    }
    if (!continuesSome) currentGroups.emplace_back(group, 0);
  }
  mvConsistentGroups = std::move(currentGroups);
  mpKeyFrameDB->add(cur);
  if (mvpEnoughConsistentCandidates.empty()) {
    cur->SetErase();
    return false;
  }
  return true;
}

bool LoopClosing::ComputeSim3() {
  KeyFrame* cur = mpCurrentKF;
  const size_t n = mvpEnoughConsistentCandidates.size();
  ORBmatcher matcher(kLoopBoWRatio, true);
  std::vector<std::unique_ptr<Sim3Solver>> solvers(n);
  std::vector<std::vector<MapPoint*>> matches(n);
  std::vector<bool> discarded(n, false);
  size_t live = 0;
  const Eigen::Matrix4d T1w = cur->GetPose();
  for (size_t i = 0; i < n; i++) {
    KeyFrame* kf = mvpEnoughConsistentCandidates[i];
    kf->SetNotErase();
    if (kf->isBad() || matcher.SearchByBoW(cur, kf, matches[i]) < kMinBoWMatches) {
      discarded[i] = true;
      continue;
    }
    // The solver's matches: each current map point and its match, in camera coordinates.
    const Eigen::Matrix4d T2w = kf->GetPose();
    const std::vector<MapPoint*> own = cur->GetMapPointMatches();
    std::vector<Eigen::Vector3d> X1, X2;
    std::vector<double> s1, s2;
    std::vector<size_t> at;
    for (size_t j = 0; j < matches[i].size(); j++) {
      MapPoint* mp2 = matches[i][j];
      MapPoint* mp1 = own[j];
      if (!mp1 || !mp2 || mp1->isBad() || mp2->isBad()) continue;
      const int i2 = mp2->GetIndexInKeyFrame(kf);
      if (i2 < 0) continue;
      X1.push_back(T1w.block<3, 3>(0, 0) * mp1->GetWorldPos() + T1w.block<3, 1>(0, 3));
      X2.push_back(T2w.block<3, 3>(0, 0) * mp2->GetWorldPos() + T2w.block<3, 1>(0, 3));
      s1.push_back(cur->mvLevelSigma2[cur->mvKeysUn[j].octave]);
      s2.push_back(kf->mvLevelSigma2[kf->mvKeysUn[i2].octave]);
      at.push_back(j);
    }
    if (X1.size() < static_cast<size_t>(kMinBoWMatches)) {
      discarded[i] = true;
      continue;
    }
    // Keep only the matches the solver sees, in its order (inlier flags index into them).
    std::vector<MapPoint*> kept(cur->N, nullptr);
    for (size_t j : at) kept[j] = matches[i][j];
    matches[i] = std::move(kept);
    solvers[i] = std::make_unique<Sim3Solver>(X1, X2, s1, s2, CameraMatrix(cur), CameraMatrix(kf),
                                              mbFixScale, static_cast<uint64_t>(cur->mnId));
    solvers[i]->SetRansacParameters(kSim3Probability, kSim3MinInliers, kSim3MaxIterations);
    live++;
  }

  bool found = false;
  while (live > 0 && !found) {
    for (size_t i = 0; i < n && !found; i++) {
      if (discarded[i]) continue;
      bool noMore = false;
      std::vector<bool> inliers;
      int nInliers = 0;
      Sim3Solver::Sim3 S12;
      const bool ok = solvers[i]->Iterate(kSim3IterationsPerRound, noMore, inliers, nInliers, S12);
      if (noMore) {
        discarded[i] = true;
        live--;
      }
      if (!ok) continue;
      KeyFrame* kf = mvpEnoughConsistentCandidates[i];
      // The inlier matches (flags are in the order the solver got them).
      std::vector<MapPoint*> refined(cur->N, nullptr);
      size_t k = 0;
      for (size_t j = 0; j < matches[i].size(); j++) {
        if (!matches[i][j]) continue;
        if (inliers[k++]) refined[j] = matches[i][j];
      }
      matcher.SearchBySim3(cur, kf, refined, S12, kSim3SearchRadius);
      if (Optimizer::OptimizeSim3(cur, kf, refined, S12, kSim3RefineChi2, mbFixScale) <
          kMinRefinedInliers)
        continue;
      found = true;
      mpMatchedKF = kf;
      mScw = S12 * Sim3Solver::Sim3::FromPose(kf->GetPose());
      mvpCurrentMatchedPoints = std::move(refined);
    }
  }
  auto releaseCandidates = [&](KeyFrame* keep) {
    for (KeyFrame* kf : mvpEnoughConsistentCandidates)
      if (kf != keep) kf->SetErase();
  };
  if (!found) {
    releaseCandidates(nullptr);
    cur->SetErase();
    return false;
  }

  // The loop side's map points (matched keyframe and its neighbours) into the current one.
  std::vector<KeyFrame*> loopKFs = mpMatchedKF->GetVectorCovisibleKeyFrames();
  loopKFs.push_back(mpMatchedKF);
  mvpLoopMapPoints.clear();
  for (KeyFrame* kf : loopKFs)
    for (MapPoint* mp : kf->GetMapPointMatches()) {
      if (!mp || mp->isBad() || mp->mnLoopPointForKF == cur->mnId) continue;
      mvpLoopMapPoints.push_back(mp);
      mp->mnLoopPointForKF = cur->mnId;
    }
  matcher.SearchByProjection(cur, mScw, mvpLoopMapPoints, mvpCurrentMatchedPoints, kLoopProjectionRadius);
  const int total = static_cast<int>(std::count_if(mvpCurrentMatchedPoints.begin(), mvpCurrentMatchedPoints.end(),
                                                   [](MapPoint* mp) { return mp != nullptr; }));
  if (total < kMinLoopMatches) {
    releaseCandidates(nullptr);
    cur->SetErase();
    return false;
  }
  releaseCandidates(mpMatchedKF);
  return true;
}

void LoopClosing::CorrectLoop() {
  KeyFrame* cur = mpCurrentKF;
  // Local mapping stops between keyframes; a running global BA is abandoned (its map is
  // about to change under it) and a new one starts after the correction.
  StopGlobalBA();  // before pausing: its merge pauses local mapping too
  std::optional<LocalMapping::Pause> paused;
  if (mpLocalMapper && mbThreaded) paused.emplace(mpLocalMapper);
  std::unique_lock<std::mutex> mapLock(mpMap->mMutexMapUpdate);
  cur->UpdateConnections();
  std::vector<KeyFrame*> connected = cur->GetVectorCovisibleKeyFrames();
  connected.push_back(cur);

  KeyFrameAndPose corrected, nonCorrected;
  corrected[cur] = mScw;
  const Eigen::Matrix4d Twc = cur->GetPoseInverse();
  for (KeyFrame* kf : connected) {
    const Eigen::Matrix4d Tiw = kf->GetPose();
    if (kf != cur) corrected[kf] = Sim3Solver::Sim3::FromPose(Tiw * Twc) * mScw;
    nonCorrected[kf] = Sim3Solver::Sim3::FromPose(Tiw);
  }
  // Points first (through their keyframe's old and new pose), then the poses.
  for (auto& [kf, Siw] : corrected) {
    const Sim3Solver::Sim3 Swi = Siw.Inverse();
    const Sim3Solver::Sim3& Siw0 = nonCorrected[kf];
    for (MapPoint* mp : kf->GetMapPointMatches()) {
      if (!mp || mp->isBad() || mp->mnCorrectedByKF == cur->mnId) continue;
      mp->SetWorldPos(Swi.Map(Siw0.Map(mp->GetWorldPos())));
      mp->mnCorrectedByKF = cur->mnId;
      mp->mnCorrectedReference = kf->mnId;
      mp->UpdateNormalAndDepth();
    }
    kf->SetPose(Siw.ToPose());
    kf->UpdateConnections();
  }
  // The matched loop points replace the current keyframe's duplicates.
  for (size_t i = 0; i < mvpCurrentMatchedPoints.size(); i++) {
    MapPoint* loopMP = mvpCurrentMatchedPoints[i];
    if (!loopMP || loopMP->isBad()) continue;
    MapPoint* curMP = cur->GetMapPoint(i);
    if (curMP) {
      if (curMP != loopMP) curMP->Replace(loopMP);
    } else {
      cur->AddMapPoint(loopMP, i);
      loopMP->AddObservation(cur, i);
      loopMP->ComputeDistinctiveDescriptors();
    }
  }
  SearchAndFuse(corrected);

  // The new links the fusion made across the loop (not the old neighbourhood).
  std::map<KeyFrame*, KeyFrameSet, ById> loopConnections;
  const KeyFrameSet connectedBefore(connected.begin(), connected.end());
  for (KeyFrame* kf : connected) {
    const std::vector<KeyFrame*> previous = kf->GetVectorCovisibleKeyFrames();
    kf->UpdateConnections();
    KeyFrameSet links = kf->GetConnectedKeyFrames();
    for (KeyFrame* p : previous) links.erase(p);
    for (KeyFrame* c : connectedBefore) links.erase(c);
    loopConnections[kf] = std::move(links);
  }
  mapLock.unlock();
  // Outside the map lock, as ORB-SLAM2: tracking goes on over the corrected map while the
  // pose graph is optimised (local mapping is paused, so no keyframe comes or moves);
  // the optimiser takes the lock for its write-back.
  Optimizer::OptimizeEssentialGraph(mpMap, mpMatchedKF, cur, nonCorrected, corrected,
                                    loopConnections, mbFixScale);
  mpMatchedKF->AddLoopEdge(cur);
  cur->AddLoopEdge(mpMatchedKF);
  {
    std::lock_guard<std::mutex> lock(mMutexLoops);
    LoopEvent e;
    e.keyFrameId = cur->mnId;
    e.loopKeyFrameId = mpMatchedKF->mnId;
    e.stamp = cur->mTimeStamp;
    e.loopStamp = mpMatchedKF->mTimeStamp;
    e.matches = static_cast<int>(std::count_if(mvpCurrentMatchedPoints.begin(), mvpCurrentMatchedPoints.end(),
                                               [](MapPoint* mp) { return mp != nullptr; }));
    mLoops.push_back(e);
  }
  mLastLoopKFid = cur->mnId;
  paused.reset();
  StartGlobalBA(cur->mnId);
}

void LoopClosing::SearchAndFuse(const KeyFrameAndPose& correctedPoses) {
  ORBmatcher matcher(0.8f);
  for (auto& [kf, Scw] : correctedPoses) {
    std::vector<MapPoint*> replace;
    matcher.Fuse(kf, Scw, mvpLoopMapPoints, kLoopFuseRadius, replace);
    for (size_t j = 0; j < replace.size(); j++)
      if (replace[j] && replace[j] != mvpLoopMapPoints[j]) replace[j]->Replace(mvpLoopMapPoints[j]);
  }
}

void LoopClosing::StartGlobalBA(long loopKF) {
  std::lock_guard<std::mutex> lock(mMutexGBA);
  mbStopGBA = false;
  // The map keeps its loop-corrected state when the BA fails.
  auto run = [this, loopKF] {
    mErrors.Guard("global BA", [this, loopKF] { RunGlobalBundleAdjustment(loopKF); });
  };
  if (!mbThreaded) {
    run();
    return;
  }
  mThreadGBA = std::thread(run);
}

void LoopClosing::StopGlobalBA() {
  std::thread running;
  {
    std::lock_guard<std::mutex> lock(mMutexGBA);
    mbStopGBA = true;
    running = std::move(mThreadGBA);
  }
  if (running.joinable()) running.join();
}

void LoopClosing::WaitGlobalBA() {
  std::thread running;
  {
    std::lock_guard<std::mutex> lock(mMutexGBA);
    running = std::move(mThreadGBA);
  }
  if (running.joinable()) running.join();
}

void LoopClosing::RunGlobalBundleAdjustment(long loopKF) {
  Optimizer::GlobalBundleAdjustment(mpMap, kGlobalBAIterations, &mbStopGBA, loopKF);
  if (mbStopGBA) return;
  // Merge: keyframes made while the BA ran follow their parent's correction through the
  // spanning tree; points not in the BA follow their reference keyframe.
  std::optional<LocalMapping::Pause> paused;
  if (mpLocalMapper && mbThreaded) paused.emplace(mpLocalMapper);
  std::lock_guard<std::mutex> lock(mpMap->mMutexMapUpdate);
  std::vector<KeyFrame*> all = mpMap->GetAllKeyFrames();
  std::deque<KeyFrame*> toCheck;
  for (KeyFrame* kf : all)
    if (!kf->GetParent() && kf->mnBAGlobalForKF == loopKF) toCheck.push_back(kf);
  while (!toCheck.empty()) {
    KeyFrame* kf = toCheck.front();
    toCheck.pop_front();
    const Eigen::Matrix4d Twc = kf->GetPoseInverse();
    for (KeyFrame* child : kf->GetChilds()) {
      if (child->mnBAGlobalForKF != loopKF) {
        child->mTcwGBA = child->GetPose() * Twc * kf->mTcwGBA;
        child->mnBAGlobalForKF = loopKF;
      }
      toCheck.push_back(child);
    }
    kf->mTcwBefGBA = kf->GetPose();
    kf->SetPose(kf->mTcwGBA);
  }
  for (MapPoint* mp : mpMap->GetAllMapPoints()) {
    if (mp->isBad()) continue;
    if (mp->mnBAGlobalForKF == loopKF) {
      mp->SetWorldPos(mp->mPosGBA);
    } else {
      KeyFrame* ref = mp->GetReferenceKeyFrame();
      if (!ref || ref->mnBAGlobalForKF != loopKF) continue;
      const Eigen::Vector3d Xc = ref->mTcwBefGBA.block<3, 3>(0, 0) * mp->GetWorldPos() +
                                 ref->mTcwBefGBA.block<3, 1>(0, 3);
      const Eigen::Matrix4d Twc = ref->GetPoseInverse();
      mp->SetWorldPos(Twc.block<3, 3>(0, 0) * Xc + Twc.block<3, 1>(0, 3));
    }
    mp->UpdateNormalAndDepth();
  }
}

}  // namespace sfgslam

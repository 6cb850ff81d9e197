#include "KeyFrame.h"

#include <algorithm>
#include <cmath>

#include "Map.h"
#include "MapPoint.h"

namespace sfgslam {

namespace {
// Covisibility edges need at least this many shared map points (ORB-SLAM2: 15).
constexpr int kCovisibilityThreshold = 15;
}  // namespace

KeyFrame::KeyFrame(const Frame& F, Map* map, long id)
    : mnId(id),
      mnFrameId(F.mnId),
      mTimeStamp(F.mTimeStamp),
      mCam(F.mCam),
      N(F.N),
      mvKeys(F.mvKeys),
      mvKeysUn(F.mvKeysUn),
      mvuRight(F.mvuRight),
      mvDepth(F.mvDepth),
      mDescriptors(F.mDescriptors.clone()),
      mvbMasked(F.mvbMasked),
      mnScaleLevels(F.mnScaleLevels),
      mfScaleFactor(F.mfScaleFactor),
      mfLogScaleFactor(F.mfLogScaleFactor),
      mvScaleFactors(F.mvScaleFactors),
      mvLevelSigma2(F.mvLevelSigma2),
      mvInvLevelSigma2(F.mvInvLevelSigma2),
      mBowVec(F.mBowVec),
      mFeatVec(F.mFeatVec),
      mvpMapPoints(F.mvpMapPoints),
      mpMap(map) {
  mGrid.assign(FRAME_GRID_COLS, std::vector<std::vector<size_t>>(FRAME_GRID_ROWS));
  for (int i = 0; i < FRAME_GRID_COLS; i++)
    for (int j = 0; j < FRAME_GRID_ROWS; j++) mGrid[i][j] = F.mGrid[i][j];
  SetPose(F.GetPose());
}

void KeyFrame::SetPose(const Eigen::Matrix4d& Tcw) {
  std::lock_guard<std::mutex> lock(mMutexPose);
  mTcw = Tcw;
  const Eigen::Matrix3d Rwc = Tcw.block<3, 3>(0, 0).transpose();
  mOw = -Rwc * Tcw.block<3, 1>(0, 3);
  mTwc.setIdentity();
  mTwc.block<3, 3>(0, 0) = Rwc;
  mTwc.block<3, 1>(0, 3) = mOw;
}

Eigen::Matrix4d KeyFrame::GetPose() {
  std::lock_guard<std::mutex> lock(mMutexPose);
  return mTcw;
}

Eigen::Matrix4d KeyFrame::GetPoseInverse() {
  std::lock_guard<std::mutex> lock(mMutexPose);
  return mTwc;
}

Eigen::Vector3d KeyFrame::GetCameraCenter() {
  std::lock_guard<std::mutex> lock(mMutexPose);
  return mOw;
}

void KeyFrame::AddConnection(KeyFrame* kf, int weight) {
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    auto it = mConnectedKeyFrameWeights.find(kf);
    if (it != mConnectedKeyFrameWeights.end() && it->second == weight) return;
    mConnectedKeyFrameWeights[kf] = weight;
  }
  UpdateBestCovisibles();
}

void KeyFrame::UpdateBestCovisibles() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  std::vector<std::pair<int, KeyFrame*>> pairs;
  pairs.reserve(mConnectedKeyFrameWeights.size());
  for (auto& [kf, w] : mConnectedKeyFrameWeights) pairs.emplace_back(w, kf);
  // Heaviest first; ties by id so that the order never depends on addresses.
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second->mnId < b.second->mnId;
  });
  mvpOrderedConnectedKeyFrames.clear();
  for (auto& [w, kf] : pairs) {
    mvpOrderedConnectedKeyFrames.push_back(kf);
  }
}

std::vector<KeyFrame*> KeyFrame::GetVectorCovisibleKeyFrames() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  return mvpOrderedConnectedKeyFrames;
}

std::vector<KeyFrame*> KeyFrame::GetBestCovisibilityKeyFrames(int n) {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  const size_t k = std::min(mvpOrderedConnectedKeyFrames.size(), static_cast<size_t>(std::max(n, 0)));
  return {mvpOrderedConnectedKeyFrames.begin(), mvpOrderedConnectedKeyFrames.begin() + k};
}

int KeyFrame::GetWeight(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  auto it = mConnectedKeyFrameWeights.find(kf);
  return it == mConnectedKeyFrameWeights.end() ? 0 : it->second;
}

void KeyFrame::EraseConnection(KeyFrame* kf) {
  bool update = false;
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    update = mConnectedKeyFrameWeights.erase(kf) > 0;
  }
  if (update) UpdateBestCovisibles();
}

void KeyFrame::UpdateConnections() {
  KeyFrameMap<int> counter;
  std::vector<MapPoint*> mps;
  {
    std::lock_guard<std::mutex> lock(mMutexFeatures);
    mps = mvpMapPoints;
  }
  for (MapPoint* mp : mps) {
    if (!mp || mp->isBad()) continue;
    for (auto& [kf, idx] : mp->GetObservations())
      if (kf != this && !kf->isBad()) counter[kf]++;
  }
  if (counter.empty()) return;

  int maxW = 0;
  KeyFrame* maxKF = nullptr;
  std::vector<std::pair<int, KeyFrame*>> pairs;
  for (auto& [kf, w] : counter) {
    if (w > maxW) {
      maxW = w;
      maxKF = kf;
    }
    if (w >= kCovisibilityThreshold) {
      pairs.emplace_back(w, kf);
      kf->AddConnection(this, w);
    }
  }
  if (pairs.empty()) {
    pairs.emplace_back(maxW, maxKF);
    maxKF->AddConnection(this, maxW);
  }
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second->mnId < b.second->mnId;
  });
  KeyFrame* newParent = nullptr;
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    mConnectedKeyFrameWeights = counter;
    mvpOrderedConnectedKeyFrames.clear();
    for (auto& [w, kf] : pairs) {
      mvpOrderedConnectedKeyFrames.push_back(kf);
    }
    if (mbFirstConnection && mnId != 0) {
      mpParent = newParent = mvpOrderedConnectedKeyFrames.front();
      mbFirstConnection = false;
    }
  }
  // The parent's lock only after ours is released: SetBadFlag takes a parent's and then
  // its children's, so holding ours here would be the opposite order (ThreadSanitizer
  // reports the cycle; a deadlock once two threads change the graph at once).
  if (newParent) newParent->AddChild(this);
}

void KeyFrame::AddChild(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  mspChildrens.insert(kf);
}

void KeyFrame::EraseChild(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  mspChildrens.erase(kf);
}

void KeyFrame::ChangeParent(KeyFrame* kf) {
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    mpParent = kf;
  }
  kf->AddChild(this);
}

KeyFrameSet KeyFrame::GetChilds() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  return mspChildrens;
}

KeyFrame* KeyFrame::GetParent() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  return mpParent;
}

Eigen::Matrix4d KeyFrame::GetTcp() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  return mTcp;
}

void KeyFrame::AddMapPoint(MapPoint* mp, size_t idx) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  mvpMapPoints[idx] = mp;
}

void KeyFrame::EraseMapPointMatch(size_t idx) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  mvpMapPoints[idx] = nullptr;
}

void KeyFrame::EraseMapPointMatch(MapPoint* mp) {
  const int idx = mp->GetIndexInKeyFrame(this);
  if (idx >= 0) EraseMapPointMatch(static_cast<size_t>(idx));
}

void KeyFrame::ReplaceMapPointMatch(size_t idx, MapPoint* mp) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  mvpMapPoints[idx] = mp;
}

std::vector<MapPoint*> KeyFrame::GetMapPointMatches() {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mvpMapPoints;
}

MapPoint* KeyFrame::GetMapPoint(size_t idx) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mvpMapPoints[idx];
}

int KeyFrame::TrackedMapPoints(int minObs) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  int n = 0;
  for (MapPoint* mp : mvpMapPoints)
    if (mp && !mp->isBad() && (minObs <= 0 || mp->Observations() >= minObs)) n++;
  return n;
}

float KeyFrame::ComputeSceneMedianDepth(int q) {
  std::vector<MapPoint*> mps;
  Eigen::Matrix4d Tcw;
  {
    std::lock_guard<std::mutex> lock(mMutexFeatures);
    mps = mvpMapPoints;
  }
  {
    std::lock_guard<std::mutex> lock(mMutexPose);
    Tcw = mTcw;
  }
  std::vector<float> depths;
  depths.reserve(mps.size());
  for (MapPoint* mp : mps) {
    if (!mp || mp->isBad()) continue;
    const Eigen::Vector3d X = mp->GetWorldPos();
    depths.push_back(static_cast<float>(Tcw.block<1, 3>(2, 0).dot(X) + Tcw(2, 3)));
  }
  if (depths.empty() || q < 1) return -1.0f;
  const size_t k = (depths.size() - 1) / static_cast<size_t>(q);
  std::nth_element(depths.begin(), depths.begin() + static_cast<long>(k), depths.end());
  return depths[k];
}

std::vector<size_t> KeyFrame::GetFeaturesInArea(float x, float y, float r) const {
  std::vector<size_t> indices;
  const int minCellX = std::max(0, static_cast<int>(std::floor((x - mCam.minX - r) * mCam.gridWidthInv)));
  const int maxCellX = std::min(FRAME_GRID_COLS - 1,
                                static_cast<int>(std::ceil((x - mCam.minX + r) * mCam.gridWidthInv)));
  const int minCellY = std::max(0, static_cast<int>(std::floor((y - mCam.minY - r) * mCam.gridHeightInv)));
  const int maxCellY = std::min(FRAME_GRID_ROWS - 1,
                                static_cast<int>(std::ceil((y - mCam.minY + r) * mCam.gridHeightInv)));
  if (minCellX >= FRAME_GRID_COLS || maxCellX < 0 || minCellY >= FRAME_GRID_ROWS || maxCellY < 0)
    return indices;
  for (int ix = minCellX; ix <= maxCellX; ix++)
    for (int iy = minCellY; iy <= maxCellY; iy++)
      for (size_t j : mGrid[ix][iy]) {
        const cv::KeyPoint& kp = mvKeysUn[j];
        if (std::fabs(kp.pt.x - x) < r && std::fabs(kp.pt.y - y) < r) indices.push_back(j);
      }
  return indices;
}

bool KeyFrame::UnprojectStereo(int i, Eigen::Vector3d& x3D) {
  const float z = mvDepth[i];
  if (z <= 0) return false;
  const double u = mvKeysUn[i].pt.x, v = mvKeysUn[i].pt.y;
  const Eigen::Vector3d xc((u - mCam.cx) * z / mCam.fx, (v - mCam.cy) * z / mCam.fy, z);
  std::lock_guard<std::mutex> lock(mMutexPose);
  x3D = mTwc.block<3, 3>(0, 0) * xc + mTwc.block<3, 1>(0, 3);
  return true;
}

bool KeyFrame::IsInImage(float x, float y) const {
  return x >= mCam.minX && x < mCam.maxX && y >= mCam.minY && y < mCam.maxY;
}

bool KeyFrame::isBad() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  return mbBad;
}

void KeyFrame::SetNotErase() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  mbNotErase = true;
}

void KeyFrame::SetErase() {
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    // A keyframe with loop edges stays: the essential graph needs it.
    if (mspLoopEdges.empty()) mbNotErase = false;
  }
  if (mbToBeErased) SetBadFlag();
}

void KeyFrame::AddLoopEdge(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  mbNotErase = true;
  mspLoopEdges.insert(kf);
}

KeyFrameSet KeyFrame::GetLoopEdges() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  return mspLoopEdges;
}

KeyFrameSet KeyFrame::GetConnectedKeyFrames() {
  std::lock_guard<std::mutex> lock(mMutexConnections);
  KeyFrameSet out;
  for (auto& [kf, w] : mConnectedKeyFrameWeights) out.insert(kf);
  return out;
}

void KeyFrame::SetBadFlag() {
  if (mnId == 0 || GetParent() == nullptr) return;  // the origin of the map stays
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    if (mbBad) return;
    if (mbNotErase) {
      mbToBeErased = true;
      return;
    }
  }
  KeyFrameMap<int> connected;
  {
    std::lock_guard<std::mutex> lock(mMutexConnections);
    connected = mConnectedKeyFrameWeights;
  }
  for (auto& [kf, w] : connected) kf->EraseConnection(this);
  for (size_t i = 0; i < mvpMapPoints.size(); i++) {
    MapPoint* mp = GetMapPoint(i);
    if (mp) mp->EraseObservation(this);
  }
  std::lock_guard<std::mutex> lock(mMutexConnections);
  std::lock_guard<std::mutex> lock2(mMutexFeatures);
  mConnectedKeyFrameWeights.clear();
  mvpOrderedConnectedKeyFrames.clear();

  // Reattach each child to the candidate parent it shares most points with, growing the
  // candidate set with every reattached child; the rest go to this keyframe's parent.
  KeyFrameSet candidates{mpParent};
  while (!mspChildrens.empty()) {
    int best = -1;
    KeyFrame* bestChild = nullptr;
    KeyFrame* bestParent = nullptr;
    for (KeyFrame* child : mspChildrens) {
      if (child->isBad()) continue;
      for (KeyFrame* cov : child->GetVectorCovisibleKeyFrames()) {
        if (!candidates.count(cov)) continue;
        const int w = child->GetWeight(cov);
        if (w > best) {
          best = w;
          bestChild = child;
          bestParent = cov;
        }
      }
    }
    if (!bestChild) break;
    bestChild->ChangeParent(bestParent);
    candidates.insert(bestChild);
    mspChildrens.erase(bestChild);
  }
  for (KeyFrame* child : mspChildrens) child->ChangeParent(mpParent);
  mspChildrens.clear();
  mpParent->EraseChild(this);
  mTcp = GetPose() * mpParent->GetPoseInverse();
  mbBad = true;
  mpMap->EraseKeyFrame(this);
}

}  // namespace sfgslam

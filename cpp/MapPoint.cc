#include "MapPoint.h"

#include <algorithm>
#include <cmath>

#include "KeyFrame.h"
#include "Map.h"
#include "ORBmatcher.h"

namespace sfgslam {

MapPoint::MapPoint(const Eigen::Vector3d& pos, KeyFrame* refKF, Map* map, long id)
    : mnId(id),
      mnFirstKFid(refKF->mnId),
      mWorldPos(pos),
      mpRefKF(refKF),
      mpMap(map) {}

void MapPoint::SetWorldPos(const Eigen::Vector3d& pos) {
  std::lock_guard<std::mutex> lock(mMutexPos);
  mWorldPos = pos;
}

Eigen::Vector3d MapPoint::GetWorldPos() {
  std::lock_guard<std::mutex> lock(mMutexPos);
  return mWorldPos;
}

Eigen::Vector3d MapPoint::GetNormal() {
  std::lock_guard<std::mutex> lock(mMutexPos);
  return mNormalVector;
}

void MapPoint::AddObservation(KeyFrame* kf, size_t idx) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  if (mObservations.count(kf)) return;
  mObservations[kf] = idx;
  nObs += kf->mvuRight[idx] >= 0 ? 2 : 1;
}

void MapPoint::EraseObservation(KeyFrame* kf) {
  bool bad = false;
  {
    std::lock_guard<std::mutex> lock(mMutexFeatures);
    auto it = mObservations.find(kf);
    if (it == mObservations.end()) return;
    nObs -= kf->mvuRight[it->second] >= 0 ? 2 : 1;
    mObservations.erase(it);
    if (mpRefKF == kf && !mObservations.empty()) mpRefKF = mObservations.begin()->first;
    // A point seen by two views or fewer carries no information.
    bad = nObs <= 2;
  }
  if (bad) SetBadFlag();
}

KeyFrameMap<size_t> MapPoint::GetObservations() {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mObservations;
}

int MapPoint::Observations() {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return nObs;
}

int MapPoint::GetIndexInKeyFrame(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  auto it = mObservations.find(kf);
  return it == mObservations.end() ? -1 : static_cast<int>(it->second);
}

bool MapPoint::IsInKeyFrame(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mObservations.count(kf) > 0;
}

void MapPoint::SetBadFlag() {
  KeyFrameMap<size_t> obs;
  {
    std::lock_guard<std::mutex> lock1(mMutexFeatures);
    std::lock_guard<std::mutex> lock2(mMutexPos);
    mbBad = true;
    obs.swap(mObservations);
  }
  for (auto& [kf, idx] : obs) kf->EraseMapPointMatch(idx);
  mpMap->EraseMapPoint(this);
}

bool MapPoint::isBad() {
  std::lock_guard<std::mutex> lock1(mMutexFeatures);
  std::lock_guard<std::mutex> lock2(mMutexPos);
  return mbBad;
}

MapPoint* MapPoint::GetReplaced() {
  std::lock_guard<std::mutex> lock1(mMutexFeatures);
  std::lock_guard<std::mutex> lock2(mMutexPos);
  return mpReplaced;
}

void MapPoint::Replace(MapPoint* pMP) {
  if (pMP == this || pMP == nullptr) return;
  KeyFrameMap<size_t> obs;
  int visible, found;
  {
    std::lock_guard<std::mutex> lock1(mMutexFeatures);
    std::lock_guard<std::mutex> lock2(mMutexPos);
    obs.swap(mObservations);
    mbBad = true;
    visible = mnVisible;
    found = mnFound;
    mpReplaced = pMP;
  }
  for (auto& [kf, idx] : obs) {
    if (!pMP->IsInKeyFrame(kf)) {
      kf->ReplaceMapPointMatch(idx, pMP);
      pMP->AddObservation(kf, idx);
    } else {
      kf->EraseMapPointMatch(idx);
    }
  }
  pMP->IncreaseFound(found);
  pMP->IncreaseVisible(visible);
  pMP->ComputeDistinctiveDescriptors();
  mpMap->EraseMapPoint(this);
}

void MapPoint::IncreaseVisible(int n) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  mnVisible += n;
}

void MapPoint::IncreaseFound(int n) {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  mnFound += n;
}

float MapPoint::GetFoundRatio() {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return static_cast<float>(mnFound) / mnVisible;
}

int MapPoint::GetFound() {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mnFound;
}

void MapPoint::ComputeDistinctiveDescriptors() {
  KeyFrameMap<size_t> obs;
  {
    std::lock_guard<std::mutex> lock(mMutexFeatures);
    if (mbBad) return;
    obs = mObservations;
  }
  std::vector<cv::Mat> descs;
  descs.reserve(obs.size());
  for (auto& [kf, idx] : obs)
    if (!kf->isBad()) descs.push_back(kf->mDescriptors.row(static_cast<int>(idx)));
  if (descs.empty()) return;
  const size_t n = descs.size();
  std::vector<std::vector<int>> dist(n, std::vector<int>(n, 0));
  for (size_t i = 0; i < n; i++)
    for (size_t j = i + 1; j < n; j++)
      dist[i][j] = dist[j][i] = ORBmatcher::DescriptorDistance(descs[i], descs[j]);
  int bestMedian = INT32_MAX;
  size_t bestIdx = 0;
  for (size_t i = 0; i < n; i++) {
    std::vector<int> d = dist[i];
    std::nth_element(d.begin(), d.begin() + (n - 1) / 2, d.end());
    const int median = d[(n - 1) / 2];
    if (median < bestMedian) {
      bestMedian = median;
      bestIdx = i;
    }
  }
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  mDescriptor = descs[bestIdx].clone();
}

cv::Mat MapPoint::GetDescriptor() {
  // A copy, as ORB-SLAM2 returns: a shared buffer would be freed by whichever thread drops
  // the last reference, handed over through OpenCV's own atomic reference count, which
  // ThreadSanitizer cannot see (CI's TSan loop run reported it); a copy is taken and
  // freed under this lock only.
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mDescriptor.clone();
}

void MapPoint::UpdateNormalAndDepth() {
  KeyFrameMap<size_t> obs;
  KeyFrame* ref;
  Eigen::Vector3d pos;
  {
    std::lock_guard<std::mutex> lock1(mMutexFeatures);
    std::lock_guard<std::mutex> lock2(mMutexPos);
    if (mbBad) return;
    obs = mObservations;
    ref = mpRefKF;
    pos = mWorldPos;
  }
  if (obs.empty()) return;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  int n = 0;
  for (auto& [kf, idx] : obs) {
    const Eigen::Vector3d v = pos - kf->GetCameraCenter();
    normal += v.normalized();
    n++;
  }
  const double dist = (pos - ref->GetCameraCenter()).norm();
  const int level = ref->mvKeysUn[obs.count(ref) ? obs[ref] : obs.begin()->second].octave;
  const float levelScale = ref->mvScaleFactors[level];
  const float maxScale = ref->mvScaleFactors[ref->mnScaleLevels - 1];
  std::lock_guard<std::mutex> lock(mMutexPos);
  mfMaxDistance = static_cast<float>(dist) * levelScale;
  mfMinDistance = mfMaxDistance / maxScale;
  mNormalVector = normal / n;
}

// ORB-SLAM2 widens the scale-invariance range by 20% on each side.
float MapPoint::GetMinDistanceInvariance() {
  std::lock_guard<std::mutex> lock(mMutexPos);
  return 0.8f * mfMinDistance;
}

float MapPoint::GetMaxDistanceInvariance() {
  std::lock_guard<std::mutex> lock(mMutexPos);
  return 1.2f * mfMaxDistance;
}

int MapPoint::PredictScale(float dist, float logScaleFactor, int nLevels) {
  float ratio;
  {
    std::lock_guard<std::mutex> lock(mMutexPos);
    ratio = mfMaxDistance / dist;
  }
  const int level = static_cast<int>(std::ceil(std::log(ratio) / logScaleFactor));
  return std::clamp(level, 0, nLevels - 1);
}

KeyFrame* MapPoint::GetReferenceKeyFrame() {
  std::lock_guard<std::mutex> lock(mMutexFeatures);
  return mpRefKF;
}

}  // namespace sfgslam

#include "Map.h"

#include <algorithm>
#include <unordered_set>

#include "KeyFrame.h"
#include "KeyFrameDatabase.h"
#include "MapPoint.h"

namespace sfgslam {

Map::Map() = default;
Map::~Map() = default;

void Map::AddKeyFrame(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutexMap);
  mspKeyFrames.insert(kf);
  if (!mOwned.insert(kf).second) return;
  mOwnedKeyFrames.emplace_back(kf);
}

void Map::AddMapPoint(MapPoint* mp) {
  std::lock_guard<std::mutex> lock(mMutexMap);
  if (!mOwned.insert(mp).second) return;
  mspMapPoints.insert(mp);
  mOwnedMapPoints.emplace_back(mp);
}

void Map::EraseMapPoint(MapPoint* mp) {
  std::lock_guard<std::mutex> lock(mMutexMap);
  mspMapPoints.erase(mp);
}

void Map::EraseKeyFrame(KeyFrame* kf) {
  {
    std::lock_guard<std::mutex> lock(mMutexMap);
    mspKeyFrames.erase(kf);
  }
  if (mpKeyFrameDB) mpKeyFrameDB->erase(kf);
}

std::vector<KeyFrame*> Map::GetAllKeyFrames() {
  std::lock_guard<std::mutex> lock(mMutexMap);
  return {mspKeyFrames.begin(), mspKeyFrames.end()};
}

std::vector<MapPoint*> Map::GetAllMapPoints() {
  std::lock_guard<std::mutex> lock(mMutexMap);
  return {mspMapPoints.begin(), mspMapPoints.end()};
}

long Map::KeyFramesInMap() {
  std::lock_guard<std::mutex> lock(mMutexMap);
  return static_cast<long>(mspKeyFrames.size());
}

long Map::NextKeyFrameId() {
  std::lock_guard<std::mutex> lock(mMutexMap);
  return mnNextKFid++;
}

long Map::NextMapPointId() {
  std::lock_guard<std::mutex> lock(mMutexMap);
  return mnNextMPid++;
}

void Map::clear() {
  if (mpKeyFrameDB) mpKeyFrameDB->clear();
  std::lock_guard<std::mutex> lock(mMutexMap);
  mspKeyFrames.clear();
  mspMapPoints.clear();
  mOwnedKeyFrames.clear();
  mOwnedMapPoints.clear();
  mOwned.clear();
  mnNextKFid = 0;
  mnNextMPid = 0;
}

}  // namespace sfgslam

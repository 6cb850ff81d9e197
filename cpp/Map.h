// The map: keyframes and map points, the id counters, and the mutex that serialises map
// changes between tracking and local mapping. Removed objects are kept until the map
// dies, since other threads may still hold a pointer to them (ORB-SLAM2 never frees).
#pragma once

#include <memory>
#include <mutex>
#include <unordered_set>
#include <vector>

#include "Ordering.h"

namespace sfgslam {

class KeyFrame;
class KeyFrameDatabase;
class MapPoint;

class Map {
 public:
  Map();
  ~Map();
  Map(const Map&) = delete;
  Map& operator=(const Map&) = delete;

  void AddKeyFrame(KeyFrame* kf);
  void AddMapPoint(MapPoint* mp);
  void EraseMapPoint(MapPoint* mp);
  // Also takes the keyframe out of the place-recognition database, if one is attached.
  void EraseKeyFrame(KeyFrame* kf);
  void SetKeyFrameDatabase(KeyFrameDatabase* db) { mpKeyFrameDB = db; }

  std::vector<KeyFrame*> GetAllKeyFrames();
  std::vector<MapPoint*> GetAllMapPoints();
  long KeyFramesInMap();

  long NextKeyFrameId();
  long NextMapPointId();
  // Frees everything (reset after an early loss).
  void clear();

  // Held by tracking for a whole frame, and by the writers of an optimisation's result
  // (local and global BA, the loop correction) while they write it (ORB-SLAM2's scope).
  std::mutex mMutexMapUpdate;

 private:
  KeyFrameSet mspKeyFrames;
  MapPointSet mspMapPoints;
  std::vector<std::unique_ptr<KeyFrame>> mOwnedKeyFrames;
  std::vector<std::unique_ptr<MapPoint>> mOwnedMapPoints;
  std::unordered_set<const void*> mOwned;  // adding twice must not own twice
  KeyFrameDatabase* mpKeyFrameDB = nullptr;
  long mnNextKFid = 0;
  long mnNextMPid = 0;
  std::mutex mMutexMap;
};

}  // namespace sfgslam

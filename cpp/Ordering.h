// Containers of keyframes and map points ordered by id, not by address: iteration order
// then does not depend on the allocator, which keeps deterministic runs byte-identical.
#pragma once

#include <map>
#include <set>

namespace sfgslam {

struct ById {
  template <class T>
  bool operator()(const T* a, const T* b) const {
    return a->mnId < b->mnId;
  }
};

class KeyFrame;
class MapPoint;
using KeyFrameSet = std::set<KeyFrame*, ById>;
using MapPointSet = std::set<MapPoint*, ById>;
template <class V>
using KeyFrameMap = std::map<KeyFrame*, V, ById>;

}  // namespace sfgslam

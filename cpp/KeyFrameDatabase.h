// Place recognition: an inverted file from each vocabulary word to the keyframes that
// contain it (ORB-SLAM2's KeyFrameDatabase). Loop closing asks it for keyframes that look
// like a new keyframe but are not its neighbours; relocalisation asks it for keyframes
// that look like a frame tracking has lost. Masked keypoints are not in any BoW vector,
// so moving objects never make two places look alike.
#pragma once

#include <mutex>
#include <vector>

#include "Vocabulary.h"

namespace sfgslam {

class Frame;
class KeyFrame;

class KeyFrameDatabase {
 public:
  explicit KeyFrameDatabase(const ORBVocabulary& vocabulary);

  void add(KeyFrame* kf);
  void erase(KeyFrame* kf);
  void clear();

  // Keyframes not connected to kf whose score is at least minScore, that share more than
  // 0.8 x the best count of common words, and whose covisibility group scores above 0.75
  // x the best group (the best keyframe of each such group is returned).
  std::vector<KeyFrame*> DetectLoopCandidates(KeyFrame* kf, double minScore);
  // The same ranking for a lost frame, with no score floor and no neighbours to exclude.
  std::vector<KeyFrame*> DetectRelocalizationCandidates(Frame* F);

 private:
  std::vector<std::vector<KeyFrame*>> mvInvertedFile;  // word id -> keyframes
  std::mutex mMutex;
};

}  // namespace sfgslam

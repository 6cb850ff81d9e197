#include "KeyFrameDatabase.h"

#include <algorithm>

#include "Frame.h"
#include "KeyFrame.h"

namespace sfgslam {

namespace {
// ORB-SLAM2's candidate filters: a candidate shares more than 80% of the best count of
// common words, and its covisibility group (its 10 best neighbours) scores at least 75%
// of the best group.
constexpr float kCommonWordsShare = 0.8f;
constexpr float kGroupScoreShare = 0.75f;
constexpr int kGroupNeighbours = 10;

// The fields one kind of query uses in KeyFrame's scratch.
struct QueryFields {
  long KeyFrame::*query;
  int KeyFrame::*words;
  double KeyFrame::*score;
};
constexpr QueryFields kLoopFields{&KeyFrame::mnLoopQuery, &KeyFrame::mnLoopWords, &KeyFrame::mLoopScore};
constexpr QueryFields kRelocFields{&KeyFrame::mnRelocQuery, &KeyFrame::mnRelocWords,
                                   &KeyFrame::mRelocScore};

// Ranks `sharing` (keyframes with a word in common, words counted) for the query BoW
// vector: the shared-words filter, the score floor, then the covisibility groups.
std::vector<KeyFrame*> Rank(const std::vector<KeyFrame*>& sharing, const BowVector& bow,
                            long queryId, double minScore, const QueryFields& f) {
  if (sharing.empty()) return {};
  int maxCommon = 0;
  for (KeyFrame* kf : sharing) maxCommon = std::max(maxCommon, kf->*f.words);
  const int minCommon = static_cast<int>(kCommonWordsShare * maxCommon);
  std::vector<KeyFrame*> scored;
  for (KeyFrame* kf : sharing) {
    if (kf->*f.words <= minCommon) continue;
    kf->*f.score = ORBVocabulary::Score(bow, kf->mBowVec);
    if (kf->*f.score >= minScore) scored.push_back(kf);
  }
  if (scored.empty()) return {};
  std::vector<std::pair<double, KeyFrame*>> groups;
  double bestGroup = minScore;
  for (KeyFrame* kf : scored) {
    double acc = kf->*f.score, best = kf->*f.score;
    KeyFrame* bestKF = kf;
    for (KeyFrame* n : kf->GetBestCovisibilityKeyFrames(kGroupNeighbours)) {
      if (n->*f.query != queryId || n->*f.words <= minCommon) continue;
      acc += n->*f.score;
      if (n->*f.score > best) {
        best = n->*f.score;
        bestKF = n;
      }
    }
    groups.emplace_back(acc, bestKF);
    bestGroup = std::max(bestGroup, acc);
  }
  const double retain = kGroupScoreShare * bestGroup;
  std::vector<KeyFrame*> out;
  KeyFrameSet seen;
  for (auto& [acc, kf] : groups) {
    if (acc > retain && seen.insert(kf).second) out.push_back(kf);
  }
  return out;
}
}  // namespace

KeyFrameDatabase::KeyFrameDatabase(const ORBVocabulary& vocabulary)
    : mvInvertedFile(vocabulary.WordCount()) {}

void KeyFrameDatabase::add(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutex);
  for (const auto& [word, value] : kf->mBowVec) mvInvertedFile[word].push_back(kf);
}

void KeyFrameDatabase::erase(KeyFrame* kf) {
  std::lock_guard<std::mutex> lock(mMutex);
  for (const auto& [word, value] : kf->mBowVec) {
    auto& list = mvInvertedFile[word];
    list.erase(std::remove(list.begin(), list.end(), kf), list.end());
  }
}

void KeyFrameDatabase::clear() {
  std::lock_guard<std::mutex> lock(mMutex);
  for (auto& list : mvInvertedFile) list.clear();
}

std::vector<KeyFrame*> KeyFrameDatabase::DetectLoopCandidates(KeyFrame* kf, double minScore) {
  const KeyFrameSet connected = kf->GetConnectedKeyFrames();
  std::lock_guard<std::mutex> lock(mMutex);
  std::vector<KeyFrame*> sharing;
  for (const auto& [word, value] : kf->mBowVec) {
    for (KeyFrame* other : mvInvertedFile[word]) {
      if (other->mnLoopQuery != kf->mnId) {
        other->mnLoopWords = 0;
        if (other == kf || connected.count(other)) continue;
        other->mnLoopQuery = kf->mnId;
        sharing.push_back(other);
      }
      other->mnLoopWords++;
    }
  }
  return Rank(sharing, kf->mBowVec, kf->mnId, minScore, kLoopFields);
}

std::vector<KeyFrame*> KeyFrameDatabase::DetectRelocalizationCandidates(Frame* F) {
  std::lock_guard<std::mutex> lock(mMutex);
  std::vector<KeyFrame*> sharing;
  for (const auto& [word, value] : F->mBowVec) {
    for (KeyFrame* other : mvInvertedFile[word]) {
      if (other->mnRelocQuery != F->mnId) {
        other->mnRelocWords = 0;
        other->mnRelocQuery = F->mnId;
        sharing.push_back(other);
      }
      other->mnRelocWords++;
    }
  }
  return Rank(sharing, F->mBowVec, F->mnId, 0.0, kRelocFields);
}

}  // namespace sfgslam

// The ORB bag-of-words vocabulary: a DBoW2-compatible tree of binary words.
//
// Reads ORB-SLAM2's ORBvoc.txt (the DBoW2 text format) in parallel, reads and writes a
// compact binary format of our own that loads in tens of milliseconds, writes the text
// format back losslessly, turns a frame's descriptors into its BoW vector and feature
// vector, scores two BoW vectors (L1, TF-IDF), and trains a new vocabulary by
// hierarchical k-medians.
//
// Storage is flat arrays indexed by node id (root = 0, then the text file's line order),
// so that loading is a handful of bulk reads and a descent touches contiguous memory.
#pragma once

#include <algorithm>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace sfgslam {

using WordId = uint32_t;
using NodeId = uint32_t;
using WordValue = double;

// Word -> weight, L1-normalised (DBoW2's BowVector).
using BowVector = std::map<WordId, WordValue>;
// Node `levelsup` levels above the leaves -> indices of the descriptors under it
// (DBoW2's FeatureVector); ORBmatcher compares only descriptors under the same node.
using FeatureVector = std::map<NodeId, std::vector<unsigned int>>;

// A std::allocator whose value-initialising construct() default-initialises instead, so
// that resize() leaves numbers unwritten: the loaders overwrite every element, and
// zero-filling ~50 MB of node arrays first would cost a pass over memory (and its page
// faults on one thread rather than on the parsing threads).
template <typename T>
struct UninitializedAllocator : std::allocator<T> {
  template <typename U>
  struct rebind {
    using other = UninitializedAllocator<U>;
  };
  UninitializedAllocator() = default;
  template <typename U>
  UninitializedAllocator(const UninitializedAllocator<U>&) noexcept {}
  template <typename U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <typename T>
using NodeArray = std::vector<T, UninitializedAllocator<T>>;

class ORBVocabulary {
 public:
  static constexpr int kDescriptorBytes = 32;  // ORB: 256 bits
  // ORB-SLAM2 groups features 4 levels above the leaves.
  static constexpr int kDefaultLevelsUp = 4;
  // DBoW2 enum values as written in the text header (`k L scoring weighting`).
  static constexpr int kScoringL1 = 0;
  static constexpr int kWeightingTfIdf = 0;

  struct TrainOptions {
    int k = 10;          // branching factor (ORBvoc: 10)
    int levels = 6;      // depth L (ORBvoc: 6)
    unsigned seed = 0;   // k-means++ seeding: a fixed seed gives the same tree every run
  };

  ORBVocabulary() = default;
  ORBVocabulary(ORBVocabulary&&) = default;
  ORBVocabulary& operator=(ORBVocabulary&&) = default;
  ORBVocabulary(const ORBVocabulary&) = delete;
  ORBVocabulary& operator=(const ORBVocabulary&) = delete;

  // Reads a vocabulary, text or binary (told apart by the binary magic). Throws
  // std::runtime_error naming the file (and, for text, the line) on any problem.
  // A binary file is mapped, not copied (every array is checked once on load): it must
  // not be truncated or rewritten in place while the vocabulary lives (write a new file
  // and rename it over the old one instead, as SaveBinary's callers should).
  static ORBVocabulary Load(const std::string& path);
  static ORBVocabulary LoadText(const std::string& path);
  static ORBVocabulary LoadBinary(const std::string& path);
  // The binary format from memory (the vocabulary embedded in the program); `name` is what
  // errors call it. The bytes are copied.
  static ORBVocabulary LoadBinary(const uint8_t* bytes, std::size_t size, const std::string& name);
  // Writes by extension: ".bin" binary, ".txt" text; anything else throws.
  void Save(const std::string& path) const;
  void SaveText(const std::string& path) const;
  void SaveBinary(const std::string& path) const;

  // Hierarchical k-medians over binary descriptors (k-means++ seeding, bitwise majority
  // as the median); leaves become words with idf = ln(N_docs / N_docs_with_word), one
  // document per entry of `documents` (each an N x 32 CV_8U matrix).
  static ORBVocabulary Train(const std::vector<cv::Mat>& documents, const TrainOptions& options);

  // BoW vector (sum of word idf per descriptor, L1-normalised) and feature vector of a
  // frame's descriptors (N x 32 CV_8U; empty gives empty vectors).
  void Transform(const cv::Mat& descriptors, BowVector& bow, FeatureVector& features,
                 int levelsUp = kDefaultLevelsUp) const;
  // The same with the descriptors flagged in `skip` (one flag per row, or empty) left out:
  // masked keypoints take no part in place recognition. Feature indices stay row indices.
  void Transform(const cv::Mat& descriptors, const std::vector<bool>& skip, BowVector& bow,
                 FeatureVector& features, int levelsUp) const;
  // The levelsUp a frame's feature vector uses: ORB-SLAM2's 4 on ORBvoc (L = 6, nodes at
  // depth 2); a shallower vocabulary keeps depth 2 so that groups still split the features.
  int FeatureLevelsUp() const { return std::max(0, std::min(kDefaultLevelsUp, L_ - 2)); }
  // Word and its weight for one descriptor (32 bytes), and the ancestor node at depth
  // L - levelsUp (or the leaf, in a branch shallower than that).
  WordId Quantize(const uint8_t* descriptor, WordValue* weight, NodeId* ancestor,
                  int levelsUp) const;

  // L1 score 1 - 0.5 * | a/|a| - b/|b| |_1, in [0, 1]; 0 if either is empty.
  static double Score(const BowVector& a, const BowVector& b);

  bool Empty() const { return wordCount_ == 0; }
  int BranchingFactor() const { return k_; }
  int DepthLevels() const { return L_; }
  int Scoring() const { return scoring_; }
  int Weighting() const { return weighting_; }
  std::size_t NodeCount() const { return nodeCount_; }
  std::size_t WordCount() const { return wordCount_; }

  bool operator==(const ORBVocabulary& o) const;

 private:
  // Views of the node arrays, into owned_ (text load, training) or into the mapped
  // binary file (zero-copy load). Moving keeps them valid (vector buffers and the
  // mapping move along); copying would not, hence move-only.
  struct Arrays {
    NodeArray<NodeId> parent;
    NodeArray<uint8_t> isLeaf;
    NodeArray<uint8_t> descriptors;  // NodeCount() x 32
    NodeArray<double> weight;        // idf for words, 0 (as written) for inner nodes
    // Derived: children of node n are childList[childStart[n] .. childStart[n + 1]).
    NodeArray<uint32_t> childStart;
    NodeArray<NodeId> childList;
    NodeArray<WordId> wordOfNode;    // node id -> word id (leaves only)
    NodeArray<NodeId> words;         // word id -> node id, leaves in node order
  };

  // Computes the derived arrays of owned_ from parent / isLeaf and points the views at
  // owned_; throws on a structure that is not a tree (a leaf with children, an inner
  // node without any).
  void Index(const std::string& what);
  // Views a binary image kept alive by `owner`; checks every array.
  static ORBVocabulary FromBinary(std::shared_ptr<const void> owner, const char* data,
                                  std::size_t size, const std::string& path);

  int k_ = 0, L_ = 0, scoring_ = kScoringL1, weighting_ = kWeightingTfIdf;
  std::size_t nodeCount_ = 0, wordCount_ = 0;
  Arrays owned_;
  std::shared_ptr<const void> mapping_;
  const NodeId* parent_ = nullptr;
  const uint8_t* isLeaf_ = nullptr;
  const uint8_t* descriptors_ = nullptr;
  const double* weight_ = nullptr;
  const uint32_t* childStart_ = nullptr;
  const NodeId* childList_ = nullptr;
  const WordId* wordOfNode_ = nullptr;
  const NodeId* words_ = nullptr;
};

}  // namespace sfgslam

#include "bridge/vocab.h"

#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "ORBextractor.h"

#include "sfgslam/src/bridge/vocab.rs.h"

namespace sfgslam::bridge::vocab {

namespace {

constexpr int kBytes = ORBVocabulary::kDescriptorBytes;
// ORB-SLAM2's example settings (ORBextractor.scaleFactor, nLevels, iniThFAST, minThFAST).
constexpr float kTrainScaleFactor = 1.2f;
constexpr int kTrainLevels = 8;
constexpr int kTrainIniThFast = 20;
constexpr int kTrainMinThFast = 7;

// A view of packed rows as an N x 32 matrix (no copy).
cv::Mat Rows(rust::Slice<const uint8_t> data) {
  if (data.size() % kBytes != 0) {
    throw std::invalid_argument("descriptors: " + std::to_string(data.size()) +
                                " bytes is not a whole number of 32-byte rows");
  }
  return cv::Mat(static_cast<int>(data.size() / kBytes), kBytes, CV_8UC1,
                 const_cast<uint8_t*>(data.data()));
}

BowVector ToRust(const sfgslam::BowVector& v) {
  BowVector out;
  for (const auto& [word, weight] : v) {
    out.words.push_back(word);
    out.weights.push_back(weight);
  }
  return out;
}

sfgslam::BowVector FromRust(const BowVector& v) {
  if (v.words.size() != v.weights.size()) {
    throw std::invalid_argument("BowVector: words and weights differ in length");
  }
  sfgslam::BowVector out;
  for (std::size_t i = 0; i < v.words.size(); ++i) out[v.words[i]] = v.weights[i];
  return out;
}

}  // namespace

std::unique_ptr<ORBVocabulary> load_vocabulary(rust::Str path) {
  return std::make_unique<ORBVocabulary>(ORBVocabulary::Load(std::string(path)));
}

std::unique_ptr<ORBVocabulary> load_vocabulary_bytes(rust::Slice<const uint8_t> bytes, rust::Str name) {
  return std::make_unique<ORBVocabulary>(ORBVocabulary::LoadBinary(bytes.data(), bytes.size(), std::string(name)));
}

void save_vocabulary(const ORBVocabulary& voc, rust::Str path) { voc.Save(std::string(path)); }

VocabInfo vocabulary_info(const ORBVocabulary& voc) {
  return VocabInfo{voc.BranchingFactor(), voc.DepthLevels(), voc.Scoring(), voc.Weighting(),
                   voc.NodeCount(),       voc.WordCount()};
}

bool vocabularies_equal(const ORBVocabulary& a, const ORBVocabulary& b) { return a == b; }

std::unique_ptr<ORBVocabulary> train_vocabulary(rust::Slice<const uint8_t> descriptors,
                                                rust::Slice<const uint32_t> doc_sizes, int32_t k,
                                                int32_t levels, uint32_t seed) {
  const cv::Mat all = Rows(descriptors);
  std::vector<cv::Mat> docs;
  int row = 0;
  for (uint32_t n : doc_sizes) {
    if (row + static_cast<int64_t>(n) > all.rows) {
      throw std::invalid_argument("train_vocabulary: doc_sizes add up to more than the " +
                                  std::to_string(all.rows) + " descriptors given");
    }
    docs.push_back(all.rowRange(row, row + static_cast<int>(n)));
    row += static_cast<int>(n);
  }
  if (row != all.rows) {
    throw std::invalid_argument("train_vocabulary: doc_sizes cover " + std::to_string(row) +
                                " of " + std::to_string(all.rows) + " descriptors");
  }
  ORBVocabulary::TrainOptions options;
  options.k = k;
  options.levels = levels;
  options.seed = seed;
  return std::make_unique<ORBVocabulary>(ORBVocabulary::Train(docs, options));
}

rust::Vec<uint8_t> orb_descriptors_from_file(rust::Str path, int32_t n_features) {
  const std::string file(path);
  const cv::Mat image = cv::imread(file, cv::IMREAD_GRAYSCALE);
  if (image.empty()) throw std::runtime_error(file + ": cannot read the image");
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  // The core's own extractor at ORB-SLAM2's default settings: a vocabulary trained on
  // the keypoints (and spread) that tracking will look words up for.
  ORBextractor extractor(n_features, kTrainScaleFactor, kTrainLevels, kTrainIniThFast,
                         kTrainMinThFast);
  extractor(image, keypoints, descriptors);
  rust::Vec<uint8_t> out;
  out.reserve(descriptors.total());
  for (int r = 0; r < descriptors.rows; ++r) {
    const uint8_t* p = descriptors.ptr<uint8_t>(r);
    for (int c = 0; c < kBytes; ++c) out.push_back(p[c]);
  }
  return out;
}

Bow transform_masked(const ORBVocabulary& voc, rust::Slice<const uint8_t> descriptors,
                     rust::Slice<const bool> masked, int32_t levels_up) {
  sfgslam::BowVector bow;
  sfgslam::FeatureVector features;
  voc.Transform(Rows(descriptors), std::vector<bool>(masked.begin(), masked.end()), bow, features,
                levels_up);
  Bow out;
  out.bow = ToRust(bow);
  out.features.offsets.push_back(0);
  for (const auto& [node, indices] : features) {
    out.features.nodes.push_back(node);
    for (unsigned i : indices) out.features.indices.push_back(i);
    out.features.offsets.push_back(static_cast<uint32_t>(out.features.indices.size()));
  }
  return out;
}

Bow transform(const ORBVocabulary& voc, rust::Slice<const uint8_t> descriptors, int32_t levels_up) {
  return transform_masked(voc, descriptors, {}, levels_up);
}

double score(const BowVector& a, const BowVector& b) {
  return ORBVocabulary::Score(FromRust(a), FromRust(b));
}

}  // namespace sfgslam::bridge::vocab

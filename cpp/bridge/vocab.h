// C++ side of src/bridge/vocab.rs: packed descriptor bytes <-> cv::Mat, std::map BoW
// vectors <-> sorted Rust vectors; the vocabulary itself stays opaque.
#pragma once

#include <cstdint>
#include <memory>

#include "Vocabulary.h"
#include "rust/cxx.h"

namespace sfgslam::bridge::vocab {

struct VocabInfo;
struct BowVector;
struct Bow;

std::unique_ptr<ORBVocabulary> load_vocabulary(rust::Str path);
std::unique_ptr<ORBVocabulary> load_vocabulary_bytes(rust::Slice<const uint8_t> bytes, rust::Str name);
void save_vocabulary(const ORBVocabulary& voc, rust::Str path);
VocabInfo vocabulary_info(const ORBVocabulary& voc);
bool vocabularies_equal(const ORBVocabulary& a, const ORBVocabulary& b);
std::unique_ptr<ORBVocabulary> train_vocabulary(rust::Slice<const uint8_t> descriptors,
                                                rust::Slice<const uint32_t> doc_sizes, int32_t k,
                                                int32_t levels, uint32_t seed);
rust::Vec<uint8_t> orb_descriptors_from_file(rust::Str path, int32_t n_features);
Bow transform(const ORBVocabulary& voc, rust::Slice<const uint8_t> descriptors, int32_t levels_up);
Bow transform_masked(const ORBVocabulary& voc, rust::Slice<const uint8_t> descriptors,
                     rust::Slice<const bool> masked, int32_t levels_up);
double score(const BowVector& a, const BowVector& b);

}  // namespace sfgslam::bridge::vocab

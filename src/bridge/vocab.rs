//! Bridge to the bag-of-words vocabulary (`cpp/Vocabulary.h`): load (text or binary),
//! save, describe, train, and turn descriptors into BoW / feature vectors and scores.
//! Descriptors cross as packed rows of 32 bytes (ORB, 256 bits).

#[cxx::bridge(namespace = "sfgslam::bridge::vocab")]
pub mod ffi {
    /// What a vocabulary file holds.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    struct VocabInfo {
        k: i32,
        levels: i32,
        scoring: i32,
        weighting: i32,
        nodes: u64,
        words: u64,
    }

    /// Word ids (ascending) and their L1-normalised weights.
    #[derive(Debug, Clone, PartialEq)]
    struct BowVector {
        words: Vec<u32>,
        weights: Vec<f64>,
    }

    /// Node ids (ascending); the descriptors under `nodes[i]` are
    /// `indices[offsets[i]..offsets[i + 1]]`.
    #[derive(Debug, Clone, PartialEq, Eq)]
    struct FeatureVector {
        nodes: Vec<u32>,
        offsets: Vec<u32>,
        indices: Vec<u32>,
    }

    #[derive(Debug, Clone, PartialEq)]
    struct Bow {
        bow: BowVector,
        features: FeatureVector,
    }

    unsafe extern "C++" {
        include!("sfgslam/cpp/bridge/vocab.h");

        #[namespace = "sfgslam"]
        type ORBVocabulary;

        /// Text (DBoW2 `ORBvoc.txt`) or our binary format, told apart by content.
        fn load_vocabulary(path: &str) -> Result<UniquePtr<ORBVocabulary>>;
        /// The binary format from memory (`name` is what errors call it).
        fn load_vocabulary_bytes(bytes: &[u8], name: &str) -> Result<UniquePtr<ORBVocabulary>>;
        /// `.txt`: DBoW2 text; `.bin`: our binary format.
        fn save_vocabulary(voc: &ORBVocabulary, path: &str) -> Result<()>;
        fn vocabulary_info(voc: &ORBVocabulary) -> VocabInfo;
        fn vocabularies_equal(a: &ORBVocabulary, b: &ORBVocabulary) -> bool;

        /// Trains on packed descriptors; `doc_sizes[i]` rows belong to image i (the idf
        /// documents), in order.
        fn train_vocabulary(
            descriptors: &[u8],
            doc_sizes: &[u32],
            k: i32,
            levels: i32,
            seed: u32,
        ) -> Result<UniquePtr<ORBVocabulary>>;
        /// The core extractor's ORB descriptors (packed rows; ORB-SLAM2's default scale
        /// factor, levels and FAST thresholds) of the image file, grey-converted.
        fn orb_descriptors_from_file(path: &str, n_features: i32) -> Result<Vec<u8>>;

        /// BoW and feature vector (nodes `levels_up` above the leaves; ORB-SLAM2: 4).
        fn transform(voc: &ORBVocabulary, descriptors: &[u8], levels_up: i32) -> Result<Bow>;
        /// The same with the descriptors flagged in `masked` (one per row) left out, as
        /// the core does for keypoints under the motion mask.
        fn transform_masked(
            voc: &ORBVocabulary,
            descriptors: &[u8],
            masked: &[bool],
            levels_up: i32,
        ) -> Result<Bow>;
        /// DBoW2 L1 score, in [0, 1].
        fn score(a: &BowVector, b: &BowVector) -> Result<f64>;
    }
}

// SAFETY: the C++ ORBVocabulary owns plain arrays (or a read-only file mapping) and has
// no interior mutability: moving it to another thread is fine, and every method callable
// through `&ORBVocabulary` is const and reentrant (loop closing and tracking threads
// share one vocabulary in ORB-SLAM2 too).
unsafe impl Send for ffi::ORBVocabulary {}
unsafe impl Sync for ffi::ORBVocabulary {}

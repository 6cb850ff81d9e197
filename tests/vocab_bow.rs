//! Bag of words on real images (OpenCV's sample photos): a vocabulary trained on some of
//! them, then BoW vectors, feature vectors and L1 scores of others; and the training
//! itself (k-medians centres, idf weights, determinism).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::vocab::ffi::{
    orb_descriptors_from_file, save_vocabulary, score, train_vocabulary, transform,
    transform_masked, vocabularies_equal, vocabulary_info, Bow, BowVector, ORBVocabulary,
};
use std::sync::OnceLock;

const DATA: &str = "/usr/share/doc/opencv-doc/examples/data";
const TRAIN: [&str; 12] = [
    "baboon.jpg",
    "fruits.jpg",
    "home.jpg",
    "butterfly.jpg",
    "sudoku.png",
    "board.jpg",
    "HappyFish.jpg",
    "orange.jpg",
    "apple.jpg",
    "blox.jpg",
    "pic1.png",
    "starry_night.jpg",
];
/// Many more training descriptors than a test frame has: with W words and n descriptors
/// per frame, two unrelated frames share about n / W of their weight by chance.
const TRAIN_FEATURES: i32 = 3000;
const FRAME_FEATURES: i32 = 500;
const K: i32 = 10;
const LEVELS: i32 = 6;

fn descriptors_n(name: &str, n: i32) -> Vec<u8> {
    orb_descriptors_from_file(&format!("{DATA}/{name}"), n).unwrap()
}

fn descriptors(name: &str) -> Vec<u8> {
    descriptors_n(name, FRAME_FEATURES)
}

/// Trained once for the whole file (training is the slow part).
fn trained() -> &'static ORBVocabulary {
    static VOC: OnceLock<cxx::UniquePtr<ORBVocabulary>> = OnceLock::new();
    VOC.get_or_init(train)
}

fn train() -> cxx::UniquePtr<ORBVocabulary> {
    let mut all = Vec::new();
    let mut sizes = Vec::new();
    for name in TRAIN {
        let d = descriptors_n(name, TRAIN_FEATURES);
        sizes.push((d.len() / 32) as u32);
        all.extend(d);
    }
    train_vocabulary(&all, &sizes, K, LEVELS, 1).unwrap()
}

fn bow(voc: &ORBVocabulary, name: &str) -> BowVector {
    transform(voc, &descriptors(name), 4).unwrap().bow
}

#[test]
fn identical_frames_score_one_and_unrelated_frames_score_low() {
    let voc = trained();
    for name in ["graf1.png", "building.jpg", "messi5.jpg", "baboon.jpg"] {
        let v = bow(voc, name);
        assert!((score(&v, &v).unwrap() - 1.0).abs() < 1e-12, "{name}");
    }
    // Queries and, first in the database, the same scene from the other camera of a
    // stereo pair, from another viewpoint, a moment later.
    let queries = ["aloeL.jpg", "Blender_Suzanne1.jpg", "basketball1.png"];
    let database = [
        "aloeR.jpg",
        "Blender_Suzanne2.jpg",
        "basketball2.png",
        "building.jpg",
        "box_in_scene.png",
        "graf1.png",
        "aero3.jpg",
        "left01.jpg",
        "leuvenA.jpg",
    ];
    let db: Vec<BowVector> = database.iter().map(|n| bow(voc, n)).collect();
    for (q, query) in queries.iter().enumerate() {
        let v = bow(voc, query);
        let scores: Vec<f64> = db.iter().map(|d| score(&v, d).unwrap()).collect();
        eprintln!("{query}: {scores:.3?}");
        let best = (0..db.len())
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]))
            .unwrap();
        assert_eq!(database[best], database[q], "{query}: {scores:?}");
        let runner_up = scores
            .iter()
            .enumerate()
            .filter(|&(d, _)| d != q)
            .map(|(_, s)| *s);
        assert!(
            scores[q] > 1.5 * runner_up.fold(0.0, f64::max),
            "{query}: {scores:?}"
        );
        // Unrelated scenes share little beyond chance (~ words per frame / words).
        for (d, s) in scores.iter().enumerate().skip(queries.len()) {
            assert!(*s < 0.1, "{query} vs {}: {s}", database[d]);
        }
    }
}

#[test]
fn bow_is_l1_normalised_and_the_feature_vector_partitions_the_descriptors() {
    let voc = trained();
    let d = descriptors("graf1.png");
    let n = d.len() / 32;
    let Bow { bow, features } = transform(voc, &d, LEVELS - 1).unwrap();
    let sum: f64 = bow.weights.iter().sum();
    assert!((sum - 1.0).abs() < 1e-12, "{sum}");
    assert!(bow.weights.iter().all(|&w| w > 0.0));
    assert!(bow.words.windows(2).all(|w| w[0] < w[1]));
    // Every descriptor with a weighted word is listed once, under exactly one node.
    let mut seen = features.indices.clone();
    seen.sort_unstable();
    seen.dedup();
    assert_eq!(seen.len(), features.indices.len());
    assert!(
        seen.len() > n / 2 && seen.len() <= n,
        "{} of {n}",
        seen.len()
    );
    assert_eq!(features.offsets.len(), features.nodes.len() + 1);
    // levels_up = L puts everything under the root; 0 under the words' own leaves.
    let root = transform(voc, &d, LEVELS).unwrap().features;
    assert_eq!(root.nodes, vec![0]);
    assert_eq!(root.indices.len(), seen.len());
    let leaves = transform(voc, &d, 0).unwrap().features;
    assert_eq!(leaves.nodes.len(), bow.words.len());
    // Grouping is coarser the higher the node.
    let mid = transform(voc, &d, 2).unwrap().features;
    assert!(root.nodes.len() < features.nodes.len() && features.nodes.len() < mid.nodes.len());
    assert!(mid.nodes.len() < leaves.nodes.len());
}

#[test]
fn masked_descriptors_take_no_part_in_the_bow_vector() {
    let voc = trained();
    let d = descriptors("graf1.png");
    let n = d.len() / 32;
    // Mask the first half: the result is that of the second half alone, with the
    // feature vector still indexing the original rows.
    let masked: Vec<bool> = (0..n).map(|i| i < n / 2).collect();
    let half = transform_masked(voc, &d, &masked, 2).unwrap();
    let second = transform(voc, &d[32 * (n / 2)..], 2).unwrap();
    assert_eq!(half.bow, second.bow);
    assert!(half.features.indices.iter().all(|&i| i as usize >= n / 2));
    let shifted: Vec<u32> = second
        .features
        .indices
        .iter()
        .map(|&i| i + (n / 2) as u32)
        .collect();
    assert_eq!(half.features.indices, shifted);
    // Everything masked: nothing to recognise; a mask of the wrong length is an error.
    let all = transform_masked(voc, &d, &vec![true; n], 2).unwrap();
    assert!(all.bow.words.is_empty() && all.features.indices.is_empty());
    assert!(transform_masked(voc, &d, &[true], 2).is_err());
}

/// Parses a saved text vocabulary: (parent, is_leaf, descriptor, weight) per node.
fn nodes_of(voc: &ORBVocabulary) -> Vec<(usize, bool, Vec<u8>, f64)> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.txt");
    save_vocabulary(voc, path.to_str().unwrap()).unwrap();
    std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let t: Vec<&str> = l.split_whitespace().collect();
            (
                t[0].parse().unwrap(),
                t[1] == "1",
                t[2..34].iter().map(|b| b.parse().unwrap()).collect(),
                t[34].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn training_respects_k_and_depth_and_weights_words_by_idf() {
    let docs = 5u32;
    let mut r = ChaCha8Rng::seed_from_u64(3);
    let all: Vec<u8> = (0..docs * 400 * 32).map(|_| r.gen()).collect();
    let sizes = vec![400; docs as usize];
    let voc = train_vocabulary(&all, &sizes, 6, 3, 9).unwrap();
    let nodes = nodes_of(&voc);
    let mut children = vec![0usize; nodes.len() + 1];
    let mut depth = vec![0usize; nodes.len() + 1];
    for (i, (parent, _, _, _)) in nodes.iter().enumerate() {
        children[*parent] += 1;
        depth[i + 1] = depth[*parent] + 1;
    }
    assert!(children.iter().all(|&c| c <= 6));
    assert_eq!(depth.iter().max(), Some(&3));
    // idf = ln(N / n) for n of the 5 documents; inner nodes weigh 0.
    let idf: Vec<f64> = (1..=docs).map(|n| (docs as f64 / n as f64).ln()).collect();
    for (parent, leaf, _, w) in &nodes {
        if *leaf {
            assert!(idf.iter().any(|v| (v - w).abs() < 1e-15), "weight {w}");
        } else {
            assert_eq!(*w, 0.0, "inner node under {parent}");
        }
    }
    // Same seed, same tree; another seed, another tree.
    assert!(vocabularies_equal(
        &voc,
        &train_vocabulary(&all, &sizes, 6, 3, 9).unwrap()
    ));
    assert!(!vocabularies_equal(
        &voc,
        &train_vocabulary(&all, &sizes, 6, 3, 10).unwrap()
    ));
}

#[test]
fn cluster_centres_are_bitwise_majorities() {
    // Two clusters: all-zero and all-one descriptors with a few random bits flipped
    // (under half per bit), so the medians are exactly 0x00.. and 0xff...
    let mut r = ChaCha8Rng::seed_from_u64(4);
    let mut all = Vec::new();
    for i in 0..200 {
        let base = if i % 2 == 0 { 0u8 } else { 255u8 };
        for _ in 0..32 {
            let flip: u8 = if r.gen_bool(0.2) {
                1 << r.gen_range(0..8)
            } else {
                0
            };
            all.push(base ^ flip);
        }
    }
    let voc = train_vocabulary(&all, &[100, 100], 2, 1, 0).unwrap();
    let nodes = nodes_of(&voc);
    assert_eq!(nodes.len(), 2);
    let mut centres: Vec<Vec<u8>> = nodes.into_iter().map(|n| n.2).collect();
    centres.sort();
    assert_eq!(centres, vec![vec![0u8; 32], vec![255u8; 32]]);
    let info = vocabulary_info(&voc);
    assert_eq!((info.words, info.nodes), (2, 3));
}

#[test]
fn bad_input_is_an_error() {
    let voc = trained();
    let e = transform(voc, &[0u8; 33], 4).unwrap_err();
    assert!(e.what().contains("32-byte rows"), "{}", e.what());
    let train_error = |sizes: &[u32], k: i32| match train_vocabulary(&[0u8; 64], sizes, k, 2, 0) {
        Ok(_) => panic!("trained with sizes {sizes:?}, k {k}"),
        Err(e) => e.what().to_owned(),
    };
    let e = train_error(&[3], 10);
    assert!(e.contains("doc_sizes"), "{e}");
    let e = train_error(&[2], 1);
    assert!(e.contains("k <="), "{e}");
    let e = orb_descriptors_from_file("/nonexistent.png", 100).unwrap_err();
    assert!(e.what().contains("/nonexistent.png"), "{}", e.what());
    let empty = BowVector {
        words: vec![],
        weights: vec![],
    };
    assert_eq!(score(&empty, &bow(voc, "graf1.png")).unwrap(), 0.0);
}

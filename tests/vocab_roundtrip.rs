//! The vocabulary's formats: text -> binary -> text is lossless, DBoW2's own spacing
//! reads back to the same numbers, malformed files are errors that name the line.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::vocab::ffi::{
    load_vocabulary, save_vocabulary, train_vocabulary, vocabularies_equal, vocabulary_info,
};
use std::path::Path;

/// `docs` documents of `per_doc` random descriptors each, packed.
fn random_docs(seed: u64, docs: usize, per_doc: usize) -> (Vec<u8>, Vec<u32>) {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let bytes = (0..docs * per_doc * 32).map(|_| r.gen()).collect();
    (bytes, vec![per_doc as u32; docs])
}

/// The error of a load that must fail.
fn load_error(path: &str) -> String {
    match load_vocabulary(path) {
        Ok(_) => panic!("{path} loaded"),
        Err(e) => e.what().to_owned(),
    }
}

fn p(dir: &Path, name: &str) -> String {
    dir.join(name).to_str().unwrap().to_owned()
}

/// The numbers of a text vocabulary, line by line (whitespace-insensitive).
fn numbers(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
        .collect()
}

#[test]
fn text_to_binary_to_text_is_lossless() {
    let dir = tempfile::tempdir().unwrap();
    let (d, sizes) = random_docs(1, 6, 300);
    let voc = train_vocabulary(&d, &sizes, 5, 3, 7).unwrap();
    save_vocabulary(&voc, &p(dir.path(), "a.txt")).unwrap();
    let from_text = load_vocabulary(&p(dir.path(), "a.txt")).unwrap();
    assert!(vocabularies_equal(&voc, &from_text));
    save_vocabulary(&from_text, &p(dir.path(), "a.bin")).unwrap();
    let from_bin = load_vocabulary(&p(dir.path(), "a.bin")).unwrap();
    assert!(vocabularies_equal(&voc, &from_bin));
    save_vocabulary(&from_bin, &p(dir.path(), "b.txt")).unwrap();
    let a = std::fs::read(dir.path().join("a.txt")).unwrap();
    let b = std::fs::read(dir.path().join("b.txt")).unwrap();
    assert_eq!(a, b);
    let info = vocabulary_info(&from_bin);
    assert_eq!(
        (info.k, info.levels, info.scoring, info.weighting),
        (5, 3, 0, 0)
    );
    assert!(info.words > 100 && info.nodes > info.words, "{info:?}");
    // The binary file is the smaller one.
    let bin = std::fs::metadata(dir.path().join("a.bin")).unwrap().len();
    assert!(bin < a.len() as u64, "{bin} vs {}", a.len());
}

#[test]
fn dbow2_spacing_reads_back_to_the_same_numbers() {
    // DBoW2 writes `k L  scoring weighting` and a space after every descriptor byte.
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("3 2  0 0\r\n");
    let mut r = ChaCha8Rng::seed_from_u64(2);
    // Root's 3 children (inner), each with 2 leaves.
    for _ in 0..3 {
        text.push_str("0 0 ");
        (0..32).for_each(|_| text.push_str(&format!("{} ", r.gen::<u8>())));
        text.push_str(" 0\r\n");
    }
    for parent in 1..=3 {
        for _ in 0..2 {
            text.push_str(&format!("{parent} 1 "));
            (0..32).for_each(|_| text.push_str(&format!("{} ", r.gen::<u8>())));
            text.push_str(&format!(" {}\n", r.gen_range(0.0..3.0f64)));
        }
    }
    text.push_str("\n\n");
    std::fs::write(dir.path().join("dbow2.txt"), &text).unwrap();
    let voc = load_vocabulary(&p(dir.path(), "dbow2.txt")).unwrap();
    let info = vocabulary_info(&voc);
    assert_eq!((info.nodes, info.words), (10, 6));
    save_vocabulary(&voc, &p(dir.path(), "ours.txt")).unwrap();
    let ours = std::fs::read_to_string(dir.path().join("ours.txt")).unwrap();
    assert_eq!(numbers(&ours), numbers(&text));
}

/// A small valid vocabulary as text, to corrupt.
fn valid_text(dir: &Path) -> String {
    let (d, sizes) = random_docs(3, 4, 100);
    let voc = train_vocabulary(&d, &sizes, 4, 2, 0).unwrap();
    save_vocabulary(&voc, &p(dir, "valid.txt")).unwrap();
    std::fs::read_to_string(dir.join("valid.txt")).unwrap()
}

/// Replaces file line `line` (1-based) by `f(old)` and loads the result.
fn load_with_line(dir: &Path, text: &str, line: usize, f: impl Fn(&str) -> String) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[line - 1] = f(&lines[line - 1]);
    let path = p(dir, "bad.txt");
    std::fs::write(&path, lines.join("\n")).unwrap();
    load_error(&path)
}

#[test]
fn a_malformed_text_vocabulary_names_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = valid_text(dir.path());
    let n_lines = text.lines().count();
    assert!(n_lines > 20);
    let replace_token = |i: usize, by: &'static str| {
        move |l: &str| {
            let mut t: Vec<&str> = l.split(' ').collect();
            t[i] = by;
            t.join(" ")
        }
    };
    let e = load_with_line(dir.path(), &text, 7, replace_token(5, "256"));
    assert!(
        e.contains("bad.txt:7:") && e.contains("descriptor byte 3"),
        "{e}"
    );
    let e = load_with_line(dir.path(), &text, n_lines, |l| {
        l.rsplit_once(' ').unwrap().0.to_owned()
    });
    assert!(e.contains(&format!(":{n_lines}:")), "{e}");
    let e = load_with_line(dir.path(), &text, 12, replace_token(34, "abc"));
    assert!(e.contains(":12:") && e.contains("weight"), "{e}");
    let e = load_with_line(dir.path(), &text, 9, replace_token(1, "2"));
    assert!(e.contains(":9:") && e.contains("is_leaf"), "{e}");
    let e = load_with_line(dir.path(), &text, 4, replace_token(0, "99"));
    assert!(e.contains(":4:") && e.contains("parent"), "{e}");
    let e = load_with_line(dir.path(), &text, 15, |l| format!("{l} 7"));
    assert!(e.contains(":15:") && e.contains("after the weight"), "{e}");
    let e = load_with_line(dir.path(), &text, 1, |_| "10 6 1 0".into());
    assert!(e.contains(":1:") && e.contains("scoring"), "{e}");
    let e = load_with_line(dir.path(), &text, 1, |_| "10".into());
    assert!(e.contains(":1:") && e.contains("header"), "{e}");
    // A blank line in the middle shifts every node id: an error, not a silent shift.
    let e = load_with_line(dir.path(), &text, 10, |_| String::new());
    assert!(e.contains(":10:"), "{e}");
}

/// A download or copy cut short: in the middle of a line, or at a line end (the text
/// format has no node count, so the loss shows as an inner node without children).
#[test]
fn a_text_vocabulary_cut_in_the_middle_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let text = valid_text(dir.path());
    let path = p(dir.path(), "cut.txt");
    let half = text.len() / 2;
    let mid_line = text[half..].find(' ').unwrap() + half;
    std::fs::write(&path, &text[..mid_line]).unwrap();
    let line = text[..mid_line].lines().count();
    let e = load_error(&path);
    assert!(e.contains(&format!("cut.txt:{line}:")), "{e}");
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&path, lines[..lines.len() / 2].join("\n") + "\n").unwrap();
    let e = load_error(&path);
    assert!(
        e.contains("cut.txt") && e.contains("not a leaf but has no children"),
        "{e}"
    );
}

#[test]
fn a_damaged_binary_vocabulary_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (d, sizes) = random_docs(4, 4, 100);
    let voc = train_vocabulary(&d, &sizes, 4, 2, 0).unwrap();
    let path = p(dir.path(), "v.bin");
    save_vocabulary(&voc, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for cut in [bytes.len() - 9, bytes.len() / 2] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let e = load_error(&path);
        assert!(e.contains("v.bin") && e.contains("truncated"), "{e}");
    }
    let mut wrong_version = bytes.clone();
    wrong_version[8] = 9;
    std::fs::write(&path, &wrong_version).unwrap();
    let e = load_error(&path);
    assert!(e.contains("version 9"), "{e}");
    let e = load_error(&p(dir.path(), "missing.txt"));
    assert!(
        e.contains("missing.txt") && e.contains("cannot open"),
        "{e}"
    );
    let e = save_vocabulary(&voc, &p(dir.path(), "v.voc")).unwrap_err();
    assert!(e.what().contains("extension"), "{}", e.what());
}

mod vocab_synth;

#[test]
fn a_multi_chunk_file_loads_in_parallel_and_reports_the_right_line() {
    // ~14 MB: split into one chunk per core by the loader.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.txt");
    let nodes = vocab_synth::write_random_text_vocabulary(&path, 10, 5, 5);
    let voc = load_vocabulary(path.to_str().unwrap()).unwrap();
    let info = vocabulary_info(&voc);
    assert_eq!((info.nodes as usize, info.words), (nodes, 100_000));
    // Round trip at this size too.
    save_vocabulary(&voc, &p(dir.path(), "big.bin")).unwrap();
    let back = load_vocabulary(&p(dir.path(), "big.bin")).unwrap();
    assert!(vocabularies_equal(&voc, &back));
    // A bad line near the end (in the last chunk) and one near the start: the earliest
    // is reported, with its own line number.
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let late = nodes - 10;
    lines[late - 1] = "1 1 2 3";
    std::fs::write(&path, lines.join("\n")).unwrap();
    let e = load_error(path.to_str().unwrap());
    assert!(e.contains(&format!("big.txt:{late}:")), "{e}");
    lines[99] = "x";
    std::fs::write(&path, lines.join("\n")).unwrap();
    let e = load_error(path.to_str().unwrap());
    assert!(e.contains("big.txt:100:"), "{e}");
}

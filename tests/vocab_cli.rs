//! `sfgslam vocab train | convert | info` end to end, on OpenCV's sample photos.

#[path = "support/cli.rs"]
mod cli;

use std::process::Command;

use cli::outcome;

const DATA: &str = "/usr/share/doc/opencv-doc/examples/data";

fn sfgslam(args: &[&str]) -> (bool, String) {
    outcome(Command::new(env!("CARGO_BIN_EXE_sfgslam")).args(args))
}

#[test]
fn train_convert_and_info() {
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("v.bin");
    let txt = dir.path().join("v.txt");
    let images: Vec<String> = ["baboon.jpg", "fruits.jpg", "home.jpg"]
        .iter()
        .map(|n| format!("{DATA}/{n}"))
        .collect();
    let mut args = vec![
        "vocab",
        "train",
        "--k",
        "5",
        "--levels",
        "3",
        "--features",
        "300",
    ];
    args.extend(["--out", bin.to_str().unwrap()]);
    args.extend(images.iter().map(String::as_str));
    let (ok, out) = sfgslam(&args);
    assert!(ok, "{out}");
    assert!(out.contains("from 3 images"), "{out}");
    let (ok, out) = sfgslam(&[
        "vocab",
        "convert",
        bin.to_str().unwrap(),
        txt.to_str().unwrap(),
    ]);
    assert!(ok, "{out}");
    let header = std::fs::read_to_string(&txt).unwrap();
    assert!(header.starts_with("5 3 0 0\n"), "{}", &header[..20]);
    // Converting a (memory-mapped) binary file onto itself is safe.
    let (ok, out) = sfgslam(&[
        "vocab",
        "convert",
        bin.to_str().unwrap(),
        bin.to_str().unwrap(),
    ]);
    assert!(ok, "{out}");
    let (ok, info_bin) = sfgslam(&["vocab", "info", bin.to_str().unwrap()]);
    assert!(ok, "{info_bin}");
    let (ok, info_txt) = sfgslam(&["vocab", "info", txt.to_str().unwrap()]);
    assert!(ok, "{info_txt}");
    // Same parameters and counts from both formats (the part before the timing).
    let counts = |s: &str| {
        s.split(": ")
            .nth(1)
            .unwrap()
            .split(" (")
            .next()
            .unwrap()
            .to_owned()
    };
    assert_eq!(counts(&info_bin), counts(&info_txt));
    assert!(
        counts(&info_bin).starts_with("k 5 levels 3 scoring 0 weighting 0"),
        "{info_bin}"
    );
}

#[test]
fn a_missing_or_malformed_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, out) = sfgslam(&["vocab", "info", "/nonexistent/ORBvoc.txt"]);
    assert!(
        !ok && out.contains("/nonexistent/ORBvoc.txt") && out.contains("cannot open"),
        "{out}"
    );
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, "10 6 0 0\n0 0 1 2 3\n").unwrap();
    let (ok, out) = sfgslam(&["vocab", "info", bad.to_str().unwrap()]);
    assert!(!ok && out.contains("bad.txt:2:"), "{out}");
    let (ok, out) = sfgslam(&["vocab", "train", "--out", "x.bin", "/nonexistent.png"]);
    assert!(!ok && out.contains("/nonexistent.png"), "{out}");
}

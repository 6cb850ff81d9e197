//! `sfgslam features` end to end on a real photo from `opencv-doc`: the JSON holds the
//! core's keypoints in full-resolution pixels with `cv::KeyPoint`'s angle convention, so
//! `cv::ORB::compute` on the written keypoints reproduces the written descriptors.

#[path = "support/cli.rs"]
mod cli;

use std::process::Command;

use cli::outcome;
use sfgslam::bridge::features::ffi::{opencv_orb_compute, FrontKeyPoint};
use sfgslam::settings::{CameraSettings, Settings};

const PHOTO: &str = "/usr/share/doc/opencv-doc/examples/data/graf1.png";

fn sfgslam(args: &[&str]) -> (bool, String) {
    outcome(Command::new(env!("CARGO_BIN_EXE_sfgslam")).args(args))
}

fn parse_hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn keypoints(json: &std::path::Path) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["keypoints"].as_array().unwrap().clone()
}

#[test]
fn written_keypoints_reproduce_their_descriptors_under_cv_orb_compute() {
    let dir = tempfile::tempdir().unwrap();
    let (json, overlay) = (dir.path().join("k.json"), dir.path().join("k.png"));
    let (ok, out) = sfgslam(&[
        "features",
        PHOTO,
        "--out",
        json.to_str().unwrap(),
        "--overlay",
        overlay.to_str().unwrap(),
    ]);
    assert!(ok, "{out}");
    let kps = keypoints(&json);
    assert!(
        kps.len() > 900 && kps.len() <= 1000,
        "{} keypoints",
        kps.len()
    );
    let img = image::open(PHOTO).unwrap().into_luma8();
    let (w, h) = img.dimensions();
    let mut front = Vec::new();
    let mut written = Vec::new();
    let mut octaves = std::collections::BTreeSet::new();
    for k in &kps {
        let (x, y) = (
            k["x"].as_f64().unwrap() as f32,
            k["y"].as_f64().unwrap() as f32,
        );
        assert!(x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32, "{k}");
        let octave = k["octave"].as_i64().unwrap() as i32;
        octaves.insert(octave);
        let angle = k["angle"].as_f64().unwrap() as f32;
        assert!((0.0..360.0).contains(&angle), "{k}");
        let d = k["descriptor"].as_str().unwrap();
        assert_eq!(d.len(), 64, "{k}");
        written.push(parse_hex(d));
        front.push(FrontKeyPoint {
            x,
            y,
            x_un: x,
            y_un: y,
            octave,
            angle,
            response: k["response"].as_f64().unwrap() as f32,
            depth: -1.0,
            u_right: -1.0,
            masked: false,
        });
    }
    assert_eq!(
        octaves.len(),
        8,
        "every pyramid level has keypoints: {octaves:?}"
    );
    let cv = opencv_orb_compute(img.as_raw(), w, h, &front, 1.2, 8).unwrap();
    let equal = cv
        .indices
        .iter()
        .enumerate()
        .filter(|&(i, &k)| written[k as usize] == cv.descriptors[32 * i..32 * i + 32])
        .count();
    assert!(
        equal as f64 >= 0.95 * kps.len() as f64,
        "{equal} of {} written descriptors equal cv::ORB::compute's",
        kps.len()
    );
    let pic = image::open(&overlay).unwrap().into_rgb8();
    assert_eq!(pic.dimensions(), (w, h));
    let coloured = pic
        .pixels()
        .filter(|p| p.0[0] != p.0[1] || p.0[1] != p.0[2])
        .count();
    assert!(
        coloured > kps.len(),
        "overlay has {coloured} coloured pixels"
    );
}

#[test]
fn the_settings_budget_is_used_and_a_missing_image_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let mut settings = Settings::new(CameraSettings::pinhole(
        500.0, 500.0, 400.0, 320.0, 800, 640, 30.0,
    ));
    settings.orb.n_features = 300;
    settings.orb.ini_th_fast = 12;
    let yaml = dir.path().join("s.yaml");
    std::fs::write(&yaml, settings.to_yaml_string()).unwrap();
    let json = dir.path().join("k.json");
    let (ok, out) = sfgslam(&[
        "features",
        PHOTO,
        "--settings",
        yaml.to_str().unwrap(),
        "--out",
        json.to_str().unwrap(),
    ]);
    assert!(ok, "{out}");
    let n = keypoints(&json).len();
    assert!(n > 250 && n <= 300, "{n} keypoints for a budget of 300");

    let missing = dir.path().join("nope.png");
    let (ok, out) = sfgslam(&[
        "features",
        missing.to_str().unwrap(),
        "--out",
        json.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        out.contains("nope.png") && !out.contains("panicked"),
        "{out}"
    );
}

//! Faults a user meets, through `sfgslam run` (the reliability issue's list): each gives
//! a clear error naming the file and the problem, never a panic or a crash, and a run
//! that has started keeps the trajectory it has. Missing and corrupt images, black and
//! saturated frames, non-finite depth and cut vocabularies are tested beside their
//! readers (`slam_rgbd`, `motion_synth`, `vocab_roundtrip`); time stamps in `dropin_cli`.

#[path = "support/cli.rs"]
mod cli;

use std::path::Path;
use std::process::Command;

use cli::outcome;

use sfgslam::synth::{render_tum, TumPreset};

const FRAMES: usize = 12;

fn sfgslam(args: &[&str]) -> (bool, String) {
    outcome(Command::new(env!("CARGO_BIN_EXE_sfgslam")).args(args))
}

fn rgbd(settings: &Path, seq: &Path, out: &Path, extra: &[&str]) -> (bool, String) {
    let mut args = vec![
        "run".to_string(),
        "rgbd".into(),
        "--settings".into(),
        settings.display().to_string(),
        "--sequence".into(),
        seq.display().to_string(),
        "--associations".into(),
        seq.join("associations.txt").display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    sfgslam(&refs)
}

fn no_panic(text: &str) {
    assert!(
        !text.contains("panicked") && !text.contains("RUST_BACKTRACE"),
        "{text}"
    );
}

/// `yaml` with the line of `key` replaced by `key: value`.
fn with_setting(yaml: &str, key: &str, value: &str) -> String {
    yaml.lines()
        .map(|l| {
            if l.starts_with(key) {
                format!("{key}: {value}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect()
}

fn poses(path: &Path) -> usize {
    sfgslam::trajectory::Trajectory::read_tum(path)
        .unwrap()
        .len()
}

#[test]
fn bad_settings_values_name_the_key_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 2, &seq).unwrap();
    let yaml = std::fs::read_to_string(&s.settings).unwrap();
    for (key, value, expect) in [
        ("Camera.fx", "0.0", "must be > 0"),
        ("Camera.fx", "-525.0", "must be > 0"),
        ("ORBextractor.nFeatures", "0", ">= 1"),
    ] {
        let line = yaml.lines().position(|l| l.starts_with(key)).unwrap() + 1;
        let path = dir.path().join("bad.yaml");
        std::fs::write(&path, with_setting(&yaml, key, value)).unwrap();
        let (ok, text) = rgbd(
            &path,
            &seq,
            &dir.path().join("out"),
            &["--motion-removal", "off"],
        );
        assert!(!ok, "{key} = {value} was accepted: {text}");
        assert!(
            text.contains(&format!("bad.yaml:{line}"))
                && text.contains(key)
                && text.contains(expect),
            "{key} = {value}: {text}"
        );
        no_panic(&text);
    }
}

/// An absurd feature budget is not an error (ORB-SLAM2 takes it too): the extractor
/// finds what FAST finds, and the run ends normally.
#[test]
fn an_absurd_feature_budget_runs() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 5, &seq).unwrap();
    let yaml = std::fs::read_to_string(&s.settings).unwrap();
    let path = dir.path().join("huge.yaml");
    let huge = with_setting(&yaml, "ORBextractor.nFeatures", "100000000");
    std::fs::write(&path, huge).unwrap();
    let out = dir.path().join("out");
    let (ok, text) = rgbd(&path, &seq, &out, &["--motion-removal", "off"]);
    assert!(ok, "{text}");
    assert_eq!(poses(&out.join("CameraTrajectory.txt")), FRAMES, "{text}");
}

/// A depth image of another size than the settings' camera stops the run with an error
/// naming the file and both sizes; the frames before it keep their poses.
#[test]
fn a_depth_image_of_the_wrong_size_is_named_and_the_trajectory_kept() {
    const BAD: usize = 8;
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 6, &seq).unwrap();
    let depth = seq.join("depth").join(format!("{}.png", s.stems[BAD]));
    image::ImageBuffer::<image::Luma<u16>, _>::from_pixel(320, 240, image::Luma([5000]))
        .save(&depth)
        .unwrap();
    let out = dir.path().join("out");
    let (ok, text) = rgbd(&s.settings, &seq, &out, &["--motion-removal", "off"]);
    assert!(!ok, "{text}");
    assert!(
        text.contains(&depth.display().to_string()) && text.contains("320x240"),
        "{text}"
    );
    assert!(text.contains("640x480"), "{text}");
    no_panic(&text);
    assert_eq!(poses(&out.join("CameraTrajectory.txt")), BAD);
}

#[test]
fn an_output_folder_that_cannot_be_made_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 3, &seq).unwrap();
    // A folder under a plain file cannot be created (permissions do not stop root).
    let file = dir.path().join("plain");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("run");
    let (ok, text) = rgbd(&s.settings, &seq, &out, &["--motion-removal", "off"]);
    assert!(!ok, "{text}");
    assert!(text.contains(&out.display().to_string()), "{text}");
    assert!(text.contains("Not a directory"), "{text}");
    // Each cause once: the message does not repeat itself.
    assert_eq!(text.matches("Not a directory").count(), 1, "{text}");
    no_panic(&text);
}

#[test]
fn a_file_that_is_not_an_onnx_model_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 4, &seq).unwrap();
    let fake = dir.path().join("depth.onnx");
    std::fs::write(&fake, "this is not a protobuf").unwrap();
    let out = dir.path().join("out");
    let (ok, text) = sfgslam(&[
        "run",
        "mono",
        "--settings",
        &s.settings.to_string_lossy(),
        "--sequence",
        &seq.to_string_lossy(),
        "--depth-model",
        &fake.to_string_lossy(),
        "--out",
        &out.to_string_lossy(),
    ]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("depth.onnx") && text.contains("failed"),
        "{text}"
    );
    no_panic(&text);
}

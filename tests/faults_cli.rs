//! Faults a user meets, through `sfgslam run` (the reliability issue's list): each gives
//! a clear error naming the file and the problem, never a panic or a crash, and a run
//! that has started keeps the trajectory it has. Missing and corrupt images, a depth
//! image of the wrong size, a blackout and cut vocabularies are tested beside their
//! readers (`slam_rgbd`, `vocab_roundtrip`); time stamps in `dropin_cli`.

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
        let bad: String = yaml
            .lines()
            .map(|l| {
                if l.starts_with(key) {
                    format!("{key}: {value}\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        let path = dir.path().join("bad.yaml");
        std::fs::write(&path, bad).unwrap();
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

//! `mono_tum` and `mono_kitti` as ORB-SLAM2 users call them: `VOCABULARY SETTINGS
//! SEQUENCE`, `KeyFrameTrajectory.txt` in the current directory, and clear failures
//! (exit status non-zero, the file named) for bad inputs. `sfgslam run mono` takes the
//! same inputs as named options.

#[path = "support/cli.rs"]
mod cli;

use std::path::Path;
use std::process::Command;

use cli::outcome;

use sfgslam::synth::{render_kitti, render_tum, KittiPreset, TumPreset};

const FRAMES: usize = 30;

fn call(bin: &str, cwd: &Path, args: &[&str]) -> (bool, String) {
    outcome(
        Command::new(bin)
            .args(args)
            .args(["--motion-removal", "off", "--deterministic"])
            .current_dir(cwd),
    )
}

#[test]
fn mono_tum_command_line_and_its_failures() {
    let bin = env!("CARGO_BIN_EXE_mono_tum");
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 5, &seq).unwrap();
    let settings = s.settings.to_string_lossy().to_string();
    let seq_s = seq.to_string_lossy().to_string();

    // Exactly Examples/Monocular/mono_tum's arguments; outputs in the current directory.
    let cwd = dir.path().join("run");
    std::fs::create_dir_all(&cwd).unwrap();
    let (ok, text) = call(bin, &cwd, &["-", &settings, &seq_s]);
    assert!(ok, "{text}");
    assert!(text.contains("median tracking time"), "{text}");
    let kf = std::fs::read_to_string(cwd.join("KeyFrameTrajectory.txt")).unwrap();
    assert!(kf.lines().count() >= 2, "{kf}");
    assert!(cwd.join("CameraTrajectory.txt").is_file());
    assert!(cwd.join("stats.json").is_file());

    // Too few arguments: usage, non-zero exit.
    let (ok, text) = call(bin, &cwd, &["-", &settings]);
    assert!(!ok && text.contains("SEQUENCE"), "{text}");

    // Missing vocabulary.
    let (ok, text) = call(bin, &cwd, &["/nope/ORBvoc.txt", &settings, &seq_s]);
    assert!(!ok && text.contains("/nope/ORBvoc.txt"), "{text}");

    // A settings file without Camera.fx: the error names the key.
    let bad = dir.path().join("bad.yaml");
    let yaml: String = std::fs::read_to_string(&s.settings)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("Camera.fx"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&bad, yaml).unwrap();
    let (ok, text) = call(bin, &cwd, &["-", &bad.to_string_lossy(), &seq_s]);
    assert!(!ok && text.contains("Camera.fx"), "{text}");

    // Monocular settings need no baseline: Camera.bf and ThDepth may be absent.
    let no_bf = dir.path().join("no_bf.yaml");
    let yaml: String = std::fs::read_to_string(&s.settings)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("Camera.bf") && !l.starts_with("ThDepth"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&no_bf, yaml).unwrap();
    let (ok, text) = call(bin, &cwd, &["-", &no_bf.to_string_lossy(), &seq_s]);
    assert!(ok, "{text}");

    // A folder without rgb.txt.
    let (ok, text) = call(bin, &cwd, &["-", &settings, &cwd.to_string_lossy()]);
    assert!(!ok && text.contains("rgb.txt"), "{text}");

    // An unreadable image in the middle: the error names it, the trajectory so far kept.
    let png = seq.join("rgb").join(format!("{}.png", s.stems[FRAMES / 2]));
    std::fs::write(&png, b"not a png").unwrap();
    let broken = dir.path().join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    let (ok, text) = call(bin, &broken, &["-", &settings, &seq_s]);
    assert!(!ok && text.contains(s.stems[FRAMES / 2].as_str()), "{text}");
    assert!(broken.join("KeyFrameTrajectory.txt").is_file());
    let stats = std::fs::read_to_string(broken.join("stats.json")).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&stats).unwrap();
    assert_eq!(stats["frames"].as_array().unwrap().len(), FRAMES / 2);
}

#[test]
fn mono_kitti_and_sfgslam_run_mono_read_the_left_images() {
    let dir = tempfile::tempdir().unwrap();
    let s = render_kitti(KittiPreset::Static, 8, 6, &dir.path().join("kitti")).unwrap();
    let seq = s.sequence_dir.to_string_lossy().to_string();
    let settings = s.settings.to_string_lossy().to_string();
    let cwd = dir.path().join("run");
    std::fs::create_dir_all(&cwd).unwrap();
    let (ok, text) = call(
        env!("CARGO_BIN_EXE_mono_kitti"),
        &cwd,
        &["-", &settings, &seq],
    );
    assert!(ok, "{text}");
    assert!(text.contains("frames: 8"), "{text}");
    assert!(cwd.join("KeyFrameTrajectory.txt").is_file());
    // Without image_0 the error names the folder.
    let (ok, text) = call(
        env!("CARGO_BIN_EXE_mono_kitti"),
        &cwd,
        &["-", &settings, &cwd.to_string_lossy()],
    );
    assert!(!ok && text.contains(&*cwd.to_string_lossy()), "{text}");

    // The same run through `sfgslam run mono --format kitti`.
    let out = dir.path().join("named");
    let (ok, text) = call(
        env!("CARGO_BIN_EXE_sfgslam"),
        dir.path(),
        &[
            "run",
            "mono",
            "--format",
            "kitti",
            "--settings",
            &settings,
            "--sequence",
            &seq,
            "--out",
            &out.to_string_lossy(),
        ],
    );
    assert!(ok, "{text}");
    assert_eq!(
        std::fs::read_to_string(out.join("KeyFrameTrajectory.txt")).unwrap(),
        std::fs::read_to_string(cwd.join("KeyFrameTrajectory.txt")).unwrap()
    );
}

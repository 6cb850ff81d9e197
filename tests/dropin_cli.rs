//! The drop-in binaries as ORB-SLAM2 users call them: positional arguments, files in the
//! current directory, and clear failures (exit status non-zero) for bad inputs, with the
//! trajectory so far saved.

#[path = "support/cli.rs"]
mod cli;

use std::path::Path;
use std::process::Command;

use cli::outcome;

use sfgslam::synth::{render_tum, TumPreset};

const FRAMES: usize = 24;

fn rgbd_tum(cwd: &Path, args: &[&str]) -> (bool, String) {
    outcome(
        Command::new(env!("CARGO_BIN_EXE_rgbd_tum"))
            .args(args)
            .arg("--motion-removal")
            .arg("off")
            .current_dir(cwd),
    )
}

#[test]
fn orbslam2_command_line_and_its_failures() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 4, &seq).unwrap();
    let settings = s.settings.to_string_lossy().to_string();
    let seq_s = seq.to_string_lossy().to_string();
    let assoc = seq.join("associations.txt").to_string_lossy().to_string();

    // Exactly Examples/RGB-D/rgbd_tum's arguments; outputs land in the current directory.
    let cwd = dir.path().join("run");
    std::fs::create_dir_all(&cwd).unwrap();
    let (ok, text) = rgbd_tum(&cwd, &["-", &settings, &seq_s, &assoc]);
    assert!(ok, "{text}");
    assert!(text.contains("median tracking time"), "{text}");
    let lines = std::fs::read_to_string(cwd.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(lines.lines().count(), FRAMES);
    assert!(cwd.join("KeyFrameTrajectory.txt").is_file());

    // Missing vocabulary.
    let (ok, text) = rgbd_tum(&cwd, &["/nope/ORBvoc.txt", &settings, &seq_s, &assoc]);
    assert!(!ok && text.contains("/nope/ORBvoc.txt"), "{text}");

    // A settings file without Camera.fx: the error names the key.
    let bad = dir.path().join("bad.yaml");
    let yaml = std::fs::read_to_string(&s.settings).unwrap();
    let yaml: String = yaml
        .lines()
        .filter(|l| !l.starts_with("Camera.fx"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&bad, yaml).unwrap();
    let (ok, text) = rgbd_tum(&cwd, &["-", &bad.to_string_lossy(), &seq_s, &assoc]);
    assert!(!ok && text.contains("Camera.fx"), "{text}");

    // An empty sequence.
    let empty = dir.path().join("empty.txt");
    std::fs::write(&empty, "").unwrap();
    let (ok, text) = rgbd_tum(&cwd, &["-", &settings, &seq_s, &empty.to_string_lossy()]);
    assert!(!ok && text.contains("empty.txt"), "{text}");

    // An image missing in the middle is found when the sequence is opened, before any
    // work: the message names it and the associations line.
    let missing = &s.stems[FRAMES / 2];
    let png = seq.join("rgb").join(format!("{missing}.png"));
    let bytes = std::fs::read(&png).unwrap();
    std::fs::remove_file(&png).unwrap();
    let (ok, text) = rgbd_tum(&cwd, &["-", &settings, &seq_s, &assoc]);
    assert!(
        !ok && text.contains(missing.as_str()) && text.contains("associations.txt:"),
        "{text}"
    );

    // An unreadable image in the middle: clear error naming it, the trajectory so far kept.
    std::fs::write(&png, &bytes[..bytes.len() / 3]).unwrap();
    let broken = dir.path().join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    let (ok, text) = rgbd_tum(&broken, &["-", &settings, &seq_s, &assoc]);
    assert!(!ok && text.contains(missing.as_str()), "{text}");
    let saved = std::fs::read_to_string(broken.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(saved.lines().count(), FRAMES / 2);
}

#[test]
fn repeated_and_decreasing_time_stamps_warn_and_keep_every_pose() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let s = render_tum(TumPreset::Static, FRAMES, 6, &seq).unwrap();
    let assoc_path = seq.join("associations.txt");
    let mut lines: Vec<String> = std::fs::read_to_string(&assoc_path)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    // Line 9 takes line 8's stamps (a repeat); lines 15 and 16 trade places (a step back).
    let stamps_of = |l: &str| -> (String, String) {
        let f: Vec<&str> = l.split_whitespace().collect();
        (f[0].to_string(), f[2].to_string())
    };
    let (rgb_t, depth_t) = stamps_of(&lines[8]);
    let f: Vec<String> = lines[9].split_whitespace().map(str::to_string).collect();
    lines[9] = format!("{rgb_t} {} {depth_t} {}", f[1], f[3]);
    lines.swap(15, 16);
    std::fs::write(&assoc_path, lines.join("\n") + "\n").unwrap();
    let cwd = dir.path().join("run");
    std::fs::create_dir_all(&cwd).unwrap();
    let (ok, text) = rgbd_tum(
        &cwd,
        &[
            "-",
            &s.settings.to_string_lossy(),
            &seq.to_string_lossy(),
            &assoc_path.to_string_lossy(),
        ],
    );
    assert!(ok, "{text}");
    assert!(
        text.contains("warning: the previous frame's time stamp repeated in 1 frame")
            && text.contains(&format!("at {rgb_t}")),
        "{text}"
    );
    assert!(
        text.contains("warning: a time stamp earlier than the frame before in 1 frame"),
        "{text}"
    );
    let traj = std::fs::read_to_string(cwd.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(traj.lines().count(), FRAMES, "every frame keeps its pose");
}

//! End-to-end monocular tracking on `sfgslam synth tum` sequences (the colour images of
//! `rgb.txt` only): initialisation time, the Sim(3)-aligned keyframe ATE (monocular scale
//! is arbitrary), masks from the epipolar residual on walking people, determinism, a
//! loop closed round the `wide_loop` preset, and the errors of a system used with the
//! wrong input.

#[path = "support/ate.rs"]
mod ate;

use std::path::{Path, PathBuf};

use sfgslam::cli::motion_args::MotionArgs;
use sfgslam::eval::align::Alignment;
use sfgslam::motion::Variant;
use sfgslam::settings::Settings;
use sfgslam::slam::run::{run_mono_tum, RunOptions, RunSummary};
use sfgslam::slam::{Sensor, SlamConfig, SlamError, System, TrackingState, Vocabulary};
use sfgslam::synth::{render_tum, TumPreset, TUM_FPS, WIDE_LOOP_OVERRUN};
use sfgslam::trajectory::Trajectory;

/// The acceptance's bounds: initialised within the first 30 frames, Sim(3)-aligned
/// keyframe ATE at most 2 cm on the static room.
const MAX_INIT_FRAMES: usize = 30;
const MAX_STATIC_ATE_M: f64 = 0.02;

/// Sim(3)-aligned ATE RMSE (metres) of a TUM trajectory file against the ground truth.
fn ate_sim3(gt: &Path, est: &Path) -> f64 {
    ate::ate_rmse(gt, est, Alignment::Sim3)
}

struct Run {
    summary: RunSummary,
    /// Keyframe trajectory ATE after Sim(3) alignment (m).
    ate: f64,
    /// Index of the first tracked frame (the one that built the initial map).
    first_ok: Option<usize>,
    keyframes: String,
}

fn sequence(dir: &Path, preset: TumPreset, frames: usize, seed: u64) -> PathBuf {
    let seq = dir.join(format!("{}-{frames}-{seed}", preset.name()));
    if !seq.join("rgb.txt").exists() {
        render_tum(preset, frames, seed, &seq).unwrap();
    }
    seq
}

fn run(seq: &Path, variant: Variant, deterministic: bool, out: &Path) -> Run {
    let motion = MotionArgs {
        variant,
        instances: Some(seq.join("gt/instances")),
        ..MotionArgs::default()
    };
    let summary = run_mono_tum(
        &seq.join("settings.yaml"),
        seq,
        &RunOptions {
            deterministic,
            motion,
            ..RunOptions::new(out.to_path_buf())
        },
    )
    .unwrap();
    let kf = out.join("KeyFrameTrajectory.txt");
    let ate = ate_sim3(&seq.join("groundtruth.txt"), &kf);
    let stats = std::fs::read_to_string(out.join("stats.json")).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&stats).unwrap();
    let first_ok = stats["frames"]
        .as_array()
        .unwrap()
        .iter()
        .position(|s| s["state"] == "ok");
    eprintln!(
        "{}: keyframe ATE (Sim3) {:.2} cm, initialised at frame {first_ok:?}, {} of {} \
         frames tracked, median {:.1} ms, masked {:.1}%",
        out.display(),
        ate * 100.0,
        summary.tracked,
        summary.frames,
        summary.median_ms,
        summary.masked_share * 100.0
    );
    Run {
        summary,
        ate,
        first_ok,
        keyframes: std::fs::read_to_string(kf).unwrap(),
    }
}

#[test]
fn static_room_initialises_early_and_keyframes_align_within_two_centimetres() {
    let dir = tempfile::tempdir().unwrap();
    let seq = sequence(dir.path(), TumPreset::Static, 120, 1);
    let r = run(&seq, Variant::Off, true, &dir.path().join("out"));
    assert_eq!(r.summary.frames, 120);
    let first = r.first_ok.expect("never initialised");
    assert!(first < MAX_INIT_FRAMES, "initialised at frame {first}");
    // Once initialised, the static room is never lost.
    assert_eq!(r.summary.tracked, 120 - first, "{:?}", r.summary);
    let kf = Trajectory::read_tum(&dir.path().join("out/KeyFrameTrajectory.txt")).unwrap();
    assert!(kf.len() >= 5, "{} keyframes", kf.len());
    assert!(r.ate <= MAX_STATIC_ATE_M, "keyframe ATE {} m", r.ate);
    // The camera trajectory (TUM, tracked frames only) is written too.
    let cam = Trajectory::read_tum(&dir.path().join("out/CameraTrajectory.txt")).unwrap();
    assert_eq!(cam.len(), r.summary.tracked);
}

#[test]
fn deterministic_monocular_runs_are_identical() {
    let dir = tempfile::tempdir().unwrap();
    let seq = sequence(dir.path(), TumPreset::Static, 45, 2);
    let a = run(&seq, Variant::Off, true, &dir.path().join("a"));
    let b = run(&seq, Variant::Off, true, &dir.path().join("b"));
    assert!(a.first_ok.is_some());
    assert_eq!(a.keyframes, b.keyframes);
    assert_eq!(a.summary.tracked, b.summary.tracked);
}

#[test]
fn epipolar_masks_on_walking_people_lower_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let seq = sequence(dir.path(), TumPreset::WalkingXyz, 90, 1);
    let off = run(&seq, Variant::Off, true, &dir.path().join("off"));
    let sf = run(&seq, Variant::SemanticFlow, true, &dir.path().join("sf"));
    assert_eq!(off.summary.masked_share, 0.0);
    assert!(sf.summary.masked_share > 0.02, "{:?}", sf.summary);
    assert!(
        sf.ate < off.ate,
        "semantic-flow {} m vs off {} m",
        sf.ate,
        off.ate
    );
}

/// The wide loop: one lap (12 s at 0.57 m radius) and a quarter lap on, so the camera sees
/// the views the map began with again.
const WIDE_LOOP_FRAMES: usize = 450;
const WIDE_LOOP_LAP_S: f64 = WIDE_LOOP_FRAMES as f64 / TUM_FPS / (1.0 + WIDE_LOOP_OVERRUN);
const MAX_WIDE_LOOP_ATE_M: f64 = 0.01;

#[test]
fn a_monocular_loop_closes_round_the_wide_loop() {
    let dir = tempfile::tempdir().unwrap();
    let seq = sequence(dir.path(), TumPreset::WideLoop, WIDE_LOOP_FRAMES, 3);
    let out = dir.path().join("out");
    let r = run(&seq, Variant::Off, true, &out);
    let first = r.first_ok.expect("never initialised");
    // Monocular tracking holds all the way round (the map keeps growing while it turns).
    assert_eq!(
        r.summary.tracked,
        WIDE_LOOP_FRAMES - first,
        "{:?}",
        r.summary
    );
    let stats = std::fs::read_to_string(out.join("stats.json")).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&stats).unwrap();
    let start = stats["frames"][0]["stamp"].as_f64().unwrap();
    let loops = stats["loops"].as_array().unwrap();
    assert!(!loops.is_empty(), "no loop closed");
    // It closes back on the lap's first keyframes, once the camera has come round.
    let l = &loops[0];
    let (at, to) = (
        l["stamp"].as_f64().unwrap(),
        l["loop_stamp"].as_f64().unwrap(),
    );
    assert!(
        at - start > WIDE_LOOP_LAP_S,
        "closed at {:.1} s",
        at - start
    );
    assert!(
        to - start < 0.25 * WIDE_LOOP_LAP_S,
        "closed on {:.1} s",
        to - start
    );
    assert!(r.ate <= MAX_WIDE_LOOP_ATE_M, "keyframe ATE {} m", r.ate);
}

#[test]
fn a_monocular_system_rejects_other_input_and_wrong_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let seq = sequence(dir.path(), TumPreset::Static, 2, 3);
    let settings = Settings::load(&seq.join("settings.yaml")).unwrap();
    let mut config = SlamConfig::from_settings(&settings, Sensor::Monocular, true);
    // Monocular needs no stereo baseline.
    config.camera.bf = 0.0;
    let mut system = System::new(config, Vocabulary::embedded().unwrap()).unwrap();
    let n = (config.camera.width * config.camera.height) as usize;
    let gray = vec![128u8; n];
    let err = system.track_mono(&gray[1..], &[], 0.0).unwrap_err();
    assert!(
        matches!(err, SlamError::Size { what: "image", .. }),
        "{err}"
    );
    let err = system.track_mono(&gray, &gray[..10], 0.0).unwrap_err();
    assert!(matches!(err, SlamError::Size { what: "mask", .. }), "{err}");
    let err = system
        .track_rgbd(&gray, &vec![1.0f32; n], &[], 0.0)
        .unwrap_err();
    assert!(err.to_string().contains("TrackRGBD"), "{err}");
    // A blank image has no keypoints: not initialised, no error.
    let r = system.track_mono(&gray, &[], 0.0).unwrap();
    assert_eq!(r.state, TrackingState::NotInitialized);
    system.shutdown().unwrap();
    assert!(system.keyframe_trajectory().is_empty());
    // Stereo and RGB-D still need the baseline.
    let err = System::new(
        SlamConfig {
            sensor: Sensor::Rgbd,
            ..config
        },
        Vocabulary::embedded().unwrap(),
    )
    .err()
    .expect("RGB-D without bf");
    assert!(err.to_string().contains("bf"), "{err}");
}

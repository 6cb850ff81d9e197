//! End-to-end RGB-D tracking on `sfgslam synth tum` sequences: accuracy against the
//! ground truth (SE(3)-aligned ATE), the mask hook on walking people, determinism.

#[path = "support/ate.rs"]
mod ate;
#[path = "support/blackout.rs"]
mod blackout;

use std::path::Path;

use blackout::{black_out, fill};

use sfgslam::cli::motion_args::MotionArgs;
use sfgslam::dataset::{tum, Sequence};
use sfgslam::eval::align::Alignment;
use sfgslam::motion::Variant;
use sfgslam::settings::Settings;
use sfgslam::slam::run::{run_rgbd_tum, RunOptions, RunSummary};
use sfgslam::slam::{Sensor, SlamConfig, System, TrackingState, Vocabulary};
use sfgslam::synth::{render_tum, render_tum_scene, TumPreset, TumScene};
use sfgslam::trajectory::Trajectory;

/// SE(3)-aligned ATE RMSE (metres) of a TUM trajectory file against the ground truth.
fn ate_rmse(gt: &Path, est: &Path) -> f64 {
    ate::ate_rmse(gt, est, Alignment::Se3)
}

struct Run {
    summary: RunSummary,
    ate: f64,
    camera: String,
}

fn run(
    dir: &Path,
    preset: TumPreset,
    frames: usize,
    seed: u64,
    variant: Variant,
    deterministic: bool,
    tag: &str,
) -> Run {
    let seq = dir.join(format!("{}-{seed}", preset.name()));
    if !seq.join("associations.txt").exists() {
        render_tum(preset, frames, seed, &seq).unwrap();
    }
    let out = dir.join(format!("out-{tag}"));
    let motion = MotionArgs {
        variant,
        instances: Some(seq.join("gt/instances")),
        ..MotionArgs::default()
    };
    let summary = run_rgbd_tum(
        &seq.join("settings.yaml"),
        &seq,
        &seq.join("associations.txt"),
        &RunOptions {
            deterministic,
            motion,
            ..RunOptions::new(out.clone())
        },
    )
    .unwrap();
    let cam = out.join("CameraTrajectory.txt");
    let ate = ate_rmse(&seq.join("groundtruth.txt"), &cam);
    eprintln!(
        "{tag}: ATE {:.2} cm over {} frames ({} tracked), median {:.1} ms",
        ate * 100.0,
        summary.frames,
        summary.tracked,
        summary.median_ms
    );
    Run {
        summary,
        ate,
        camera: std::fs::read_to_string(cam).unwrap(),
    }
}

#[test]
fn static_room_is_tracked_to_the_centimetre() {
    let dir = tempfile::tempdir().unwrap();
    // Threaded local mapping, as ORB-SLAM2 runs (the other default tests use lockstep).
    let r = run(
        dir.path(),
        TumPreset::Static,
        90,
        1,
        Variant::Off,
        false,
        "static",
    );
    assert_eq!(r.summary.frames, 90);
    assert!(r.summary.tracked >= 88, "{:?}", r.summary);
    assert!(r.ate < 0.01, "ATE {} m", r.ate);
    let stats = std::fs::read_to_string(dir.path().join("out-static/stats.json")).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&stats).unwrap();
    let frames = stats["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 90);
    // Local mapping's time per keyframe: one entry for each keyframe it processed (the
    // initial one included), each a real duration.
    let lm = stats["local_mapping_ms"].as_array().unwrap();
    let made = frames.iter().filter(|f| f["keyframe"] == true).count();
    assert!(
        !lm.is_empty() && lm.len() <= made + 1,
        "{} of {made}",
        lm.len()
    );
    assert_eq!(lm.len(), r.summary.local_mapping_keyframes);
    assert!(lm.iter().all(|v| v.as_f64().is_some_and(|ms| ms > 0.0)));
    // And the map points each of them triangulated: the moving camera keeps adding some.
    let created = stats["local_mapping_new_points"].as_array().unwrap();
    assert_eq!(created.len(), lm.len());
    let total: u64 = created.iter().filter_map(|v| v.as_u64()).sum();
    assert!(
        total > 0,
        "no map point triangulated in {} keyframes",
        created.len()
    );
    assert!(dir
        .path()
        .join("out-static/KeyFrameTrajectory.txt")
        .exists());
}

#[test]
fn deterministic_runs_are_identical() {
    let dir = tempfile::tempdir().unwrap();
    let a = run(
        dir.path(),
        TumPreset::Static,
        40,
        2,
        Variant::Off,
        true,
        "det-a",
    );
    let b = run(
        dir.path(),
        TumPreset::Static,
        40,
        2,
        Variant::Off,
        true,
        "det-b",
    );
    assert_eq!(a.summary.tracked, 40);
    assert_eq!(a.camera, b.camera);
    let kf = |t: &str| {
        std::fs::read_to_string(dir.path().join(format!("out-{t}/KeyFrameTrajectory.txt"))).unwrap()
    };
    assert_eq!(kf("det-a"), kf("det-b"));
    assert!(a.ate < 0.01);
}

#[test]
fn a_broken_frame_is_an_error_and_the_trajectory_so_far_is_saved() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let synth = render_tum(TumPreset::Static, 30, 4, &seq).unwrap();
    // Frame 20's image becomes garbage.
    let broken = seq.join("rgb").join(format!("{}.png", synth.stems[20]));
    std::fs::write(&broken, b"not a png").unwrap();
    let out = dir.path().join("out");
    let err = run_rgbd_tum(
        &synth.settings,
        &seq,
        &seq.join("associations.txt"),
        &RunOptions {
            deterministic: true,
            motion: MotionArgs {
                variant: Variant::Off,
                ..MotionArgs::default()
            },
            ..RunOptions::new(out.clone())
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains(&synth.stems[20]), "{err}");
    let saved = Trajectory::read_tum(&out.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(saved.len(), 20);
    // A settings file that does not exist is named in the error.
    let err = run_rgbd_tum(
        &dir.path().join("missing.yaml"),
        &seq,
        &seq.join("associations.txt"),
        &RunOptions {
            deterministic: true,
            ..RunOptions::new(out)
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("missing.yaml"), "{err}");
}

#[test]
fn masking_walking_people_cuts_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 60;
    // Threaded: unmasked, people make a keyframe of nearly every frame, and lockstep
    // local mapping would make the baseline slow.
    let off = run(
        dir.path(),
        TumPreset::WalkingXyz,
        frames,
        1,
        Variant::Off,
        false,
        "walk-off",
    );
    let sem = run(
        dir.path(),
        TumPreset::WalkingXyz,
        frames,
        1,
        Variant::Semantic,
        true,
        "walk-semantic",
    );
    assert!(sem.summary.masked_share > 0.05, "{:?}", sem.summary);
    assert_eq!(off.summary.masked_share, 0.0);
    // Neither waits for flow: `semantic` needs none, `off` no mask.
    assert_eq!((sem.summary.unsettled, off.summary.unsettled), (0, 0));
    assert!(
        2.0 * sem.ate <= off.ate,
        "semantic {} m vs off {} m",
        sem.ate,
        off.ate
    );
    assert!(sem.ate < 0.02, "semantic ATE {} m", sem.ate);
}

/// Acceptance: 300 frames of the static room, ATE <= 1 cm.
#[test]
#[ignore]
fn static_room_300_frames_ate_under_one_centimetre() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(
        dir.path(),
        TumPreset::Static,
        300,
        1,
        Variant::Off,
        false,
        "static-300",
    );
    assert!(r.ate <= 0.01, "ATE {} m", r.ate);
}

/// Acceptance: 300 frames of walking_xyz, semantic masks from the ground-truth
/// instances at least halve the error of the unmasked baseline.
#[test]
#[ignore]
fn walking_xyz_300_frames_semantic_halves_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let off = run(
        dir.path(),
        TumPreset::WalkingXyz,
        300,
        1,
        Variant::Off,
        false,
        "w-off",
    );
    let sem = run(
        dir.path(),
        TumPreset::WalkingXyz,
        300,
        1,
        Variant::Semantic,
        false,
        "w-sem",
    );
    assert!(
        2.0 * sem.ate <= off.ate,
        "semantic {} vs off {}",
        sem.ate,
        off.ate
    );
}

#[test]
fn lost_frames_are_reported_and_tracking_recovers() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let synth = render_tum(TumPreset::Static, 50, 5, &seq).unwrap();
    // Black frames 3-4 (a young map: reset and re-initialise), black frames 30-32 and
    // saturated frames 40-42 (lost, then found again from the last pose).
    const BLACK: [usize; 5] = [3, 4, 30, 31, 32];
    const WHITE: [usize; 3] = [40, 41, 42];
    black_out(&seq, &synth.stems, BLACK);
    fill(&seq, &synth.stems, WHITE, 255);
    let out = dir.path().join("out");
    let summary = run_rgbd_tum(
        &synth.settings,
        &seq,
        &seq.join("associations.txt"),
        &RunOptions {
            deterministic: true,
            motion: MotionArgs {
                variant: Variant::Off,
                ..MotionArgs::default()
            },
            ..RunOptions::new(out.clone())
        },
    )
    .unwrap();
    assert_eq!(summary.frames, 50);
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    let state = |i: usize| stats["frames"][i]["state"].as_str().unwrap().to_string();
    for i in BLACK.into_iter().chain(WHITE) {
        assert_ne!(state(i), "ok", "frame {i}");
    }
    for i in (6..30).chain(34..40).chain(44..50) {
        assert_eq!(state(i), "ok", "frame {i}");
    }
    // One reset, named in the run's report.
    let near = |a: f64, b: f64| (a - b).abs() < 1e-3;
    assert_eq!(summary.resets.len(), 1, "{:?}", summary.resets);
    assert!(near(summary.resets[0], synth.groundtruth.stamps[3]));
    let report = summary.report();
    assert!(report.contains("map reset 1 time(s)"), "{report}");
    // The frames before the reset stay in both trajectories, and the new map goes on from
    // the last tracked pose: one alignment fits the whole run.
    let traj = Trajectory::read_tum(&out.join("CameraTrajectory.txt")).unwrap();
    assert!(near(traj.stamps[0], synth.groundtruth.stamps[0]));
    assert!(traj.len() >= 50 - BLACK.len() - WHITE.len() - 2);
    let keyframes = Trajectory::read_tum(&out.join("KeyFrameTrajectory.txt")).unwrap();
    assert!(near(keyframes.stamps[0], synth.groundtruth.stamps[0]));
    assert!(keyframes.stamps.windows(2).all(|w| w[0] < w[1]));
    let ate = ate_rmse(
        &seq.join("groundtruth.txt"),
        &out.join("CameraTrajectory.txt"),
    );
    assert!(ate < 0.01, "ATE {ate} m");
}

/// NaN, +Inf and -Inf in a depth image passed to the core (a float depth from a
/// simulator or a user's own reader) are no depth: no crash, no map point at infinity,
/// tracking as accurate as on the bands that are left.
/// The static room (seed 6) rendered into `seq`: its settings and frames, for tests that
/// drive the core frame by frame.
fn static_room(seq: &Path, frames: usize) -> (Settings, Sequence) {
    let synth = render_tum(TumPreset::Static, frames, 6, seq).unwrap();
    let settings = Settings::load(&synth.settings).unwrap();
    let sequence = tum::open_associations(seq, &seq.join("associations.txt")).unwrap();
    (settings, sequence)
}

/// A lockstep RGB-D system with the embedded vocabulary.
fn rgbd_system(settings: &Settings) -> System {
    let config = SlamConfig::from_settings(settings, Sensor::Rgbd, true);
    System::new(config, Vocabulary::embedded().unwrap()).unwrap()
}

#[test]
fn non_finite_depth_is_no_depth() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let (settings, frames) = static_room(&seq, 40);
    let mut system = rgbd_system(&settings);
    let width = settings.camera.width as usize;
    for rec in &frames.frames {
        let frame = rec.load(settings.depth_map_factor).unwrap();
        let mut depth = frame.depth.unwrap().into_raw();
        for (i, d) in depth.iter_mut().enumerate() {
            let (x, y) = (i % width, i / width);
            if x < 100 {
                *d = f32::NAN;
            } else if x >= width - 100 {
                *d = f32::INFINITY;
            } else if y < 60 {
                *d = f32::NEG_INFINITY;
            }
        }
        let r = system
            .track_rgbd(frame.gray.as_raw(), &depth, &[], frame.stamp)
            .unwrap();
        if rec.index > 0 {
            assert_eq!(r.state, TrackingState::Ok, "frame {}", rec.index);
        }
    }
    system.shutdown().unwrap();
    let out = dir.path().join("CameraTrajectory.txt");
    system.save_trajectory_tum(&out).unwrap();
    let ate = ate_rmse(&seq.join("groundtruth.txt"), &out);
    assert!(ate < 0.01, "ATE {ate} m");
}

fn moving_culled(dir: &Path, tag: &str) -> u64 {
    let stats: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join(format!("out-{tag}/stats.json"))).unwrap(),
    )
    .unwrap();
    stats["moving_map_points_culled"].as_u64().unwrap()
}

/// The moving-mask rule (Tracking::CullMovingMapPoints): map points made on an object
/// before the mask covered it (the walkers in the first frames, before the flow has
/// confirmed them; the seated person who stands up; the pushed box) are culled once a
/// masked keypoint shows them carried away; seated people who stay put keep theirs.
#[test]
fn map_points_carried_off_by_movers_are_culled_and_still_ones_are_not() {
    let dir = tempfile::tempdir().unwrap();
    let varied = run(
        dir.path(),
        TumPreset::WalkingVaried,
        150,
        402,
        Variant::SemanticFlow,
        true,
        "varied",
    );
    let culled = moving_culled(dir.path(), "varied");
    assert!(culled >= 5, "{culled} map points culled as moving");
    // Tracking starts on the first settled mask: frame 3, the first 3-frame flow pair
    // (the ground-truth instances come with every frame).
    assert_eq!(varied.summary.unsettled, 3, "{:?}", varied.summary);
    assert_eq!(varied.summary.frames, 150);
    assert_eq!(varied.camera.lines().count(), 147);
    assert!(varied.ate < 0.02, "ATE {} m", varied.ate);
    run(
        dir.path(),
        TumPreset::SittingXyz,
        90,
        402,
        Variant::SemanticFlow,
        true,
        "sitting",
    );
    let still = moving_culled(dir.path(), "sitting");
    assert!(
        still <= 2,
        "{still} map points of seated people culled as moving"
    );
}

/// Masked keypoints never track, so the extraction budget grows with the mask
/// (Tracking::BudgetFeatures): with half the image masked, tracking still gets about
/// nFeatures keypoints off the mask, where a fixed budget would leave it half.
#[test]
fn a_mask_does_not_take_keypoints_from_tracking() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let (settings, frames) = static_room(&seq, 2);
    let frame = frames.frames[0].load(settings.depth_map_factor).unwrap();
    let depth = frame.depth.unwrap().into_raw();
    let (w, h) = frame.gray.dimensions();
    let first = |mask: &[u8]| {
        let mut system = rgbd_system(&settings);
        let r = system
            .track_rgbd(frame.gray.as_raw(), &depth, mask, frame.stamp)
            .unwrap();
        system.shutdown().unwrap();
        r
    };
    let plain = first(&[]);
    let half: Vec<u8> = (0..w * h)
        .map(|i| if i % w < w / 2 { 255 } else { 0 })
        .collect();
    let masked = first(&half);
    let free = masked.keypoints - masked.masked;
    assert_eq!(plain.masked, 0);
    assert!(
        f64::from(free) >= 0.85 * f64::from(plain.keypoints),
        "{free} keypoints off the mask, {} without one",
        plain.keypoints
    );
    assert!(masked.masked > 0, "{masked:?}");
}

/// Background a mover hid when the map was made is mapped once it is uncovered
/// (Tracking::CreateNewKeyFrame): on a still camera LocalMapping has no baseline to
/// triangulate it, and ORB-SLAM2's close-points rule maps no far point after the first
/// keyframe, so without the rule the map keeps the hole the mover left. A mask the size
/// of a near walker crosses the first frames of walking_static's camera path (rendered
/// without its movers) and leaves; afterwards tracking finds about as many map points
/// as a run that never had a mask.
#[test]
fn background_a_mover_uncovered_is_mapped() {
    const FRAMES: usize = 75;
    const CROSSING: usize = 30;
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let scene = TumScene::new(TumPreset::WalkingStatic, FRAMES, 7)
        .unwrap()
        .without_movers();
    let synth = render_tum_scene(&scene, &seq).unwrap();
    let settings = Settings::load(&synth.settings).unwrap();
    let frames = tum::open_associations(&seq, &seq.join("associations.txt")).unwrap();
    let inliers_after = |masked: bool| {
        let mut system = rgbd_system(&settings);
        let mut after = Vec::new();
        for (i, rec) in frames.frames.iter().enumerate() {
            let frame = rec.load(settings.depth_map_factor).unwrap();
            let (w, h) = frame.gray.dimensions();
            let depth = frame.depth.unwrap().into_raw();
            // A band a third of the image wide, from the left edge to the right one.
            let mask: Vec<u8> = if masked && i < CROSSING {
                let left = (i as u32 * w) / CROSSING as u32;
                (0..w * h)
                    .map(|p| {
                        let x = p % w;
                        if x >= left && x < left + w / 3 {
                            255
                        } else {
                            0
                        }
                    })
                    .collect()
            } else {
                Vec::new()
            };
            let r = system
                .track_rgbd(frame.gray.as_raw(), &depth, &mask, frame.stamp)
                .unwrap();
            assert_eq!(r.state, TrackingState::Ok, "frame {i}");
            if i >= CROSSING + 15 {
                after.push(f64::from(r.inliers));
            }
        }
        system.shutdown().unwrap();
        after.iter().sum::<f64>() / after.len() as f64
    };
    let plain = inliers_after(false);
    let crossed = inliers_after(true);
    eprintln!("inliers after the crossing: {crossed:.0}, never masked: {plain:.0}");
    assert!(
        crossed >= 0.85 * plain,
        "{crossed:.0} map points tracked after the mask left, {plain:.0} without a mask"
    );
}

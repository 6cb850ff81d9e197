//! Place recognition end to end on `sfgslam synth tum` sequences: relocalisation after
//! the camera goes blind, and loop closing on the `loop` preset (detected, reported in
//! `stats.json`, and lowering the drift a run without it keeps); both again with a
//! vocabulary trained on OpenCV's ORB instead of the shipped one (the descriptors must
//! live in cv::ORB's bit space, as ORBvoc.txt's do).

#[path = "support/ate.rs"]
mod ate;
#[path = "support/blackout.rs"]
mod blackout;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use blackout::black_out;

use sfgslam::bridge::features::ffi::{opencv_orb_compute, opencv_orb_keypoints};
use sfgslam::bridge::vocab::ffi::{save_vocabulary, train_vocabulary, vocabulary_info};
use sfgslam::cli::motion_args::MotionArgs;
use sfgslam::eval::align::Alignment;
use sfgslam::motion::Variant;
use sfgslam::slam::run::{run_rgbd_tum, RunOptions};
use sfgslam::synth::{render_tum, SynthSummary, TumPreset};

/// Frames of the `loop` preset: one circuit.
const LOOP_FRAMES: usize = 600;

/// The `loop` sequence, rendered once for the tests that run it (the render is the
/// larger part of their time), into cargo's scratch folder for integration tests.
fn loop_sequence() -> &'static SynthSummary {
    static SEQ: OnceLock<SynthSummary> = OnceLock::new();
    SEQ.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("slam_place_recognition_loop");
        // A fresh render each test run: a folder left by an older renderer must not pass.
        if dir.exists() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
        render_tum(TumPreset::Loop, LOOP_FRAMES, 0, &dir).unwrap()
    })
}

fn options(out: &Path, loop_closing: bool) -> RunOptions {
    RunOptions {
        deterministic: true,
        motion: MotionArgs {
            variant: Variant::Off,
            ..MotionArgs::default()
        },
        loop_closing,
        ..RunOptions::new(out.to_path_buf())
    }
}

fn stats(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap()
}

/// Where Debian's `opencv-doc` keeps OpenCV's sample photos (the set-up installs it).
const DOC_DATA: &str = "/usr/share/doc/opencv-doc/examples/data";

/// A vocabulary (k = 10, L = 4, as the shipped one) trained on OpenCV's own ORB,
/// detector and descriptor, over the photos of `opencv-doc`; written to `path`.
fn opencv_orb_vocabulary(path: &Path) -> PathBuf {
    let mut photos: Vec<PathBuf> = std::fs::read_dir(DOC_DATA)
        .unwrap_or_else(|e| panic!("{DOC_DATA}: {e} (apt install opencv-doc)"))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "jpg" || x == "png"))
        .collect();
    photos.sort();
    let (mut rows, mut sizes) = (Vec::new(), Vec::new());
    for photo in &photos {
        // A few samples are not photos the image crate reads (palettes, 16-bit): skipped.
        let Ok(img) = image::open(photo).map(|i| i.into_luma8()) else {
            continue;
        };
        let (w, h) = img.dimensions();
        let Ok(kps) = opencv_orb_keypoints(img.as_raw(), w, h, 1000) else {
            continue;
        };
        let d = opencv_orb_compute(img.as_raw(), w, h, &kps, 1.2, 8).unwrap();
        if !d.indices.is_empty() {
            sizes.push(d.indices.len() as u32);
            rows.extend(d.descriptors);
        }
    }
    assert!(
        sizes.len() >= 50,
        "only {} photos in {DOC_DATA}",
        sizes.len()
    );
    let voc = train_vocabulary(&rows, &sizes, 10, 4, 1).unwrap();
    assert!(vocabulary_info(&voc).words > 5000);
    save_vocabulary(&voc, path.to_str().unwrap()).unwrap();
    path.to_path_buf()
}

#[test]
fn place_recognition_works_with_a_vocabulary_trained_on_opencv_orb() {
    let dir = tempfile::tempdir().unwrap();
    let vocabulary = Some(opencv_orb_vocabulary(&dir.path().join("cv_orb.bin")));
    // Relocalisation after 1 s of black frames (30 at 30 Hz).
    let seq = dir.path().join("static");
    let synth = render_tum(TumPreset::Static, 120, 5, &seq).unwrap();
    const BLACK: std::ops::Range<usize> = 50..80;
    black_out(&seq, &synth.stems, BLACK);
    let out = dir.path().join("out-reloc");
    run_rgbd_tum(
        &synth.settings,
        &seq,
        &seq.join("associations.txt"),
        &RunOptions {
            vocabulary: vocabulary.clone(),
            ..options(&out, false)
        },
    )
    .unwrap();
    let st = stats(&out);
    let state = |i: usize| st["frames"][i]["state"].as_str().unwrap().to_string();
    let back = (BLACK.end..120)
        .find(|&i| state(i) == "ok")
        .expect("tracking never came back");
    assert!(back < BLACK.end + 5, "relocalised at frame {back}");
    // The loop closes.
    let synth = loop_sequence();
    let seq = &synth.sequence_dir;
    let out = dir.path().join("out-loop");
    run_rgbd_tum(
        &synth.settings,
        seq,
        &seq.join("associations.txt"),
        &RunOptions {
            vocabulary,
            ..options(&out, true)
        },
    )
    .unwrap();
    let loops = stats(&out)["loops"].as_array().unwrap().clone();
    assert!(
        !loops.is_empty(),
        "no loop detected with the cv::ORB vocabulary"
    );
    let t0 = synth.groundtruth.stamps[0];
    let span = synth.groundtruth.stamps[LOOP_FRAMES - 1] - t0;
    assert!(
        loops[0]["loop_stamp"].as_f64().unwrap() - t0 < 0.25 * span,
        "{}",
        loops[0]
    );
}

#[test]
fn relocalisation_recovers_after_fifteen_black_frames() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let synth = render_tum(TumPreset::Static, 120, 5, &seq).unwrap();
    // 15 black frames while the camera keeps moving: tracking is lost and the pose it
    // comes back to is 0.5 s away from the last one it knew.
    const BLACK: std::ops::Range<usize> = 55..70;
    const RECOVERY_FRAMES: usize = 5;
    black_out(&seq, &synth.stems, BLACK);
    let out = dir.path().join("out");
    let summary = run_rgbd_tum(
        &synth.settings,
        &seq,
        &seq.join("associations.txt"),
        &options(&out, true),
    )
    .unwrap();
    assert_eq!(summary.frames, 120);
    let st = stats(&out);
    let state = |i: usize| st["frames"][i]["state"].as_str().unwrap().to_string();
    for i in BLACK {
        assert_ne!(state(i), "ok", "frame {i} is black");
    }
    let back = (BLACK.end..120)
        .find(|&i| state(i) == "ok")
        .expect("tracking never came back");
    assert!(
        back < BLACK.end + RECOVERY_FRAMES,
        "relocalised at frame {back}, {} frames after the scene came back",
        back - BLACK.end
    );
    for i in back..120 {
        assert_eq!(state(i), "ok", "frame {i} after relocalisation");
    }
    // One alignment for the whole run: the poses after the gap must agree with the
    // ground truth in the same frame as those before it (the map was not reset).
    let (stamps, errs) = ate::aligned_errors(
        &seq.join("groundtruth.txt"),
        &out.join("CameraTrajectory.txt"),
        Alignment::Se3,
    );
    assert!(summary.resets.is_empty(), "the map was reset");
    let after: Vec<f64> = stamps
        .iter()
        .zip(&errs)
        .filter(|(s, _)| **s >= synth.groundtruth.stamps[back])
        .map(|(_, e)| *e)
        .collect();
    assert!(after.len() >= 120 - back - 1);
    eprintln!(
        "relocalised at frame {back}; ATE {:.2} cm overall, {:.2} cm after",
        ate::rmse(&errs) * 100.0,
        ate::rmse(&after) * 100.0
    );
    assert!(
        ate::rmse(&after) < 0.015,
        "ATE after relocalisation {} m",
        ate::rmse(&after)
    );
    assert!(ate::rmse(&errs) < 0.015, "ATE {} m", ate::rmse(&errs));
}

#[test]
fn loop_closing_detects_the_loop_and_removes_drift() {
    let dir = tempfile::tempdir().unwrap();
    const THREADED_BOUND: f64 = 1.5;
    let synth = loop_sequence();
    let seq = &synth.sequence_dir;
    // Lockstep with and without loop closing, then threaded as users run it (loop
    // closing and global BA in their own threads).
    let mut ate = [0.0; 3];
    for (k, (loop_closing, deterministic)) in [(true, true), (false, true), (true, false)]
        .into_iter()
        .enumerate()
    {
        let out = dir.path().join(format!("out-{k}"));
        run_rgbd_tum(
            &synth.settings,
            seq,
            &seq.join("associations.txt"),
            &RunOptions {
                deterministic,
                ..options(&out, loop_closing)
            },
        )
        .unwrap();
        let st = stats(&out);
        // The worker threads (local mapping, loop closing, global BA) caught nothing.
        assert_eq!(
            st["worker_errors"],
            serde_json::json!([]),
            "{}",
            st["worker_errors"]
        );
        let loops = st["loops"].as_array().unwrap().clone();
        if loop_closing {
            assert!(!loops.is_empty(), "no loop detected");
            // The loop joins the end of the circuit to its start.
            let first = &loops[0];
            let t0 = synth.groundtruth.stamps[0];
            let span = synth.groundtruth.stamps[LOOP_FRAMES - 1] - t0;
            assert!(
                first["loop_stamp"].as_f64().unwrap() - t0 < 0.25 * span,
                "{first}"
            );
            assert!(
                first["stamp"].as_f64().unwrap() - t0 > 0.75 * span,
                "{first}"
            );
        } else {
            assert!(loops.is_empty(), "loop closing was off: {loops:?}");
        }
        let (_, errs) = ate::aligned_errors(
            &seq.join("groundtruth.txt"),
            &out.join("KeyFrameTrajectory.txt"),
            Alignment::Se3,
        );
        ate[k] = ate::rmse(&errs);
    }
    eprintln!(
        "keyframe ATE with loop closing {:.2} cm, without {:.2} cm, threaded {:.2} cm",
        ate[0] * 100.0,
        ate[1] * 100.0,
        ate[2] * 100.0
    );
    assert!(
        ate[0] < 0.75 * ate[1],
        "with {} m, without {} m",
        ate[0],
        ate[1]
    );
    // Threaded, the result depends on when the loop thread gets the CPU (0.56-0.67 cm
    // alone on 2 cores, 0.97 cm under a parallel test run): this bound catches a corrupted
    // correction (keyframes left uncorrected gave up to 6.4 cm), not the accuracy.
    assert!(
        ate[2] < THREADED_BOUND * ate[1],
        "threaded {} m, without loop closing {} m",
        ate[2],
        ate[1]
    );
}

//! End-to-end stereo tracking on `sfgslam synth kitti` sequences: drift against the
//! ground truth. KITTI frames are expensive to render, so the default test is short;
//! the 200-frame acceptance run (KITTI devkit t_rel) is `#[ignore]`d.

use std::path::Path;

use sfgslam::cli::motion_args::MotionArgs;
use sfgslam::eval::align::{align_trajectory, Alignment};
use sfgslam::eval::ape::ape_errors;
use sfgslam::eval::kitti::kitti_metric;
use sfgslam::eval::PoseRelation;
use sfgslam::motion::Variant;
use sfgslam::slam::run::{run_stereo_kitti, RunOptions, RunSummary};
use sfgslam::synth::{render_kitti, KittiPreset};
use sfgslam::trajectory::Trajectory;

fn run(dir: &Path, frames: usize, seed: u64) -> (RunSummary, Trajectory, Trajectory) {
    let synth = render_kitti(KittiPreset::Static, frames, seed, &dir.join("seq")).unwrap();
    let out = dir.join("out");
    let summary = run_stereo_kitti(
        &synth.settings,
        &synth.sequence_dir,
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
    let gt = Trajectory::read_kitti(&synth.groundtruth_file).unwrap();
    let est = Trajectory::read_kitti(&out.join("CameraTrajectory.txt")).unwrap();
    eprintln!(
        "stereo: {} frames, {} tracked, median {:.1} ms, mean {:.1} ms",
        summary.frames, summary.tracked, summary.median_ms, summary.mean_ms
    );
    (summary, gt, est)
}

#[test]
fn static_street_drifts_under_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 25;
    let (summary, gt, mut est) = run(dir.path(), frames, 3);
    assert_eq!(summary.frames, frames);
    assert_eq!(summary.tracked, frames);
    // One KITTI line per input frame.
    assert_eq!(est.len(), frames);
    let path: f64 = gt
        .poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum();
    align_trajectory(&mut est, &gt, Alignment::Se3).unwrap();
    let errs = ape_errors(&gt, &est, PoseRelation::Trans).unwrap();
    let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    eprintln!("ATE {rmse:.3} m over a {path:.1} m path");
    assert!(path > 10.0);
    assert!(rmse < 0.01 * path, "ATE {rmse} m over {path} m");
}

/// Acceptance: 200 frames, KITTI devkit t_rel <= 1 %.
#[test]
#[ignore]
fn static_street_200_frames_t_rel_under_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    let (summary, gt, est) = run(dir.path(), 200, 1);
    assert_eq!(summary.frames, 200);
    let k = kitti_metric(&gt, &est).unwrap();
    eprintln!(
        "t_rel {:.3} %, r_rel {:.3} deg/100 m, t_abs {:.3} m",
        k.t_rel_percent, k.r_rel_deg_per_100m, k.t_abs_rmse_m
    );
    assert!(k.t_rel_percent <= 1.0);
}

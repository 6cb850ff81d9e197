//! Bundle adjustment (ORB-SLAM2's local BA on Ceres) on a synthetic scene: keyframes on a
//! short path looking at a cloud of points, observations projected exactly.

mod optimize_synth;

use nalgebra::{Isometry3, Point3};
use optimize_synth::*;
use rand::Rng;
use sfgslam::bridge::optim::ffi::{bundle_adjust, BaObservation, BaOptions, BaPoint, BaPose};

/// ORB-SLAM2's local BA schedule.
const LOCAL_BA: BaOptions = BaOptions {
    first_iterations: 5,
    second_iterations: 10,
    robust: true,
    stop: false,
};

/// Root mean square reprojection error (pixels, u and v) over the non-outliers.
fn rms(poses: &[BaPose], points: &[BaPoint], obs: &[BaObservation]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for o in obs.iter().filter(|o| !o.outlier) {
        let tcw = from_row_major(&poses[o.pose].tcw);
        let x = points[o.point].xw;
        let xc = tcw * Point3::new(x[0], x[1], x[2]);
        let u = CAM.fx * xc.x / xc.z + CAM.cx;
        let v = CAM.fy * xc.y / xc.z + CAM.cy;
        sum += (u - o.uv[0]).powi(2) + (v - o.uv[1]).powi(2);
        n += 1;
    }
    (sum / n as f64).sqrt()
}

fn max_point_error(points: &[BaPoint], truth: &[Point3<f64>]) -> f64 {
    points
        .iter()
        .zip(truth)
        .map(|(p, t)| (Point3::new(p.xw[0], p.xw[1], p.xw[2]) - t).norm())
        .fold(0.0, f64::max)
}

fn max_pose_error(poses: &[BaPose], truth: &[Isometry3<f64>]) -> (f64, f64) {
    poses.iter().zip(truth).fold((0.0, 0.0), |(r, t), (p, g)| {
        let (dr, dt) = pose_error(g, &from_row_major(&p.tcw));
        (f64::max(r, dr), f64::max(t, dt))
    })
}

#[test]
fn ba_recovers_poses_and_points_and_reduces_the_reprojection_error() {
    for stereo in [false, true] {
        let s = scene(21, 6, 300, stereo);
        // Two fixed keyframes fix the gauge, scale included (monocular).
        let mut poses = ba_poses(&s.poses, 2);
        let mut points = ba_points(&s.points);
        perturb(22, &mut poses, &mut points);
        let mut obs = s.obs.clone();
        let before = rms(&poses, &points, &obs);
        assert!(bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &LOCAL_BA).unwrap());
        let after = rms(&poses, &points, &obs);
        let (dr, dt) = max_pose_error(&poses, &s.poses);
        let dx = max_point_error(&points, &s.points);
        eprintln!("stereo {stereo}: rms {before:.3} -> {after:.2e} px, pose {dr:.1e} rad {dt:.1e} m, points {dx:.1e} m");
        assert!(before > 5.0, "{before}");
        assert!(after < 1e-6, "{after}");
        assert!(dr < 1e-6 && dt < 1e-6 && dx < 1e-5, "{dr} {dt} {dx}");
        assert!(obs.iter().all(|o| !o.outlier));
    }
}

#[test]
fn fixed_poses_and_points_stay_bitwise_unchanged() {
    let s = scene(23, 5, 200, false);
    let mut poses = ba_poses(&s.poses, 2);
    let mut points = ba_points(&s.points);
    for p in points.iter_mut().step_by(5) {
        p.fixed = true;
    }
    perturb(24, &mut poses, &mut points);
    let (poses0, points0) = (poses.clone(), points.clone());
    let mut obs = s.obs.clone();
    assert!(bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &LOCAL_BA).unwrap());
    for (p, p0) in poses.iter().zip(&poses0) {
        let same = p
            .tcw
            .iter()
            .zip(&p0.tcw)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert_eq!(same, p.fixed, "{p:?}");
    }
    for (x, x0) in points.iter().zip(&points0) {
        let same =
            x.xw.iter()
                .zip(&x0.xw)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        assert_eq!(same, x.fixed, "{x:?}");
    }
}

#[test]
fn gross_outliers_are_flagged_and_excluded() {
    let s = scene(25, 6, 300, true);
    let mut poses = ba_poses(&s.poses, 2);
    let mut points = ba_points(&s.points);
    perturb(26, &mut poses, &mut points);
    let mut obs = s.obs.clone();
    let mut r = rng(27);
    let corrupted: Vec<bool> = obs
        .iter_mut()
        .map(|o| {
            let bad = r.gen_bool(0.05);
            if bad {
                o.uv[0] += 40.0;
                o.uv[1] -= 30.0;
            }
            bad
        })
        .collect();
    assert!(bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &LOCAL_BA).unwrap());
    for (i, (o, c)) in obs.iter().zip(&corrupted).enumerate() {
        assert_eq!(o.outlier, *c, "observation {i}");
    }
    let (dr, dt) = max_pose_error(&poses, &s.poses);
    assert!(dr < 1e-6 && dt < 1e-6, "{dr} {dt}");
}

#[test]
fn a_stop_request_returns_at_once() {
    let s = scene(28, 4, 100, false);
    let mut poses = ba_poses(&s.poses, 1);
    let mut points = ba_points(&s.points);
    perturb(29, &mut poses, &mut points);
    let (poses0, points0) = (poses.clone(), points.clone());
    let mut obs = s.obs.clone();
    let stop = BaOptions {
        stop: true,
        ..LOCAL_BA
    };
    assert!(!bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &stop).unwrap());
    assert_eq!(poses, poses0);
    assert_eq!(points, points0);
}

#[test]
fn an_observation_out_of_range_is_an_error() {
    let s = scene(30, 3, 50, false);
    let mut poses = ba_poses(&s.poses, 1);
    let mut points = ba_points(&s.points);
    let mut obs = s.obs.clone();
    obs[7].point = points.len();
    let e = bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &LOCAL_BA).unwrap_err();
    assert!(e.what().contains("observation 7"), "{}", e.what());
}

//! Motion-only BA (ORB-SLAM2's PoseOptimization on Ceres) on synthetic 2D-3D
//! correspondences: exact recovery, outlier rejection, the stereo residual, bad input.

mod optimize_synth;

use nalgebra::Isometry3;
use optimize_synth::*;
use rand::Rng;
use sfgslam::bridge::optim::ffi::{max_jacobian_error, optimize_pose, PoseObservation};

fn truth_pose() -> Isometry3<f64> {
    random_pose(&mut rng(1), 0.4, 1.5)
}

/// Pose after optimisation from `truth` perturbed by (rot rad, trans m).
fn solve(
    truth: &Isometry3<f64>,
    obs: &mut [PoseObservation],
    rot: f64,
    trans: f64,
) -> (i32, Isometry3<f64>) {
    let start = random_pose(&mut rng(7), rot, trans) * truth;
    let mut tcw = to_row_major(&start);
    let inliers = optimize_pose(&CAM, &mut tcw, obs).unwrap();
    (inliers, from_row_major(&tcw))
}

#[test]
fn analytic_jacobians_match_finite_differences() {
    let err = max_jacobian_error(3, 50).unwrap();
    assert!(err < 1e-5, "max relative Jacobian error {err}");
}

#[test]
fn perturbed_pose_recovers_ground_truth_from_noiseless_observations() {
    let truth = truth_pose();
    for stereo_every in [0, 1, 3] {
        let mut obs = pose_scene(11, &truth, 600, stereo_every);
        let (inliers, est) = solve(&truth, &mut obs, 0.05, 0.1);
        let (dr, dt) = pose_error(&truth, &est);
        assert!(
            dr < 1e-6 && dt < 1e-6,
            "stereo_every {stereo_every}: {dr} rad, {dt} m"
        );
        assert_eq!(inliers, 600);
        assert!(obs.iter().all(|o| !o.outlier));
    }
}

#[test]
fn gross_outliers_are_flagged_and_the_pose_stays_accurate() {
    let truth = truth_pose();
    let mut obs = pose_scene(12, &truth, 600, 2);
    let mut r = rng(13);
    let mut corrupted = vec![false; obs.len()];
    for (o, c) in obs.iter_mut().zip(corrupted.iter_mut()) {
        if r.gen_bool(0.2) {
            // 20-60 px off in a random direction: far beyond sqrt(chi2) * sigma.
            let a: f64 = r.gen_range(0.0..std::f64::consts::TAU);
            let d = r.gen_range(20.0..60.0);
            o.uv[0] += d * a.cos();
            o.uv[1] += d * a.sin();
            *c = true;
        }
    }
    let n_bad = corrupted.iter().filter(|&&c| c).count();
    assert!(n_bad > 90, "{n_bad}");
    let (inliers, est) = solve(&truth, &mut obs, 0.02, 0.05);
    let (dr, dt) = pose_error(&truth, &est);
    assert!(dr < 1e-6 && dt < 1e-6, "{dr} rad, {dt} m");
    for (i, (o, c)) in obs.iter().zip(&corrupted).enumerate() {
        assert_eq!(o.outlier, *c, "observation {i}");
    }
    assert_eq!(inliers as usize, obs.len() - n_bad);
}

#[test]
fn initially_flagged_outliers_come_back_when_they_fit() {
    let truth = truth_pose();
    let mut obs = pose_scene(14, &truth, 200, 0);
    for o in obs.iter_mut().step_by(4) {
        o.outlier = true;
    }
    let (inliers, _) = solve(&truth, &mut obs, 0.01, 0.02);
    assert_eq!(inliers, 200);
    assert!(obs.iter().all(|o| !o.outlier));
}

#[test]
fn the_stereo_residual_uses_the_right_coordinate() {
    let truth = truth_pose();
    let mut obs = pose_scene(15, &truth, 300, 1);
    // Shift uR alone on a third of them: u and v still fit perfectly.
    for o in obs.iter_mut().step_by(3) {
        o.u_r += 15.0; // (a shift down could make uR < 0, which means monocular)
    }
    let (_, est) = solve(&truth, &mut obs, 0.01, 0.02);
    let (dr, dt) = pose_error(&truth, &est);
    assert!(dr < 1e-6 && dt < 1e-6, "{dr} rad, {dt} m");
    for (i, o) in obs.iter().enumerate() {
        assert_eq!(o.outlier, i % 3 == 0, "observation {i} {o:?}");
    }
    // The same shifted observations as monocular ones are all inliers.
    for o in obs.iter_mut() {
        o.u_r = -1.0;
    }
    let (inliers, _) = solve(&truth, &mut obs, 0.01, 0.02);
    assert_eq!(inliers, 300);
}

#[test]
fn fewer_than_three_correspondences_leave_the_pose_alone() {
    let truth = truth_pose();
    let mut obs = pose_scene(16, &truth, 2, 0);
    let start = to_row_major(&(random_pose(&mut rng(2), 0.1, 0.1) * truth));
    let mut tcw = start;
    assert_eq!(optimize_pose(&CAM, &mut tcw, &mut obs).unwrap(), 0);
    assert_eq!(tcw, start);
}

#[test]
fn bad_input_is_an_error() {
    let truth = truth_pose();
    let mut obs = pose_scene(17, &truth, 20, 0);
    let mut short = [0.0; 12];
    let e = optimize_pose(&CAM, &mut short, &mut obs).unwrap_err();
    assert!(e.what().contains("16 values"), "{}", e.what());
    let mut scaled = to_row_major(&truth);
    for k in [0, 5, 10] {
        scaled[k] *= 2.0;
    }
    let e = optimize_pose(&CAM, &mut scaled, &mut obs).unwrap_err();
    assert!(e.what().contains("not a rotation"), "{}", e.what());
    obs[3].xw[1] = f64::NAN;
    let e = optimize_pose(&CAM, &mut to_row_major(&truth), &mut obs).unwrap_err();
    assert!(e.what().contains("observation 3"), "{}", e.what());
}

#[test]
fn a_point_on_the_camera_centre_is_an_outlier_not_a_failure() {
    let truth = truth_pose();
    let mut obs = pose_scene(18, &truth, 100, 0);
    let start = random_pose(&mut rng(7), 0.01, 0.02) * truth;
    // Depth 0 at the starting pose: its residual is not finite there.
    let centre = start.inverse().translation.vector;
    obs[0].xw = [centre.x, centre.y, centre.z];
    let mut tcw = to_row_major(&start);
    let inliers = optimize_pose(&CAM, &mut tcw, &mut obs).unwrap();
    let (dr, dt) = pose_error(&truth, &from_row_major(&tcw));
    assert!(dr < 1e-6 && dt < 1e-6, "{dr} rad, {dt} m");
    assert!(obs[0].outlier);
    assert_eq!(inliers, 99);
}

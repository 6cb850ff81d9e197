//! Loop closing's similarity refinement (ORB-SLAM2's OptimizeSim3 on Ceres): two keyframes
//! whose map points carry RGB-D-like depth noise (growing with the square of the depth,
//! along the viewing ray) and a share of wrong matches. The refinement works on the
//! reprojection errors in both images, so the depth noise hardly moves it, and it must
//! flag the wrong matches.

mod optimize_synth;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use optimize_synth::*;
use rand::Rng;
use sfgslam::bridge::optim::ffi::{optimize_sim3, Sim3Match, Similarity};

const MATCHES: usize = 120;
const WRONG: usize = 24;
/// Depth noise at 1 m (grows with z^2: 11 cm at 6 m), a Kinect's order of magnitude.
const DEPTH_NOISE_1M: f64 = 0.003;
const PIXEL_NOISE: f64 = 0.5;
const CHI2: f64 = 10.0; // ORB-SLAM2's loop closing threshold

struct Case {
    matches: Vec<Sim3Match>,
    truth: (f64, Matrix3<f64>, Vector3<f64>),
}

/// A point of a keyframe's map in its camera frame: the true point moved along its ray.
fn noisy_along_ray(rng: &mut rand_chacha::ChaCha8Rng, xc: &Point3<f64>) -> [f64; 3] {
    let z = xc.z;
    let dz: f64 = rng.gen_range(-2.0..2.0) * DEPTH_NOISE_1M * z * z;
    let p = xc.coords * ((z + dz) / z);
    [p.x, p.y, p.z]
}

fn pixel(rng: &mut rand_chacha::ChaCha8Rng, uv: [f64; 3]) -> [f64; 2] {
    [
        uv[0] + rng.gen_range(-PIXEL_NOISE..PIXEL_NOISE),
        uv[1] + rng.gen_range(-PIXEL_NOISE..PIXEL_NOISE),
    ]
}

/// Keyframe 2 sees the scene from 40 cm aside and turned by 0.2 rad; x1 = s R x2 + t maps
/// its camera frame to keyframe 1's (a true similarity when `scale` != 1, as a monocular
/// map's scale drift).
fn case(seed: u64, scale: f64) -> Case {
    let mut rng = rng(seed);
    let t1w = Isometry3::identity();
    let t2w = random_pose(&mut rng, 0.2, 0.4);
    let mut matches = Vec::new();
    while matches.len() < MATCHES {
        let xw = point_in_view(&mut rng, &t1w);
        let (Some(uv1), Some(uv2)) = (project(&t1w, &xw), project(&t2w, &xw)) else {
            continue;
        };
        let x1 = t1w * xw;
        // Keyframe 2's map is `scale` times smaller: its points are x2 / scale.
        let x2 = Point3::from((t2w * xw).coords / scale);
        matches.push(Sim3Match {
            x1: noisy_along_ray(&mut rng, &x1),
            x2: noisy_along_ray(&mut rng, &x2),
            uv1: pixel(&mut rng, uv1),
            uv2: pixel(&mut rng, uv2),
            inv_sigma2_1: inv_sigma2(0),
            inv_sigma2_2: inv_sigma2(0),
            outlier: false,
        });
    }
    // Wrong matches: keyframe 2's point of another match.
    for k in 0..WRONG {
        let other = (k * 7 + 31) % MATCHES;
        matches[k].x2 = matches[other].x2;
    }
    let t12 = t1w * t2w.inverse();
    let r = *t12.rotation.to_rotation_matrix().matrix();
    Case {
        matches,
        truth: (scale, r, t12.translation.vector),
    }
}

/// The true similarity put 6 cm and 0.03 rad off, as RANSAC's minimal fit leaves it.
fn start(truth: &(f64, Matrix3<f64>, Vector3<f64>), scale: f64) -> Similarity {
    let off = nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.02, -0.015, 0.015));
    let r = off.matrix() * truth.1;
    let t = truth.2 + Vector3::new(0.04, -0.03, 0.03);
    let mut rm = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            rm[3 * i + j] = r[(i, j)];
        }
    }
    Similarity {
        s: scale,
        r: rm,
        t: [t.x, t.y, t.z],
    }
}

fn errors(s: &Similarity, truth: &(f64, Matrix3<f64>, Vector3<f64>)) -> (f64, f64, f64) {
    let r = Matrix3::from_row_slice(&s.r);
    let dr = nalgebra::Rotation3::from_matrix_unchecked(r * truth.1.transpose()).angle();
    let dt = (Vector3::from_row_slice(&s.t) - truth.2).norm();
    (dr, dt, (s.s / truth.0 - 1.0).abs())
}

fn flagged(matches: &[Sim3Match]) -> (usize, usize) {
    let wrong = matches[..WRONG].iter().filter(|m| m.outlier).count();
    let right = matches[WRONG..].iter().filter(|m| m.outlier).count();
    (wrong, right)
}

#[test]
fn rigid_refinement_recovers_the_pose_and_flags_wrong_matches() {
    for seed in 0..4 {
        let mut c = case(seed, 1.0);
        let mut s = start(&c.truth, 1.0);
        let inliers = optimize_sim3(&CAM, &CAM, &mut s, &mut c.matches, true, CHI2).unwrap();
        let (dr, dt, ds) = errors(&s, &c.truth);
        let (wrong, right) = flagged(&c.matches);
        eprintln!(
            "seed {seed}: {inliers} inliers, rotation {:.4} rad, translation {:.2} cm; \
             wrong flagged {wrong}/{WRONG}, right flagged {right}",
            dr,
            dt * 100.0
        );
        assert_eq!(s.s, 1.0, "the scale is held for RGB-D and stereo");
        assert!(ds == 0.0);
        assert!(dt < 0.01, "translation off by {dt} m");
        assert!(dr < 0.003, "rotation off by {dr} rad");
        assert!(
            wrong >= WRONG - 2,
            "{wrong} of {WRONG} wrong matches flagged"
        );
        assert!(
            right <= (MATCHES - WRONG) / 10,
            "{right} right matches flagged"
        );
        assert_eq!(inliers as usize, MATCHES - wrong - right);
    }
}

#[test]
fn similarity_refinement_recovers_a_scale_drift() {
    let mut c = case(7, 1.3);
    let mut s = start(&c.truth, 1.2);
    optimize_sim3(&CAM, &CAM, &mut s, &mut c.matches, false, CHI2).unwrap();
    let (dr, dt, ds) = errors(&s, &c.truth);
    eprintln!(
        "scale {:.4} (true 1.3), rotation {dr:.4} rad, translation {dt:.4} m",
        s.s
    );
    assert!(ds < 0.02, "scale {} against 1.3", s.s);
    assert!(dt < 0.015 && dr < 0.003);
}

#[test]
fn non_finite_input_is_an_error() {
    let mut c = case(1, 1.0);
    c.matches[3].x1[2] = f64::NAN;
    let mut s = start(&c.truth, 1.0);
    let err = optimize_sim3(&CAM, &CAM, &mut s, &mut c.matches, true, CHI2).unwrap_err();
    assert!(err.what().contains("match 3"), "{}", err.what());
}

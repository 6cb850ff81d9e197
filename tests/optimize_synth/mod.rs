//! Synthetic scenes shared by the optimisation tests: a TUM-like camera, poses as
//! nalgebra isometries (world-to-camera `Tcw`), points in front of the cameras, and
//! exact projections (mono `(u, v)` and stereo `(u, v, uR = u - bf / z)`).
#![allow(dead_code)] // each test file uses a different part of it

use nalgebra::{Isometry3, Matrix4, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::optim::ffi::{BaObservation, BaPoint, BaPose, Camera, PoseObservation};

pub const CAM: Camera = Camera {
    fx: 517.3,
    fy: 516.5,
    cx: 318.6,
    cy: 255.3,
    bf: 40.0,
};
pub const WIDTH: f64 = 640.0;
pub const HEIGHT: f64 = 480.0;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn to_row_major(t: &Isometry3<f64>) -> [f64; 16] {
    let m = t.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    out
}

pub fn from_row_major(a: &[f64]) -> Isometry3<f64> {
    let m = Matrix4::from_row_slice(a);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
    Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Rotation angle (rad) and translation distance (m) between two poses.
pub fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        d.rotation.angle(),
        (a.translation.vector - b.translation.vector).norm(),
    )
}

pub fn random_pose(rng: &mut ChaCha8Rng, rot: f64, trans: f64) -> Isometry3<f64> {
    let axis = Vector3::new(
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    );
    let t = Vector3::new(
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    );
    Isometry3::from_parts(
        Translation3::from(t.normalize() * trans),
        UnitQuaternion::from_scaled_axis(axis.normalize() * rot),
    )
}

/// (u, v, uR) of a world point seen from `tcw`; None when behind the camera or outside
/// the image.
pub fn project(tcw: &Isometry3<f64>, xw: &Point3<f64>) -> Option<[f64; 3]> {
    let xc = tcw * xw;
    if xc.z <= 0.1 {
        return None;
    }
    let u = CAM.fx * xc.x / xc.z + CAM.cx;
    let v = CAM.fy * xc.y / xc.z + CAM.cy;
    if !(0.0..WIDTH).contains(&u) || !(0.0..HEIGHT).contains(&v) {
        return None;
    }
    Some([u, v, u - CAM.bf / xc.z])
}

/// A world point that projects inside the image of `tcw`, at depth 1-6 m.
pub fn point_in_view(rng: &mut ChaCha8Rng, tcw: &Isometry3<f64>) -> Point3<f64> {
    let u = rng.gen_range(20.0..WIDTH - 20.0);
    let v = rng.gen_range(20.0..HEIGHT - 20.0);
    let z = rng.gen_range(1.0..6.0);
    let xc = Point3::new((u - CAM.cx) * z / CAM.fx, (v - CAM.cy) * z / CAM.fy, z);
    tcw.inverse() * xc
}

/// ORB-SLAM2's 1 / sigma^2 for a pyramid level (scale factor 1.2).
pub fn inv_sigma2(level: i32) -> f64 {
    1.0 / 1.2f64.powi(2 * level)
}

pub struct Scene {
    pub poses: Vec<Isometry3<f64>>,
    pub points: Vec<Point3<f64>>,
    pub obs: Vec<BaObservation>,
}

/// `n_kf` keyframes 15 cm apart, slightly rotated, and `n_points` points 1-6 m ahead;
/// every visible (keyframe, point) pair is an observation, stereo when `stereo`.
pub fn scene(seed: u64, n_kf: usize, n_points: usize, stereo: bool) -> Scene {
    let mut r = rng(seed);
    let poses: Vec<Isometry3<f64>> = (0..n_kf)
        .map(|k| {
            let center = Vector3::new(0.15 * k as f64, 0.02 * (k as f64).sin(), 0.0);
            let rot = UnitQuaternion::from_euler_angles(0.01 * k as f64, -0.03 * k as f64, 0.0);
            // Tcw = (Twc)^-1 with Twc = (rot, center).
            Isometry3::from_parts(Translation3::from(center), rot).inverse()
        })
        .collect();
    // Points in view of a random keyframe, kept when at least two keyframes see them
    // (a point seen once is not constrained in depth).
    let mut points = Vec::new();
    let mut obs = Vec::new();
    while points.len() < n_points {
        let k = r.gen_range(0..n_kf);
        let xw = point_in_view(&mut r, &poses[k]);
        let seen: Vec<(usize, [f64; 3])> = poses
            .iter()
            .enumerate()
            .filter_map(|(k, tcw)| project(tcw, &xw).map(|p| (k, p)))
            .collect();
        if seen.len() < 2 {
            continue;
        }
        for (k, p) in seen {
            obs.push(BaObservation {
                pose: k,
                point: points.len(),
                uv: [p[0], p[1]],
                u_r: if stereo { p[2] } else { -1.0 },
                inv_sigma2: inv_sigma2(r.gen_range(0..4)),
                outlier: false,
            });
        }
        points.push(xw);
    }
    Scene { poses, points, obs }
}

pub fn ba_poses(poses: &[Isometry3<f64>], fixed: usize) -> Vec<BaPose> {
    poses
        .iter()
        .enumerate()
        .map(|(k, p)| BaPose {
            tcw: to_row_major(p),
            fixed: k < fixed,
        })
        .collect()
}

pub fn ba_points(points: &[Point3<f64>]) -> Vec<BaPoint> {
    points
        .iter()
        .map(|x| BaPoint {
            xw: [x.x, x.y, x.z],
            fixed: false,
        })
        .collect()
}

/// Perturbs the non-fixed poses (~0.01 rad, 3 cm) and every point (~5 cm).
pub fn perturb(seed: u64, poses: &mut [BaPose], points: &mut [BaPoint]) {
    let mut r = rng(seed);
    for p in poses.iter_mut().filter(|p| !p.fixed) {
        let delta = random_pose(&mut r, 0.01, 0.03);
        p.tcw = to_row_major(&(delta * from_row_major(&p.tcw)));
    }
    for x in points.iter_mut() {
        for c in x.xw.iter_mut() {
            *c += r.gen_range(-0.05..0.05);
        }
    }
}

/// `n` exact observations from `truth`; every `stereo_every`-th is stereo (0: none).
pub fn pose_scene(
    seed: u64,
    truth: &Isometry3<f64>,
    n: usize,
    stereo_every: usize,
) -> Vec<PoseObservation> {
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let xw = point_in_view(&mut r, truth);
            let p = project(truth, &xw).expect("point built in view");
            let stereo = stereo_every > 0 && i % stereo_every == 0;
            PoseObservation {
                xw: [xw.x, xw.y, xw.z],
                uv: [p[0], p[1]],
                u_r: if stereo { p[2] } else { -1.0 },
                inv_sigma2: inv_sigma2(r.gen_range(0..8)),
                outlier: false,
            }
        })
        .collect()
}

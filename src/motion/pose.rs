//! Camera motion between the two flow frames, estimated geometrically: the flow gives
//! 2D correspondences, depth lifts the source side to 3D, and EPnP inside RANSAC finds
//! the motion of the static majority (moving objects are its outliers). When that
//! fails (too few points with depth, RANSAC finds no consensus) the constant-velocity
//! prediction is used, as ORB-SLAM2's motion model would.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::flow::FlowField;
use super::{Intrinsics, MotionError};
use crate::dataset::DepthImage;
use crate::vision::{solve_pnp_ransac, PnpRansac};

/// Sampling step of the grid of flow samples for the depth-free model fits, in pixels
/// (~4800 points at 640x480).
pub const SAMPLE_STEP: u32 = 8;
/// About this many flow correspondences go into PnP, whatever the image size: six
/// degrees of freedom are fixed by far fewer, and RANSAC's cost grows with the count
/// (4800 samples took 12.8 ms of the 23 ms residual stage at 640x480; 1200, a 16 px
/// grid there, are still hundreds of inliers with people on 40% of the view).
pub const PNP_TARGET_SAMPLES: u32 = 1200;
/// Border left out of sampling: flow is least reliable there.
pub const SAMPLE_BORDER: u32 = 8;
/// RANSAC settings: a 2 px reprojection tolerance suits DIS flow accuracy.
pub const RANSAC_ITERATIONS: i32 = 100;
pub const RANSAC_REPROJECTION_PX: f32 = 2.0;
pub const RANSAC_CONFIDENCE: f64 = 0.99;
/// Fewer correspondences than this and PnP is not attempted.
pub const MIN_CORRESPONDENCES: usize = 30;
/// The consensus must hold at least this share of the samples to be trusted: with
/// moving objects covering up to ~40% of the image the static majority exceeds it.
pub const MIN_INLIER_SHARE: f64 = 0.3;
/// Fixed RANSAC seed: masks are reproducible run to run.
pub const RANSAC_SEED: i32 = 0x5f61_6d5f;

/// Where the motion estimate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionSource {
    Pnp,
    ConstantVelocity,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionEstimate {
    /// Maps points from this frame's camera into the other frame's camera.
    pub t_other_from_this: Isometry3<f64>,
    pub source: MotionSource,
    pub inliers: usize,
    pub samples: usize,
}

/// The grid step giving about [`PNP_TARGET_SAMPLES`] samples on a w x h image.
pub fn pnp_sample_step(w: u32, h: u32) -> u32 {
    let area = f64::from(w) * f64::from(h);
    ((area / f64::from(PNP_TARGET_SAMPLES)).sqrt() as u32).clamp(2, 64)
}

/// Estimates the motion from flow correspondences with depth; `prediction` is used
/// when the geometric estimate fails. `pixel` is the size of one image pixel in
/// full-resolution pixels (see `motion::scale`): the RANSAC tolerance is
/// [`RANSAC_REPROJECTION_PX`] of those, so a shrunk image does not let slow movers in.
pub fn estimate_motion(
    flow: &FlowField,
    depth: &DepthImage,
    k: &Intrinsics,
    prediction: Isometry3<f64>,
    pixel: f32,
) -> Result<MotionEstimate, MotionError> {
    let mut object = Vec::new();
    let mut image = Vec::new();
    let (w, h) = (flow.width, flow.height);
    let step = pnp_sample_step(w, h);
    let mut y = SAMPLE_BORDER;
    while y + SAMPLE_BORDER < h {
        let mut x = SAMPLE_BORDER;
        while x + SAMPLE_BORDER < w {
            let z = depth.get_pixel(x, y).0[0];
            let (fx, fy) = flow.at(x, y);
            let (u2, v2) = (x as f32 + fx, y as f32 + fy);
            if z > 0.0 && z.is_finite() && u2 >= 0.0 && v2 >= 0.0 && u2 < w as f32 && v2 < h as f32
            {
                object.push((x as f32 - k.cx as f32) / k.fx as f32 * z);
                object.push((y as f32 - k.cy as f32) / k.fy as f32 * z);
                object.push(z);
                image.push(u2);
                image.push(v2);
            }
            x += step;
        }
        y += step;
    }
    let samples = image.len() / 2;
    let fallback = MotionEstimate {
        t_other_from_this: prediction,
        source: MotionSource::ConstantVelocity,
        inliers: 0,
        samples,
    };
    if samples < MIN_CORRESPONDENCES {
        return Ok(fallback);
    }
    let ransac = PnpRansac {
        iterations: RANSAC_ITERATIONS,
        reprojection_px: RANSAC_REPROJECTION_PX / pixel.max(1.0),
        confidence: RANSAC_CONFIDENCE,
        seed: RANSAC_SEED,
    };
    let Some(sol) = solve_pnp_ransac(&object, &image, [k.fx, k.fy, k.cx, k.cy], &ransac)? else {
        return Ok(fallback);
    };
    if (sol.inliers as f64) < MIN_INLIER_SHARE * samples as f64 {
        return Ok(fallback);
    }
    let r = Matrix3::from_row_slice(&sol.rotation);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = Vector3::new(sol.translation[0], sol.translation[1], sol.translation[2]);
    Ok(MotionEstimate {
        t_other_from_this: Isometry3::from_parts(Translation3::from(t), rot),
        source: MotionSource::Pnp,
        inliers: sol.inliers,
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::rigid::rigid_target;

    #[test]
    fn recovers_camera_motion_despite_a_moving_object() {
        let k = Intrinsics {
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
        };
        let truth = Isometry3::from_parts(
            Translation3::new(0.02, -0.01, 0.03),
            UnitQuaternion::from_euler_angles(0.01, 0.015, -0.005),
        );
        let (w, h) = (640u32, 480u32);
        let depth = DepthImage::from_raw(
            w,
            h,
            (0..w * h)
                .map(|i| 1.5 + ((i % w) as f32 * 0.01).sin() * 0.5 + (i / w) as f32 * 0.002)
                .collect(),
        )
        .unwrap();
        let mut flow = FlowField::zeros(w, h);
        for y in 0..h {
            for x in 0..w {
                let (tu, tv) = rigid_target(
                    &k,
                    &truth,
                    f64::from(x),
                    f64::from(y),
                    f64::from(depth.get_pixel(x, y).0[0]),
                )
                .unwrap();
                let i = 2 * (y * w + x) as usize;
                flow.data[i] = (tu - f64::from(x)) as f32;
                flow.data[i + 1] = (tv - f64::from(y)) as f32;
                // A person-sized region (25% of the image) moving on its own.
                if (100..340).contains(&x) && (100..400).contains(&y) {
                    flow.data[i] += 6.0;
                    flow.data[i + 1] -= 2.0;
                }
            }
        }
        let est = estimate_motion(&flow, &depth, &k, Isometry3::identity(), 1.0).unwrap();
        assert_eq!(est.source, MotionSource::Pnp);
        let err = est.t_other_from_this.inverse() * truth;
        assert!(err.translation.vector.norm() < 1e-3, "{err:?}");
        assert!(err.rotation.angle() < 1e-3);
    }

    #[test]
    fn falls_back_to_the_prediction_without_depth() {
        let k = Intrinsics::guess(64, 48);
        let depth = DepthImage::from_raw(64, 48, vec![0.0; 64 * 48]).unwrap();
        let pred = Isometry3::translation(0.1, 0.0, 0.0);
        let est = estimate_motion(&FlowField::zeros(64, 48), &depth, &k, pred, 1.0).unwrap();
        assert_eq!(est.source, MotionSource::ConstantVelocity);
        assert_eq!(est.t_other_from_this, pred);
    }
}

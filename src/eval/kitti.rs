//! The KITTI odometry devkit metric (Geiger et al., `evaluate_odometry.cpp`, as published
//! with the benchmark), plus the SE(3)-aligned translation RMSE that papers print next
//! to it as "t_abs".
//!
//! Devkit definition: the ground truth's accumulated path length gives, for every
//! first frame taken every [`STEP_FRAMES`] frames and every length in [`LENGTHS_M`], the
//! first later frame whose path distance exceeds that length (segments that run past
//! the end are skipped). For each segment the error pose is
//! (est_first^-1 est_last)^-1 (gt_first^-1 gt_last); its translation norm and rotation
//! angle, divided by the length, are averaged over all segments. t_rel is reported in
//! percent, r_rel in degrees per 100 m.

use serde::Serialize;

use super::align::{align_trajectory, Alignment};
use super::ape::ape_errors;
use super::stats::Stats;
use super::{EvalError, PoseRelation};
use crate::trajectory::Trajectory;

/// Segment lengths of the devkit, metres.
pub const LENGTHS_M: [f64; 8] = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];
/// The devkit starts a segment every 10 frames.
pub const STEP_FRAMES: usize = 10;

/// The KITTI table row. Field names are the JSON keys of `sfgslam eval kitti --json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KittiResult {
    /// Mean translational drift, percent of the segment length.
    pub t_rel_percent: f64,
    /// Mean rotational drift, degrees per 100 m.
    pub r_rel_deg_per_100m: f64,
    /// Translation RMSE after a rigid Umeyama alignment, metres.
    pub t_abs_rmse_m: f64,
    /// Number of segments averaged.
    pub segments: usize,
}

/// One devkit segment error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentError {
    pub first_frame: usize,
    pub length_m: f64,
    /// Translation error per metre.
    pub t_err: f64,
    /// Rotation error, radians per metre.
    pub r_err: f64,
}

/// The devkit's per-segment errors. `gt` and `est` pair by index.
pub fn segment_errors(gt: &Trajectory, est: &Trajectory) -> Result<Vec<SegmentError>, EvalError> {
    if gt.len() != est.len() {
        return Err(EvalError::CountMismatch {
            reference: gt.len(),
            estimate: est.len(),
        });
    }
    let mut dist = Vec::with_capacity(gt.len());
    dist.push(0.0);
    for w in gt.poses.windows(2) {
        let d = (w[1].translation.vector - w[0].translation.vector).norm();
        dist.push(dist[dist.len() - 1] + d);
    }
    let mut out = Vec::new();
    for first in (0..gt.len()).step_by(STEP_FRAMES) {
        for &len in &LENGTHS_M {
            let Some(last) = (first..gt.len()).find(|&i| dist[i] > dist[first] + len) else {
                continue;
            };
            let delta_gt = gt.poses[first].inverse() * gt.poses[last];
            let delta_est = est.poses[first].inverse() * est.poses[last];
            let error = delta_est.inverse() * delta_gt;
            let r = error.rotation.to_rotation_matrix();
            let m = r.matrix();
            // The devkit's rotationError: acos of the clamped 0.5 * (trace - 1).
            let cos = (0.5 * (m[(0, 0)] + m[(1, 1)] + m[(2, 2)] - 1.0)).clamp(-1.0, 1.0);
            out.push(SegmentError {
                first_frame: first,
                length_m: len,
                t_err: error.translation.vector.norm() / len,
                r_err: cos.acos() / len,
            });
        }
    }
    Ok(out)
}

/// t_rel, r_rel (devkit) and t_abs (SE(3)-aligned translation RMSE) of `est` against `gt`.
pub fn kitti_metric(gt: &Trajectory, est: &Trajectory) -> Result<KittiResult, EvalError> {
    let segs = segment_errors(gt, est)?;
    if segs.is_empty() {
        return Err(EvalError::NoPairs(format!(
            "the ground truth path ({} poses) is shorter than the shortest KITTI segment ({} m)",
            gt.len(),
            LENGTHS_M[0]
        )));
    }
    let n = segs.len() as f64;
    let t_err = segs.iter().map(|s| s.t_err).sum::<f64>() / n;
    let r_err = segs.iter().map(|s| s.r_err).sum::<f64>() / n;
    let mut aligned = est.clone();
    align_trajectory(&mut aligned, gt, Alignment::Se3)?;
    let t_abs = Stats::from_errors(&ape_errors(gt, &aligned, PoseRelation::Trans)?)?.rmse;
    Ok(KittiResult {
        t_rel_percent: 100.0 * t_err,
        r_rel_deg_per_100m: 100.0 * r_err.to_degrees(),
        t_abs_rmse_m: t_abs,
        segments: segs.len(),
    })
}

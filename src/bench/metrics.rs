//! One run's figures, in the paper's units.
//!
//! TUM and EuRoC: APE (translation RMSE after SE(3) alignment; Sim(3) for monocular,
//! on the keyframe trajectory as ORB-SLAM2's monocular evaluation) in
//! cm, RPE over consecutive frames in cm/frame and deg/frame (RMSE). KITTI: the devkit's
//! t_rel (%) and r_rel (deg/100 m) and the SE(3)-aligned translation RMSE (m).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::manifest::SequenceFormat;
use super::BenchError;
use crate::eval::rpe::RpeOptions;
use crate::eval::stats::Stats;
use crate::eval::{align, ape, assoc, kitti, rpe, Alignment, PoseRelation};
use crate::trajectory::{Format, Trajectory};

/// What every run writes (ORB-SLAM2's file name).
pub const CAMERA_TRAJECTORY: &str = "CameraTrajectory.txt";
pub const STATS_FILE: &str = "stats.json";
/// What monocular runs are evaluated on (ORB-SLAM2's monocular examples write only it).
pub const KEYFRAME_TRAJECTORY: &str = "KeyFrameTrajectory.txt";

/// The trajectory file a run is evaluated on.
pub fn trajectory_file(monocular: bool) -> &'static str {
    if monocular {
        KEYFRAME_TRAJECTORY
    } else {
        CAMERA_TRAJECTORY
    }
}
const M_TO_CM: f64 = 100.0;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub ape_cm: Option<f64>,
    pub rpe_t_cm: Option<f64>,
    pub rpe_r_deg: Option<f64>,
    pub t_rel_percent: Option<f64>,
    pub r_rel_deg_per_100m: Option<f64>,
    pub t_abs_m: Option<f64>,
    /// Share of input frames with a pose.
    pub tracked: Option<f64>,
    /// Median tracking time per frame (the core's own clock).
    pub median_ms: Option<f64>,
    /// Frames in `stats.json`.
    #[serde(default)]
    pub frames: Option<usize>,
    /// Wall time of the whole process (reading, masks, tracking, writing), and per frame:
    /// what a user waits for, where `median_ms` is tracking alone.
    #[serde(default)]
    pub wall_s: Option<f64>,
    #[serde(default)]
    pub wall_ms_per_frame: Option<f64>,
}

impl Metrics {
    /// Records the process's wall time (from the run record).
    pub fn set_wall(&mut self, seconds: f64) {
        self.wall_s = Some(seconds);
        self.wall_ms_per_frame = self
            .frames
            .filter(|&n| n > 0)
            .map(|n| seconds * 1e3 / n as f64);
    }
}

/// Evaluates the trajectory in `run_dir` against `groundtruth`.
pub fn evaluate(
    format: SequenceFormat,
    monocular: bool,
    groundtruth: &Path,
    run_dir: &Path,
) -> Result<Metrics, BenchError> {
    let est_path = run_dir.join(trajectory_file(monocular));
    let mut m = Metrics::default();
    read_stats(&run_dir.join(STATS_FILE), &mut m);
    match format {
        SequenceFormat::Kitti => {
            let gt = Trajectory::read_kitti(groundtruth)?;
            let est = Trajectory::read_kitti(&est_path)?;
            let k = kitti::kitti_metric(&gt, &est)?;
            m.t_rel_percent = Some(k.t_rel_percent);
            m.r_rel_deg_per_100m = Some(k.r_rel_deg_per_100m);
            m.t_abs_m = Some(k.t_abs_rmse_m);
        }
        SequenceFormat::Tum | SequenceFormat::Euroc => {
            let ref_format = if format == SequenceFormat::Euroc {
                Format::Euroc
            } else {
                Format::Tum
            };
            let gt = Trajectory::read_reference(ref_format, groundtruth)?;
            let est = Trajectory::read_tum(&est_path)?;
            let (gt, mut est) = assoc::associate(&gt, &est, assoc::DEFAULT_T_MAX_DIFF, 0.0)?;
            let mode = if monocular {
                Alignment::Sim3
            } else {
                Alignment::Se3
            };
            align::align_trajectory(&mut est, &gt, mode)?;
            let rmse = |e: Vec<f64>| Stats::from_errors(&e).map(|s| s.rmse);
            m.ape_cm = Some(rmse(ape::ape_errors(&gt, &est, PoseRelation::Trans)?)? * M_TO_CM);
            let opts = RpeOptions::default();
            m.rpe_t_cm =
                Some(rmse(rpe::rpe_errors(&gt, &est, PoseRelation::Trans, &opts)?.0)? * M_TO_CM);
            m.rpe_r_deg = Some(rmse(
                rpe::rpe_errors(&gt, &est, PoseRelation::Angle, &opts)?.0,
            )?);
        }
    }
    Ok(m)
}

/// The estimate associated with the reference by stamps and aligned to it (SE(3);
/// Sim(3) for monocular), with the matching reference poses.
pub fn aligned(
    reference: &Trajectory,
    estimate: &Trajectory,
    monocular: bool,
) -> Result<(Trajectory, Trajectory), BenchError> {
    let (gt, mut est) = assoc::associate(reference, estimate, assoc::DEFAULT_T_MAX_DIFF, 0.0)?;
    let mode = if monocular {
        Alignment::Sim3
    } else {
        Alignment::Se3
    };
    align::align_trajectory(&mut est, &gt, mode)?;
    Ok((gt, est))
}

/// Tracking share and median time from `stats.json` when the run wrote one: either a
/// list of per-frame records or an object with a `frames` list; each record may carry
/// `ms` and `state` (tracked when it is "ok"/"OK" or a number 2, ORB-SLAM2's OK).
fn read_stats(path: &Path, m: &mut Metrics) {
    let Ok(text) = std::fs::read_to_string(path) else {
        return;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return;
    };
    let frames = v.get("frames").unwrap_or(&v);
    let Some(frames) = frames.as_array() else {
        return;
    };
    let mut ms: Vec<f64> = frames
        .iter()
        .filter_map(|f| f.get("ms").and_then(|x| x.as_f64()))
        .collect();
    ms.sort_by(f64::total_cmp);
    m.median_ms = ms.get(ms.len() / 2).copied();
    let tracked = frames
        .iter()
        .filter(|f| match f.get("state") {
            Some(serde_json::Value::String(s)) => s.eq_ignore_ascii_case("ok"),
            Some(serde_json::Value::Number(n)) => n.as_i64() == Some(2),
            _ => false,
        })
        .count();
    if !frames.is_empty() {
        m.tracked = Some(tracked as f64 / frames.len() as f64);
        m.frames = Some(frames.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn tum_run_is_scored_in_cm() {
        let dir = tempfile::tempdir().unwrap();
        let mut gt = Trajectory::default();
        let mut est = Trajectory::default();
        for i in 0..50 {
            let t = i as f64 / 30.0;
            let a = i as f64 * std::f64::consts::TAU / 50.0;
            let (x, y) = (a.cos(), a.sin());
            gt.push(
                t,
                Isometry3::from_parts(Translation3::new(x, y, 0.0), UnitQuaternion::identity()),
            );
            // A 2 cm offset in z on every other pose: alignment removes the 1 cm mean,
            // leaving +-1 cm (APE rmse 1 cm) and +-2 cm steps (RPE rmse 2 cm/frame).
            let off = if i % 2 == 0 { 0.02 } else { 0.0 };
            est.push(
                t,
                Isometry3::from_parts(Translation3::new(x, y, off), UnitQuaternion::identity()),
            );
        }
        gt.write_tum(&dir.path().join("gt.txt")).unwrap();
        est.write_tum(&dir.path().join(CAMERA_TRAJECTORY)).unwrap();
        std::fs::write(dir.path().join(STATS_FILE), r#"{"frames":[{"ms":3.0,"state":"ok"},{"ms":5.0,"state":"lost"},{"ms":4.0,"state":"ok"}]}"#).unwrap();
        let m = evaluate(
            SequenceFormat::Tum,
            false,
            &dir.path().join("gt.txt"),
            dir.path(),
        )
        .unwrap();
        assert!((m.ape_cm.unwrap() - 1.0).abs() < 1e-6, "{m:?}");
        assert!((m.rpe_t_cm.unwrap() - 2.0).abs() < 1e-6, "{m:?}");
        assert_eq!(m.median_ms, Some(4.0));
        assert!((m.tracked.unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }
}

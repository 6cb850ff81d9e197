//! Trajectory evaluation that reproduces evo and the KITTI odometry devkit.
//!
//! People compare SLAM results with `evo_ape`, `evo_rpe` and the KITTI devkit; a table
//! printed by this crate is only trusted if it agrees with those tools digit for digit.
//! So each step follows the published behaviour of those tools:
//!
//! - [`assoc`]: evo's nearest-stamp association (`--t_max_diff`, default 0.01 s);
//! - [`align`]: Umeyama's least-squares SE(3) / Sim(3) / scale-only alignment, applied
//!   to the estimate (scale first, then the rigid part, as evo does);
//! - [`ape`] and [`rpe`]: per-pose / per-pair errors for a [`PoseRelation`], with evo's
//!   pair selection (`--delta`, `--delta_unit`, `--all_pairs`, pairs taken from the
//!   estimate);
//! - [`stats`]: rmse, mean, median, population std, min, max, sse (numpy's definitions);
//! - [`kitti`]: the devkit's t_rel / r_rel over 100..800 m segments plus the SE(3)-aligned
//!   translation RMSE;
//! - [`plot`]: a PNG of both trajectories seen from above;
//! - [`masks`]: motion masks against per-object ground truth (synthetic sequences).
//!
//! Typical use:
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use sfgslam::eval::{ape, assoc, align, stats::Stats, PoseRelation, Alignment};
//! use sfgslam::trajectory::Trajectory;
//! let gt = Trajectory::read_tum("gt.txt".as_ref())?;
//! let est = Trajectory::read_tum("est.txt".as_ref())?;
//! let (gt, mut est) = assoc::associate(&gt, &est, assoc::DEFAULT_T_MAX_DIFF, 0.0)?;
//! align::align_trajectory(&mut est, &gt, Alignment::Se3)?;
//! let s = Stats::from_errors(&ape::ape_errors(&gt, &est, PoseRelation::Trans)?)?;
//! println!("APE rmse {} m", s.rmse);
//! # Ok(()) }
//! ```

pub mod align;
pub mod ape;
pub mod assoc;
pub mod kitti;
pub mod masks;
pub mod plot;
pub mod rpe;
pub mod stats;

pub use align::Alignment;

use nalgebra::Matrix3;

use crate::trajectory::Pose;

/// Failures of an evaluation; each says what to change.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(
        "no overlapping time stamps: no pose of the shorter trajectory has a partner within \
         {max_diff} s (time offset {offset} s); check that both files use the same clock"
    )]
    NoOverlap { max_diff: f64, offset: f64 },
    #[error(
        "pose count mismatch: reference has {reference} poses, estimate has {estimate} \
         (KITTI files pair poses by line: the estimate needs one pose per ground-truth line)"
    )]
    CountMismatch { reference: usize, estimate: usize },
    #[error("alignment impossible: {0}")]
    Degenerate(String),
    #[error("{0}")]
    NoPairs(String),
    #[error("no errors to summarise (empty selection)")]
    Empty,
    #[error("plot {path}: {message}")]
    Plot {
        path: std::path::PathBuf,
        message: String,
    },
}

/// What part of a pose error is measured (evo's `--pose_relation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PoseRelation {
    /// Translation part, metres (evo `trans_part`).
    Trans,
    /// Rotation part: Frobenius norm of R - I, unitless (evo `rot_part`).
    Rot,
    /// Rotation angle in degrees (evo `angle_deg`).
    Angle,
    /// Full transformation: Frobenius norm of E - I, unitless (evo `full`).
    Full,
}

impl PoseRelation {
    /// The unit of the raw error values, for tables and JSON.
    pub fn unit(self) -> &'static str {
        match self {
            PoseRelation::Trans => "m",
            PoseRelation::Angle => "deg",
            PoseRelation::Rot | PoseRelation::Full => "unitless",
        }
    }

    /// The error of a relative pose `e` that would be the identity for a perfect estimate.
    pub fn error_of(self, e: &Pose) -> f64 {
        let r = e.rotation.to_rotation_matrix().into_inner();
        let t = e.translation.vector;
        match self {
            PoseRelation::Trans => t.norm(),
            PoseRelation::Rot => (r - Matrix3::identity()).norm(),
            PoseRelation::Angle => e.rotation.angle().to_degrees(),
            PoseRelation::Full => {
                ((r - Matrix3::identity()).norm_squared() + t.norm_squared()).sqrt()
            }
        }
    }
}

//! Motion removal, the paper's section III: per frame t, a mask of the moving objects.
//!
//! - [`semantic`]: instance masks of potentially moving classes (eq. 1), from a
//!   [`semantic::Segmenter`] backend (embedded NanoDet + person segmentation, a folder of
//!   precomputed masks, or users' Mask R-CNN / YOLO-seg exports in [`crate::infer`]).
//! - [`flow`] and [`rigid`]: the full optical flow against the rigid flow
//!   `K T D K^-1 p - p` that depth and camera motion ([`pose`]) predict (eq. 2); the
//!   residual normalised by its maximum (eq. 3) is split by [`kmeans`] (eq. 4).
//! - [`fusion`]: an instance is moving when at least `r_th` of its pixels are in the flow
//!   mask (eqs. 5-6); the variants `semantic`, `flow` and `semantic-flow`.
//! - [`tracks`]: the decision made on instance tracks over time (flow-warped
//!   association, a moving probability per track, missed-detection compensation, movers
//!   of unknown class), so that a pause, a turn or a detector dropout does not unmask a
//!   walker.
//! - [`scale`]: the working resolution of the per-pixel stages (the networks see the
//!   full frame).
//! - [`pipeline`]: all of it per frame; [`thread`] runs it in front of tracking, with a
//!   bounded queue; [`schedule`] spaces the networks' runs; [`stereo`] gives stereo runs
//!   their depth.

pub mod flow;
pub mod fusion;
pub mod instances;
pub mod kmeans;
pub mod pipeline;
pub mod pose;
pub mod rigid;
pub mod scale;
pub mod schedule;
pub mod semantic;
pub mod stereo;
pub mod thread;
pub mod tracks;

use std::path::PathBuf;

pub use fusion::{MaskConfig, Variant};
pub use instances::InstanceMap;

/// Pinhole intrinsics of the (undistorted or rectified) image the masks are made for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The pinhole part of an ORB-SLAM2 settings file (`Camera.fx fy cx cy`).
    pub fn from_settings(settings: &crate::settings::Settings) -> Self {
        Self {
            fx: settings.camera.fx,
            fy: settings.camera.fy,
            cx: settings.camera.cx,
            cy: settings.camera.cy,
        }
    }

    /// K as a matrix.
    pub fn matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// The default for footage without settings: fx = fy = image width, centred.
    pub fn guess(width: u32, height: u32) -> Self {
        Self {
            fx: f64::from(width),
            fy: f64::from(width),
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("image size mismatch: {0}")]
    Size(String),
    #[error(transparent)]
    Infer(#[from] crate::infer::InferError),
    #[error("OpenCV: {0}")]
    Vision(#[from] crate::vision::VisionError),
    #[error("unknown {what} {value:?} (expected one of: {expected})")]
    Unknown {
        what: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("motion pipeline thread stopped: {0}")]
    Pipeline(String),
}

//! sfgslam: ORB-SLAM2 with semantic flow-guided motion removal.
//!
//! A frame travels one way through the crate:
//! [`dataset`] reader -> frame (images, depth, stamp) -> [`motion`] pipeline thread
//! (flow, depth, pose, instances -> mask) -> [`bridge`] -> the C++ core in `cpp/`
//! ([`slam`]: `System::Track*`, keypoints flagged by the mask) -> [`trajectory`] and
//! per-frame stats -> [`eval`] and [`bench`] tables. [`synth`] renders the dynamic
//! test scenes; [`infer`] holds the ONNX Runtime backends.

pub mod bench;
pub mod bridge;
pub mod cli;
pub mod dataset;
pub mod eval;
pub mod infer;
pub mod motion;
pub mod settings;
pub mod slam;
pub mod synth;
pub mod trajectory;
pub mod vision;

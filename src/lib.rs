//! sfgslam: ORB-SLAM2 with semantic flow-guided motion removal.
//!
//! A frame travels one way through the crate:
//! [`dataset`] reader -> [`motion`] (flow, depth, pose, instances -> mask) ->
//! [`bridge`] -> the C++ core in `cpp/` (`System::Track*`, keypoints flagged by
//! the mask) -> [`trajectory`] and per-frame stats -> [`eval`] and [`bench`] tables.

pub mod bridge;
pub mod cli;
pub mod infer;

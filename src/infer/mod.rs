//! Neural-network backends on ONNX Runtime, loaded at run time (`load-dynamic`), so
//! that the crate builds without the runtime and a missing library is a clear error
//! instead of a panic inside `ort`.
//!
//! The embedded default ([`EmbeddedSegmenter`]: NanoDet + person segmentation) ships
//! with the crate; the adapters read the ONNX exports users have of Mask R-CNN,
//! YOLO-seg, RAFT / PWC-style flow and monocular depth networks.

pub mod adapter_io;
pub mod depth_onnx;
pub mod embedded;
pub mod flow_onnx;
pub mod maskrcnn;
pub mod movenet;
pub mod nanodet;
pub mod person_seg;
pub mod resample;
pub mod runtime;
pub mod rvm;
pub mod yolo_seg;

pub use embedded::EmbeddedSegmenter;
pub use person_seg::PersonSegmenter;
pub use runtime::{load_session, InferError};

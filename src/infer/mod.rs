//! Neural-network backends on ONNX Runtime, loaded at run time (`load-dynamic`), so
//! that the crate builds without the runtime and a missing library is a clear error
//! instead of a panic inside `ort`.

pub mod person_seg;
pub mod runtime;

pub use person_seg::PersonSegmenter;
pub use runtime::{load_session, InferError};

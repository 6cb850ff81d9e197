//! Dataset readers (to be written; video only for now).
pub mod video;

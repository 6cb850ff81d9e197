//! The only place where Rust meets the C++ core: one `#[cxx::bridge]` per file, plain
//! data across, no logic.
//!
//! Each bridge lives in its own file so that editing any other Rust module does not
//! make `cxx-build` regenerate and recompile the C++ side (`build.rs` watches only
//! these files and `cpp/`).

pub mod features;
pub mod geometry;
pub mod optim;
pub mod system;
pub mod vocab;

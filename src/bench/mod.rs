//! `sfgslam bench`: sequences x variants x repeats, each run a separate process, N at
//! a time, evaluated into the paper's tables.
//!
//! - [`manifest`]: the TOML file listing sequences (path, format, settings, ground
//!   truth) and variants, expanded into a plan of runs, each with a key over its inputs,
//!   its variant and the build, so finished runs are kept and skipped on a rerun;
//! - [`runner`]: runs the plan in parallel with a progress bar, or emits a Slurm array;
//! - [`metrics`]: one run's figures (TUM / EuRoC: APE cm, RPE cm/frame and deg/frame;
//!   KITTI: t_rel %, r_rel deg/100 m, t_abs m);
//! - [`report`]: `results.csv`, `results.json`, the Markdown table (median over repeats,
//!   best per row in bold) and per-sequence trajectory plots.

pub mod manifest;
pub mod metrics;
pub mod report;
pub mod runner;

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{path}: {message}")]
    Manifest { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("run {run}: {message}")]
    Run { run: String, message: String },
    #[error(transparent)]
    Eval(#[from] crate::eval::EvalError),
    #[error(transparent)]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
}

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> BenchError + '_ {
    move |source| BenchError::Io {
        path: path.to_path_buf(),
        source,
    }
}

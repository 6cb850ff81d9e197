//! Shared by the end-to-end SLAM tests: per-frame translation errors of a TUM trajectory
//! file against the ground truth after one alignment, and their RMSE.
//! Each test crate uses a subset of these helpers.
#![allow(dead_code)]

use std::path::Path;

use sfgslam::eval::align::{align_trajectory, Alignment};
use sfgslam::eval::ape::ape_errors;
use sfgslam::eval::assoc::associate;
use sfgslam::eval::PoseRelation;
use sfgslam::trajectory::Trajectory;

/// Stamps of the associated estimates and their errors (m) after aligning the whole file.
pub fn aligned_errors(gt: &Path, est: &Path, alignment: Alignment) -> (Vec<f64>, Vec<f64>) {
    let gt = Trajectory::read_tum(gt).unwrap();
    let est = Trajectory::read_tum(est).unwrap();
    let (r, mut e) = associate(&gt, &est, 0.01, 0.0).unwrap();
    align_trajectory(&mut e, &r, alignment).unwrap();
    let errs = ape_errors(&r, &e, PoseRelation::Trans).unwrap();
    (e.stamps.clone(), errs)
}

pub fn rmse(errs: &[f64]) -> f64 {
    (errs.iter().map(|x| x * x).sum::<f64>() / errs.len() as f64).sqrt()
}

/// ATE RMSE (m) of a TUM trajectory file after the given alignment.
pub fn ate_rmse(gt: &Path, est: &Path, alignment: Alignment) -> f64 {
    rmse(&aligned_errors(gt, est, alignment).1)
}

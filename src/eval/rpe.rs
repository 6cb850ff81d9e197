//! Relative pose error: for pose pairs (i, j) chosen on the estimate, the error of the
//! estimated motion against the reference motion, E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)
//! (Q reference, P estimate; the TUM RGB-D benchmark's notation, as evo computes it).
//!
//! Pair selection follows evo's `id_pairs_from_delta`:
//! - frames: consecutive pairs (0, d), (d, 2d), ...; with `all_pairs` every (i, i + d);
//! - metres: consecutive pairs where the path travelled since the last chosen index
//!   reaches `delta`; with `all_pairs` for each i the j whose path distance from i is
//!   closest to `delta`, kept within `delta * rel_tol`;
//! - degrees / radians: the same with the accumulated rotation angle; with `all_pairs`
//!   every j whose direct angle to i is within `delta +- delta * rel_tol`;
//! - seconds (not in evo): like metres, with elapsed time instead of path length.

use super::{EvalError, PoseRelation};
use crate::trajectory::Trajectory;

/// evo's default `--delta_tol` (relative tolerance in all-pairs mode).
pub const DEFAULT_REL_TOL: f64 = 0.1;

/// Index pairs (i, j), i < j, of poses compared.
pub type IdPairs = Vec<(usize, usize)>;

/// The unit of `--delta`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DeltaUnit {
    /// Frames (poses).
    #[value(name = "f")]
    Frames,
    /// Metres of path.
    #[value(name = "m")]
    Meters,
    /// Seconds of elapsed time.
    #[value(name = "s")]
    Seconds,
    /// Degrees of rotation.
    #[value(name = "d")]
    Degrees,
    /// Radians of rotation.
    #[value(name = "r")]
    Radians,
}

impl DeltaUnit {
    /// Short unit name for tables.
    pub fn short(self) -> &'static str {
        match self {
            DeltaUnit::Frames => "frame",
            DeltaUnit::Meters => "m",
            DeltaUnit::Seconds => "s",
            DeltaUnit::Degrees => "deg",
            DeltaUnit::Radians => "rad",
        }
    }
}

/// How pairs are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpeOptions {
    pub delta: f64,
    pub unit: DeltaUnit,
    pub all_pairs: bool,
    pub rel_tol: f64,
}

impl Default for RpeOptions {
    /// evo's defaults: one frame, consecutive pairs.
    fn default() -> Self {
        RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Frames,
            all_pairs: false,
            rel_tol: DEFAULT_REL_TOL,
        }
    }
}

/// Index pairs on `traj` for `opts`; fails if none (delta too large) or delta invalid.
pub fn id_pairs(traj: &Trajectory, opts: &RpeOptions) -> Result<IdPairs, EvalError> {
    let n = traj.len();
    if !(opts.delta.is_finite() && opts.delta > 0.0) {
        return Err(EvalError::NoPairs(format!(
            "delta must be a positive number, got {}",
            opts.delta
        )));
    }
    let tol = opts.delta * opts.rel_tol;
    let pairs = match opts.unit {
        DeltaUnit::Frames => {
            if opts.delta.fract() != 0.0 {
                return Err(EvalError::NoPairs(format!(
                    "delta must be an integer number of frames, got {}",
                    opts.delta
                )));
            }
            let d = opts.delta as usize;
            if opts.all_pairs {
                (0..n).filter(|i| i + d < n).map(|i| (i, i + d)).collect()
            } else {
                let ids: Vec<usize> = (0..n).step_by(d).collect();
                ids.windows(2).map(|w| (w[0], w[1])).collect()
            }
        }
        DeltaUnit::Meters => {
            let steps: Vec<f64> = traj
                .poses
                .windows(2)
                .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
                .collect();
            accumulated_pairs(&steps, opts.delta, tol, opts.all_pairs)
        }
        DeltaUnit::Seconds => {
            let steps: Vec<f64> = traj.stamps.windows(2).map(|w| w[1] - w[0]).collect();
            accumulated_pairs(&steps, opts.delta, tol, opts.all_pairs)
        }
        DeltaUnit::Degrees | DeltaUnit::Radians => {
            let to_rad = if opts.unit == DeltaUnit::Degrees {
                std::f64::consts::PI / 180.0
            } else {
                1.0
            };
            let (delta, tol) = (opts.delta * to_rad, tol * to_rad);
            if delta > std::f64::consts::PI {
                return Err(EvalError::NoPairs(
                    "delta angle must be within [0, 180] deg".into(),
                ));
            }
            let angle =
                |i: usize, j: usize| traj.poses[i].rotation.angle_to(&traj.poses[j].rotation);
            if opts.all_pairs {
                let mut pairs = Vec::new();
                for i in 0..n.saturating_sub(1) {
                    for j in i + 1..n {
                        let a = angle(i, j);
                        if (delta - tol..=delta + tol).contains(&a) {
                            pairs.push((i, j));
                        }
                    }
                }
                pairs
            } else {
                let steps: Vec<f64> = (1..n).map(|j| angle(j - 1, j)).collect();
                accumulated_pairs(&steps, delta, tol, false)
            }
        }
    };
    if pairs.is_empty() {
        return Err(EvalError::NoPairs(format!(
            "delta = {} {} produced no pose pairs among {n} poses: try a smaller delta",
            opts.delta,
            opts.unit.short()
        )));
    }
    Ok(pairs)
}

/// Pairs by an accumulated quantity whose increments are `steps[k]` (pose k to k + 1).
fn accumulated_pairs(steps: &[f64], delta: f64, tol: f64, all_pairs: bool) -> Vec<(usize, usize)> {
    if all_pairs {
        let mut acc = Vec::with_capacity(steps.len() + 1);
        acc.push(0.0);
        for s in steps {
            acc.push(acc[acc.len() - 1] + s);
        }
        let mut pairs = Vec::new();
        for i in 0..acc.len().saturating_sub(1) {
            // The j > i whose accumulated distance from i is closest to delta (first on ties).
            let mut best = i + 1;
            for j in i + 1..acc.len() {
                if ((acc[j] - acc[i]) - delta).abs() < ((acc[best] - acc[i]) - delta).abs() {
                    best = j;
                }
            }
            if ((acc[best] - acc[i]) - delta).abs() <= tol {
                pairs.push((i, best));
            }
        }
        pairs
    } else {
        let mut pairs = Vec::new();
        let mut start = 0;
        let mut acc = 0.0;
        for (k, s) in steps.iter().enumerate() {
            acc += s;
            if acc >= delta {
                pairs.push((start, k + 1));
                start = k + 1;
                acc = 0.0;
            }
        }
        pairs
    }
}

/// Errors per pair, and the pairs, of the (associated, aligned) trajectories. Pairs are
/// chosen on the estimate, as evo does by default.
pub fn rpe_errors(
    reference: &Trajectory,
    estimate: &Trajectory,
    relation: PoseRelation,
    opts: &RpeOptions,
) -> Result<(Vec<f64>, IdPairs), EvalError> {
    if reference.len() != estimate.len() {
        return Err(EvalError::CountMismatch {
            reference: reference.len(),
            estimate: estimate.len(),
        });
    }
    let pairs = id_pairs(estimate, opts)?;
    let q = &reference.poses;
    let p = &estimate.poses;
    let errors = pairs
        .iter()
        .map(|&(i, j)| {
            let q_rel = q[i].inverse() * q[j];
            let p_rel = p[i].inverse() * p[j];
            relation.error_of(&(q_rel.inverse() * p_rel))
        })
        .collect();
    Ok((errors, pairs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3};

    fn line(n: usize, step: f64) -> Trajectory {
        let mut t = Trajectory::default();
        for i in 0..n {
            t.push(
                0.1 * i as f64,
                Isometry3::from_parts(
                    Translation3::new(step * i as f64, 0.0, 0.0),
                    Default::default(),
                ),
            );
        }
        t
    }

    #[test]
    fn pair_selection() {
        let t = line(7, 0.4);
        let f2 = RpeOptions {
            delta: 2.0,
            ..Default::default()
        };
        assert_eq!(id_pairs(&t, &f2).unwrap(), vec![(0, 2), (2, 4), (4, 6)]);
        let all = RpeOptions {
            all_pairs: true,
            ..f2
        };
        assert_eq!(id_pairs(&t, &all).unwrap().len(), 5);
        let m1 = RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Meters,
            ..Default::default()
        };
        // 0.4 + 0.4 + 0.4 = 1.2 >= 1 after three steps.
        assert_eq!(id_pairs(&t, &m1).unwrap(), vec![(0, 3), (3, 6)]);
        let s = RpeOptions {
            delta: 0.25,
            unit: DeltaUnit::Seconds,
            ..Default::default()
        };
        assert_eq!(id_pairs(&t, &s).unwrap(), vec![(0, 3), (3, 6)]);
        let big = RpeOptions {
            delta: 100.0,
            unit: DeltaUnit::Meters,
            ..Default::default()
        };
        assert!(id_pairs(&t, &big).is_err());
    }

    #[test]
    fn scaled_motion_error() {
        let r = line(4, 1.0);
        let e = line(4, 1.5);
        let (err, _) = rpe_errors(&r, &e, PoseRelation::Trans, &RpeOptions::default()).unwrap();
        assert!(err.iter().all(|x| (x - 0.5).abs() < 1e-12));
    }
}

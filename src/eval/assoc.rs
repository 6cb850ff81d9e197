//! Time association of two trajectories, as evo's `associate_trajectories` behaves.
//!
//! evo walks the trajectory with fewer poses and gives each of its stamps the nearest
//! stamp of the other (after adding the offset to the second trajectory's stamps),
//! keeping the pair when they are at most `max_diff` apart. A pose of the longer
//! trajectory may be used twice. On a tie the earlier stamp wins. When the longer
//! trajectory's stamps are not sorted the nearest is found by a linear scan (first
//! minimum), otherwise by binary search.

use super::EvalError;
use crate::trajectory::Trajectory;

/// evo's default `--t_max_diff`, seconds.
pub const DEFAULT_T_MAX_DIFF: f64 = 0.01;

/// Indices `(i1, i2)` of matching stamps: for each stamp of `stamps_1` (in order) the
/// nearest of `stamps_2 + offset_2`, if it is within `max_diff`.
pub fn matching_time_indices(
    stamps_1: &[f64],
    stamps_2: &[f64],
    max_diff: f64,
    offset_2: f64,
) -> (Vec<usize>, Vec<usize>) {
    let s2: Vec<f64> = stamps_2.iter().map(|t| t + offset_2).collect();
    let mut out1 = Vec::new();
    let mut out2 = Vec::new();
    if s2.is_empty() {
        return (out1, out2);
    }
    let sorted = s2.windows(2).all(|w| w[1] >= w[0]);
    for (i1, &t1) in stamps_1.iter().enumerate() {
        let best = if sorted {
            nearest_sorted(&s2, t1, max_diff)
        } else {
            nearest_linear(&s2, t1, max_diff)
        };
        if let Some(i2) = best {
            out1.push(i1);
            out2.push(i2);
        }
    }
    (out1, out2)
}

fn nearest_linear(s2: &[f64], t1: f64, max_diff: f64) -> Option<usize> {
    let mut best = 0;
    for (i, t) in s2.iter().enumerate() {
        if (t - t1).abs() < (s2[best] - t1).abs() {
            best = i;
        }
    }
    ((s2[best] - t1).abs() <= max_diff).then_some(best)
}

fn nearest_sorted(s2: &[f64], t1: f64, max_diff: f64) -> Option<usize> {
    let last = s2.len() - 1;
    if t1 < s2[0] - max_diff || t1 > s2[last] + max_diff {
        return None;
    }
    // First index whose stamp is greater than t1 (numpy searchsorted, side "right").
    let upper = s2.partition_point(|&t| t <= t1).min(last);
    let diff_ub = s2[upper] - t1;
    let diff_lb = if upper > 0 {
        t1 - s2[upper - 1]
    } else {
        f64::INFINITY
    };
    if diff_ub <= max_diff && diff_ub < diff_lb {
        Some(upper)
    } else if diff_lb <= max_diff && diff_lb <= diff_ub {
        Some(upper - 1)
    } else {
        None
    }
}

/// Synchronised copies of `(traj_1, traj_2)` with equal length; `offset_2` is added to
/// the second trajectory's stamps for matching only. Fails when nothing matches.
pub fn associate(
    traj_1: &Trajectory,
    traj_2: &Trajectory,
    max_diff: f64,
    offset_2: f64,
) -> Result<(Trajectory, Trajectory), EvalError> {
    let second_longer = traj_2.len() > traj_1.len();
    let (short, long, offset) = if second_longer {
        (traj_1, traj_2, offset_2)
    } else {
        (traj_2, traj_1, -offset_2)
    };
    let (ids_short, ids_long) =
        matching_time_indices(&short.stamps, &long.stamps, max_diff, offset);
    if ids_short.is_empty() {
        return Err(EvalError::NoOverlap {
            max_diff,
            offset: offset_2,
        });
    }
    let short = short.select(&ids_short);
    let long = long.select(&ids_long);
    Ok(if second_longer {
        (short, long)
    } else {
        (long, short)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_within_max_diff_ties_to_earlier() {
        let (a, b) =
            matching_time_indices(&[0.0, 1.0, 2.005, 5.0], &[0.004, 1.0, 2.0, 2.01], 0.01, 0.0);
        assert_eq!(a, vec![0, 1, 2]);
        // 2.005 is 0.005 from both 2.0 and 2.01: the earlier one wins.
        assert_eq!(b, vec![0, 1, 2]);
        // Unsorted second list: same answer by linear search.
        let (a2, b2) = matching_time_indices(&[1.0, 2.005], &[2.01, 1.0, 2.0], 0.01, 0.0);
        assert_eq!(a2, vec![0, 1]);
        assert_eq!(b2, vec![1, 0]);
        let (a3, _) = matching_time_indices(&[10.0], &[0.0, 1.0], 0.01, 9.0);
        assert_eq!(a3, vec![0]);
    }
}

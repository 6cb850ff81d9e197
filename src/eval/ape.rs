//! Absolute pose error: for every associated pose the error of the estimate against the
//! reference. The translation relation is the distance between positions; the others
//! use E = P_est^-1 * P_ref (evo's `ape_base`, the Kuemmerle et al. notation).

use super::{EvalError, PoseRelation};
use crate::trajectory::Trajectory;

/// One error per pose pair of the (associated, aligned) trajectories.
pub fn ape_errors(
    reference: &Trajectory,
    estimate: &Trajectory,
    relation: PoseRelation,
) -> Result<Vec<f64>, EvalError> {
    if reference.len() != estimate.len() {
        return Err(EvalError::CountMismatch {
            reference: reference.len(),
            estimate: estimate.len(),
        });
    }
    Ok(reference
        .poses
        .iter()
        .zip(&estimate.poses)
        .map(|(r, e)| match relation {
            PoseRelation::Trans => (e.translation.vector - r.translation.vector).norm(),
            _ => relation.error_of(&(e.inverse() * r)),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn known_offsets() {
        let mut r = Trajectory::default();
        let mut e = Trajectory::default();
        for i in 0..3 {
            r.push(i as f64, Isometry3::identity());
            e.push(
                i as f64,
                Isometry3::from_parts(
                    Translation3::new(0.0, 3.0, 4.0),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1 * i as f64),
                ),
            );
        }
        assert_eq!(
            ape_errors(&r, &e, PoseRelation::Trans).unwrap(),
            vec![5.0; 3]
        );
        let a = ape_errors(&r, &e, PoseRelation::Angle).unwrap();
        assert!((a[2] - 0.2f64.to_degrees()).abs() < 1e-9);
        e.poses.pop();
        assert!(ape_errors(&r, &e, PoseRelation::Trans).is_err());
    }
}

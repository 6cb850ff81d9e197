//! Umeyama's least-squares similarity between point sets (IEEE PAMI 1991), used as evo
//! uses it: the estimate's positions are fitted onto the reference's, then the estimate
//! is scaled (translations only: its rotations stay rotations) and moved rigidly.

use nalgebra::{Isometry3, Matrix3, Translation3, Vector3};

use super::EvalError;
use crate::trajectory::Trajectory;

/// Which alignment `--align` / `--correct-scale` ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alignment {
    /// Compare as given.
    None,
    /// Rigid SE(3) (`--align`).
    Se3,
    /// Similarity Sim(3) (`--align --correct-scale`).
    Sim3,
    /// Scale only (`--correct-scale` alone).
    Scale,
}

impl Alignment {
    /// The alignment evo applies for its two flags.
    pub fn from_flags(align: bool, correct_scale: bool) -> Alignment {
        match (align, correct_scale) {
            (false, false) => Alignment::None,
            (true, false) => Alignment::Se3,
            (true, true) => Alignment::Sim3,
            (false, true) => Alignment::Scale,
        }
    }
}

/// y ~= scale * rotation * x + translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
    pub scale: f64,
}

/// Least-squares `Similarity` taking points `x` onto `y` (scale 1 unless `with_scale`).
/// Fails on unequal lengths or when the cross-covariance has rank < 2 (all points on a
/// line or one point), where the rotation is not determined.
pub fn umeyama(
    x: &[Vector3<f64>],
    y: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Similarity, EvalError> {
    if x.len() != y.len() || x.is_empty() {
        return Err(EvalError::Degenerate(format!(
            "need equally many points on both sides, got {} and {}",
            x.len(),
            y.len()
        )));
    }
    let n = x.len() as f64;
    let mean_x = x.iter().sum::<Vector3<f64>>() / n;
    let mean_y = y.iter().sum::<Vector3<f64>>() / n;
    let sigma_x = x.iter().map(|p| (p - mean_x).norm_squared()).sum::<f64>() / n;
    let mut cov = Matrix3::zeros();
    for (px, py) in x.iter().zip(y) {
        cov += (py - mean_y) * (px - mean_x).transpose();
    }
    cov /= n;
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(EvalError::Degenerate("SVD did not converge".into()));
    };
    let d = svd.singular_values;
    // evo / Umeyama: the rank must be at least m - 1 = 2 (singular values above eps).
    if d.iter().filter(|&&s| s > f64::EPSILON).count() < 2 {
        return Err(EvalError::Degenerate(
            "degenerate covariance rank (the positions lie on a line or a point)".into(),
        ));
    }
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        // Reflection: flip the axis of the smallest singular value (Kabsch).
        s[(2, 2)] = -1.0;
    }
    let rotation = u * s * v_t;
    let scale = if with_scale {
        (d[0] * s[(0, 0)] + d[1] * s[(1, 1)] + d[2] * s[(2, 2)]) / sigma_x
    } else {
        1.0
    };
    let translation = mean_y - scale * (rotation * mean_x);
    Ok(Similarity {
        rotation,
        translation,
        scale,
    })
}

/// Aligns `estimate` onto `reference` (equal length, already associated) in place and
/// returns the similarity used (identity for [`Alignment::None`]).
pub fn align_trajectory(
    estimate: &mut Trajectory,
    reference: &Trajectory,
    mode: Alignment,
) -> Result<Similarity, EvalError> {
    let identity = Similarity {
        rotation: Matrix3::identity(),
        translation: Vector3::zeros(),
        scale: 1.0,
    };
    if mode == Alignment::None {
        return Ok(identity);
    }
    let sim = umeyama(
        &estimate.positions(),
        &reference.positions(),
        mode != Alignment::Se3,
    )?;
    for p in &mut estimate.poses {
        p.translation.vector *= sim.scale;
    }
    if mode == Alignment::Scale {
        return Ok(Similarity {
            scale: sim.scale,
            ..identity
        });
    }
    let rigid = Isometry3::from_parts(
        Translation3::from(sim.translation),
        crate::trajectory::quaternion_from_matrix(&sim.rotation),
    );
    for p in &mut estimate.poses {
        *p = rigid * *p;
    }
    Ok(sim)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn recovers_a_known_similarity() {
        let rot = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let t = Vector3::new(1.0, -2.0, 0.5);
        let x: Vec<Vector3<f64>> = (0..20)
            .map(|i| {
                let f = i as f64;
                Vector3::new(f.sin(), (0.7 * f).cos(), 0.1 * f)
            })
            .collect();
        let y: Vec<Vector3<f64>> = x.iter().map(|p| 2.5 * (rot * p) + t).collect();
        let s = umeyama(&x, &y, true).unwrap();
        assert!((s.scale - 2.5).abs() < 1e-10);
        assert!((s.rotation - rot.to_rotation_matrix().into_inner()).norm() < 1e-10);
        assert!((s.translation - t).norm() < 1e-10);
        let line: Vec<Vector3<f64>> = (0..5).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        assert!(umeyama(&line, &line, false).is_err());
    }
}

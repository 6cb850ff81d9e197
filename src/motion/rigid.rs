//! Rigid flow and the flow residual (eqs. 2-3).
//!
//! The rigid flow of pixel p is where the static world would carry it:
//! `K T D(p) K^-1 p - p`, with `T` the camera motion from frame t to the other frame.
//! The residual `||f_full - f_rig||` is near zero on the static background and large on
//! independently moving objects. Without depth (monocular) a homography fitted to the
//! flow is exact for a camera that stands still or only rotates, and the distance of the
//! flow to its epipolar line is the depth-free residual for a general motion; with K it
//! becomes the distance to the half-line of positive depth ([`EpipolarMotion`]).

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

use super::flow::FlowField;
use super::fusion::MAD_TO_SIGMA;
use super::Intrinsics;
use crate::dataset::DepthImage;

/// Per-pixel residual in pixels; NaN where it is unknown (no depth, or the rigid
/// projection falls behind the camera).
#[derive(Debug, Clone, PartialEq)]
pub struct Residual {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl Residual {
    /// Largest finite value (the normaliser of eq. 3), 0 when none.
    pub fn max(&self) -> f32 {
        self.data
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f32::max)
    }

    pub fn known(&self) -> impl Iterator<Item = f32> + '_ {
        self.data.iter().copied().filter(|v| v.is_finite())
    }
}

/// Where pixel (u, v) with depth `z` moves under the camera motion `t_other_from_this`.
#[inline]
pub fn rigid_target(
    k: &Intrinsics,
    t_other_from_this: &Isometry3<f64>,
    u: f64,
    v: f64,
    z: f64,
) -> Option<(f64, f64)> {
    let p = Point3::new((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
    let q = t_other_from_this * p;
    if q.z <= 1e-6 {
        return None;
    }
    Some((k.fx * q.x / q.z + k.cx, k.fy * q.y / q.z + k.cy))
}

/// A pixel is hidden in the other frame when the other frame's depth at its rigid target
/// is nearer than its own predicted depth there by more than this (metres) ...
pub const OCCLUSION_MARGIN_M: f64 = 0.1;
/// ... plus this share of that depth (Kinect noise grows with depth; a walker steps
/// ~8 cm in depth over a 0.1 s flow pair, well inside the margin at 1-4 m).
pub const OCCLUSION_MARGIN_SHARE: f64 = 0.1;

/// [`visible_rigid_residual`]'s result.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidResidual {
    pub residual: Residual,
    /// Per pixel, the other frame's depth where the camera motion puts the pixel minus
    /// the depth the pixel would have there if static (metres over the pair; NaN where
    /// unknown, hidden, or landing on something farther by more than the occlusion
    /// margin). Only with the other frame's depth. Why: an object that moves along the
    /// line of sight, or rises slowly, barely moves in the image (its flow residual is
    /// within the static scene's noise) while its depth changes by millimetres per frame
    /// over thousands of pixels; a static object's median change is the camera-motion
    /// estimate's error (see [`super::tracks`]).
    pub depth_change: Option<Vec<f32>>,
}

/// `||f_full - f_rig||` per pixel with depth (eqs. 2-3 before normalisation), left
/// unknown (NaN) on the pixels that the other frame did not see: out of its view, or
/// (with its depth) hidden: its depth where the camera motion puts the pixel is much
/// nearer than the pixel would be.
/// Why: backward flow pairs t with t-gap, and a static pixel that a passer-by covered
/// at t-gap has no correspondence there; DIS fills in the passer-by's motion, and the
/// pixel (a seated person's sliver beside the passer-by) would read as moving.
/// One pass for both: the back-projection and the motion are shared.
///
/// With the other frame's depth, the pass also gives each visible pixel's depth change
/// ([`RigidResidual::depth_change`]).
pub fn visible_rigid_residual(
    flow: &FlowField,
    depth: &DepthImage,
    other_depth: Option<&DepthImage>,
    k: &Intrinsics,
    t_other_from_this: &Isometry3<f64>,
) -> RigidResidual {
    let (w, h) = (flow.width, flow.height);
    let other = other_depth
        .filter(|d| d.dimensions() == (w, h))
        .map(|d| d.as_raw().as_slice());
    let mut data = vec![f32::NAN; (w * h) as usize];
    let mut change = other.map(|_| vec![f32::NAN; (w * h) as usize]);
    if depth.dimensions() != (w, h) {
        return RigidResidual {
            residual: Residual {
                width: w,
                height: h,
                data,
            },
            depth_change: None,
        };
    }
    // q = R p + t = z R (rx, ry, 1) + t, and R (rx, ry, 1) = rx R_0 + (ry R_1 + R_2):
    // per row one vector, per pixel two multiply-adds before the depth (this loop runs
    // on every pixel of every frame).
    let r = t_other_from_this.rotation.to_rotation_matrix().into_inner();
    let t = t_other_from_this.translation.vector;
    let (r0, r1, r2) = (r.column(0).into_owned(), r.column(1), r.column(2));
    let rx_of: Vec<f64> = (0..w).map(|x| (f64::from(x) - k.cx) / k.fx).collect();
    let z_raw = depth.as_raw();
    let (wi, hi) = (i64::from(w), i64::from(h));
    for y in 0..h {
        let ry = (f64::from(y) - k.cy) / k.fy;
        let base: Vector3<f64> = r1 * ry + r2;
        let row = (y * w) as usize;
        for (x, &rx) in (0..w).zip(&rx_of) {
            let i = row + x as usize;
            let z = z_raw[i];
            if z <= 0.0 || !z.is_finite() {
                continue;
            }
            let q = (base + r0 * rx) * f64::from(z) + t;
            if q.z <= 1e-6 {
                continue;
            }
            let inv_z = 1.0 / q.z;
            let (tu, tv) = (k.fx * q.x * inv_z + k.cx, k.fy * q.y * inv_z + k.cy);
            // Where the pixel was if static (its rigid target), not where the flow says:
            // the flow of a pixel that was hidden is a guess.
            let (u, v) = ((tu + 0.5) as i64, (tv + 0.5) as i64);
            if tu + 0.5 < 0.0 || tv + 0.5 < 0.0 || u >= wi || v >= hi {
                // Out of the other frame's view: DIS extrapolates the flow there.
                continue;
            }
            if let Some(other) = other {
                let seen = f64::from(other[(v * wi + u) as usize]);
                let margin = OCCLUSION_MARGIN_M + OCCLUSION_MARGIN_SHARE * q.z;
                if seen > 0.0 && seen.is_finite() {
                    if seen < q.z - margin {
                        continue;
                    }
                    if let Some(change) = change.as_mut() {
                        // Farther by more than the margin: the pixel lands on what lies
                        // behind it there (an edge, a mover's wake), not on itself.
                        if seen <= q.z + margin {
                            change[i] = (seen - q.z) as f32;
                        }
                    }
                }
            }
            let (fx, fy) = (flow.data[2 * i], flow.data[2 * i + 1]);
            let dx = f64::from(x) + f64::from(fx) - tu;
            let dy = f64::from(y) + f64::from(fy) - tv;
            data[i] = (dx * dx + dy * dy).sqrt() as f32;
        }
    }
    RigidResidual {
        residual: Residual {
            width: w,
            height: h,
            data,
        },
        depth_change: change,
    }
}

/// Sample step of the depth-change levelling fit (pixels of the working image; three
/// parameters need a few thousand samples, not all 300k).
pub const LEVEL_SAMPLE_STEP: usize = 7;
/// Samples farther than this many robust sigmas from the first fit are left out of the
/// second (the movers the exclusion did not cover: a pushed box, a mover's wake).
pub const LEVEL_INLIER_SIGMAS: f64 = 3.0;

/// Removes the camera-motion estimate's error from a depth change (see
/// [`RigidResidual::depth_change`]), fitted on the pixels `exclude` leaves (those that can
/// be static). Why: a small error (w, dt) of the estimated motion changes a static point's
/// predicted depth by `w_x y - w_y x + dt_z` (p = (x, y, z) in this frame), millimetres
/// per frame at 2 m for a tenth of a degree: as much as a person rising from a chair.
/// The model is linear in (w_x, w_y, dt_z), so a robust least-squares fit on the static
/// scene levels it. Leaves the change as it is without enough samples.
pub fn level_depth_change(
    change: &mut [f32],
    depth: &DepthImage,
    k: &Intrinsics,
    exclude: Option<&[bool]>,
) {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    if change.len() != depth.as_raw().len() || w == 0 {
        return;
    }
    // Per column and row once: the correction below runs on every pixel of every frame.
    let rx: Vec<f64> = (0..w).map(|x| (x as f64 - k.cx) / k.fx).collect();
    let ry: Vec<f64> = (0..h).map(|y| (y as f64 - k.cy) / k.fy).collect();
    let basis = |i: usize| -> Vector3<f64> {
        let z = f64::from(depth.as_raw()[i]);
        Vector3::new(ry[i / w] * z, -rx[i % w] * z, 1.0)
    };
    let samples: Vec<(Vector3<f64>, f64)> = (0..change.len())
        .step_by(LEVEL_SAMPLE_STEP)
        .filter(|&i| change[i].is_finite() && exclude.is_none_or(|e| e.get(i) != Some(&true)))
        .map(|i| (basis(i), f64::from(change[i])))
        .collect();
    let fit = |keep: &dyn Fn(&Vector3<f64>, f64) -> bool| -> Option<Vector3<f64>> {
        let (mut a, mut b) = (Matrix3::zeros(), Vector3::zeros());
        let mut n = 0usize;
        for (v, dz) in samples.iter().filter(|(v, dz)| keep(v, *dz)) {
            a += v * v.transpose();
            b += v * *dz;
            n += 1;
        }
        (n >= MIN_LEVEL_SAMPLES).then(|| a.lu().solve(&b)).flatten()
    };
    let Some(first) = fit(&|_, _| true) else {
        return;
    };
    let mut dev: Vec<f64> = samples
        .iter()
        .map(|(v, dz)| (dz - first.dot(v)).abs())
        .collect();
    let mid = dev.len() / 2;
    let sigma = MAD_TO_SIGMA * *dev.select_nth_unstable_by(mid, f64::total_cmp).1;
    let cut = LEVEL_INLIER_SIGMAS * sigma;
    let Some(model) = fit(&|v, dz| (dz - first.dot(v)).abs() <= cut) else {
        return;
    };
    for (i, z) in change.iter_mut().enumerate() {
        if z.is_finite() {
            *z -= model.dot(&basis(i)) as f32;
        }
    }
}

/// Fewest samples [`level_depth_change`] fits on.
const MIN_LEVEL_SAMPLES: usize = 100;

/// The residual `distance(x, y, u, v)` of every pixel (x, y) and its flow target (u, v);
/// NaN where it gives none.
fn per_flow_target(
    flow: &FlowField,
    distance: impl Fn(f64, f64, f64, f64) -> Option<f64>,
) -> Residual {
    let (w, ht) = (flow.width, flow.height);
    let mut data = vec![f32::NAN; (w * ht) as usize];
    for y in 0..ht {
        for x in 0..w {
            let (fx, fy) = flow.at(x, y);
            let (xf, yf) = (f64::from(x), f64::from(y));
            let d = distance(xf, yf, xf + f64::from(fx), yf + f64::from(fy));
            data[(y * w + x) as usize] = d.map_or(f32::NAN, |d| d as f32);
        }
    }
    Residual {
        width: w,
        height: ht,
        data,
    }
}

/// Residual against a homography `h` (row-major, maps this frame to the other).
pub fn homography_residual(flow: &FlowField, h: &Matrix3<f64>) -> Residual {
    per_flow_target(flow, |x, y, u, v| {
        let p = h * Vector3::new(x, y, 1.0);
        if p.z.abs() < 1e-12 {
            return None;
        }
        let (dx, dy) = (u - p.x / p.z, v - p.y / p.z);
        Some((dx * dx + dy * dy).sqrt())
    })
}

/// Distance of (u, v) in the other image to the epipolar line `F (x, y, 1)` of pixel
/// (x, y) (x_other^T F x_this = 0); `None` where F gives no line.
pub fn epipolar_distance(f: &Matrix3<f64>, x: f64, y: f64, u: f64, v: f64) -> Option<f64> {
    let l = f * Vector3::new(x, y, 1.0);
    let norm = (l.x * l.x + l.y * l.y).sqrt();
    (norm >= 1e-12).then(|| (l.x * u + l.y * v + l.z).abs() / norm)
}

/// Distance of each flow target to its epipolar line `F x` (x_other^T F x_this = 0).
pub fn epipolar_residual(flow: &FlowField, f: &Matrix3<f64>) -> Residual {
    per_flow_target(flow, |x, y, u, v| epipolar_distance(f, x, y, u, v))
}

/// A flow sample: a pixel and where the flow carries it.
pub type FlowSample = ((f64, f64), (f64, f64));

/// The camera motion a fundamental matrix implies once K is known: the rotation and the
/// direction of translation from this frame to the other.
///
/// Why: the plain epipolar distance cannot tell a static point from one that slides
/// along its epipolar line. With the motion, a static point can only move along the
/// half-line that starts where it would be at infinite depth (`K R K^-1 p`) and runs
/// toward the epipole (positive depth); flow pointing the other way is motion whatever
/// its size, so about half the objects that walk along the epipolar lines stand out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpipolarMotion {
    /// `K R K^-1`: the image of a point at infinite depth.
    infinite: Matrix3<f64>,
    /// `K t`: the homogeneous epipole in the other image.
    epipole: Vector3<f64>,
}

impl EpipolarMotion {
    /// From a rotation and translation (any scale) mapping this camera's frame to the
    /// other's.
    pub fn new(
        k: &Intrinsics,
        rotation: &Matrix3<f64>,
        translation: &Vector3<f64>,
    ) -> Option<Self> {
        let km = k.matrix();
        let kinv = km.try_inverse()?;
        Some(Self {
            infinite: km * rotation * kinv,
            epipole: km * translation,
        })
    }

    /// The decompositions of `E = K^T F K` (two rotations x two signs of t), and for
    /// each how many of the samples lie within `tolerance` px of their half-line; best
    /// first.
    pub fn candidates(
        f: &Matrix3<f64>,
        k: &Intrinsics,
        samples: &[FlowSample],
        tolerance: f64,
    ) -> Vec<(Self, usize)> {
        let km = k.matrix();
        let svd = (km.transpose() * f * km).svd(true, true);
        let (Some(mut u), Some(mut vt)) = (svd.u, svd.v_t) else {
            return Vec::new();
        };
        // Proper rotations need det(U) = det(V) = 1; E is defined up to sign.
        if u.determinant() < 0.0 {
            u = -u;
        }
        if vt.determinant() < 0.0 {
            vt = -vt;
        }
        let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let t: Vector3<f64> = u.column(2).into_owned();
        let mut out: Vec<(Self, usize)> = [u * w * vt, u * w.transpose() * vt]
            .iter()
            .flat_map(|r| [(*r, t), (*r, -t)])
            .filter_map(|(r, t)| Self::new(k, &r, &t))
            .map(|m| {
                let support = samples
                    .iter()
                    .filter(|&&((x, y), (u, v))| {
                        m.distance(x, y, u, v).is_some_and(|d| d <= tolerance)
                    })
                    .count();
                (m, support)
            })
            .collect();
        out.sort_by_key(|c| std::cmp::Reverse(c.1));
        out
    }

    /// Distance of the flow target (u, v) of pixel (x, y) to the half-line its static
    /// image may occupy; `None` where the pixel's point at infinity lies behind the
    /// other camera (no static point can be seen there: the motion is wrong for it).
    pub fn distance(&self, x: f64, y: f64, u: f64, v: f64) -> Option<f64> {
        let a = self.infinite * Vector3::new(x, y, 1.0);
        if a.z <= 1e-12 {
            return None;
        }
        let (px, py) = (a.x / a.z, a.y / a.z);
        // d/d(1/Z) of the projection at infinite depth: the way positive depth moves.
        let b = &self.epipole;
        let (dx, dy) = (b.x - px * b.z, b.y - py * b.z);
        let (ox, oy) = (u - px, v - py);
        let norm = (dx * dx + dy * dy).sqrt();
        let along = (ox * dx + oy * dy) / norm;
        Some(if norm < 1e-12 || along < 0.0 {
            // Behind infinity (negative depth), or at the epipole where every depth
            // maps to the same place.
            (ox * ox + oy * oy).sqrt()
        } else {
            ((ox * dy - oy * dx) / norm).abs()
        })
    }
}

/// Distance of each flow target to the half-line of its static image under `motion`.
pub fn oriented_epipolar_residual(flow: &FlowField, motion: &EpipolarMotion) -> Residual {
    per_flow_target(flow, |x, y, u, v| motion.distance(x, y, u, v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    const K: Intrinsics = Intrinsics {
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    };

    /// A slanted plane's depth and the exact flow a camera motion induces on it,
    /// with a square "object" that moves on its own.
    fn scene(t: &Isometry3<f64>, object_shift: f32) -> (DepthImage, FlowField) {
        let (w, h) = (160u32, 120u32);
        let depth = DepthImage::from_raw(
            w,
            h,
            (0..w * h)
                .map(|i| 2.0 + 0.004 * (i % w) as f32 + 0.003 * (i / w) as f32)
                .collect(),
        )
        .unwrap();
        let mut flow = FlowField::zeros(w, h);
        for y in 0..h {
            for x in 0..w {
                let (tu, tv) = rigid_target(
                    &K,
                    t,
                    f64::from(x),
                    f64::from(y),
                    f64::from(depth.get_pixel(x, y).0[0]),
                )
                .unwrap();
                let i = 2 * (y * w + x) as usize;
                flow.data[i] = (tu - f64::from(x)) as f32;
                flow.data[i + 1] = (tv - f64::from(y)) as f32;
                if (40..60).contains(&x) && (40..60).contains(&y) {
                    flow.data[i] += object_shift;
                }
            }
        }
        (depth, flow)
    }

    #[test]
    fn levelling_removes_a_motion_error_and_keeps_a_mover_s_depth_change() {
        // The depth change a small error of the estimated motion leaves on a tilted wall
        // (w_x = 1 mrad, w_y = -2 mrad, dt_z = 1.5 mm), plus 5 mm on a 20x20 block.
        let (w, h) = (160u32, 120u32);
        let depth = DepthImage::from_fn(w, h, |x, _| image::Luma([2.0 + 0.01 * x as f32]));
        let (wx, wy, tz) = (0.001, -0.002, 0.0015);
        let mut change: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let z = f64::from(depth.get_pixel(x, y).0[0]);
                let (px, py) = (
                    (f64::from(x) - K.cx) / K.fx * z,
                    (f64::from(y) - K.cy) / K.fy * z,
                );
                let block = (40..60).contains(&x) && (40..60).contains(&y);
                (wx * py - wy * px + tz + if block { 0.005 } else { 0.0 }) as f32
            })
            .collect();
        let before = change[(10 * w + 150) as usize].abs();
        assert!(before > 0.001, "the error is there: {before}");
        level_depth_change(&mut change, &depth, &K, None);
        let wall = change
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                !((40..60).contains(&(*i as u32 % w)) && (40..60).contains(&(*i as u32 / w)))
            })
            .map(|(_, z)| z.abs())
            .fold(0.0f32, f32::max);
        assert!(wall < 1e-4, "wall left at {wall}");
        let block = change[(50 * w + 50) as usize];
        assert!((block - 0.005).abs() < 1e-4, "block at {block}");
    }

    #[test]
    fn pure_camera_motion_gives_zero_residual() {
        let t = Isometry3::from_parts(
            Translation3::new(0.03, -0.01, 0.02),
            UnitQuaternion::from_euler_angles(0.01, -0.02, 0.005),
        );
        let (depth, flow) = scene(&t, 0.0);
        let r = visible_rigid_residual(&flow, &depth, None, &K, &t).residual;
        assert!(r.max() < 1e-3, "max residual {}", r.max());
    }

    #[test]
    fn moving_object_stands_out() {
        let t = Isometry3::translation(0.02, 0.0, 0.0);
        let (depth, flow) = scene(&t, 4.0);
        let r = visible_rigid_residual(&flow, &depth, None, &K, &t).residual;
        assert!((r.data[(50 * 160 + 50) as usize] - 4.0).abs() < 1e-3);
        assert!(r.data[(10 * 160 + 10) as usize] < 1e-3);
    }

    #[test]
    fn an_object_moving_off_its_epipolar_lines_stands_out_of_the_epipolar_residual() {
        // Sideways camera motion: epipolar lines run along x, so the object moves across
        // them (in y) by 3 px while the static pixels lie on theirs.
        let t = Isometry3::from_parts(
            Translation3::new(0.05, 0.0, 0.01),
            UnitQuaternion::from_euler_angles(0.0, 0.01, 0.0),
        );
        let (_, mut flow) = scene(&t, 0.0);
        for y in 40..60u32 {
            for x in 40..60u32 {
                flow.data[2 * (y * 160 + x) as usize + 1] += 3.0;
            }
        }
        let kmat = Matrix3::new(K.fx, 0.0, K.cx, 0.0, K.fy, K.cy, 0.0, 0.0, 1.0);
        let kinv = kmat.try_inverse().unwrap();
        let tv = t.translation.vector;
        let tx = Matrix3::new(0.0, -tv.z, tv.y, tv.z, 0.0, -tv.x, -tv.y, tv.x, 0.0);
        let fmat = kinv.transpose() * tx * t.rotation.to_rotation_matrix().matrix() * kinv;
        let r = epipolar_residual(&flow, &fmat);
        let at = |x: u32, y: u32| r.data[(y * 160 + x) as usize];
        assert!(at(10, 10) < 1e-3 && at(120, 100) < 1e-3);
        assert!(at(50, 50) > 2.5, "object residual {}", at(50, 50));
    }

    #[test]
    fn a_walk_against_the_parallax_stands_out_of_the_oriented_residual_only() {
        // Sideways camera motion: static pixels move 11-15 px along x (depth 2-3 m).
        // The object slides 16 px the other way, along its epipolar line: the plain
        // residual cannot see it, the oriented one sees the flow point to negative depth.
        let t = Isometry3::from_parts(
            Translation3::new(0.05, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.004, 0.0),
        );
        let (_, mut flow) = scene(&t, -16.0);
        let kmat = K.matrix();
        let kinv = kmat.try_inverse().unwrap();
        let tv = t.translation.vector;
        let tx = Matrix3::new(0.0, -tv.z, tv.y, tv.z, 0.0, -tv.x, -tv.y, tv.x, 0.0);
        let rot = *t.rotation.to_rotation_matrix().matrix();
        let fmat = kinv.transpose() * tx * rot * kinv;
        let at = |r: &Residual, x: u32, y: u32| r.data[(y * 160 + x) as usize];
        let plain = epipolar_residual(&flow, &fmat);
        assert!(
            at(&plain, 50, 50) < 1e-3,
            "plain residual {}",
            at(&plain, 50, 50)
        );

        // The motion recovered from F alone: of the four decompositions, the true one
        // explains every static sample and puts the object off its half-line.
        let samples: Vec<_> = (0..120u32)
            .step_by(8)
            .flat_map(|y| (0..160u32).step_by(8).map(move |x| (x, y)))
            .filter(|&(x, y)| !((40..60).contains(&x) && (40..60).contains(&y)))
            .map(|(x, y)| {
                let (dx, dy) = flow.at(x, y);
                let (xf, yf) = (f64::from(x), f64::from(y));
                ((xf, yf), (xf + f64::from(dx), yf + f64::from(dy)))
            })
            .collect();
        let ranked = EpipolarMotion::candidates(&fmat, &K, &samples, 0.5);
        assert_eq!(ranked.len(), 4);
        assert_eq!(
            ranked[0].1,
            samples.len(),
            "the true motion explains all static flow"
        );
        assert!(
            ranked[1].1 < samples.len() / 2,
            "a wrong sign or rotation does not"
        );
        let oriented = oriented_epipolar_residual(&flow, &ranked[0].0);
        assert!(at(&oriented, 10, 10) < 1e-3 && at(&oriented, 120, 100) < 1e-3);
        assert!(
            at(&oriented, 50, 50) > 3.0,
            "object residual {}",
            at(&oriented, 50, 50)
        );

        // The same slide with the parallax (positive depth) is invisible to both.
        for y in 40..60u32 {
            for x in 40..60u32 {
                flow.data[2 * (y * 160 + x) as usize] += 32.0;
            }
        }
        let oriented = oriented_epipolar_residual(&flow, &ranked[0].0);
        assert!(at(&oriented, 50, 50) < 1e-3);
    }

    #[test]
    fn homography_and_epipolar_residuals_vanish_on_consistent_flow() {
        // Pure rotation: the flow is a homography K R K^-1 for any depth.
        let t = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_euler_angles(0.0, 0.02, 0.01),
        );
        let (_, flow) = scene(&t, 0.0);
        let kmat = Matrix3::new(K.fx, 0.0, K.cx, 0.0, K.fy, K.cy, 0.0, 0.0, 1.0);
        let kinv = kmat.try_inverse().unwrap();
        let hmat = kmat * t.rotation.to_rotation_matrix().matrix() * kinv;
        assert!(homography_residual(&flow, &hmat).max() < 1e-3);
        // Translation + rotation: F = K^-T [t]x R K^-1.
        let t = Isometry3::from_parts(
            Translation3::new(0.05, 0.01, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.01, 0.0),
        );
        let (_, flow) = scene(&t, 0.0);
        let tv = t.translation.vector;
        let tx = Matrix3::new(0.0, -tv.z, tv.y, tv.z, 0.0, -tv.x, -tv.y, tv.x, 0.0);
        let fmat = kinv.transpose() * tx * t.rotation.to_rotation_matrix().matrix() * kinv;
        assert!(epipolar_residual(&flow, &fmat).max() < 1e-3);
    }
}

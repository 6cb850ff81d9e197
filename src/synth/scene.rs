//! Scene description and exact ray/primitive intersection.
//!
//! A scene is a list of [`Object`]s (one instance id, one class, one `moving` flag), each
//! made of rigid [`Part`]s: boxes, the inside of a box (a room) or ellipsoids. Every part
//! carries its own local frame; textures are evaluated in that frame, so a static surface
//! shows the same texture from every view and a moving part carries its texture with it
//! (optical flow and SLAM see rigidly moving texture, as on a real person's clothes).
//!
//! Geometry is analytic (no meshes): a hit is exact to floating point, which is what makes
//! the depth, instance and pose ground truth consistent with the images.

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Vector3};

/// A rigid transform (local to parent).
pub type Iso = Isometry3<f64>;

/// A time-dependent rigid transform (seconds since the first frame).
pub type Motion = Arc<dyn Fn(f64) -> Iso + Send + Sync>;

/// Rays closer than this (in units of camera depth) do not count as hits: it keeps a
/// camera that touches a surface from seeing its own plane.
const MIN_HIT_DEPTH: f64 = 1e-4;

/// Primitive shapes, in their local frame (centred at the origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A solid box with these half extents, seen from outside.
    Cuboid(Vector3<f64>),
    /// A box with these half extents seen from inside (the walls of a room).
    Room(Vector3<f64>),
    /// A solid ellipsoid with these radii.
    Ellipsoid(Vector3<f64>),
}

impl Shape {
    /// Radius of a sphere around the local origin that holds the shape; `None` for a
    /// room, which surrounds the viewer.
    pub fn bounding_radius(&self) -> Option<f64> {
        match self {
            Shape::Cuboid(h) => Some(h.norm()),
            Shape::Room(_) => None,
            Shape::Ellipsoid(r) => Some(r.max()),
        }
    }
}

/// Where a part sits in its object's frame.
#[derive(Clone)]
pub enum Placement {
    Fixed(Iso),
    Animated(Motion),
}

impl Placement {
    pub fn at(&self, t: f64) -> Iso {
        match self {
            Placement::Fixed(iso) => *iso,
            Placement::Animated(f) => f(t),
        }
    }
}

/// One rigid piece of an object.
#[derive(Clone)]
pub struct Part {
    pub shape: Shape,
    /// Material per box face, indexed by [`face_index`]; ellipsoids use the first.
    pub materials: [u16; 6],
    pub placement: Placement,
}

impl Part {
    pub fn new(shape: Shape, material: u16, placement: Iso) -> Self {
        Part {
            shape,
            materials: [material; 6],
            placement: Placement::Fixed(placement),
        }
    }

    pub fn animated(shape: Shape, material: u16, motion: Motion) -> Self {
        Part {
            shape,
            materials: [material; 6],
            placement: Placement::Animated(motion),
        }
    }
}

/// An object: id 0 is the static background (walls, furniture of non-movable classes).
#[derive(Clone)]
pub struct Object {
    pub id: u16,
    pub class: &'static str,
    pub moving: bool,
    /// The stretch of time (seconds) in which a `moving` object really moves, where it
    /// moves only for a while; `None` is an open end (see [`super::ObjectInfo`]).
    pub moving_from: Option<f64>,
    pub moving_until: Option<f64>,
    pub placement: Placement,
    pub parts: Vec<Part>,
}

/// Sky seen where no surface is hit: a vertical gradient (no depth, no instance).
#[derive(Debug, Clone, Copy)]
pub struct Sky {
    /// Unit vector pointing up in the world.
    pub up: Vector3<f64>,
    pub horizon: [f32; 3],
    pub zenith: [f32; 3],
}

/// Everything the renderer needs: objects, their materials, one directional light.
#[derive(Clone)]
pub struct World {
    pub objects: Vec<Object>,
    pub materials: Vec<super::texture::Material>,
    /// Unit vector towards the light (shading is Lambertian: view independent, so
    /// static surfaces keep their colour between views).
    pub light: Vector3<f64>,
    pub sky: Sky,
}

/// A part posed in the world at one instant, with its transforms precomputed.
#[derive(Debug, Clone)]
pub struct PosedPart {
    pub shape: Shape,
    pub materials: [u16; 6],
    /// Local-to-world rotation and the part centre in the world.
    pub rot_wl: Matrix3<f64>,
    pub rot_lw: Matrix3<f64>,
    pub centre: Vector3<f64>,
    pub object: usize,
}

/// An object posed at one instant (what a hit part reports).
#[derive(Debug, Clone)]
pub struct PosedObject {
    pub id: u16,
}

/// Every object posed at one instant.
#[derive(Debug, Clone, Default)]
pub struct PosedScene {
    pub objects: Vec<PosedObject>,
    pub parts: Vec<PosedPart>,
}

impl PosedScene {
    pub fn at(objects: &[Object], t: f64) -> Self {
        let mut posed = PosedScene::default();
        for (index, object) in objects.iter().enumerate() {
            let world_object = object.placement.at(t);
            for part in &object.parts {
                let world = world_object * part.placement.at(t);
                let rot_wl = *world.rotation.to_rotation_matrix().matrix();
                posed.parts.push(PosedPart {
                    shape: part.shape,
                    materials: part.materials,
                    rot_wl,
                    rot_lw: rot_wl.transpose(),
                    centre: world.translation.vector,
                    object: index,
                });
            }
            posed.objects.push(PosedObject { id: object.id });
        }
        posed
    }
}

/// Index of the box face a local point lies on: 2 * axis + (1 if on the positive side).
pub fn face_index(local: &Vector3<f64>, half: &Vector3<f64>) -> usize {
    let mut axis = 0;
    let mut best = f64::NEG_INFINITY;
    for a in 0..3 {
        let closeness = local[a].abs() / half[a];
        if closeness > best {
            best = closeness;
            axis = a;
        }
    }
    2 * axis + usize::from(local[axis] > 0.0)
}

/// Depth along `d` (the ray is `origin + t * d`, `origin` given in the part frame) of the
/// first visible surface of a shape, if any.
pub fn intersect(shape: &Shape, origin: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
    match shape {
        Shape::Cuboid(h) | Shape::Room(h) => {
            let mut t_near = f64::NEG_INFINITY;
            let mut t_far = f64::INFINITY;
            for a in 0..3 {
                let inv = 1.0 / d[a];
                let t1 = (-h[a] - origin[a]) * inv;
                let t2 = (h[a] - origin[a]) * inv;
                let (lo, hi) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
                t_near = t_near.max(lo);
                t_far = t_far.min(hi);
            }
            if t_far < t_near || t_far <= MIN_HIT_DEPTH {
                return None;
            }
            match shape {
                Shape::Room(_) if t_near <= 0.0 => Some(t_far),
                Shape::Cuboid(_) if t_near > MIN_HIT_DEPTH => Some(t_near),
                _ => None,
            }
        }
        Shape::Ellipsoid(r) => {
            let o = origin.component_div(r);
            let v = d.component_div(r);
            let a = v.norm_squared();
            let b = o.dot(&v);
            let c = o.norm_squared() - 1.0;
            let disc = b * b - a * c;
            if disc < 0.0 || c < 0.0 {
                return None;
            }
            let t = (-b - disc.sqrt()) / a;
            (t > MIN_HIT_DEPTH).then_some(t)
        }
    }
}

/// Outward (for rooms: inward, towards the viewer) unit normal at a local surface point.
pub fn local_normal(shape: &Shape, local: &Vector3<f64>) -> Vector3<f64> {
    match shape {
        Shape::Cuboid(h) | Shape::Room(h) => {
            let face = face_index(local, h);
            let mut n = Vector3::zeros();
            let sign = if face % 2 == 1 { 1.0 } else { -1.0 };
            n[face / 2] = if matches!(shape, Shape::Room(_)) {
                -sign
            } else {
                sign
            };
            n
        }
        Shape::Ellipsoid(r) => local
            .component_div(&r.component_mul(r))
            .try_normalize(f64::EPSILON)
            .unwrap_or_else(Vector3::z),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_hit_depth_and_face() {
        let h = Vector3::new(1.0, 2.0, 0.5);
        let shape = Shape::Cuboid(h);
        let origin = Vector3::new(0.2, 0.1, -5.0);
        let t = intersect(&shape, &origin, &Vector3::new(0.0, 0.0, 1.0)).unwrap();
        assert!((t - 4.5).abs() < 1e-12);
        let p = origin + Vector3::new(0.0, 0.0, t);
        assert_eq!(face_index(&p, &h), 4);
        assert_eq!(local_normal(&shape, &p), Vector3::new(0.0, 0.0, -1.0));
        assert!(intersect(&shape, &origin, &Vector3::new(0.0, 0.0, -1.0)).is_none());
        assert!(intersect(&shape, &origin, &Vector3::new(1.0, 0.0, 1.0)).is_none());
    }

    #[test]
    fn room_is_seen_from_inside() {
        let shape = Shape::Room(Vector3::new(2.0, 2.0, 2.0));
        let t = intersect(&shape, &Vector3::zeros(), &Vector3::new(0.5, 0.0, 1.0)).unwrap();
        assert!((t - 2.0).abs() < 1e-12);
        let n = local_normal(&shape, &Vector3::new(1.0, 0.0, 2.0));
        assert_eq!(n, Vector3::new(0.0, 0.0, -1.0));
    }

    #[test]
    fn ellipsoid_hit_depth() {
        let shape = Shape::Ellipsoid(Vector3::new(1.0, 1.0, 2.0));
        let t = intersect(&shape, &Vector3::new(0.0, 0.0, -10.0), &Vector3::z()).unwrap();
        assert!((t - 8.0).abs() < 1e-12);
        let miss = intersect(&shape, &Vector3::new(1.5, 0.0, -10.0), &Vector3::z());
        assert!(miss.is_none());
    }

    #[test]
    fn posed_parts_follow_their_motion() {
        let motion: Motion = Arc::new(|t| Iso::translation(t, 0.0, 0.0));
        let object = Object {
            id: 3,
            class: "person",
            moving: true,
            moving_from: None,
            moving_until: None,
            placement: Placement::Animated(motion),
            parts: vec![Part::new(
                Shape::Ellipsoid(Vector3::new(0.1, 0.1, 0.1)),
                0,
                Iso::translation(0.0, 1.0, 0.0),
            )],
        };
        let posed = PosedScene::at(&[object], 2.0);
        assert_eq!(posed.parts[0].centre, Vector3::new(2.0, 1.0, 0.0));
        assert_eq!(posed.objects[0].id, 3);
    }
}

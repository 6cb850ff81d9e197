//! The outdoor scene of the KITTI presets: a gently curving road in the first camera's
//! frame (x right, y down, z forward, metres), lined with textured buildings, trees and
//! poles, with parked and moving cars.
//!
//! Objects are generated along the whole stretch the camera drives plus the view range
//! ahead; the renderer's screen-space binning keeps the cost to the parts in view. Cars in
//! one lane share one speed, so they never drive through each other.

use std::sync::Arc;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::camera::{kitti_road, road_frame, KITTI_CAMERA_HEIGHT};
use super::scene::{Iso, Motion, Object, Part, Placement, Shape, Sky, World};
use super::texture::Material;
use super::KittiPreset;

/// How far ahead of the last camera position the street is furnished (m): beyond KITTI's
/// useful stereo range, and the curve hides the rest.
const VIEW_RANGE: f64 = 140.0;
/// Street furniture starts this far behind the first camera (m).
const BEHIND: f64 = 40.0;
/// Wheel radius of the cars (m).
const WHEEL_RADIUS: f64 = 0.33;

/// Lane and kerb layout across the road, as lateral offsets from the ego lane (m, + right).
struct Layout {
    /// Same-direction moving lanes with their speeds (m/s).
    lanes: Vec<(f64, f64)>,
    /// Oncoming lanes with their speeds.
    oncoming: Vec<(f64, f64)>,
    parking: Vec<f64>,
    dashes: Vec<f64>,
    /// Sidewalk strips (from, to) and building fronts (lateral, side sign).
    sidewalks: Vec<(f64, f64)>,
    fronts: Vec<(f64, f64)>,
    /// A continuous low wall between carriageways (highway median).
    median: Option<f64>,
    trees: Vec<f64>,
}

fn layout(preset: KittiPreset) -> Layout {
    match preset {
        KittiPreset::Street | KittiPreset::Static => Layout {
            lanes: vec![(0.0, 9.0)],
            oncoming: vec![(-3.6, 9.0)],
            parking: vec![3.2, -6.8],
            dashes: vec![-1.8],
            sidewalks: vec![(4.4, 8.2), (-11.8, -8.0)],
            fronts: vec![(8.2, 1.0), (-11.8, -1.0)],
            median: None,
            trees: vec![6.6, -10.2],
        },
        KittiPreset::Highway => Layout {
            lanes: vec![(3.7, 12.5), (0.0, 15.0), (-3.7, 18.0)],
            oncoming: vec![(-11.0, 20.0), (-14.7, 17.0)],
            parking: vec![6.2],
            dashes: vec![1.85, -1.85, -12.85],
            sidewalks: vec![(7.6, 10.0), (-18.5, -16.6)],
            fronts: vec![(10.0, 1.0), (-18.5, -1.0)],
            median: Some(-7.4),
            trees: vec![8.3, -17.5],
        },
    }
}

struct Builder {
    materials: Vec<Material>,
    objects: Vec<Object>,
    rng: ChaCha8Rng,
    seed: u64,
    preset: KittiPreset,
    next_id: u16,
}

impl Builder {
    fn material(&mut self, dark: [f32; 3], light: [f32; 3], cell: f64) -> u16 {
        let index = self.materials.len() as u16;
        self.materials.push(Material::new(
            dark,
            light,
            cell,
            self.seed.wrapping_add(u64::from(index) * 104_729),
        ));
        index
    }

    fn frame(&self, z: f64, lateral: f64) -> Iso {
        road_frame(self.preset, z, lateral, false)
    }

    fn car_parts(&mut self, wheels: Option<Arc<dyn Fn(f64) -> f64 + Send + Sync>>) -> Vec<Part> {
        let colours = [
            [200.0, 30.0, 30.0],
            [220.0, 220.0, 225.0],
            [40.0, 60.0, 160.0],
            [170.0, 170.0, 170.0],
            [60.0, 60.0, 60.0],
            [230.0, 190.0, 40.0],
        ];
        let paint = colours[self.rng.gen_range(0..colours.len())];
        let body = self.material([15.0, 15.0, 15.0], paint, 0.5);
        let glass = self.material([10.0, 12.0, 20.0], [110.0, 130.0, 150.0], 0.35);
        let tyre = self.material([5.0, 5.0, 5.0], [90.0, 90.0, 90.0], 0.12);
        let mut parts = vec![
            Part::new(
                Shape::Cuboid(Vector3::new(0.88, 0.38, 2.2)),
                body,
                Iso::translation(0.0, -0.68, 0.0),
            ),
            Part::new(
                Shape::Cuboid(Vector3::new(0.78, 0.3, 1.2)),
                glass,
                Iso::translation(0.0, -1.36, -0.25),
            ),
        ];
        for (x, z) in [(-0.86, 1.35), (0.86, 1.35), (-0.86, -1.35), (0.86, -1.35)] {
            let shape = Shape::Ellipsoid(Vector3::new(0.12, WHEEL_RADIUS, WHEEL_RADIUS));
            let at = Iso::translation(x, -WHEEL_RADIUS, z);
            parts.push(match &wheels {
                None => Part::new(shape, tyre, at),
                Some(distance) => {
                    // Rolling wheels: the tyre texture turns with the distance driven.
                    let distance = Arc::clone(distance);
                    let motion: Motion = Arc::new(move |t| {
                        at * Iso::rotation(Vector3::x() * (distance(t) / WHEEL_RADIUS))
                    });
                    Part::animated(shape, tyre, motion)
                }
            });
        }
        parts
    }

    fn push(&mut self, class: &'static str, moving: bool, placement: Placement, parts: Vec<Part>) {
        let id = if class == "background" {
            0
        } else {
            self.next_id += 1;
            self.next_id - 1
        };
        self.objects.push(Object {
            id,
            class,
            moving,
            moving_from: None,
            moving_until: None,
            placement,
            parts,
        });
    }

    fn parked_car(&mut self, z: f64, lateral: f64) {
        let yaw = self.rng.gen_range(-0.05..0.05);
        let pose = self.frame(z, lateral) * Iso::rotation(Vector3::y() * yaw);
        let parts = self.car_parts(None);
        self.push("car", false, Placement::Fixed(pose), parts);
    }

    /// A car driving at `speed` m/s in lane `lateral` from `z0` (oncoming when `reverse`).
    fn moving_car(&mut self, z0: f64, lateral: f64, speed: f64, reverse: bool) {
        let preset = self.preset;
        let sign = if reverse { -1.0 } else { 1.0 };
        let body: Motion =
            Arc::new(move |t| road_frame(preset, z0 + sign * speed * t, lateral, reverse));
        let distance: Arc<dyn Fn(f64) -> f64 + Send + Sync> = Arc::new(move |t| speed * t);
        let parts = self.car_parts(Some(distance));
        self.push("car", true, Placement::Animated(body), parts);
    }
}

/// The static street (instance 0): ground, kerbs, markings, buildings, trees, poles.
fn street(b: &mut Builder, l: &Layout, z_end: f64) -> Vec<Part> {
    let asphalt = b.material([35.0, 35.0, 40.0], [125.0, 125.0, 130.0], 0.5);
    let kerb = b.material([90.0, 90.0, 85.0], [200.0, 195.0, 185.0], 0.4);
    let paint = b.material([170.0, 170.0, 170.0], [250.0, 250.0, 250.0], 0.3);
    let bark = b.material([30.0, 20.0, 10.0], [120.0, 90.0, 60.0], 0.15);
    let leaves = b.material([10.0, 40.0, 10.0], [110.0, 190.0, 80.0], 0.5);
    let steel = b.material([30.0, 30.0, 35.0], [160.0, 165.0, 170.0], 0.2);
    let facades: Vec<u16> = [
        [230.0, 210.0, 170.0],
        [200.0, 120.0, 90.0],
        [180.0, 190.0, 200.0],
        [240.0, 240.0, 230.0],
        [170.0, 150.0, 120.0],
    ]
    .iter()
    .map(|&c| b.material([25.0, 25.0, 30.0], c, 1.6))
    .collect();
    let z_start = -BEHIND;
    let length = z_end - z_start;
    let mut parts = vec![Part::new(
        Shape::Cuboid(Vector3::new(400.0, 0.5, length / 2.0 + 400.0)),
        asphalt,
        Iso::translation(0.0, KITTI_CAMERA_HEIGHT + 0.5, (z_start + z_end) / 2.0),
    )];
    // Straight pieces following the curve: kerbs, dashes and the median every few metres.
    const PIECE: f64 = 6.0;
    let mut z = z_start;
    while z < z_end {
        for &(from, to) in &l.sidewalks {
            let pose = b.frame(z + PIECE / 2.0, (from + to) / 2.0);
            parts.push(Part::new(
                Shape::Cuboid(Vector3::new((to - from).abs() / 2.0, 0.075, PIECE / 2.0)),
                kerb,
                pose * Iso::translation(0.0, -0.075, 0.0),
            ));
        }
        if let Some(median) = l.median {
            let pose = b.frame(z + PIECE / 2.0, median);
            parts.push(Part::new(
                Shape::Cuboid(Vector3::new(0.25, 0.45, PIECE / 2.0)),
                kerb,
                pose * Iso::translation(0.0, -0.45, 0.0),
            ));
        }
        if (z / PIECE).round() as i64 % 2 == 0 {
            for &d in &l.dashes {
                let pose = b.frame(z + PIECE / 2.0, d);
                parts.push(Part::new(
                    Shape::Cuboid(Vector3::new(0.075, 0.005, 1.5)),
                    paint,
                    pose * Iso::translation(0.0, -0.005, 0.0),
                ));
            }
        }
        z += PIECE;
    }
    // Buildings: boxes of random width and height behind each front, small gaps.
    for &(front, side) in &l.fronts {
        let mut z = z_start;
        while z < z_end {
            let width = b.rng.gen_range(8.0..20.0);
            let height = b.rng.gen_range(7.0..18.0);
            let depth = 10.0;
            let setback = b.rng.gen_range(0.0..1.5);
            let material = facades[b.rng.gen_range(0..facades.len())];
            let pose = b.frame(z + width / 2.0, front + side * setback);
            parts.push(Part::new(
                Shape::Cuboid(Vector3::new(depth / 2.0, height / 2.0, width / 2.0)),
                material,
                pose * Iso::translation(side * depth / 2.0, -height / 2.0, 0.0),
            ));
            z += width + b.rng.gen_range(0.5..4.0);
        }
    }
    // Trees and poles on the sidewalks.
    for &lateral in &l.trees {
        let mut z = z_start + b.rng.gen_range(0.0..10.0);
        while z < z_end {
            let pose = b.frame(z, lateral);
            if b.rng.gen_bool(0.7) {
                parts.push(Part::new(
                    Shape::Cuboid(Vector3::new(0.15, 1.5, 0.15)),
                    bark,
                    pose * Iso::translation(0.0, -1.5, 0.0),
                ));
                let r = b.rng.gen_range(0.9..1.4);
                parts.push(Part::new(
                    Shape::Ellipsoid(Vector3::new(r, r * 1.1, r)),
                    leaves,
                    pose * Iso::translation(0.0, -3.0 - r, 0.0),
                ));
            } else {
                parts.push(Part::new(
                    Shape::Cuboid(Vector3::new(0.08, 3.0, 0.08)),
                    steel,
                    pose * Iso::translation(0.0, -3.0, 0.0),
                ));
            }
            z += b.rng.gen_range(9.0..18.0);
        }
    }
    parts
}

/// The street, its parked and moving cars, for a sequence of `duration` seconds.
pub fn build(preset: KittiPreset, seed: u64, duration: f64) -> World {
    let (_, _, ego_speed) = kitti_road(preset);
    let z_end = ego_speed * duration + VIEW_RANGE;
    let mut b = Builder {
        materials: Vec::new(),
        objects: Vec::new(),
        rng: ChaCha8Rng::seed_from_u64(seed),
        seed,
        preset,
        next_id: 1,
    };
    let l = layout(preset);
    let parts = street(&mut b, &l, z_end);
    b.push(
        "background",
        false,
        Placement::Fixed(Iso::identity()),
        parts,
    );
    // Parked cars along the parking lanes, with gaps.
    let parked_gap = if preset == KittiPreset::Static {
        5.5..9.0
    } else {
        6.0..16.0
    };
    for &lateral in &l.parking {
        let mut z = -BEHIND + b.rng.gen_range(0.0..6.0);
        while z < z_end {
            b.parked_car(z, lateral);
            z += b.rng.gen_range(parked_gap.clone());
        }
    }
    if preset != KittiPreset::Static {
        // Same-direction traffic: cars spaced along each lane, from behind the camera to
        // the view range; the ego lane keeps clear of the camera itself.
        let spacing = if preset == KittiPreset::Highway {
            22.0..45.0
        } else {
            30.0..60.0
        };
        for (lateral, speed) in l.lanes.clone() {
            let reach = (speed - ego_speed).abs() * duration;
            let mut z = if lateral == 0.0 {
                14.0
            } else {
                -BEHIND - reach
            } + b.rng.gen_range(0.0..8.0);
            while z < VIEW_RANGE + reach {
                b.moving_car(z, lateral, speed, false);
                z += b.rng.gen_range(spacing.clone());
            }
        }
        // Oncoming traffic, met at staggered times.
        for (lateral, speed) in l.oncoming.clone() {
            let reach = (speed + ego_speed) * duration;
            let mut z = b.rng.gen_range(10.0..30.0);
            while z < VIEW_RANGE + reach {
                b.moving_car(z, lateral, speed, true);
                z += b.rng.gen_range(spacing.clone());
            }
        }
    }
    World {
        objects: b.objects,
        materials: b.materials,
        light: Vector3::new(0.4, -0.8, -0.45).normalize(),
        sky: Sky {
            up: -Vector3::y(),
            horizon: [200.0, 210.0, 220.0],
            zenith: [120.0, 150.0, 200.0],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_their_traffic() {
        let count = |preset| {
            let w = build(preset, 1, 10.0);
            let moving = w.objects.iter().filter(|o| o.moving).count();
            let parked = w
                .objects
                .iter()
                .filter(|o| o.class == "car" && !o.moving)
                .count();
            (moving, parked)
        };
        let (m, p) = count(KittiPreset::Static);
        assert_eq!(m, 0);
        assert!(p > 10);
        let (m_street, p_street) = count(KittiPreset::Street);
        assert!(m_street >= 3 && p_street > 5);
        let (m_high, p_high) = count(KittiPreset::Highway);
        assert!(m_high > p_high, "highway: {m_high} moving, {p_high} parked");
    }
}

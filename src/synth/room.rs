//! The indoor scene of the TUM presets: a furnished, textured office room (world z up,
//! metres) with walking or seated persons and chairs.
//!
//! Layout (top view, camera near y = -1.6 looking towards +y): a desk with monitors along
//! the far wall, a shelf on the left wall, a cabinet on the right, posters everywhere so
//! that every view direction (the `loop` and `walking_rpy` presets turn a lot) has texture.
//! Walking persons go round an ellipse in the open middle of the room, so they cross the
//! view at 1.4 to 3 m from the camera; a seated person and chairs never move. The
//! `walking_varied` preset's occupants (seed-drawn routes, a person standing up, a pushed
//! box) are drawn in [`super::varied`].

use std::f64::consts::PI;
use std::sync::Arc;

use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::scene::{Iso, Motion, Object, Part, Placement, Shape, Sky, World};
use super::texture::Material;
use super::varied::Occupants;
use super::TumPreset;

/// Walking speed of the persons (m/s; a slow indoor walk as in TUM's walking sequences).
const WALK_SPEED: f64 = 0.8;
/// Length of one gait cycle (two steps), metres.
pub(super) const STRIDE: f64 = 1.3;
/// Leg and arm swing amplitudes (radians).
pub(super) const LEG_SWING: f64 = 0.4;
pub(super) const ARM_SWING: f64 = 0.3;
/// The walking ellipse: centre (x, y) and semi-axes (m).
const WALK_CENTRE: [f64; 2] = [0.0, 0.35];
const WALK_AXES: [f64; 2] = [1.05, 0.8];
/// Starting angles of the two walkers on the ellipse (apart, so that one is in view while
/// the other turns at an end).
const WALK_START: [f64; 2] = [-PI / 2.0 + 0.2, -PI / 2.0 + 2.2];

/// Builds materials; the seed varies their patterns (not their colours: see [`look`]).
pub(super) struct Materials {
    list: Vec<Material>,
    rng: ChaCha8Rng,
    seed: u64,
}

impl Materials {
    pub(super) fn add(&mut self, dark: [f32; 3], light: [f32; 3], cell: f64) -> u16 {
        let index = self.list.len() as u16;
        self.list.push(Material::new(
            dark,
            light,
            cell,
            self.seed.wrapping_add(u64::from(index) * 7919),
        ));
        index
    }
}

pub(super) fn at(x: f64, y: f64, z: f64) -> Iso {
    Iso::translation(x, y, z)
}

pub(super) fn yawed(x: f64, y: f64, z: f64, yaw: f64) -> Iso {
    Iso::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

pub(super) fn cuboid(hx: f64, hy: f64, hz: f64) -> Shape {
    Shape::Cuboid(Vector3::new(hx, hy, hz))
}

pub(super) fn ellipsoid(rx: f64, ry: f64, rz: f64) -> Shape {
    Shape::Ellipsoid(Vector3::new(rx, ry, rz))
}

pub(super) fn pitch(angle: f64) -> Iso {
    Iso::rotation(Vector3::x() * angle)
}

/// Materials of one person.
#[derive(Clone, Copy)]
pub(super) struct Look {
    pub(super) shirt: u16,
    pub(super) trousers: u16,
    pub(super) skin: u16,
}

/// The clothes of person number `index`. Colours are fixed per index and of one
/// brightness (luma ~175) so that, whatever the seed, persons offer ORB the same contrast
/// (OpenCV keeps the strongest corners image-wide, so a brighter shirt would take a larger
/// share of the keypoints).
pub(super) fn look(m: &mut Materials, index: usize) -> Look {
    let shirts = [
        [210.0, 180.0, 70.0],
        [130.0, 180.0, 250.0],
        [255.0, 150.0, 120.0],
        [130.0, 215.0, 130.0],
        [175.0, 175.0, 180.0],
    ];
    let shirt = shirts[index % shirts.len()];
    Look {
        shirt: m.add([20.0, 20.0, 25.0], shirt, 0.13),
        trousers: m.add([18.0, 18.0, 26.0], [130.0, 140.0, 200.0], 0.12),
        skin: m.add([60.0, 35.0, 25.0], [245.0, 200.0, 170.0], 0.06),
    }
}

/// A person walking round the ellipse, starting at angle `start`: torso, head, arms and
/// legs, each rigid, limbs swinging with the gait.
fn walking_person(id: u16, start: f64, look: Look) -> Object {
    let [cx, cy] = WALK_CENTRE;
    let [ax, ay] = WALK_AXES;
    let mean_radius = ((ax * ax + ay * ay) / 2.0).sqrt();
    let omega = WALK_SPEED / mean_radius;
    let gait = |t: f64| 2.0 * PI * WALK_SPEED * t / STRIDE;
    let body: Motion = Arc::new(move |t| {
        let a = start + omega * t;
        let dir = Vector3::new(-ax * a.sin(), ay * a.cos(), 0.0);
        let yaw = (-dir.x).atan2(dir.y);
        let bob = 0.0125 * (1.0 - (2.0 * gait(t)).cos());
        yawed(cx + ax * a.cos(), cy + ay * a.sin(), bob, yaw)
    });
    let limb = |pivot: [f64; 3], length: f64, amplitude: f64| -> Motion {
        Arc::new(move |t| {
            at(pivot[0], pivot[1], pivot[2])
                * pitch(amplitude * gait(t).sin())
                * at(0.0, 0.0, -length)
        })
    };
    Object {
        id,
        class: "person",
        moving: true,
        moving_from: None,
        moving_until: None,
        placement: Placement::Animated(body),
        parts: vec![
            Part::new(ellipsoid(0.22, 0.15, 0.32), look.shirt, at(0.0, 0.0, 1.2)),
            Part::new(ellipsoid(0.09, 0.1, 0.12), look.skin, at(0.0, 0.0, 1.64)),
            Part::animated(
                ellipsoid(0.085, 0.09, 0.45),
                look.trousers,
                limb([-0.11, 0.0, 0.92], 0.45, LEG_SWING),
            ),
            Part::animated(
                ellipsoid(0.085, 0.09, 0.45),
                look.trousers,
                limb([0.11, 0.0, 0.92], 0.45, -LEG_SWING),
            ),
            Part::animated(
                ellipsoid(0.06, 0.06, 0.31),
                look.shirt,
                limb([-0.28, 0.0, 1.45], 0.3, -ARM_SWING),
            ),
            Part::animated(
                ellipsoid(0.06, 0.06, 0.31),
                look.shirt,
                limb([0.28, 0.0, 1.45], 0.3, ARM_SWING),
            ),
        ],
    }
}

/// A seated person at `pose` (origin on the floor under the seat, facing local +y).
/// `gesture` > 0 makes the upper body sway and the arms move by about that many radians
/// (TUM's sitting sequences); 0 keeps every part fixed.
fn seated_person(id: u16, pose: Iso, look: Look, gesture: f64, seed: u64) -> Object {
    let hip = at(0.0, 0.0, 0.5);
    let phase = (seed % 1000) as f64 * 0.01;
    // Upper-body parts: fixed pose relative to the hips, swayed about them.
    let upper = |local: Iso, nod: f64, arm: f64| -> Placement {
        if gesture == 0.0 {
            return Placement::Fixed(hip * local);
        }
        Placement::Animated(Arc::new(move |t| {
            let sway = gesture * 0.3 * (2.0 * PI * t / 3.7 + phase).sin();
            let turn = gesture * nod * (2.0 * PI * t / 2.9 + phase).sin();
            let lift = gesture * arm * (2.0 * PI * t / 2.1 + phase).sin();
            hip * pitch(sway) * local * Iso::rotation(Vector3::z() * turn) * pitch(lift)
        }))
    };
    let arm = |side: f64| at(side * 0.24, 0.0, 0.55) * pitch(0.6) * at(0.0, 0.0, -0.29);
    let part = |shape, material, placement| Part {
        shape,
        materials: [material; 6],
        placement,
    };
    Object {
        id,
        class: "person",
        moving: gesture > 0.0,
        moving_from: None,
        moving_until: None,
        placement: Placement::Fixed(pose),
        parts: vec![
            part(
                ellipsoid(0.19, 0.12, 0.3),
                look.shirt,
                upper(at(0.0, -0.04, 0.32), 0.0, 0.0),
            ),
            part(
                ellipsoid(0.09, 0.1, 0.12),
                look.skin,
                upper(at(0.0, -0.02, 0.76), 1.0, 0.0),
            ),
            part(
                ellipsoid(0.05, 0.055, 0.3),
                look.shirt,
                upper(arm(-1.0), 0.0, 1.0),
            ),
            part(
                ellipsoid(0.05, 0.055, 0.3),
                look.shirt,
                upper(arm(1.0), 0.0, -0.6),
            ),
            Part::new(
                ellipsoid(0.075, 0.23, 0.075),
                look.trousers,
                at(-0.1, 0.17, 0.5),
            ),
            Part::new(
                ellipsoid(0.075, 0.23, 0.075),
                look.trousers,
                at(0.1, 0.17, 0.5),
            ),
            Part::new(
                ellipsoid(0.06, 0.06, 0.25),
                look.trousers,
                at(-0.1, 0.4, 0.25),
            ),
            Part::new(
                ellipsoid(0.06, 0.06, 0.25),
                look.trousers,
                at(0.1, 0.4, 0.25),
            ),
        ],
    }
}

/// A chair at `pose` (origin on the floor under the seat, the back towards local -y).
pub(super) fn chair(id: u16, pose: Iso, material: u16) -> Object {
    let mut parts = vec![
        Part::new(cuboid(0.22, 0.22, 0.025), material, at(0.0, 0.0, 0.45)),
        Part::new(cuboid(0.22, 0.025, 0.25), material, at(0.0, -0.21, 0.73)),
    ];
    for (x, y) in [(-0.19, -0.19), (0.19, -0.19), (-0.19, 0.19), (0.19, 0.19)] {
        parts.push(Part::new(
            cuboid(0.02, 0.02, 0.215),
            material,
            at(x, y, 0.215),
        ));
    }
    Object {
        id,
        class: "chair",
        moving: false,
        moving_from: None,
        moving_until: None,
        placement: Placement::Fixed(pose),
        parts,
    }
}

/// The static room (instance 0): shell, furniture, posters.
fn room(m: &mut Materials) -> Object {
    let floor = m.add([100.0, 70.0, 45.0], [210.0, 160.0, 110.0], 0.5);
    let ceiling = m.add([150.0, 150.0, 145.0], [250.0, 250.0, 245.0], 0.6);
    let wall_a = m.add([80.0, 85.0, 100.0], [230.0, 225.0, 200.0], 0.7);
    let wall_b = m.add([95.0, 80.0, 75.0], [240.0, 220.0, 190.0], 0.7);
    let wood = m.add([60.0, 35.0, 15.0], [200.0, 150.0, 90.0], 0.3);
    let metal = m.add([20.0, 20.0, 25.0], [170.0, 175.0, 185.0], 0.15);
    let screen = m.add([5.0, 10.0, 30.0], [120.0, 190.0, 240.0], 0.2);
    let card = m.add([90.0, 60.0, 30.0], [220.0, 180.0, 120.0], 0.25);
    let green = m.add([10.0, 50.0, 10.0], [120.0, 210.0, 90.0], 0.12);
    let mut parts = vec![Part {
        shape: Shape::Room(Vector3::new(2.8, 2.8, 1.4)),
        // Faces: x-, x+, y-, y+, z- (floor), z+ (ceiling).
        materials: [wall_a, wall_b, wall_b, wall_a, floor, ceiling],
        placement: Placement::Fixed(at(0.0, -0.2, 1.4)),
    }];
    let mut add = |shape, material, pose| parts.push(Part::new(shape, material, pose));
    // Desk along the far wall, two monitors and a pile of boxes on it.
    add(cuboid(1.1, 0.38, 0.025), wood, at(0.5, 2.2, 0.74));
    for (x, y) in [(-0.55, 1.85), (1.55, 1.85), (-0.55, 2.53), (1.55, 2.53)] {
        add(cuboid(0.025, 0.025, 0.355), metal, at(x, y, 0.355));
    }
    add(cuboid(1.05, 0.01, 0.25), wood, at(0.5, 2.52, 0.45));
    add(
        cuboid(0.3, 0.025, 0.19),
        screen,
        yawed(0.2, 2.35, 1.03, 0.1),
    );
    add(cuboid(0.03, 0.03, 0.07), metal, at(0.2, 2.38, 0.835));
    add(
        cuboid(0.26, 0.025, 0.17),
        screen,
        yawed(0.95, 2.3, 1.0, -0.25),
    );
    add(cuboid(0.03, 0.03, 0.06), metal, at(0.95, 2.33, 0.825));
    add(cuboid(0.15, 0.11, 0.09), card, yawed(1.35, 2.1, 0.855, 0.3));
    add(cuboid(0.1, 0.08, 0.06), card, yawed(1.33, 2.12, 1.0, -0.2));
    // Shelf on the left wall, with shelf boards sticking out.
    add(cuboid(0.18, 0.75, 0.95), wood, at(-2.62, 0.9, 0.95));
    for z in [0.45, 0.9, 1.35] {
        add(cuboid(0.2, 0.74, 0.02), wood, at(-2.6, 0.9, z));
    }
    // Cabinet on the right wall with a plant on it.
    add(cuboid(0.3, 0.5, 0.55), metal, at(2.5, 1.6, 0.55));
    add(cuboid(0.1, 0.1, 0.12), card, at(2.5, 1.8, 1.22));
    add(ellipsoid(0.22, 0.22, 0.3), green, at(2.5, 1.8, 1.55));
    // Cardboard boxes on the floor, placed by the seed.
    for i in 0..3 {
        let h = m.rng.gen_range(0.12..0.3);
        let x = [2.3, -2.2, 1.9][i] + m.rng.gen_range(-0.2..0.2);
        let y = [-0.9, -1.8, -2.5][i] + m.rng.gen_range(-0.2..0.2);
        let yaw = m.rng.gen_range(-0.5..0.5);
        parts.push(Part::new(cuboid(h * 1.3, h, h), card, yawed(x, y, h, yaw)));
    }
    // Posters and a whiteboard: thin boxes on the walls, each with its own texture.
    // (centre, half extents); colours cycle through a palette.
    let posters = [
        ([-1.6, 2.595, 1.7], [0.35, 0.005, 0.5]),
        ([1.9, 2.595, 1.75], [0.45, 0.005, 0.3]),
        ([-2.795, -1.2, 1.5], [0.005, 0.5, 0.4]),
        ([-2.795, -2.4, 1.9], [0.005, 0.35, 0.3]),
        ([2.795, -0.2, 1.6], [0.005, 0.7, 0.45]),
        ([2.795, -2.2, 1.2], [0.005, 0.4, 0.55]),
        ([0.4, -2.995, 1.5], [0.9, 0.005, 0.5]),
        ([-1.8, -2.99, 1.0], [0.45, 0.01, 1.0]),
        ([1.9, -2.995, 1.7], [0.35, 0.005, 0.45]),
        ([0.4, -2.97, 0.35], [0.6, 0.03, 0.25]),
    ];
    let palette = [
        [220.0, 80.0, 60.0],
        [80.0, 200.0, 220.0],
        [240.0, 220.0, 90.0],
        [160.0, 230.0, 120.0],
        [245.0, 245.0, 245.0],
        [230.0, 150.0, 200.0],
    ];
    for (i, (c, h)) in posters.into_iter().enumerate() {
        let colour = palette[i % palette.len()];
        let material = m.add([15.0, 15.0, 20.0], colour, 0.18 + 0.03 * i as f64);
        parts.push(Part::new(
            cuboid(h[0], h[1], h[2]),
            material,
            at(c[0], c[1], c[2]),
        ));
    }
    Object {
        id: 0,
        class: "background",
        moving: false,
        moving_from: None,
        moving_until: None,
        placement: Placement::Fixed(Iso::identity()),
        parts,
    }
}

/// The room and its occupants for a preset.
pub fn build(preset: TumPreset, seed: u64) -> World {
    let mut m = Materials {
        list: Vec::new(),
        rng: ChaCha8Rng::seed_from_u64(seed),
        seed,
    };
    let mut objects = vec![room(&mut m)];
    let chair_material = m.add([20.0, 20.0, 20.0], [140.0, 60.0, 50.0], 0.15);
    let mut next_id = 1u16;
    let mut id = || {
        let v = next_id;
        next_id += 1;
        v
    };
    match preset {
        TumPreset::Static | TumPreset::Loop | TumPreset::WideLoop => {}
        TumPreset::SittingXyz => {
            for (i, (x, y)) in [(-0.45, 1.5), (0.8, 1.45)].into_iter().enumerate() {
                let pose = yawed(x, y, 0.0, PI + 0.3 * (i as f64 - 0.5));
                let person_look = look(&mut m, i);
                objects.push(seated_person(
                    id(),
                    pose,
                    person_look,
                    0.12,
                    seed + i as u64,
                ));
                objects.push(chair(id(), pose, chair_material));
            }
        }
        TumPreset::WalkingXyz
        | TumPreset::WalkingStatic
        | TumPreset::WalkingRpy
        | TumPreset::WalkingHalfsphere => {
            for (i, start) in WALK_START.into_iter().enumerate() {
                let person_look = look(&mut m, i);
                objects.push(walking_person(id(), start, person_look));
            }
        }
        TumPreset::WalkingVaried => {
            let occupants = Occupants::draw(seed);
            objects.extend(occupants.objects(&mut m, chair_material, &mut id));
        }
    }
    // The static movable-class objects every preset has: a seated person on a chair by
    // the left wall, and an empty chair on the right.
    let seat = yawed(-1.75, 1.6, 0.0, -2.5);
    let person_look = look(&mut m, 4);
    objects.push(seated_person(id(), seat, person_look, 0.0, seed));
    objects.push(chair(id(), seat, chair_material));
    objects.push(chair(id(), yawed(1.8, 1.15, 0.0, 1.9), chair_material));
    World {
        objects,
        materials: m.list,
        light: Vector3::new(-0.3, -0.5, 0.8).normalize(),
        sky: Sky {
            up: Vector3::z(),
            horizon: [0.0; 3],
            zenith: [0.0; 3],
        },
    }
}

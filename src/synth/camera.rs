//! Pinhole intrinsics and the camera trajectories of every preset.
//!
//! Trajectories are closed-form functions of time (sums of sinusoids), so they are smooth
//! (no jumps, continuous velocity) and exactly reproducible. Speeds are those of the TUM
//! hand-held sequences: at most ~0.45 m/s and ~40 deg/s. Camera frame: x right, y down,
//! z forward; poses are camera-to-world.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::{KittiPreset, TumPreset};
use crate::trajectory::Pose;

/// A pinhole camera without distortion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: usize,
    pub height: usize,
}

/// The TUM RGB-D default intrinsics (the values ORB-SLAM2's TUM1.yaml-style files use for
/// the registered Kinect images).
pub const TUM_INTRINSICS: Intrinsics = Intrinsics {
    fx: 525.0,
    fy: 525.0,
    cx: 319.5,
    cy: 239.5,
    width: 640,
    height: 480,
};

/// KITTI odometry sequence 00 (rectified grey cameras, from its calib.txt).
pub const KITTI_INTRINSICS: Intrinsics = Intrinsics {
    fx: 718.856,
    fy: 718.856,
    cx: 607.1928,
    cy: 185.2157,
    width: 1241,
    height: 376,
};

/// KITTI 00's baseline times fx (from P1 in its calib.txt; ORB-SLAM2's KITTI00-02.yaml
/// Camera.bf).
pub const KITTI_BF: f64 = 386.1448;

/// KITTI stereo baseline in metres (~0.54).
pub const KITTI_BASELINE: f64 = KITTI_BF / KITTI_INTRINSICS.fx;

/// TUM frame rate (Kinect, 30 Hz) and KITTI's (10 Hz).
pub const TUM_FPS: f64 = 30.0;
pub const KITTI_FPS: f64 = 10.0;

/// A camera rotation looking from `pos` at `target`, with `up` the world's up direction
/// and a roll (radians, about the optical axis).
fn look_at(pos: Vector3<f64>, target: Vector3<f64>, up: Vector3<f64>, roll: f64) -> Pose {
    let forward = (target - pos).normalize();
    let right = forward.cross(&up).normalize();
    let down = forward.cross(&right);
    let base = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward]));
    let rot = base * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
    Pose::from_parts(
        Translation3::from(pos),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Yaw (about world up, 0 = looking along +y), tilt (down positive) and roll.
fn yaw_tilt_roll(pos: Vector3<f64>, yaw: f64, tilt: f64, roll: f64) -> Pose {
    let forward = Vector3::new(-yaw.sin() * tilt.cos(), yaw.cos() * tilt.cos(), -tilt.sin());
    look_at(pos, pos + forward, Vector3::z(), roll)
}

fn wave(amplitude: f64, period: f64, phase: f64, t: f64) -> f64 {
    amplitude * (2.0 * PI * t / period + phase).sin()
}

/// Where the room camera rests (world z up; metres) and what it looks at.
const ROOM_EYE: [f64; 3] = [0.0, -1.6, 1.35];
const ROOM_TARGET: [f64; 3] = [0.0, 0.8, 0.9];

/// Highest yaw rate of the `loop` preset (rad/s, ~34 deg/s: TUM's faster hand-held turns).
const LOOP_YAW_RATE: f64 = 0.6;
/// Highest speed of the `loop` preset (m/s) and the largest loop radius (m, fits the room).
const LOOP_SPEED: f64 = 0.3;
const LOOP_MAX_RADIUS: f64 = 0.5;
/// The `wide_loop` preset's largest radius (m) and its centre, the middle of the room (its
/// walls stay 1.8 m or more from the camera).
const WIDE_LOOP_MAX_RADIUS: f64 = 1.0;
const WIDE_LOOP_CENTRE: [f64; 3] = [0.0, -0.2, 1.35];
/// How far (share of a lap) the `wide_loop` camera goes on past its start: a monocular map
/// begins a second or two in, so the lap's first views alone would give it nothing to
/// close the loop on.
pub const WIDE_LOOP_OVERRUN: f64 = 0.25;

/// The loop presets' yaw at `phase` (0 .. 2 pi) of a loop lasting `duration` seconds: one
/// full turn, or, too short for one at a hand-held rate, a turn away and back.
fn loop_yaw(phase: f64, duration: f64) -> f64 {
    let full_turn = 2.0 * PI / LOOP_YAW_RATE;
    if duration >= full_turn {
        phase
    } else {
        let amplitude = (LOOP_YAW_RATE * duration / PI).min(PI);
        amplitude * 0.5 * (1.0 - phase.cos())
    }
}

/// Camera pose of a TUM preset at time `t`; `duration` is the time of the last frame
/// (the `loop` preset returns to its start pose then).
pub fn tum_pose(preset: TumPreset, t: f64, duration: f64) -> Pose {
    let eye = Vector3::from(ROOM_EYE);
    let target = Vector3::from(ROOM_TARGET);
    match preset {
        TumPreset::Static => {
            let pos = eye
                + Vector3::new(
                    wave(0.35, 9.0, 0.0, t),
                    wave(0.25, 7.0, 1.0, t),
                    wave(0.08, 5.0, 0.5, t),
                );
            let look = target + Vector3::new(wave(0.4, 11.0, 0.3, t), 0.0, wave(0.15, 6.5, 0.0, t));
            look_at(pos, look, Vector3::z(), wave(0.04, 8.0, 0.0, t))
        }
        TumPreset::WalkingXyz | TumPreset::SittingXyz | TumPreset::WalkingVaried => {
            let offset = Vector3::new(
                wave(0.35, 7.0, 0.0, t),
                wave(0.3, 9.0, 0.7, t),
                wave(0.12, 5.0, 0.3, t),
            );
            let jitter = Vector3::new(wave(0.03, 3.1, 0.0, t), 0.0, wave(0.02, 2.3, 0.0, t));
            look_at(eye + offset, target + offset + jitter, Vector3::z(), 0.0)
        }
        TumPreset::WalkingStatic => {
            let pos = eye + Vector3::new(wave(0.008, 3.0, 0.0, t), 0.0, wave(0.006, 2.2, 0.4, t));
            let look =
                target + Vector3::new(wave(0.01, 4.1, 0.0, t), 0.0, wave(0.008, 3.3, 0.0, t));
            look_at(pos, look, Vector3::z(), wave(0.004, 5.0, 0.0, t))
        }
        TumPreset::WalkingRpy => {
            let pos = eye + Vector3::new(wave(0.03, 4.0, 0.0, t), 0.0, wave(0.02, 3.0, 0.0, t));
            yaw_tilt_roll(
                pos,
                wave(0.3, 4.5, 0.0, t),
                0.15 + wave(0.15, 3.5, 0.0, t),
                wave(0.3, 4.5, 1.3, t),
            )
        }
        TumPreset::WalkingHalfsphere => {
            let centre = Vector3::new(0.0, 0.25, 1.0);
            let radius = 2.0;
            let azimuth = wave(0.5, 18.0, 0.0, t);
            let elevation = 0.22 + wave(0.15, 10.0, 0.0, t);
            let pos = centre
                + radius
                    * Vector3::new(
                        azimuth.sin() * elevation.cos(),
                        -azimuth.cos() * elevation.cos(),
                        elevation.sin(),
                    );
            look_at(pos, centre, Vector3::z(), wave(0.05, 7.0, 0.0, t))
        }
        TumPreset::Loop => {
            let duration = duration.max(1.0 / TUM_FPS);
            let phase = 2.0 * PI * (t / duration);
            let radius = (LOOP_SPEED * duration / (2.0 * PI)).min(LOOP_MAX_RADIUS);
            let centre = Vector3::new(0.0, -0.8, 1.35);
            let pos = centre + radius * Vector3::new(phase.sin(), -phase.cos(), 0.0);
            yaw_tilt_roll(pos, loop_yaw(phase, duration), 0.15, 0.0)
        }
        TumPreset::WideLoop => {
            // One turn at walking pace, then on past the start; looking outwards, so that
            // the nearer walls give the sideways motion parallax.
            let lap = duration.max(1.0 / TUM_FPS) / (1.0 + WIDE_LOOP_OVERRUN);
            let phase = 2.0 * PI * (t / lap);
            let radius = (LOOP_SPEED * lap / (2.0 * PI)).min(WIDE_LOOP_MAX_RADIUS);
            let outward = Vector3::new(phase.sin(), -phase.cos(), 0.0);
            let pos = Vector3::from(WIDE_LOOP_CENTRE) + radius * outward;
            // yaw_tilt_roll's yaw 0 looks along +y; outward at phase 0 is -y.
            yaw_tilt_roll(pos, loop_yaw(phase, lap) + PI, 0.15, 0.0)
        }
    }
}

/// The road: its centre line (of the ego lane) is `x = a (1 - cos(z / lambda))` in the
/// first camera's frame (y down), at this height below the camera (KITTI's camera is
/// mounted 1.65 m above the road).
pub const KITTI_CAMERA_HEIGHT: f64 = 1.65;

/// Road shape and ego speed per KITTI preset: (amplitude m, wavelength m, speed m/s).
pub fn kitti_road(preset: KittiPreset) -> (f64, f64, f64) {
    match preset {
        KittiPreset::Street | KittiPreset::Static => (5.0, 40.0, 8.0),
        KittiPreset::Highway => (10.0, 90.0, 15.0),
    }
}

/// Point and heading (about y, radians) of the ego lane at distance `z` along the road.
pub fn road_at(preset: KittiPreset, z: f64) -> (Vector3<f64>, f64) {
    let (a, lambda, _) = kitti_road(preset);
    let x = a * (1.0 - (z / lambda).cos());
    let slope = a / lambda * (z / lambda).sin();
    (Vector3::new(x, 0.0, z), slope.atan())
}

/// A frame on the road: `lateral` metres right of the ego lane at distance `z`, heading
/// along the road (`reverse` for oncoming traffic), origin on the road surface.
pub fn road_frame(preset: KittiPreset, z: f64, lateral: f64, reverse: bool) -> Pose {
    let (centre, heading) = road_at(preset, z);
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), heading);
    let pos = centre
        + rot * Vector3::new(lateral, 0.0, 0.0)
        + Vector3::new(0.0, KITTI_CAMERA_HEIGHT, 0.0);
    let rot = if reverse {
        rot * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI)
    } else {
        rot
    };
    Pose::from_parts(Translation3::from(pos), rot)
}

/// Left camera pose of a KITTI preset at time `t` (identity at `t = 0`, as KITTI's
/// poses/00.txt starts). A car's body sways slightly: small pitch and roll.
pub fn kitti_pose(preset: KittiPreset, t: f64) -> Pose {
    let (_, _, speed) = kitti_road(preset);
    let (centre, heading) = road_at(preset, speed * t);
    let sway = |amp: f64, period: f64| amp * (1.0 - (2.0 * PI * t / period).cos());
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), heading)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), sway(0.002, 1.7))
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), sway(0.0015, 2.3));
    Pose::from_parts(Translation3::from(centre), rot)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rates(pose: impl Fn(f64) -> Pose, seconds: f64, dt: f64) -> (f64, f64, f64) {
        let (mut v_max, mut w_max, mut jump) = (0.0f64, 0.0f64, 0.0f64);
        let mut prev_v: Option<f64> = None;
        let mut t = 0.0;
        while t + dt <= seconds {
            let a = pose(t);
            let b = pose(t + dt);
            let v = (b.translation.vector - a.translation.vector).norm() / dt;
            let w = a.rotation.angle_to(&b.rotation) / dt;
            if let Some(p) = prev_v {
                jump = jump.max((v - p).abs());
            }
            prev_v = Some(v);
            v_max = v_max.max(v);
            w_max = w_max.max(w);
            t += dt;
        }
        (v_max, w_max.to_degrees(), jump)
    }

    #[test]
    fn tum_trajectories_move_like_hand_held_cameras() {
        for preset in TumPreset::ALL {
            let (v, w, jump) = rates(|t| tum_pose(preset, t, 12.0), 12.0, 1.0 / 30.0);
            assert!(v < 0.5, "{preset:?}: {v} m/s");
            assert!(w < 45.0, "{preset:?}: {w} deg/s");
            assert!(
                jump < 0.05,
                "{preset:?}: speed jumps by {jump} m/s per frame"
            );
            if preset != TumPreset::WalkingStatic {
                assert!(v > 0.1 || w > 10.0, "{preset:?} barely moves");
            }
        }
    }

    #[test]
    fn loops_return_to_their_start() {
        for (preset, overrun) in [
            (TumPreset::Loop, 0.0),
            (TumPreset::WideLoop, WIDE_LOOP_OVERRUN),
        ] {
            for duration in [2.0, 4.0, 12.0] {
                let lap = duration / (1.0 + overrun);
                let a = tum_pose(preset, 0.0, duration);
                let b = tum_pose(preset, lap, duration);
                let mid = tum_pose(preset, lap / 2.0, duration);
                assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
                assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
                assert!(a.rotation.angle_to(&mid.rotation) > 0.3);
            }
        }
    }

    #[test]
    fn kitti_starts_at_identity_and_drives_forward() {
        for preset in KittiPreset::ALL {
            let p0 = kitti_pose(preset, 0.0);
            assert!(p0.translation.vector.norm() < 1e-12);
            assert!(p0.rotation.angle() < 1e-12);
            let p = kitti_pose(preset, 1.0);
            assert!(p.translation.vector.z > 7.0);
            let (v, w, _) = rates(|t| kitti_pose(preset, t), 20.0, 0.1);
            assert!(v < 17.0 && w < 10.0, "{preset:?}: {v} m/s {w} deg/s");
        }
    }
}

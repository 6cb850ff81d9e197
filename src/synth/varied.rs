//! The occupants of the `walking_varied` preset: persons and a box whose paths and timing
//! the seed draws.
//!
//! The other walking presets move their walkers round one fixed ellipse at one speed, and
//! their seed changes only textures; so a moving-object mask checked on them is never asked
//! about a walker who stops, turns or comes towards the camera, or about an object that
//! starts or stops moving. Here the seed draws:
//! - two walkers, each going to and fro along its own lane of waypoints ([`NEAR_LANE`],
//!   [`FAR_LANE`]) in the free middle of the room: the near walker comes from the left of the room towards the
//!   camera and crosses 1.2-1.6 m in front of it along x (the `walking_xyz` camera's own
//!   motion); the far walker crosses the back of the room ~3 m away, where the near one
//!   hides it as it passes. Each run between two stops has its own speed (0.4-1.1 m/s);
//!   a walker stops 0.5-1.5 s at each lane end (and at some waypoints), then turns on the
//!   spot; waypoints walked through are rounded so that the body turns smoothly; the gait
//!   phase follows the distance walked, so legs and arms stop with the body;
//! - a person seated on a chair by the desk who stands up at 2.5-6 s, walks off to the
//!   right of the room (out of view) and comes and goes along its own lane (before standing
//!   up, every part is still);
//! - a box of class `box` (no detector knows it) pushed along the floor at 0.3-0.5 m/s for
//!   2-4 s from 1-4 s on, still before and after, in the middle of the room.
//!
//! The lanes, the box's slide and the furniture keep clear of each other by construction
//! (waypoints are jittered within ranges that keep them so; a unit test checks it over many
//! seeds), so nobody walks through anybody at any time. A draw is kept only if, seen from
//! the `walking_xyz` camera in the first [`CHECK_S`] seconds, the near walker passes
//! 1.2-1.6 m from the camera while the far one is 3 m or more away, the far one is partly
//! behind the near one, a walker pauses in view and a walker's distance to the camera
//! changes by half or more; else the seed's next draw is tried ([`Occupants::draw`]).
//! Walks are periodic and drawn once per seed, functions of time only, so a short sequence
//! is the start of a long one.

use std::f64::consts::PI;
use std::ops::Range;
use std::sync::Arc;

use nalgebra::{Point3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::camera::{tum_pose, TUM_INTRINSICS};
use super::room::{at, chair, cuboid, ellipsoid, look, pitch, yawed, Look, Materials};
use super::room::{ARM_SWING, LEG_SWING, STRIDE};
use super::scene::{Iso, Motion, Object, Part, Placement};
use super::texture::mix;
use super::TumPreset;

type P2 = Vector2<f64>;

/// Window in which a draw is checked: the 300 frames (10 s) of a TUM-length sequence and a
/// margin; time step of the check.
const CHECK_S: f64 = 12.0;
const CHECK_DT: f64 = 0.1;
/// Draws tried per seed before the best one is kept (seeds pass within a few).
const MAX_ATTEMPTS: u64 = 200;
/// Salt of the draws' random streams (keeps them apart from the texture seeds).
const VARIED_SALT: u64 = 0x7661_7269_6564;

/// Cruise speeds of a walker (m/s): a slow to a brisk indoor walk (TUM's walkers go
/// ~0.8 m/s). A walker keeps one speed between two stops.
const SPEED: Range<f64> = 0.4..1.1;
/// Pause lengths at a stop (s).
const PAUSE_S: Range<f64> = 0.5..1.5;
/// Chance that a walker stops at a waypoint inside its lane (it always stops at the ends).
const PAUSE_CHANCE: f64 = 0.35;
/// Acceleration when starting and stopping (m/s^2): people reach walking speed within
/// about a second of gait initiation.
const ACCEL: f64 = 1.2;
/// Corners are rounded by circular arcs that start this far (m) before a waypoint walked
/// through and end as far after it (at most 40% of a leg), so the heading turns within
/// about half a second at walking speed.
const CORNER: f64 = 0.6;
const CORNER_SHARE: f64 = 0.4;
/// Turning rate on the spot at the end of a pause (rad/s: about face in ~1 s).
const PIVOT_RATE: f64 = 3.0;

/// Body proportions shared with the other presets' walkers (room.rs): hip at 0.92 m, thigh
/// and shin 0.46 m each, torso centre 0.28 m and head 0.72 m above the hip, shoulders
/// 0.53 m above it and 0.28 m out, arms 0.3 m long, legs 0.11 m either side.
const HIP: f64 = 0.92;
const THIGH: f64 = 0.46;
const SHIN: f64 = 0.46;
const TORSO_UP: f64 = 0.28;
const HEAD_UP: f64 = 0.72;
const SHOULDER_UP: f64 = 0.53;
const SHOULDER_OUT: f64 = 0.28;
const ARM: f64 = 0.3;
const LEG_OUT: f64 = 0.11;
/// Body bob of the gait (m; as the other walkers).
const BOB: f64 = 0.0125;

/// The stand-up: it starts at a seed-drawn time in this range (s: 25-60% of a 300-frame
/// sequence), takes `STAND_S` (a sit-to-stand takes 1-2 s), then the person walks.
const STAND_AT: Range<f64> = 2.5..6.0;
const STAND_S: f64 = 1.4;
/// Seated: hip 0.54 m high (the chair seat is at 0.475 m) over the chair origin, which is
/// `THIGH` behind the feet; arms forward on the thighs; the trunk leans forward up to
/// `RISE_LEAN` half-way up.
const SEAT_HIP: f64 = 0.54;
const SEAT_ARM: f64 = 0.6;
const RISE_LEAN: f64 = 0.45;

/// A jittered floor point: centre (world x, y in m) and half-range of the jitter.
#[derive(Debug, Clone, Copy)]
struct Jittered {
    centre: [f64; 2],
    jitter: [f64; 2],
}

const fn jittered(x: f64, y: f64, jx: f64, jy: f64) -> Jittered {
    Jittered {
        centre: [x, y],
        jitter: [jx, jy],
    }
}

impl Jittered {
    fn draw(&self, rng: &mut ChaCha8Rng) -> P2 {
        P2::new(
            self.centre[0] + rng.gen_range(-self.jitter[0]..=self.jitter[0]),
            self.centre[1] + rng.gen_range(-self.jitter[1]..=self.jitter[1]),
        )
    }
}

/// The lanes (layout: camera near y = -1.6 looking towards +y; see room.rs). Jitter ranges
/// keep every lane 0.6 m or more from every other one and 0.35 m or more from the
/// furniture (the test `lanes_keep_clear_of_each_other_the_box_and_the_furniture` checks
/// it over many seeds).
///
/// Near walker: from the left of the room (camera ~2.5 m away) towards the camera, then
/// across in front of it, 1.45 m away (1.15-1.75 m as the `walking_xyz` camera moves
/// 0.3 m to and fro).
const NEAR_LANE: [Jittered; 3] = [
    jittered(-1.0, 0.67, 0.08, 0.03),
    jittered(-0.7, -0.15, 0.08, 0.03),
    jittered(0.95, -0.12, 0.12, 0.03),
];
/// Far walker: across the back of the room, in front of the desk (camera ~3 m away).
const FAR_LANE: [Jittered; 3] = [
    jittered(-0.74, 1.36, 0.04, 0.05),
    jittered(-0.22, 1.38, 0.12, 0.04),
    jittered(0.3, 1.34, 0.04, 0.05),
];
/// The person who stands up: its chair by the desk's right end facing the camera (centre,
/// jitter; yaw and its jitter), then its lane from in front of the chair to the right of
/// the room, out of view.
const RISER_CHAIR: Jittered = jittered(1.14, 1.45, 0.04, 0.03);
const RISER_YAW: f64 = PI - 0.36;
const RISER_YAW_JITTER: f64 = 0.08;
const RISER_LANE: [Jittered; 2] = [
    jittered(1.32, 0.56, 0.04, 0.04),
    jittered(1.95, 0.3, 0.05, 0.05),
];

/// The pushed box: edge lengths (m), speed (m/s), pushed stretch (s), start of the stretch
/// (s), and the speed ramps at its ends (s) inside the stretch.
const BOX_EDGE: Range<f64> = 0.35..0.5;
const BOX_SPEED: Range<f64> = 0.3..0.5;
const BOX_PUSH_S: Range<f64> = 2.0..4.0;
const BOX_FROM: Range<f64> = 1.0..4.0;
const BOX_RAMP_S: f64 = 0.3;
/// Where the box's centre may be: depth range (world y, m), the width of the room's
/// middle (x, m), and the clearance from the lanes' centre lines (m: a walker's feet reach
/// 0.2 m sideways; the box is too low for the arms) and from the furniture.
const BOX_Y: Range<f64> = 0.2..1.0;
const BOX_X: Range<f64> = -0.6..0.9;
const BOX_LANE_CLEARANCE: f64 = 0.25;
const BOX_FURNITURE_CLEARANCE: f64 = 0.05;
/// Slides drawn per box before the fallback (the shortest slide the ranges allow, at a spot
/// that always fits).
const BOX_TRIES: usize = 4000;
const BOX_FALLBACK: [f64; 2] = [0.0, 0.56];

/// The checks' distances to the camera (m): near walker, far walker; the share of the far
/// walker's width the near one must cover; a person's half-width (m) and the image margin
/// (px) it counts as in view within; the factor a walker's distance must change by within
/// `RADIAL_WINDOW_S`.
const NEAR: Range<f64> = 1.2..1.6;
const FAR: f64 = 3.0;
const OCCLUSION_SHARE: f64 = 0.4;
const PERSON_HALF_WIDTH: f64 = 0.25;
const VIEW_MARGIN: f64 = 40.0;
const RADIAL_RATIO: f64 = 1.5;
const RADIAL_WINDOW_S: f64 = 5.0;

/// A floor footprint the persons and the box keep clear of.
#[derive(Debug, Clone, Copy)]
enum Obstacle {
    Rect { x: [f64; 2], y: [f64; 2] },
    Circle { centre: P2, radius: f64 },
}

impl Obstacle {
    /// Distance from `p` to the footprint (0 inside).
    fn distance(&self, p: &P2) -> f64 {
        match self {
            Obstacle::Rect { x, y } => {
                let dx = (x[0] - p.x).max(p.x - x[1]).max(0.0);
                let dy = (y[0] - p.y).max(p.y - y[1]).max(0.0);
                dx.hypot(dy)
            }
            Obstacle::Circle { centre, radius } => ((p - centre).norm() - radius).max(0.0),
        }
    }
}

/// The room's fixed footprints (see room.rs): desk, shelf, cabinet, the seated person by
/// the left wall with its chair and feet, the empty chair, the cardboard box by the right
/// wall at its widest seed-drawn extent.
const FURNITURE: [Obstacle; 6] = [
    Obstacle::Rect {
        x: [-0.6, 1.6],
        y: [1.82, 2.58],
    },
    Obstacle::Rect {
        x: [-2.8, -2.4],
        y: [0.15, 1.65],
    },
    Obstacle::Rect {
        x: [2.2, 2.8],
        y: [1.1, 2.1],
    },
    Obstacle::Circle {
        centre: P2::new(-1.65, 1.45),
        radius: 0.5,
    },
    Obstacle::Circle {
        centre: P2::new(1.8, 1.15),
        radius: 0.32,
    },
    Obstacle::Rect {
        x: [1.61, 2.8],
        y: [-1.4, -0.21],
    },
];

/// The footprint of the riser's chair and of its legs while seated.
fn chair_footprint(chair: &P2, fwd: &P2) -> [Obstacle; 2] {
    [
        Obstacle::Circle {
            centre: *chair,
            radius: 0.32,
        },
        Obstacle::Circle {
            centre: chair + fwd * 0.3,
            radius: 0.25,
        },
    ]
}

/// Distance from `p` to the segment `a`-`b`.
fn segment_distance(p: &P2, a: &P2, b: &P2) -> f64 {
    let ab = b - a;
    let u = ((p - a).dot(&ab) / ab.norm_squared().max(f64::EPSILON)).clamp(0.0, 1.0);
    (p - a - ab * u).norm()
}

/// One geometric piece of a route, starting at arc length `s0`.
#[derive(Debug, Clone)]
enum Piece {
    Line {
        s0: f64,
        a: P2,
        dir: P2,
        len: f64,
    },
    /// A rounded corner: a circular arc from `a` (heading `dir` there) about `centre`,
    /// turning by `sign` (+1 left, -1 right) one radian per `radius` metres.
    Arc {
        s0: f64,
        a: P2,
        dir: P2,
        centre: P2,
        radius: f64,
        sign: f64,
        len: f64,
    },
}

/// Angle between two directions (0 = straight on).
fn turn(a: &P2, b: &P2) -> f64 {
    a.perp(b).atan2(a.dot(b)).abs()
}

fn rotate(v: &P2, angle: f64) -> P2 {
    let (s, c) = angle.sin_cos();
    P2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

impl Piece {
    fn s0(&self) -> f64 {
        match self {
            Piece::Line { s0, .. } | Piece::Arc { s0, .. } => *s0,
        }
    }

    fn len(&self) -> f64 {
        match self {
            Piece::Line { len, .. } | Piece::Arc { len, .. } => *len,
        }
    }

    /// The arc that leaves the line along `d_in` at `a` and joins the line along `d_out`
    /// (unit vectors) after turning by their angle; tangent lengths `r` either side of
    /// the waypoint. Nearly straight on, a line.
    fn corner(s0: f64, a: P2, d_in: P2, d_out: P2, r: f64) -> Self {
        let angle = turn(&d_in, &d_out);
        if angle < 1e-6 {
            return Piece::Line {
                s0,
                a,
                dir: d_in,
                len: 2.0 * r,
            };
        }
        let sign = if d_in.perp(&d_out) >= 0.0 { 1.0 } else { -1.0 };
        let radius = r / (angle / 2.0).tan();
        Piece::Arc {
            s0,
            a,
            dir: d_in,
            centre: a + rotate(&d_in, sign * PI / 2.0) * radius,
            radius,
            sign,
            len: angle * radius,
        }
    }

    /// Position and unit heading at arc length `s` (clamped to the piece).
    fn at(&self, s: f64) -> (P2, P2) {
        match self {
            Piece::Line { s0, a, dir, len } => (a + dir * (s - s0).clamp(0.0, *len), *dir),
            Piece::Arc {
                s0,
                a,
                dir,
                centre,
                radius,
                sign,
                len,
            } => {
                let angle = sign * (s - s0).clamp(0.0, *len) / radius;
                (centre + rotate(&(a - centre), angle), rotate(dir, angle))
            }
        }
    }
}

/// A stretch of the time profile: from `t0`, distance `s0 + v0 dt + acc dt^2 / 2`.
#[derive(Debug, Clone, Copy)]
struct Phase {
    t0: f64,
    s0: f64,
    v0: f64,
    acc: f64,
}

/// The gait of one run (stop to stop): phase `phi0 + rate (s - s0)` (radians; legs
/// together at multiples of pi, which is where every run ends).
#[derive(Debug, Clone, Copy)]
struct Gait {
    s0: f64,
    phi0: f64,
    rate: f64,
}

/// A turn on the spot at the end of a pause, from heading `yaw0` to `yaw1` over
/// `[t0, t1]`.
#[derive(Debug, Clone, Copy)]
struct Pivot {
    t0: f64,
    t1: f64,
    yaw0: f64,
    yaw1: f64,
}

/// The still part of a pause (for the draw's checks).
#[derive(Debug, Clone, Copy)]
struct Pause {
    from: f64,
    until: f64,
}

/// Where a walker is at one instant.
#[derive(Debug, Clone, Copy)]
struct Spot {
    position: P2,
    /// Heading as a yaw about world up (0 = facing +y).
    yaw: f64,
    /// Gait phase (radians).
    phase: f64,
}

fn heading_yaw(heading: &P2) -> f64 {
    (-heading.x).atan2(heading.y)
}

/// `b - a` wrapped to [-pi, pi].
fn yaw_step(a: f64, b: f64) -> f64 {
    let d = (b - a).rem_euclid(2.0 * PI);
    if d > PI {
        d - 2.0 * PI
    } else {
        d
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// One period of a walk, in its own time from 0: a path of straight legs and rounded
/// corners, the distance along it over time, and the turns on the spot. It starts and
/// ends standing at the same place facing the same way.
#[derive(Debug, Clone, Default)]
struct Route {
    pieces: Vec<Piece>,
    phases: Vec<Phase>,
    gait: Vec<Gait>,
    pivots: Vec<Pivot>,
    pauses: Vec<Pause>,
    /// Heading while standing at the start, before the first turn on the spot.
    initial_yaw: f64,
}

impl Route {
    /// Distance walked by time `t`.
    fn distance(&self, t: f64) -> f64 {
        let i = self.phases.partition_point(|p| p.t0 <= t);
        let Some(p) = i.checked_sub(1).and_then(|i| self.phases.get(i)) else {
            return 0.0;
        };
        let dt = t - p.t0;
        p.s0 + p.v0 * dt + 0.5 * p.acc * dt * dt
    }

    /// The spot at time `t`; `first_yaw` replaces the heading the first turn on the spot
    /// starts from (for a walk that starts facing elsewhere than it ends).
    fn spot(&self, t: f64, first_yaw: Option<f64>) -> Spot {
        let s = self.distance(t);
        // The piece that reaches `s` (at a stop, the one walked in on).
        let i = self.pieces.partition_point(|p| p.s0() < s);
        let piece = i.checked_sub(1).and_then(|i| self.pieces.get(i));
        let (position, mut yaw) = match piece {
            Some(piece) => {
                let (p, heading) = piece.at(s);
                (p, heading_yaw(&heading))
            }
            None => (
                self.pieces.first().map_or(P2::zeros(), |p| p.at(0.0).0),
                first_yaw.unwrap_or(self.initial_yaw),
            ),
        };
        let k = self.pivots.partition_point(|p| p.t0 <= t);
        if let Some(p) = k.checked_sub(1).and_then(|k| self.pivots.get(k)) {
            if t <= p.t1 {
                let yaw0 = if k == 1 {
                    first_yaw.unwrap_or(p.yaw0)
                } else {
                    p.yaw0
                };
                let u = smoothstep((t - p.t0) / (p.t1 - p.t0).max(f64::EPSILON));
                yaw = yaw0 + yaw_step(yaw0, p.yaw1) * u;
            }
        }
        let g = self.gait.partition_point(|g| g.s0 < s);
        let phase = g
            .checked_sub(1)
            .and_then(|g| self.gait.get(g))
            .map_or(0.0, |g| g.phi0 + g.rate * (s - g.s0));
        Spot {
            position,
            yaw,
            phase,
        }
    }
}

/// Lays a route run by run. A run: stand still, turn on the spot towards the first
/// waypoint, walk through the waypoints (rounded corners) and stop at the last.
struct Builder {
    route: Route,
    at: P2,
    heading: P2,
    t: f64,
    s: f64,
    phi: f64,
}

impl Builder {
    fn new(at: P2, heading: P2) -> Self {
        Builder {
            route: Route {
                initial_yaw: heading_yaw(&heading),
                ..Route::default()
            },
            at,
            heading,
            t: 0.0,
            s: 0.0,
            phi: 0.0,
        }
    }

    fn push_line(&mut self, from: P2, d: P2) {
        let len = d.norm();
        if len > 0.0 {
            self.route.pieces.push(Piece::Line {
                s0: self.s,
                a: from,
                dir: d / len,
                len,
            });
            self.s += len;
        }
    }

    /// Stands `still` seconds, turns to `points[0]` and walks through `points` at `speed`
    /// (speeding up from rest and slowing down to the stop at the last point).
    fn run(&mut self, still: f64, points: &[P2], speed: f64) {
        let Some(&last) = points.last() else {
            return;
        };
        let first_dir = (points[0] - self.at).normalize();
        let (yaw0, yaw1) = (heading_yaw(&self.heading), heading_yaw(&first_dir));
        let t0 = self.t + still;
        let go = t0 + yaw_step(yaw0, yaw1).abs() / PIVOT_RATE;
        self.route.pauses.push(Pause {
            from: self.t,
            until: t0,
        });
        self.route.pivots.push(Pivot {
            t0,
            t1: go,
            yaw0,
            yaw1,
        });

        // The path: straight legs, rounded corners at the waypoints walked through.
        let start_s = self.s;
        let mut leg_from = self.at;
        for (j, w) in points.iter().enumerate() {
            let d_in = w - leg_from;
            let Some(out) = points.get(j + 1) else {
                self.push_line(leg_from, d_in);
                break;
            };
            let d_out = out - w;
            let r = CORNER
                .min(CORNER_SHARE * d_in.norm())
                .min(CORNER_SHARE * d_out.norm());
            let (d_in, d_out) = (d_in.normalize(), d_out.normalize());
            let a = w - d_in * r;
            self.push_line(leg_from, a - leg_from);
            let corner = Piece::corner(self.s, a, d_in, d_out, r);
            self.s += corner.len();
            self.route.pieces.push(corner);
            leg_from = w + d_out * r;
        }
        let end = self.s;
        let length = end - start_s;

        // Timing: speed up, cruise, slow down to the stop.
        let v = speed.min((ACCEL * length).sqrt());
        let ramp = v / ACCEL;
        let ramp_len = v * v / (2.0 * ACCEL);
        let mut t = go;
        for (acc, duration, s0, v0) in [
            (ACCEL, ramp, start_s, 0.0),
            (
                0.0,
                (length - 2.0 * ramp_len).max(0.0) / v,
                start_s + ramp_len,
                v,
            ),
            (-ACCEL, ramp, end - ramp_len, v),
        ] {
            self.route.phases.push(Phase { t0: t, s0, v0, acc });
            t += duration;
        }
        self.route.phases.push(Phase {
            t0: t,
            s0: end,
            v0: 0.0,
            acc: 0.0,
        });
        // Whole half-strides per run, so the legs are together at the stop.
        let half_steps = (2.0 * length / STRIDE).round().max(1.0);
        self.route.gait.push(Gait {
            s0: start_s,
            phi0: self.phi,
            rate: PI * half_steps / length,
        });
        self.phi += PI * half_steps;
        self.heading = (last - leg_from).try_normalize(1e-12).unwrap_or(first_dir);
        self.at = last;
        self.t = t;
    }
}

/// A lane walked to and fro for ever: one period of it, and when the period starts.
#[derive(Debug, Clone)]
struct Walk {
    route: Route,
    period: f64,
    /// Gait phase gained per period (whole strides' worth: the legs are together then).
    phase_step: f64,
    /// Sequence time of the period's time 0 (negative: the walk was under way at time 0).
    start: f64,
    /// The heading the very first turn on the spot starts from, if not the period's.
    first_yaw: Option<f64>,
}

impl Walk {
    /// Walks `lane` (its first point where the period starts and ends) to and fro: a stop
    /// at each end, at each waypoint between with `PAUSE_CHANCE`; the pause lengths and
    /// the speed of each run are drawn from `rng`.
    fn to_and_fro(rng: &mut ChaCha8Rng, lane: &[P2], start: f64) -> Self {
        let n = lane.len();
        let mut b = Builder::new(lane[0], (lane[0] - lane[1]).normalize());
        let there = (1..n).collect::<Vec<_>>();
        let back = (0..n - 1).rev().collect::<Vec<_>>();
        let mut still = rng.gen_range(PAUSE_S);
        let mut points = Vec::new();
        for i in there.into_iter().chain(back) {
            points.push(lane[i]);
            if i == 0 || i == n - 1 || rng.gen_bool(PAUSE_CHANCE) {
                let speed = rng.gen_range(SPEED);
                b.run(still, &points, speed);
                points.clear();
                still = rng.gen_range(PAUSE_S);
            }
        }
        // The next period starts with the pause at the lane's first point: its length is
        // the first run's (drawn first), so the loop closes exactly.
        Walk {
            period: b.t,
            phase_step: b.phi,
            route: b.route,
            start,
            first_yaw: None,
        }
    }

    fn spot(&self, t: f64) -> Spot {
        let tau = (t - self.start).max(0.0);
        let k = (tau / self.period).floor();
        let local = tau - k * self.period;
        let first_yaw = if k == 0.0 { self.first_yaw } else { None };
        let mut spot = self.route.spot(local, first_yaw);
        spot.phase += k * self.phase_step;
        spot
    }

    /// The still parts of the pauses in `[0, until]` (sequence time).
    fn pauses(&self, until: f64) -> Vec<Pause> {
        let mut out = Vec::new();
        let mut k = ((-self.start) / self.period).floor().max(0.0);
        loop {
            let base = self.start + k * self.period;
            if base > until {
                return out;
            }
            for p in &self.route.pauses {
                let (from, to) = (base + p.from, base + p.until);
                if to > 0.0 && from < until {
                    out.push(Pause {
                        from: from.max(0.0),
                        until: to,
                    });
                }
            }
            k += 1.0;
        }
    }
}

/// Joint angles and body pose of a person at one instant.
#[derive(Debug, Clone, Copy)]
struct Stance {
    /// Floor frame (facing local +y) in the world.
    body: Iso,
    /// Hip centre in the floor frame.
    hip: Vector3<f64>,
    /// Forward lean of the trunk about the hip (rad).
    lean: f64,
    /// Forward pitch of each thigh and flexion of each knee (left, right; rad).
    thigh: [f64; 2],
    knee: [f64; 2],
    /// Forward pitch of each arm from the shoulder (rad).
    arm: [f64; 2],
}

type StanceFn = Arc<dyn Fn(f64) -> Stance + Send + Sync>;

/// A walker's stance from its route: legs and arms swing with the gait phase.
fn walking_stance(walk: &Walk, t: f64) -> Stance {
    let spot = walk.spot(t);
    let bob = BOB * (1.0 - (2.0 * spot.phase).cos());
    let swing = spot.phase.sin();
    Stance {
        body: yawed(spot.position.x, spot.position.y, bob, spot.yaw),
        hip: Vector3::new(0.0, 0.0, HIP),
        lean: 0.0,
        thigh: [LEG_SWING * swing, -LEG_SWING * swing],
        knee: [0.0; 2],
        arm: [-ARM_SWING * swing, ARM_SWING * swing],
    }
}

/// Thigh pitch and knee flexion that put the foot on the floor under the floor-frame
/// origin, for a hip `back` metres behind it and `up` high (two-link inverse kinematics,
/// knee forward).
fn leg_ik(back: f64, up: f64) -> (f64, f64) {
    let d = back.hypot(up).min(THIGH + SHIN);
    let towards_foot = back.atan2(up);
    let at_hip = ((THIGH * THIGH + d * d - SHIN * SHIN) / (2.0 * THIGH * d)).clamp(-1.0, 1.0);
    let at_knee = ((THIGH * THIGH + SHIN * SHIN - d * d) / (2.0 * THIGH * SHIN)).clamp(-1.0, 1.0);
    (towards_foot + at_hip.acos(), PI - at_knee.acos())
}

/// The stance of the person who stands up at `stand`: seated before, rising over
/// `STAND_S` (hip forward over the feet and up, trunk leaning forward), then walking.
fn rising_stance(walk: &Walk, feet: Iso, stand: f64, t: f64) -> Stance {
    if t >= stand + STAND_S {
        return walking_stance(walk, t);
    }
    let u = smoothstep((t - stand) / STAND_S);
    let back = THIGH * (1.0 - u);
    let up = SEAT_HIP + (HIP - SEAT_HIP) * u;
    let (thigh, knee) = leg_ik(back, up);
    let arm = SEAT_ARM * (1.0 - u);
    Stance {
        body: feet,
        hip: Vector3::new(0.0, -back, up),
        lean: RISE_LEAN * (PI * u).sin(),
        thigh: [thigh; 2],
        knee: [knee; 2],
        arm: [arm; 2],
    }
}

/// A person posed by `stance`: torso, head, arms, thighs and shins, each rigid.
fn person(id: u16, look: Look, stance: StanceFn, active: (Option<f64>, Option<f64>)) -> Object {
    let part = |f: fn(&Stance) -> Iso| -> Motion {
        let stance = stance.clone();
        Arc::new(move |t| f(&stance(t)))
    };
    fn trunk(s: &Stance) -> Iso {
        at(s.hip.x, s.hip.y, s.hip.z) * pitch(-s.lean)
    }
    fn leg(s: &Stance, side: usize) -> Iso {
        let x = if side == 0 { -LEG_OUT } else { LEG_OUT };
        at(s.hip.x + x, s.hip.y, s.hip.z) * pitch(s.thigh[side])
    }
    fn arm(s: &Stance, side: usize) -> Iso {
        let x = if side == 0 {
            -SHOULDER_OUT
        } else {
            SHOULDER_OUT
        };
        trunk(s) * at(x, 0.0, SHOULDER_UP) * pitch(s.arm[side]) * at(0.0, 0.0, -ARM)
    }
    fn thigh(s: &Stance, side: usize) -> Iso {
        leg(s, side) * at(0.0, 0.0, -THIGH / 2.0)
    }
    fn shin(s: &Stance, side: usize) -> Iso {
        leg(s, side) * at(0.0, 0.0, -THIGH) * pitch(-s.knee[side]) * at(0.0, 0.0, -SHIN / 2.0)
    }
    let body = stance.clone();
    Object {
        id,
        class: "person",
        moving: true,
        moving_from: active.0,
        moving_until: active.1,
        placement: Placement::Animated(Arc::new(move |t| body(t).body)),
        parts: vec![
            Part::animated(
                ellipsoid(0.22, 0.15, 0.32),
                look.shirt,
                part(|s| trunk(s) * at(0.0, 0.0, TORSO_UP)),
            ),
            Part::animated(
                ellipsoid(0.09, 0.1, 0.12),
                look.skin,
                part(|s| trunk(s) * at(0.0, 0.0, HEAD_UP)),
            ),
            Part::animated(ellipsoid(0.06, 0.06, 0.31), look.shirt, part(|s| arm(s, 0))),
            Part::animated(ellipsoid(0.06, 0.06, 0.31), look.shirt, part(|s| arm(s, 1))),
            Part::animated(
                ellipsoid(0.085, 0.09, 0.235),
                look.trousers,
                part(|s| thigh(s, 0)),
            ),
            Part::animated(
                ellipsoid(0.085, 0.09, 0.235),
                look.trousers,
                part(|s| thigh(s, 1)),
            ),
            Part::animated(
                ellipsoid(0.07, 0.075, 0.235),
                look.trousers,
                part(|s| shin(s, 0)),
            ),
            Part::animated(
                ellipsoid(0.07, 0.075, 0.235),
                look.trousers,
                part(|s| shin(s, 1)),
            ),
        ],
    }
}

/// The pushed box: where it stands, which way it slides, how it is turned, its half
/// extents, and when and how fast it is pushed.
#[derive(Debug, Clone, Copy)]
struct PushedBox {
    start: P2,
    dir: P2,
    yaw: f64,
    half: Vector3<f64>,
    from: f64,
    duration: f64,
    speed: f64,
}

impl PushedBox {
    fn length(&self) -> f64 {
        self.speed * (self.duration - BOX_RAMP_S)
    }

    /// Distance slid by time `t`: still, speeding up over `BOX_RAMP_S`, sliding, slowing
    /// down, still.
    fn slid(&self, t: f64) -> f64 {
        let tau = (t - self.from).clamp(0.0, self.duration);
        let acc = self.speed / BOX_RAMP_S;
        if tau < BOX_RAMP_S {
            0.5 * acc * tau * tau
        } else if tau < self.duration - BOX_RAMP_S {
            self.speed * (tau - BOX_RAMP_S / 2.0)
        } else {
            let rest = self.duration - tau;
            self.length() - 0.5 * acc * rest * rest
        }
    }

    fn centre(&self, t: f64) -> P2 {
        self.start + self.dir * self.slid(t)
    }

    fn end(&self) -> P2 {
        self.start + self.dir * self.length()
    }

    /// Radius of the footprint's circumcircle.
    fn radius(&self) -> f64 {
        self.half.x.hypot(self.half.y)
    }

    /// Whether the whole slide stays in the room's middle, `BOX_LANE_CLEARANCE` clear of
    /// the `lanes` and clear of the `furniture`.
    fn fits(&self, lanes: &[Vec<P2>], furniture: &[Obstacle]) -> bool {
        let r = self.radius();
        let n = (self.length() / 0.05).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = self.start.lerp(&self.end(), k as f64 / n as f64);
            BOX_Y.contains(&p.y)
                && BOX_X.contains(&p.x)
                && lanes.iter().all(|lane| {
                    lane.windows(2)
                        .all(|w| segment_distance(&p, &w[0], &w[1]) > BOX_LANE_CLEARANCE + r)
                })
                && furniture
                    .iter()
                    .chain(FURNITURE.iter())
                    .all(|o| o.distance(&p) > BOX_FURNITURE_CLEARANCE + r)
        })
    }

    fn object(&self, id: u16, side: u16, top: u16) -> Object {
        let plan = *self;
        Object {
            id,
            class: "box",
            moving: true,
            moving_from: Some(self.from),
            moving_until: Some(self.from + self.duration),
            placement: Placement::Animated(Arc::new(move |t| {
                let c = plan.centre(t);
                yawed(c.x, c.y, plan.half.z, plan.yaw)
            })),
            parts: vec![Part {
                shape: cuboid(self.half.x, self.half.y, self.half.z),
                // Faces: x-, x+, y-, y+, z- (floor), z+ (top, taped).
                materials: [side, side, side, side, side, top],
                placement: Placement::Fixed(Iso::identity()),
            }],
        }
    }
}

/// One draw of the preset's moving occupants.
struct Draw {
    near: Walk,
    far: Walk,
    riser: Walk,
    /// The lanes the walks follow (near, far, riser; read by the clearance test).
    #[cfg_attr(not(test), allow(dead_code))]
    lanes: [Vec<P2>; 3],
    /// The riser's chair pose (origin under the seat), its feet frame, where its feet are
    /// and which way it faces, and when it stands up.
    chair: Iso,
    feet: Iso,
    #[cfg_attr(not(test), allow(dead_code))] // Read by the clearance test.
    feet_at: P2,
    #[cfg_attr(not(test), allow(dead_code))]
    facing: P2,
    stand: f64,
    pushed: PushedBox,
}

impl Draw {
    fn new(seed: u64, attempt: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, VARIED_SALT, attempt, 0));
        // The riser's chair, facing the camera, and its lane from in front of it.
        let chair_at = RISER_CHAIR.draw(&mut rng);
        let yaw = RISER_YAW + rng.gen_range(-RISER_YAW_JITTER..=RISER_YAW_JITTER);
        let facing = P2::new(-yaw.sin(), yaw.cos());
        let feet_at = chair_at + facing * THIGH;
        let stand = rng.gen_range(STAND_AT);
        let mut riser_lane = vec![feet_at];
        riser_lane.extend(RISER_LANE.iter().map(|j| j.draw(&mut rng)));
        let near_lane: Vec<P2> = NEAR_LANE.iter().map(|j| j.draw(&mut rng)).collect();
        let far_lane: Vec<P2> = FAR_LANE.iter().map(|j| j.draw(&mut rng)).collect();

        // The walks: the walkers under way at time 0 (a seed-drawn point of their period),
        // the riser from when it has stood up.
        let mut near = Walk::to_and_fro(&mut rng, &near_lane, 0.0);
        near.start = -rng.gen_range(0.0..near.period);
        let mut far = Walk::to_and_fro(&mut rng, &far_lane, 0.0);
        far.start = -rng.gen_range(0.0..far.period);
        let mut riser = Walk::to_and_fro(&mut rng, &riser_lane, stand + STAND_S);
        riser.first_yaw = Some(heading_yaw(&facing));

        // The box: a slide that keeps clear of the lanes, the furniture and the chair.
        let chair_clear = chair_footprint(&chair_at, &facing);
        let lanes = [near_lane, far_lane, riser_lane];
        let half = Vector3::new(
            rng.gen_range(BOX_EDGE) / 2.0,
            rng.gen_range(BOX_EDGE) / 2.0,
            rng.gen_range(BOX_EDGE) / 2.0,
        );
        let from = rng.gen_range(BOX_FROM);
        let mut pushed = PushedBox {
            start: P2::new(BOX_FALLBACK[0], BOX_FALLBACK[1]),
            dir: P2::x(),
            yaw: heading_yaw(&P2::x()),
            half,
            from,
            duration: BOX_PUSH_S.start,
            speed: BOX_SPEED.start,
        };
        for _ in 0..BOX_TRIES {
            // Speed and stretch are drawn with the slide: long slides fit less often.
            let angle = rng.gen_range(-PI..PI);
            let dir = P2::new(angle.cos(), angle.sin());
            let candidate = PushedBox {
                start: P2::new(rng.gen_range(BOX_X), rng.gen_range(BOX_Y)),
                dir,
                yaw: heading_yaw(&dir) + rng.gen_range(-0.3..0.3),
                half,
                from,
                duration: rng.gen_range(BOX_PUSH_S),
                speed: rng.gen_range(BOX_SPEED),
            };
            if candidate.fits(&lanes, &chair_clear) {
                pushed = candidate;
                break;
            }
        }
        Draw {
            near,
            far,
            riser,
            lanes,
            chair: yawed(chair_at.x, chair_at.y, 0.0, yaw),
            feet: yawed(feet_at.x, feet_at.y, 0.0, yaw),
            feet_at,
            facing,
            stand,
            pushed,
        }
    }

    /// What the draw shows in the checked window (see the module docs).
    fn check(&self) -> Checks {
        let mut c = Checks::default();
        let steps = (CHECK_S / CHECK_DT).round() as usize;
        // Distance to the camera of each walker over time, None when out of view.
        let mut track: [Vec<Option<f64>>; 2] = [Vec::new(), Vec::new()];
        for k in 0..=steps {
            let t = k as f64 * CHECK_DT;
            let camera = tum_pose(TumPreset::WalkingVaried, t, CHECK_S).inverse();
            // (column, half-width in px, distance) of each walker in view.
            let seen = [&self.near, &self.far].map(|w| {
                let p = w.spot(t).position;
                let q = camera * Point3::new(p.x, p.y, 1.0);
                let u = TUM_INTRINSICS.cx + TUM_INTRINSICS.fx * q.x / q.z;
                let inside =
                    q.z > 0.5 && u > VIEW_MARGIN && u < TUM_INTRINSICS.width as f64 - VIEW_MARGIN;
                inside.then(|| {
                    (
                        u,
                        TUM_INTRINSICS.fx * PERSON_HALF_WIDTH / q.z,
                        q.coords.norm(),
                    )
                })
            });
            for (d, s) in track.iter_mut().zip(&seen) {
                d.push(s.map(|s| s.2));
            }
            if let [Some((un, wn, dn)), Some((uf, wf, df))] = seen {
                if NEAR.contains(&dn) && df >= FAR {
                    c.near_far = true;
                }
                let overlap = (un + wn).min(uf + wf) - (un - wn).max(uf - wf);
                if overlap >= OCCLUSION_SHARE * 2.0 * wf {
                    c.occlusion = true;
                }
            }
        }
        // A pause in view, and a walker coming closer or going away.
        let window = (RADIAL_WINDOW_S / CHECK_DT).round() as usize;
        for (w, walk) in [&self.near, &self.far].into_iter().enumerate() {
            for pause in walk.pauses(CHECK_S) {
                let k = (pause.from / CHECK_DT).ceil() as usize;
                let end = (pause.until / CHECK_DT).floor() as usize;
                if end > k && end <= steps && (k..=end).all(|k| track[w][k].is_some()) {
                    c.pause_in_view = true;
                }
            }
            let d = &track[w];
            for (k, a) in d.iter().enumerate() {
                let Some(a) = a else { continue };
                for b in d[k + 1..d.len().min(k + window)].iter().flatten() {
                    if a.max(*b) >= RADIAL_RATIO * a.min(*b) {
                        c.radial = true;
                    }
                }
            }
        }
        c
    }
}

/// What a draw shows in the checked window.
#[derive(Debug, Clone, Copy, Default)]
struct Checks {
    near_far: bool,
    occlusion: bool,
    pause_in_view: bool,
    radial: bool,
}

impl Checks {
    fn passed(&self) -> usize {
        [
            self.near_far,
            self.occlusion,
            self.pause_in_view,
            self.radial,
        ]
        .into_iter()
        .filter(|&b| b)
        .count()
    }
}

/// A mover that starts from rest is marked moving once its parts have moved this far
/// (metres, on average) within the last [`ONSET_WINDOW_S`]: 0.1 m/s, a pixel or two a flow pair at the room's depths. Why not
/// from the mathematical start of its motion: a smoothstep start (a box pushed) moves
/// under a millimetre in its first frame, nothing a flow pair or a depth image tells from
/// a still object's noise; and a walker whose sequence opens at the end of a stop (its
/// legs settling by a centimetre) and then stands is, until its first step, a person
/// standing: no track has seen it move. On average, not any part: a shin settling by a
/// centimetre moves 2% of a person's pixels, while a turn on the spot sweeps the arms by
/// more than the torso moves. The ground truth marks what could be seen.
const ONSET_DISPLACEMENT_M: f64 = 0.01;
/// The flow baseline (`motion::pipeline::DEFAULT_FLOW_BASELINE_S`).
const ONSET_WINDOW_S: f64 = 0.1;
/// Time step and horizon of the onset search.
const ONSET_STEP_S: f64 = 0.001;
const ONSET_HORIZON_S: f64 = 60.0;

/// Where each part of `object` is at time `t`.
fn part_positions(object: &Object, t: f64) -> Vec<Vector3<f64>> {
    let body = object.placement.at(t);
    object
        .parts
        .iter()
        .map(|p| (body * p.placement.at(t)).translation.vector)
        .collect()
}

/// Whether the parts of `object` moved [`ONSET_DISPLACEMENT_M`] on average between
/// `t - ONSET_WINDOW_S` and `t`.
fn moved_by(object: &Object, t: f64) -> bool {
    let before = part_positions(object, t - ONSET_WINDOW_S);
    let now = part_positions(object, t);
    let total: f64 = now.iter().zip(&before).map(|(p, b)| (p - b).norm()).sum();
    total >= ONSET_DISPLACEMENT_M * now.len().max(1) as f64
}

/// Marks a mover that is at rest where its motion starts (at `moving_from`, or at the
/// sequence's start) moving from its first measurable motion on (see
/// [`ONSET_DISPLACEMENT_M`]).
fn mark_onset(object: &mut Object) {
    if !object.moving {
        return;
    }
    let from = object.moving_from.unwrap_or(0.0);
    if moved_by(object, from + ONSET_WINDOW_S) {
        return; // under way
    }
    let steps = (ONSET_HORIZON_S / ONSET_STEP_S) as usize;
    if let Some(onset) = (1..=steps)
        .map(|k| from + ONSET_WINDOW_S + k as f64 * ONSET_STEP_S)
        .find(|&t| moved_by(object, t))
    {
        object.moving_from = Some(onset);
    }
}

/// The drawn occupants, ready to build.
pub(super) struct Occupants {
    draw: Draw,
    /// Which attempt was kept, and whether it passed every check (read by the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    attempt: u64,
    #[cfg_attr(not(test), allow(dead_code))]
    passed: bool,
}

impl Occupants {
    /// The first draw of `seed` that passes every check, or the best of `MAX_ATTEMPTS`.
    pub(super) fn draw(seed: u64) -> Self {
        let mut best = (0, 0);
        for attempt in 0..MAX_ATTEMPTS {
            let draw = Draw::new(seed, attempt);
            let passed = draw.check().passed();
            if passed == 4 {
                return Occupants {
                    draw,
                    attempt,
                    passed: true,
                };
            }
            if passed > best.0 {
                best = (passed, attempt);
            }
        }
        Occupants {
            draw: Draw::new(seed, best.1),
            attempt: best.1,
            passed: false,
        }
    }

    /// The objects: the two walkers, the person who stands up and its chair, the box. Ids
    /// come from `id`, materials from `m`; `chair_material` is the room's chairs'.
    pub(super) fn objects(
        self,
        m: &mut Materials,
        chair_material: u16,
        id: &mut dyn FnMut() -> u16,
    ) -> Vec<Object> {
        let mut objects = Vec::new();
        for (i, walk) in [self.draw.near, self.draw.far].into_iter().enumerate() {
            let stance: StanceFn = Arc::new(move |t| walking_stance(&walk, t));
            let person_look = look(m, i);
            objects.push(person(id(), person_look, stance, (None, None)));
        }
        let (walk, feet, stand) = (self.draw.riser, self.draw.feet, self.draw.stand);
        let stance: StanceFn = Arc::new(move |t| rising_stance(&walk, feet, stand, t));
        let person_look = look(m, 3);
        objects.push(person(id(), person_look, stance, (Some(stand), None)));
        objects.push(chair(id(), self.draw.chair, chair_material));
        let side = m.add([25.0, 35.0, 60.0], [140.0, 185.0, 230.0], 0.12);
        let top = m.add([150.0, 120.0, 60.0], [235.0, 215.0, 150.0], 0.08);
        objects.push(self.draw.pushed.object(id(), side, top));
        objects.iter_mut().for_each(mark_onset);
        objects
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every seed's first draw for these seeds.
    fn draws() -> impl Iterator<Item = Draw> {
        (0..60).map(|seed| Draw::new(seed, 0))
    }

    #[test]
    fn walks_are_smooth_and_stop_with_the_legs_together() {
        let draw = Draw::new(5, 0);
        for walk in [&draw.near, &draw.far, &draw.riser] {
            let dt = 1.0 / 30.0;
            let mut last = walk.spot(walk.start.max(0.0));
            let mut t = walk.start.max(0.0);
            while t < 40.0 {
                t += dt;
                let spot = walk.spot(t);
                let v = (spot.position - last.position).norm() / dt;
                assert!(v <= SPEED.end + 1e-6, "t {t}: {v} m/s");
                let turn = yaw_step(last.yaw, spot.yaw).abs();
                assert!(turn < 0.2, "t {t}: heading turns {turn} rad in a frame");
                last = spot;
            }
            for pause in walk.pauses(40.0) {
                let spot = walk.spot((pause.from + pause.until) / 2.0);
                assert!(spot.phase.sin().abs() < 1e-9, "legs apart in a pause");
            }
        }
    }

    #[test]
    fn lanes_keep_clear_of_each_other_the_box_and_the_furniture() {
        for draw in draws() {
            let [near, far, riser] = &draw.lanes;
            let chair_at = draw.feet_at - draw.facing * THIGH;
            let chair = chair_footprint(&chair_at, &draw.facing);
            // Lane to lane (centre lines), sampled every 5 cm.
            let sample = |lane: &Vec<P2>| -> Vec<P2> {
                lane.windows(2)
                    .flat_map(|w| (0..=20).map(move |k| w[0].lerp(&w[1], k as f64 / 20.0)))
                    .collect()
            };
            let (sn, sf, sr) = (sample(near), sample(far), sample(riser));
            for (a, b) in [(&sn, &sf), (&sn, &sr), (&sf, &sr)] {
                let gap = a
                    .iter()
                    .flat_map(|p| b.iter().map(move |q| (p - q).norm()))
                    .fold(f64::INFINITY, f64::min);
                assert!(gap >= 0.6, "lanes {gap:.2} m apart");
            }
            // Lanes to furniture (the riser's own chair except for its first step).
            for (i, p) in sn.iter().chain(&sf).chain(&sr).enumerate() {
                let own_step = i >= sn.len() + sf.len() && i < sn.len() + sf.len() + 21;
                for o in FURNITURE.iter().chain(chair.iter().filter(|_| !own_step)) {
                    assert!(
                        o.distance(p) >= 0.35,
                        "{p:?} is {:.2} m from {o:?}",
                        o.distance(p)
                    );
                }
            }
            // The box's slide (it fits by construction, the fallback included).
            assert!(draw.pushed.fits(&draw.lanes, &chair));
            let speed = draw.pushed.speed;
            assert!(BOX_SPEED.contains(&speed) || speed == BOX_SPEED.start);
            assert!(
                draw.pushed.duration >= BOX_PUSH_S.start && draw.pushed.duration < BOX_PUSH_S.end
            );
        }
    }

    #[test]
    fn seeds_pass_their_checks_within_a_few_draws() {
        let mut attempts = 0;
        for seed in 0..30 {
            let o = Occupants::draw(seed);
            assert!(o.passed, "seed {seed}");
            attempts += o.attempt + 1;
        }
        assert!(attempts <= 30 * 10, "{attempts} draws for 30 seeds");
    }

    #[test]
    fn standing_up_keeps_the_feet_on_the_floor() {
        for u in [0.0, 0.3, 0.7, 1.0] {
            let back = THIGH * (1.0 - u);
            let up = SEAT_HIP + (HIP - SEAT_HIP) * u;
            let (thigh, knee) = leg_ik(back, up);
            let knee_at = Vector2::new(-back + THIGH * thigh.sin(), up - THIGH * thigh.cos());
            let shin = thigh - knee;
            let foot = knee_at + Vector2::new(SHIN * shin.sin(), -SHIN * shin.cos());
            assert!(foot.norm() < 1e-9, "u {u}: foot at {foot:?}");
        }
    }
}

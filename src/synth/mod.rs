//! Synthetic dynamic-scene sequences with full ground truth (`sfgslam synth`).
//!
//! There is no TUM or KITTI footage on the machines this project runs on, and a user who
//! wants to check an install or a parameter needs a dynamic scene in minutes; so we render
//! one. The scenes are analytic (boxes, a room, ellipsoids) and ray cast exactly, which
//! makes every piece of ground truth (camera poses, depth, instance ids, the moving mask)
//! consistent with the images to floating point.
//!
//! Two families, written in the real dataset layouts:
//! - **TUM RGB-D** ([`TumPreset`], [`render_tum`]): an office room at 640x480, 30 Hz,
//!   fx = fy = 525, with walking (or nearly still, seated) persons and static persons and
//!   chairs. `rgb/`, `depth/` (16-bit, factor 5000, 0 = no depth, Kinect noise), `rgb.txt`,
//!   `depth.txt`, `associations.txt`, `groundtruth.txt` (camera-to-world TUM lines),
//!   `settings.yaml` (ORB-SLAM2).
//! - **KITTI stereo** ([`KittiPreset`], [`render_kitti`]): a street at 1241x376 grey,
//!   10 Hz, KITTI 00 intrinsics, baseline 0.54 m, with parked and moving cars.
//!   `sequences/00/{image_0,image_1,times.txt,calib.txt}`, `poses/00.txt`, `settings.yaml`.
//!
//! Both write per-frame ground truth under `gt/`: `instances/<stem>.png` (16-bit ids,
//! 0 = background), `instances/<stem>.json` (`{"1": "person", ...}` for the ids visible in
//! that frame), `dynamic/<stem>.png` (255 where a moving object is visible) and
//! `objects.json` (`{"objects": [{"id", "class", "moving"}]}`, plus `moving_from` /
//! `moving_until` in seconds for an object that moves only for a stretch, see
//! [`ObjectInfo`]). Instance ids are stable over the sequence. The same (preset, frames,
//! seed) gives the same bytes.
//!
//! Library use (what tests call, no CLI round trip):
//! ```no_run
//! use sfgslam::synth::{render_tum, TumPreset, TumScene};
//! let summary = render_tum(TumPreset::WalkingXyz, 60, 7, std::path::Path::new("/tmp/wxyz"))?;
//! println!("{} frames, settings at {}", summary.frames, summary.settings.display());
//! // Or in memory, one frame at a time:
//! let scene = TumScene::new(TumPreset::Static, 60, 7)?;
//! let frame = scene.render(10); // rgb, depth (u16), instances, dynamic, pose
//! # Ok::<(), sfgslam::synth::SynthError>(())
//! ```
//! (`KittiScene` / [`render_kitti`] likewise.) Frame counts from 1 up work; short
//! sequences see the same scene and motion as the start of a long one, except for `loop`,
//! whose loop is always as long as the sequence.

mod camera;
mod kitti;
mod output;
mod render;
mod room;
mod scene;
mod street;
mod texture;
mod tum;
mod varied;

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

pub use camera::{
    Intrinsics, KITTI_BASELINE, KITTI_BF, KITTI_FPS, KITTI_INTRINSICS, TUM_FPS, TUM_INTRINSICS,
    WIDE_LOOP_OVERRUN,
};
pub use kitti::{render_kitti, KittiFrame, KittiScene};
pub use output::preview;
pub use tum::{render_tum, render_tum_scene, TumFrame, TumScene, TUM_DEPTH_FACTOR};

use crate::trajectory::{Trajectory, TrajectoryError};

/// The TUM-like presets, named after the TUM RGB-D dynamic sequences they imitate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum TumPreset {
    /// Hand-held motion through the room, no moving objects.
    Static,
    /// Two seated persons who barely move; camera moves along x, y, z.
    SittingXyz,
    /// Two walking persons; camera moves along x, y, z.
    WalkingXyz,
    /// Two walking persons; camera nearly still.
    WalkingStatic,
    /// Two walking persons; camera rotates (roll, pitch, yaw).
    WalkingRpy,
    /// Two walking persons; camera moves on a half sphere round them.
    WalkingHalfsphere,
    /// Static scene; the camera goes round a closed loop and ends at its start pose.
    Loop,
    /// Two walkers on seed-drawn paths (pauses, turns on the spot and on the way, legs
    /// towards, away from and across the view, near and far, one hiding the other), a
    /// seated person who stands up at a seed-drawn time and walks off, and a box of a class
    /// no detector knows pushed for a seed-drawn stretch; camera as in `walking_xyz`.
    /// (Last in the enum: the image noise is seeded by the variant's index, so the other
    /// presets keep their bytes.)
    WalkingVaried,
    /// Static scene; the camera walks a wide loop (up to 1 m radius, twice the `loop`
    /// preset's) through the room's middle, looking outwards and turning with it, back to
    /// its start pose and a quarter lap on: translation enough for a monocular map all the
    /// way round, and the first views seen again after the map has begun.
    /// (After `WalkingVaried`, for the same reason.)
    WideLoop,
}

impl TumPreset {
    pub const ALL: [TumPreset; 9] = [
        TumPreset::Static,
        TumPreset::SittingXyz,
        TumPreset::WalkingXyz,
        TumPreset::WalkingStatic,
        TumPreset::WalkingRpy,
        TumPreset::WalkingHalfsphere,
        TumPreset::Loop,
        TumPreset::WalkingVaried,
        TumPreset::WideLoop,
    ];

    pub fn name(self) -> &'static str {
        match self {
            TumPreset::Static => "static",
            TumPreset::SittingXyz => "sitting_xyz",
            TumPreset::WalkingXyz => "walking_xyz",
            TumPreset::WalkingStatic => "walking_static",
            TumPreset::WalkingRpy => "walking_rpy",
            TumPreset::WalkingHalfsphere => "walking_halfsphere",
            TumPreset::Loop => "loop",
            TumPreset::WalkingVaried => "walking_varied",
            TumPreset::WideLoop => "wide_loop",
        }
    }

    /// Whether persons walk through the scene.
    pub fn is_walking(self) -> bool {
        self.name().starts_with("walking")
    }
}

/// The KITTI-like presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum KittiPreset {
    /// A town street at 8 m/s: parked cars, a few moving ones.
    Street,
    /// A highway at 15 m/s: most cars move.
    Highway,
    /// The street with every car parked.
    Static,
}

impl KittiPreset {
    pub const ALL: [KittiPreset; 3] = [
        KittiPreset::Street,
        KittiPreset::Highway,
        KittiPreset::Static,
    ];

    pub fn name(self) -> &'static str {
        match self {
            KittiPreset::Street => "street",
            KittiPreset::Highway => "highway",
            KittiPreset::Static => "static",
        }
    }
}

fn parse_preset<P: Copy>(
    all: &[P],
    name_of: fn(P) -> &'static str,
    s: &str,
) -> Result<P, SynthError> {
    all.iter()
        .copied()
        .find(|p| name_of(*p) == s)
        .ok_or_else(|| SynthError::UnknownPreset {
            name: s.to_string(),
            expected: all
                .iter()
                .map(|p| name_of(*p))
                .collect::<Vec<_>>()
                .join(", "),
        })
}

impl FromStr for TumPreset {
    type Err = SynthError;
    fn from_str(s: &str) -> Result<Self, SynthError> {
        parse_preset(&TumPreset::ALL, TumPreset::name, s)
    }
}

impl FromStr for KittiPreset {
    type Err = SynthError;
    fn from_str(s: &str) -> Result<Self, SynthError> {
        parse_preset(&KittiPreset::ALL, KittiPreset::name, s)
    }
}

impl fmt::Display for TumPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for KittiPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One object of a scene, as listed in `gt/objects.json`.
///
/// `moving` says whether the object moves at all; where it moves only for a stretch of
/// the sequence (a person who stands up, a pushed box), `moving_from` / `moving_until`
/// bound that stretch in seconds of sequence time (frame `i` is at `i / 30` s for TUM,
/// `i / 10` s for KITTI), and `gt/dynamic/` marks the object only inside it. `None` is
/// an open end: an object with neither moves (or may move) the whole time; a walker who
/// pauses still counts as moving, since a mask must keep it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectInfo {
    pub id: u16,
    pub class: String,
    pub moving: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving_from: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub moving_until: Option<f64>,
}

impl ObjectInfo {
    /// Whether the object is moving at sequence time `t` (seconds), as `gt/dynamic/` marks
    /// it.
    pub fn moving_at(&self, t: f64) -> bool {
        self.moving
            && self.moving_from.is_none_or(|from| t >= from)
            && self.moving_until.is_none_or(|until| t <= until)
    }
}

/// What [`render_tum`] / [`render_kitti`] wrote.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    /// The output root (`--out`).
    pub out_dir: PathBuf,
    /// The directory a dataset reader takes: TUM: `out_dir`; KITTI: `out_dir/sequences/00`.
    pub sequence_dir: PathBuf,
    pub settings: PathBuf,
    /// `groundtruth.txt` (TUM) or `poses/00.txt` (KITTI).
    pub groundtruth_file: PathBuf,
    /// `out_dir/gt`.
    pub gt_dir: PathBuf,
    pub frames: usize,
    /// File stem of each frame (`1341846313.592088`, `000000`), in order.
    pub stems: Vec<String>,
    /// Camera-to-world poses (KITTI: the left camera) with the frame time stamps.
    pub groundtruth: Trajectory,
    pub objects: Vec<ObjectInfo>,
}

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write image: {source}")]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error("the number of frames must be between 1 and {max} (got {got})")]
    Frames { got: usize, max: usize },
    #[error("frame {index} is out of range: the sequence has {frames} frames")]
    FrameIndex { index: usize, frames: usize },
    #[error("unknown preset `{name}` (expected one of: {expected})")]
    UnknownPreset { name: String, expected: String },
}

/// Longest sequence accepted (a TUM one this long lasts ~55 minutes): guards against a
/// typo filling the disk.
pub const MAX_FRAMES: usize = 100_000;

fn check_frames(frames: usize) -> Result<(), SynthError> {
    if frames == 0 || frames > MAX_FRAMES {
        return Err(SynthError::Frames {
            got: frames,
            max: MAX_FRAMES,
        });
    }
    Ok(())
}

/// The objects of a world, without the background.
fn object_infos(world: &scene::World) -> Vec<ObjectInfo> {
    world
        .objects
        .iter()
        .filter(|o| o.id != 0)
        .map(|o| ObjectInfo {
            id: o.id,
            class: o.class.to_string(),
            moving: o.moving,
            moving_from: o.moving_from,
            moving_until: o.moving_until,
        })
        .collect()
}

/// 255 where the pixel shows an object that is moving at time `t` (seconds).
fn dynamic_mask(instances: &[u16], objects: &[ObjectInfo], t: f64) -> Vec<u8> {
    let max = objects.iter().map(|o| usize::from(o.id)).max().unwrap_or(0);
    let mut moving = vec![false; max + 1];
    for o in objects.iter().filter(|o| o.moving_at(t)) {
        moving[usize::from(o.id)] = true;
    }
    instances
        .iter()
        .map(|&id| {
            if moving.get(usize::from(id)).copied().unwrap_or(false) {
                255
            } else {
                0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_info_writes_a_moving_interval_only_where_there_is_one() {
        let walker = ObjectInfo {
            id: 1,
            class: "person".into(),
            moving: true,
            moving_from: None,
            moving_until: None,
        };
        // The other presets' objects.json keeps its bytes: no new keys.
        let text = serde_json::to_string(&walker).unwrap();
        assert_eq!(text, r#"{"id":1,"class":"person","moving":true}"#);
        let back: ObjectInfo = serde_json::from_str(&text).unwrap();
        assert_eq!(back, walker);
        assert!(walker.moving_at(0.0) && walker.moving_at(1e6));

        let pushed = ObjectInfo {
            id: 2,
            class: "box".into(),
            moving: true,
            moving_from: Some(1.5),
            moving_until: Some(4.0),
        };
        let text = serde_json::to_string(&pushed).unwrap();
        assert!(text.contains(r#""moving_from":1.5"#) && text.contains(r#""moving_until":4.0"#));
        assert_eq!(serde_json::from_str::<ObjectInfo>(&text).unwrap(), pushed);
        assert!(!pushed.moving_at(1.4) && pushed.moving_at(1.5) && pushed.moving_at(4.0));
        assert!(!pushed.moving_at(4.1));

        // The mask marks it only inside the interval; a still object never.
        let still = ObjectInfo {
            moving: false,
            moving_from: None,
            ..walker.clone()
        };
        let objects = [pushed, ObjectInfo { id: 3, ..still }];
        assert_eq!(dynamic_mask(&[0, 2, 3], &objects, 1.0), vec![0, 0, 0]);
        assert_eq!(dynamic_mask(&[0, 2, 3], &objects, 2.0), vec![0, 255, 0]);
    }
}

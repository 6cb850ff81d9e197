//! KITTI stereo family: the street scene, its frames in memory, and the KITTI odometry
//! layout on disk.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Translation3;
use rayon::prelude::*;

use super::camera::{kitti_pose, KITTI_BASELINE, KITTI_BF, KITTI_FPS, KITTI_INTRINSICS};
use super::output::{self, OrbSettings};
use super::render::{noisy_grey, render};
use super::scene::{PosedScene, World};
use super::texture::mix;
use super::{check_frames, dynamic_mask, object_infos, street, Intrinsics, ObjectInfo};
use super::{KittiPreset, SynthError, SynthSummary};
use crate::trajectory::{Pose, Trajectory};

/// ORB-SLAM2's KITTI settings: ThDepth 35, 2000 features, the viewer set-up of its KITTI
/// examples.
const KITTI_TH_DEPTH: f64 = 35.0;
const KITTI_FEATURES: u32 = 2000;
const KITTI_VIEWPOINT: [f64; 3] = [-100.0, -0.1, 2000.0];

/// Salt separating the image-noise streams of the two families and the two cameras.
const NOISE_SALT: u64 = 0x4bu64 << 56;

/// A KITTI-like stereo sequence, rendered on demand.
pub struct KittiScene {
    preset: KittiPreset,
    frames: usize,
    seed: u64,
    world: World,
    objects: Vec<ObjectInfo>,
}

/// One stereo frame in memory, exactly what [`render_kitti`] writes for it.
#[derive(Debug, Clone)]
pub struct KittiFrame {
    pub index: usize,
    /// Seconds from the first frame (times.txt).
    pub stamp: f64,
    /// File stem (`000000`).
    pub stem: String,
    /// Left camera-to-world (world = the first left camera).
    pub pose: Pose,
    /// Grey images, row-major.
    pub left: Vec<u8>,
    pub right: Vec<u8>,
    /// Exact z depth of the left image in metres, 0 = sky (not written to disk).
    pub depth: Vec<f32>,
    /// Instance ids and moving mask of the left image.
    pub instances: Vec<u16>,
    pub dynamic: Vec<u8>,
}

impl KittiScene {
    pub fn new(preset: KittiPreset, frames: usize, seed: u64) -> Result<Self, SynthError> {
        check_frames(frames)?;
        let world = street::build(preset, seed, Self::time(frames - 1));
        let objects = object_infos(&world);
        Ok(KittiScene {
            preset,
            frames,
            seed,
            world,
            objects,
        })
    }

    pub fn preset(&self) -> KittiPreset {
        self.preset
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    pub fn intrinsics(&self) -> Intrinsics {
        KITTI_INTRINSICS
    }

    pub fn objects(&self) -> &[ObjectInfo] {
        &self.objects
    }

    fn time(index: usize) -> f64 {
        index as f64 / KITTI_FPS
    }

    pub fn stem(index: usize) -> String {
        format!("{index:06}")
    }

    /// Left camera-to-world pose of frame `index`.
    pub fn pose(&self, index: usize) -> Pose {
        kitti_pose(self.preset, Self::time(index))
    }

    /// Right camera-to-world pose: the left one moved by the baseline along its x axis.
    pub fn right_pose(&self, index: usize) -> Pose {
        self.pose(index) * Translation3::new(KITTI_BASELINE, 0.0, 0.0)
    }

    pub fn groundtruth(&self) -> Trajectory {
        let mut traj = Trajectory::default();
        for i in 0..self.frames {
            traj.push(Self::time(i), self.pose(i));
        }
        traj
    }

    /// Renders stereo frame `index`.
    pub fn render(&self, index: usize) -> Result<KittiFrame, SynthError> {
        if index >= self.frames {
            return Err(SynthError::FrameIndex {
                index,
                frames: self.frames,
            });
        }
        let posed = PosedScene::at(&self.world.objects, Self::time(index));
        let pose = self.pose(index);
        let left = render(&self.world, &posed, &pose, KITTI_INTRINSICS);
        let right = render(
            &self.world,
            &posed,
            &self.right_pose(index),
            KITTI_INTRINSICS,
        );
        let noise = |camera: u64| mix(self.seed, NOISE_SALT, self.preset as u64, camera);
        let frame = index as u64;
        Ok(KittiFrame {
            index,
            stamp: Self::time(index),
            stem: Self::stem(index),
            pose,
            left: noisy_grey(&left, noise(0), frame),
            right: noisy_grey(&right, noise(1), frame),
            dynamic: dynamic_mask(&left.instance, &self.objects, Self::time(index)),
            depth: left.depth,
            instances: left.instance,
        })
    }
}

/// C's `%.{digits}e` (`7.188560000000e+02`), the format of KITTI's calib.txt and times.txt.
fn scientific(x: f64, digits: usize) -> String {
    let s = format!("{x:.digits$e}");
    match s.split_once('e') {
        Some((mantissa, exp)) => {
            let (sign, exp) = match exp.strip_prefix('-') {
                Some(e) => ('-', e),
                None => ('+', exp),
            };
            format!("{mantissa}e{sign}{exp:0>2}")
        }
        None => s,
    }
}

/// calib.txt: P0 (left) and P1 (right, `-bf` in its fourth column); this rig has no colour
/// cameras, so P2 and P3 repeat P0 and P1.
fn calib() -> String {
    let k = KITTI_INTRINSICS;
    let row = |tx: f64| {
        [
            k.fx, 0.0, k.cx, tx, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ]
        .iter()
        .map(|&v| scientific(v, 12))
        .collect::<Vec<_>>()
        .join(" ")
    };
    let mut s = String::new();
    for (name, tx) in [
        ("P0", 0.0),
        ("P1", -KITTI_BF),
        ("P2", 0.0),
        ("P3", -KITTI_BF),
    ] {
        let _ = writeln!(s, "{name}: {}", row(tx));
    }
    s
}

/// Renders a KITTI-like stereo sequence into `out` in the KITTI odometry layout.
pub fn render_kitti(
    preset: KittiPreset,
    frames: usize,
    seed: u64,
    out: &Path,
) -> Result<SynthSummary, SynthError> {
    let scene = KittiScene::new(preset, frames, seed)?;
    let seq = out.join("sequences").join("00");
    let gt = out.join("gt");
    output::create_dirs(
        out,
        &[
            "sequences/00/image_0",
            "sequences/00/image_1",
            "poses",
            "gt/instances",
            "gt/dynamic",
        ],
    )?;
    let (w, h) = (KITTI_INTRINSICS.width, KITTI_INTRINSICS.height);
    (0..frames).into_par_iter().try_for_each(|i| {
        let f = scene.render(i)?;
        let name = format!("{}.png", f.stem);
        output::write_grey(&seq.join("image_0").join(&name), w, h, &f.left)?;
        output::write_grey(&seq.join("image_1").join(&name), w, h, &f.right)?;
        output::write_frame_gt(&gt, &f.stem, w, h, &f.instances, &f.dynamic, &scene.objects)
    })?;
    let mut times = String::new();
    for i in 0..frames {
        let _ = writeln!(times, "{}", scientific(KittiScene::time(i), 6));
    }
    output::write_text(&seq.join("times.txt"), &times)?;
    output::write_text(&seq.join("calib.txt"), &calib())?;
    let groundtruth = scene.groundtruth();
    let gt_file = out.join("poses").join("00.txt");
    groundtruth.write_kitti(&gt_file)?;
    let settings = out.join("settings.yaml");
    output::write_text(
        &settings,
        &output::settings_yaml(&OrbSettings {
            fx: KITTI_INTRINSICS.fx,
            fy: KITTI_INTRINSICS.fy,
            cx: KITTI_INTRINSICS.cx,
            cy: KITTI_INTRINSICS.cy,
            width: w,
            height: h,
            fps: KITTI_FPS,
            bf: KITTI_BF,
            th_depth: KITTI_TH_DEPTH,
            depth_map_factor: None,
            n_features: KITTI_FEATURES,
            viewpoint: KITTI_VIEWPOINT,
        }),
    )?;
    output::write_objects(&gt, &scene.objects)?;
    Ok(SynthSummary {
        out_dir: out.to_path_buf(),
        sequence_dir: seq,
        settings,
        groundtruth_file: gt_file,
        gt_dir: gt,
        frames,
        stems: (0..frames).map(KittiScene::stem).collect(),
        groundtruth,
        objects: scene.objects.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scientific_matches_c_printf() {
        assert_eq!(scientific(718.856, 12), "7.188560000000e+02");
        assert_eq!(scientific(0.0, 6), "0.000000e+00");
        assert_eq!(scientific(0.1, 6), "1.000000e-01");
        assert_eq!(scientific(-386.1448, 12), "-3.861448000000e+02");
    }
}

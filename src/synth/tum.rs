//! TUM RGB-D family: the room scene, its frames in memory, and the TUM layout on disk.

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;

use super::camera::{tum_pose, TUM_FPS, TUM_INTRINSICS};
use super::output::{self, OrbSettings};
use super::render::{kinect_depth, noisy_rgb, render};
use super::scene::{PosedScene, World};
use super::texture::mix;
use super::{check_frames, dynamic_mask, object_infos, room, Intrinsics, ObjectInfo};
use super::{SynthError, SynthSummary, TumPreset};
use crate::trajectory::{Pose, Trajectory};

/// Depth PNG value per metre (TUM's factor; ORB-SLAM2's DepthMapFactor).
pub const TUM_DEPTH_FACTOR: f64 = 5000.0;

/// First time stamp, in microseconds: a TUM fr3-era epoch (2012), so stamps look like
/// `1341846313.592088` as in the real files.
const TUM_EPOCH_US: u64 = 1_341_846_313_592_088;

/// ORB-SLAM2's TUM settings: Camera.bf 40 (a virtual 7.6 cm baseline), ThDepth 40,
/// 1000 features, the viewer set-up of its TUM examples.
const TUM_BF: f64 = 40.0;
const TUM_TH_DEPTH: f64 = 40.0;
const TUM_FEATURES: u32 = 1000;
const TUM_VIEWPOINT: [f64; 3] = [-0.7, -1.8, 500.0];

/// Salt separating the image-noise streams of the two families.
const NOISE_SALT: u64 = 0x7u64 << 56;

/// A TUM-like sequence, rendered on demand.
pub struct TumScene {
    preset: TumPreset,
    frames: usize,
    seed: u64,
    world: World,
    objects: Vec<ObjectInfo>,
}

/// One frame in memory, exactly what [`render_tum`] writes for it.
#[derive(Debug, Clone)]
pub struct TumFrame {
    pub index: usize,
    /// Seconds (TUM epoch).
    pub stamp: f64,
    /// File stem, `stamp` with 6 decimals.
    pub stem: String,
    /// Camera-to-world.
    pub pose: Pose,
    /// Row-major RGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Depth PNG values: metres times [`TUM_DEPTH_FACTOR`], 0 = no depth.
    pub depth: Vec<u16>,
    /// Instance ids (0 = background).
    pub instances: Vec<u16>,
    /// 255 where a moving object is visible.
    pub dynamic: Vec<u8>,
}

impl TumScene {
    pub fn new(preset: TumPreset, frames: usize, seed: u64) -> Result<Self, SynthError> {
        check_frames(frames)?;
        let world = room::build(preset, seed);
        let objects = object_infos(&world);
        Ok(TumScene {
            preset,
            frames,
            seed,
            world,
            objects,
        })
    }

    /// The same scene, camera path and image noise without the objects that move: the
    /// reference a dynamic run is compared with (`sfgslam synth tum --no-movers`).
    pub fn without_movers(mut self) -> Self {
        self.world.objects.retain(|o| !o.moving);
        self.objects = object_infos(&self.world);
        self
    }

    pub fn preset(&self) -> TumPreset {
        self.preset
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    pub fn intrinsics(&self) -> Intrinsics {
        TUM_INTRINSICS
    }

    pub fn objects(&self) -> &[ObjectInfo] {
        &self.objects
    }

    fn time(index: usize) -> f64 {
        index as f64 / TUM_FPS
    }

    fn stamp_us(index: usize) -> u64 {
        // Rounded to the microsecond, as TUM's stamps are.
        TUM_EPOCH_US + (index as u64 * 1_000_000 + 15) / 30
    }

    pub fn stamp(index: usize) -> f64 {
        Self::stamp_us(index) as f64 * 1e-6
    }

    pub fn stem(index: usize) -> String {
        let us = Self::stamp_us(index);
        format!("{}.{:06}", us / 1_000_000, us % 1_000_000)
    }

    /// Camera-to-world pose of frame `index`.
    pub fn pose(&self, index: usize) -> Pose {
        let duration = Self::time(self.frames - 1);
        tum_pose(self.preset, Self::time(index), duration)
    }

    /// Ground truth of the whole sequence.
    pub fn groundtruth(&self) -> Trajectory {
        let mut traj = Trajectory::default();
        for i in 0..self.frames {
            traj.push(Self::stamp(i), self.pose(i));
        }
        traj
    }

    /// Renders frame `index`; frames are independent (any order, any thread).
    pub fn render(&self, index: usize) -> Result<TumFrame, SynthError> {
        if index >= self.frames {
            return Err(SynthError::FrameIndex {
                index,
                frames: self.frames,
            });
        }
        let posed = PosedScene::at(&self.world.objects, Self::time(index));
        let pose = self.pose(index);
        let image = render(&self.world, &posed, &pose, TUM_INTRINSICS);
        let noise_seed = mix(self.seed, NOISE_SALT, self.preset as u64, 0);
        let frame = index as u64;
        let dynamic = dynamic_mask(&image.instance, &self.objects, Self::time(index));
        Ok(TumFrame {
            index,
            stamp: Self::stamp(index),
            stem: Self::stem(index),
            pose,
            rgb: noisy_rgb(&image, noise_seed, frame),
            depth: kinect_depth(&image, TUM_DEPTH_FACTOR as f32, noise_seed, frame),
            dynamic,
            instances: image.instance,
        })
    }
}

fn list(header: &str, name: &str, dir: &str, stems: &[String]) -> String {
    let mut s = format!("# {header}\n# file: 'sfgslam_synth_{name}'\n# timestamp filename\n");
    for stem in stems {
        let _ = writeln!(s, "{stem} {dir}/{stem}.png");
    }
    s
}

/// Renders a TUM-like sequence into `out` (created if needed) in the TUM RGB-D layout.
pub fn render_tum(
    preset: TumPreset,
    frames: usize,
    seed: u64,
    out: &Path,
) -> Result<SynthSummary, SynthError> {
    render_tum_scene(&TumScene::new(preset, frames, seed)?, out)
}

/// Renders `scene` into `out` in the TUM RGB-D layout (see [`render_tum`]).
pub fn render_tum_scene(scene: &TumScene, out: &Path) -> Result<SynthSummary, SynthError> {
    let (preset, frames) = (scene.preset, scene.frames);
    let gt = out.join("gt");
    output::create_dirs(out, &["rgb", "depth", "gt/instances", "gt/dynamic"])?;
    let (w, h) = (TUM_INTRINSICS.width, TUM_INTRINSICS.height);
    (0..frames).into_par_iter().try_for_each(|i| {
        let f = scene.render(i)?;
        output::write_rgb(
            &out.join("rgb").join(format!("{}.png", f.stem)),
            w,
            h,
            &f.rgb,
        )?;
        output::write_grey16(
            &out.join("depth").join(format!("{}.png", f.stem)),
            w,
            h,
            &f.depth,
        )?;
        output::write_frame_gt(&gt, &f.stem, w, h, &f.instances, &f.dynamic, &scene.objects)
    })?;

    let stems: Vec<String> = (0..frames).map(TumScene::stem).collect();
    let name = preset.name();
    output::write_text(
        &out.join("rgb.txt"),
        &list("color images", name, "rgb", &stems),
    )?;
    output::write_text(
        &out.join("depth.txt"),
        &list("depth maps", name, "depth", &stems),
    )?;
    let mut assoc = String::new();
    for s in &stems {
        let _ = writeln!(assoc, "{s} rgb/{s}.png {s} depth/{s}.png");
    }
    output::write_text(&out.join("associations.txt"), &assoc)?;
    let groundtruth = scene.groundtruth();
    let gt_file = out.join("groundtruth.txt");
    let header = format!(
        "# ground truth trajectory\n# file: 'sfgslam_synth_{name}'\n# timestamp tx ty tz qx qy qz qw\n"
    );
    output::write_text(&gt_file, &(header + &groundtruth.to_tum_string()))?;
    let settings = out.join("settings.yaml");
    output::write_text(
        &settings,
        &output::settings_yaml(&OrbSettings {
            fx: TUM_INTRINSICS.fx,
            fy: TUM_INTRINSICS.fy,
            cx: TUM_INTRINSICS.cx,
            cy: TUM_INTRINSICS.cy,
            width: w,
            height: h,
            fps: TUM_FPS,
            bf: TUM_BF,
            th_depth: TUM_TH_DEPTH,
            depth_map_factor: Some(TUM_DEPTH_FACTOR),
            n_features: TUM_FEATURES,
            viewpoint: TUM_VIEWPOINT,
        }),
    )?;
    output::write_objects(&gt, &scene.objects)?;
    Ok(SynthSummary {
        out_dir: out.to_path_buf(),
        sequence_dir: out.to_path_buf(),
        settings,
        groundtruth_file: gt_file,
        gt_dir: gt,
        frames,
        stems,
        groundtruth,
        objects: scene.objects.clone(),
    })
}

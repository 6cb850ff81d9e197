//! `sfgslam masks`: writes the motion masks of a sequence, with the instance masks, a
//! JSON record per frame (instances with class, ratio r_q, moving or not) and, with
//! `--overlay`, pictures with kept keypoints green and removed ones red.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use image::{GrayImage, Rgb, RgbImage};

use super::motion_args::MotionArgs;
use crate::dataset::video::VideoFrames;
use crate::dataset::{euroc, images, kitti, tum, Frame, Sequence};
use crate::motion::pipeline::{DepthSource, MaskOutput, MonoResidual};
use crate::motion::thread::process_stream;
use crate::motion::Intrinsics;
use crate::settings::Settings;
use crate::vision::detect_orb;

/// Keypoints drawn on overlays (ORB-SLAM2's TUM budget).
const OVERLAY_FEATURES: u32 = 1000;
const KEPT: Rgb<u8> = Rgb([40, 220, 40]);
const REMOVED: Rgb<u8> = Rgb([230, 30, 30]);

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SequenceFormat {
    Tum,
    Kitti,
    Euroc,
    Images,
    Video,
}

#[derive(Debug, Args)]
pub struct MasksArgs {
    /// ORB-SLAM2 settings (optional for images and video: fx = fy = width, centred).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// The sequence: a dataset folder, an image folder or a video file.
    #[arg(long)]
    pub sequence: PathBuf,
    #[arg(long, value_enum)]
    pub format: SequenceFormat,
    /// TUM: the associations file (default: associate rgb.txt and depth.txt).
    #[arg(long)]
    pub associations: Option<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    /// Also write overlays with kept (green) and removed (red) keypoints.
    #[arg(long)]
    pub overlay: bool,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    #[command(flatten)]
    pub motion: MotionArgs,
}

pub fn run(args: &MasksArgs) -> anyhow::Result<()> {
    for sub in ["", "instances", "frames"] {
        std::fs::create_dir_all(args.out.join(sub))
            .with_context(|| format!("{}: cannot create", args.out.display()))?;
    }
    if args.overlay {
        for sub in ["overlay", "flow"] {
            std::fs::create_dir_all(args.out.join(sub))
                .with_context(|| format!("{}: cannot create", args.out.join(sub).display()))?;
        }
    }
    let mut source = open_source(args)?;
    let k = match source.intrinsics {
        Some(k) => k,
        None => Intrinsics::guess(source.width, source.height),
    };
    let removal = args.motion.build(k, source.depth, source.fps)?;
    let mut times: Vec<[f64; 5]> = Vec::new();
    let limit = args.max_frames.unwrap_or(usize::MAX);
    let frames = std::iter::from_fn(|| source.next().transpose()).take(limit);
    process_stream(removal, frames, |out: MaskOutput| -> anyhow::Result<()> {
        let st = out.stages;
        times.push([out.ms, st.segment, st.flow, st.residual, st.decide]);
        write_frame(&args.out, &out, args.overlay)
    })?;
    let written = times.len();
    let median = |i: usize| {
        let mut v: Vec<f64> = times.iter().map(|t| t[i]).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    let mean = times.iter().map(|t| t[0]).sum::<f64>() / written.max(1) as f64;
    println!(
        "{written} masks ({}) written to {}; median {:.1} ms per frame, mean {mean:.1} \
         (medians: segment {:.1}, flow {:.1}, residual {:.1}, decide {:.1})",
        args.motion.variant.name(),
        args.out.display(),
        median(0),
        median(1),
        median(2),
        median(3),
        median(4),
    );
    Ok(())
}

/// Frames of the sequence, from a dataset reader or a video.
struct Source {
    width: u32,
    height: u32,
    intrinsics: Option<Intrinsics>,
    depth: DepthSource,
    fps: f64,
    depth_factor: f64,
    sequence: Option<Sequence>,
    next_index: usize,
    video: Option<VideoFrames>,
}

impl Source {
    fn next(&mut self) -> anyhow::Result<Option<Frame>> {
        if let Some(v) = &mut self.video {
            return Ok(v
                .next_frame()?
                .map(|(index, stem, stamp, rgb)| Frame::from_rgb(index, stem, stamp, rgb)));
        }
        let Some(seq) = &self.sequence else {
            return Ok(None);
        };
        let Some(record) = seq.frames.get(self.next_index) else {
            return Ok(None);
        };
        self.next_index += 1;
        Ok(Some(record.load(self.depth_factor)?))
    }
}

/// Default frame rate of an image folder without settings.
const IMAGES_FPS: f64 = 30.0;

fn open_source(args: &MasksArgs) -> anyhow::Result<Source> {
    let settings = args.settings.as_deref().map(Settings::load).transpose()?;
    let intrinsics = settings.as_ref().map(Intrinsics::from_settings);
    let mono = DepthSource::Monocular(MonoResidual::Homography);
    let need_settings = || {
        settings.as_ref().with_context(|| {
            format!(
                "--format {:?} needs --settings (the ORB-SLAM2 settings file)",
                args.format
            )
        })
    };
    let (sequence, depth, depth_factor) = match args.format {
        SequenceFormat::Video => {
            let mut probe = VideoFrames::open(&args.sequence)?;
            let (_, _, _, first) = probe
                .next_frame()?
                .with_context(|| format!("{}: the video has no frames", args.sequence.display()))?;
            return Ok(Source {
                width: first.width(),
                height: first.height(),
                intrinsics,
                depth: mono,
                fps: settings
                    .as_ref()
                    .map(|s| s.camera.fps)
                    .or(probe.fps())
                    .unwrap_or(IMAGES_FPS),
                depth_factor: 0.0,
                sequence: None,
                next_index: 0,
                video: Some(VideoFrames::open(&args.sequence)?),
            });
        }
        SequenceFormat::Images => {
            let fps = settings.as_ref().map_or(IMAGES_FPS, |s| s.camera.fps);
            (images::open(&args.sequence, fps)?, mono, 0.0)
        }
        SequenceFormat::Tum => {
            let s = need_settings()?;
            let seq = match &args.associations {
                Some(a) => tum::open_associations(&args.sequence, a)?,
                None => tum::open_rgbd(&args.sequence)?,
            };
            (seq, DepthSource::Given, s.depth_map_factor)
        }
        SequenceFormat::Kitti => {
            let s = need_settings()?;
            (
                kitti::open_stereo(&args.sequence)?,
                DepthSource::Stereo { bf: s.camera.bf },
                0.0,
            )
        }
        // EuRoC images are raw (distorted, unrectified): SGBM would need the online
        // rectification first, so its masks use the depth-free residual.
        SequenceFormat::Euroc => (euroc::open_mono(&args.sequence)?, mono, 0.0),
    };
    let first = sequence
        .frames
        .first()
        .with_context(|| format!("{}: the sequence has no frames", args.sequence.display()))?;
    let (width, height) = first.load_gray()?.dimensions();
    Ok(Source {
        width,
        height,
        intrinsics,
        depth,
        fps: settings.as_ref().map_or(IMAGES_FPS, |s| s.camera.fps),
        depth_factor,
        sequence: Some(sequence),
        next_index: 0,
        video: None,
    })
}

fn write_frame(dir: &Path, out: &MaskOutput, overlay: bool) -> anyhow::Result<()> {
    let f = &out.frame;
    let (w, h) = f.gray.dimensions();
    let stem = &f.stem;
    let mask = GrayImage::from_raw(w, h, out.mask.clone()).context("mask size")?;
    let path = dir.join(format!("{stem}.png"));
    mask.save(&path)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    if let Some(inst) = &out.frame_instances() {
        let ids =
            image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, inst.ids.clone())
                .context("instance size")?;
        ids.save(dir.join("instances").join(format!("{stem}.png")))?;
        let classes: serde_json::Map<String, serde_json::Value> = inst
            .classes
            .iter()
            .map(|(id, c)| (id.to_string(), c.clone().into()))
            .collect();
        std::fs::write(
            dir.join("instances").join(format!("{stem}.json")),
            serde_json::to_string(&classes)?,
        )?;
    }
    let record = serde_json::json!({
        "stem": stem,
        "index": f.index,
        "stamp": f.stamp,
        "instances": out.decisions,
        "moving_pixels": out.mask.iter().filter(|&&m| m != 0).count(),
        "motion_source": out.motion.map(|m| m.source),
        "ms": out.ms,
        "stage_ms": out.stages,
        "segmented": out.segmented,
    });
    std::fs::write(
        dir.join("frames").join(format!("{stem}.json")),
        serde_json::to_string_pretty(&record)?,
    )?;
    if overlay {
        draw_overlay(&f.rgb, &f.gray, &out.mask)?
            .save(dir.join("overlay").join(format!("{stem}.png")))?;
        if let Some(fm) = &out.frame_flow_mask() {
            let raw = fm.iter().map(|&m| if m { 255 } else { 0 }).collect();
            GrayImage::from_raw(w, h, raw)
                .context("flow mask size")?
                .save(dir.join("flow").join(format!("{stem}.png")))?;
        }
    }
    Ok(())
}

/// The frame darkened under the mask, keypoints as small crosses.
fn draw_overlay(rgb: &RgbImage, gray: &GrayImage, mask: &[u8]) -> anyhow::Result<RgbImage> {
    let (w, h) = rgb.dimensions();
    let mut img = rgb.clone();
    for (i, px) in img.pixels_mut().enumerate() {
        if mask[i] != 0 {
            px.0 = [px.0[0] / 2 + 64, px.0[1] / 2, px.0[2] / 2];
        }
    }
    for (px, py) in detect_orb(gray, OVERLAY_FEATURES)? {
        let (x, y) = (px.round() as i64, py.round() as i64);
        if x < 0 || y < 0 || x >= i64::from(w) || y >= i64::from(h) {
            continue;
        }
        let colour = if mask[(y as u32 * w + x as u32) as usize] != 0 {
            REMOVED
        } else {
            KEPT
        };
        for d in -2i64..=2 {
            for (dx, dy) in [(d, 0), (0, d)] {
                let (u, v) = (x + dx, y + dy);
                if u >= 0 && v >= 0 && u < i64::from(w) && v < i64::from(h) {
                    img.put_pixel(u as u32, v as u32, colour);
                }
            }
        }
    }
    Ok(img)
}

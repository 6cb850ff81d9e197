//! Motion-removal options shared by `sfgslam masks`, `sfgslam run` and the drop-in
//! binaries, and the construction of a [`MotionRemoval`] from them.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::infer::depth_onnx::{DepthKind, OnnxDepth, OnnxDepthOptions};
use crate::infer::embedded::PersonFallback;
use crate::infer::movenet::MoveNet;
use crate::infer::rvm::Rvm;
use crate::infer::EmbeddedSegmenter;
use crate::motion::flow::{DisFlow, DisPreset, FlowEstimator, DEFAULT_FLOW_DOWNSCALE};
use crate::motion::fusion::{
    DEFAULT_DILATION_PX, DEFAULT_MIN_RESIDUAL_PX, DEFAULT_NOISE_SIGMAS, DEFAULT_RATIO_THRESHOLD,
};
use crate::motion::instances::DEFAULT_MOVABLE;
use crate::motion::pipeline::{
    default_flow_gap, DepthSource, FlowDirection, MonoResidual, MotionRemoval,
    DEFAULT_MASK_DOWNSCALE, FALLBACK_FRAME_DT_S,
};
use crate::motion::schedule::{SegmentSchedule, DEFAULT_SEGMENT_EVERY, DEFAULT_SEGMENT_STRETCH};
use crate::motion::semantic::{FolderSegmenter, Segmenter};
use crate::motion::tracks::{TrackConfig, DEFAULT_RELEASE_S};
use crate::motion::{Intrinsics, MaskConfig, MotionError, Variant};

/// What a `--depth-model`'s output map holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum DepthOutput {
    /// Inverse depth or disparity (Monodepth2, MiDaS): depth = 1 / (value + shift).
    #[default]
    Inverse,
    /// Depth (any unit).
    Metric,
}

/// The second person source of the embedded segmenter (see `infer::embedded`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum PersonFallbackKind {
    /// NanoDet alone: the default, since the other two cost the mask thread more than
    /// they gain on average (README, "Which person models").
    #[default]
    None,
    /// MoveNet MultiPose boxes NanoDet does not have (Apache-2.0).
    Movenet,
    /// Blobs of Robust Video Matting's matte no detected person covers (GPL-3.0).
    Rvm,
}

/// Missed-detection compensation, in seconds (see `motion::tracks`).
pub const DEFAULT_CARRY_S: f64 = 0.5;

/// Whether movers of unknown class are looked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum UnknownMovers {
    /// Where depth gives the full rigid flow (RGB-D, stereo, a depth model); off for the
    /// depth-free residuals, which cannot see some motions and see others twice.
    #[default]
    Auto,
    On,
    Off,
}

#[derive(Debug, Clone, Args)]
pub struct MotionArgs {
    /// Which mask keeps keypoints out of tracking and mapping.
    #[arg(long = "motion-removal", alias = "variant", value_enum, default_value_t = Variant::SemanticFlow)]
    pub variant: Variant,
    /// Precomputed instance masks: `DIR/<stem>.png` ids + `DIR/<stem>.json` classes, or a
    /// folder of binary masks (non-zero = object). Default: the embedded NanoDet +
    /// person-segmentation backend.
    #[arg(long)]
    pub instances: Option<PathBuf>,
    /// Pair frame t with t-1 (backward, no delay) or t+1 (forward, as the paper).
    #[arg(long, value_enum, default_value_t = FlowDirection::Backward)]
    pub flow_direction: FlowDirection,
    /// Frames apart in a flow pair (1 = adjacent, as the paper). Default: about 0.1 s
    /// at the sequence's frame rate (3 at 30 Hz, 1 at 10 Hz), so that slow motion stands
    /// out of the flow noise.
    #[arg(long)]
    pub flow_gap: Option<usize>,
    /// OpenCV DIS preset of the default flow estimator.
    #[arg(long, value_enum, default_value_t = DisPreset::Fast)]
    pub dis_preset: DisPreset,
    /// r_th: share of an instance's pixels that must move for it to be moving.
    #[arg(long, default_value_t = DEFAULT_RATIO_THRESHOLD)]
    pub ratio_threshold: f32,
    /// A fixed m_th on the normalised residual instead of 2-means.
    #[arg(long)]
    pub m_th: Option<f32>,
    /// Residual below this many pixels is never motion (0 = the paper's plain 2-means).
    #[arg(long, default_value_t = DEFAULT_MIN_RESIDUAL_PX)]
    pub min_residual_px: f32,
    /// Dilation of the final mask in pixels.
    #[arg(long, default_value_t = DEFAULT_DILATION_PX)]
    pub dilation: u32,
    /// Classes that can move (comma-separated COCO names).
    #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_MOVABLE.iter().map(|s| s.to_string()))]
    pub movable: Vec<String>,
    /// Depth-free residual for monocular input. Default: the caller's (`masks` on a
    /// video: homography; monocular SLAM runs: epipolar).
    #[arg(long, value_enum)]
    pub mono_residual: Option<MonoResidual>,
    /// Monocular input: a monocular depth network (ONNX, one image [1, 3, H, W] in, one
    /// map out) whose depth gives the paper's rigid-flow residual instead of a
    /// depth-free one; its global scale is free. Ignored where the sensor gives depth.
    #[arg(long)]
    pub depth_model: Option<PathBuf>,
    /// What the depth model's output holds.
    #[arg(long, value_enum, default_value_t = DepthOutput::Inverse)]
    pub depth_output: DepthOutput,
    /// Added to an inverse-depth output before inverting (Monodepth2: 1/max_depth in
    /// its disparity units; 0 for a plain disparity).
    #[arg(long, default_value_t = 0.0)]
    pub depth_shift: f32,
    /// Seconds a track that has moved stays masked while the flow shows it static (a
    /// person who pauses is still a walker); 0: the paper's per-frame decision. The same
    /// instance tracks for every sensor (this flag was a monocular-only 0.5 s hold before;
    /// its meaning, how long a mover stays masked without fresh evidence, is kept).
    #[arg(long, default_value_t = DEFAULT_RELEASE_S)]
    pub hold: f64,
    /// Seconds a moving track the detector misses is carried forward by the optical flow,
    /// while the residual inside it still says moving (0: off).
    #[arg(long, default_value_t = DEFAULT_CARRY_S)]
    pub carry: f64,
    /// Movers of unknown class: large, compact, persistent moving regions outside every
    /// movable instance (a pushed chair, a carried box).
    #[arg(long, value_enum, default_value_t = UnknownMovers::Auto)]
    pub unknown_movers: UnknownMovers,
    /// Grow masked movers through the moving cluster at their depth where their instance
    /// masks stop short (the embedded segmenter cuts people short); metric depth only
    /// (RGB-D, stereo). `false`: the instance masks as they are.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub extend_movers: bool,
    /// SLAM runs: start tracking at the first frame whose mask rests on its full
    /// evidence (a flow pair of the whole baseline, the networks run with flow: the 4th
    /// frame at 30 Hz by default), so that the map is not built on a person the detector
    /// missed; `false`: from the first frame, as ORB-SLAM2.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub settle: bool,
    /// Lower the 2-means split to this many robust sigmas of the static scene's residual
    /// above its median, so that one large mover does not hide a smaller one (0: the
    /// paper's max-normalised 2-means alone).
    #[arg(long, default_value_t = DEFAULT_NOISE_SIGMAS)]
    pub noise_sigmas: f32,
    /// ONNX Runtime threads of the embedded detector (2 meets the 40 ms budget at
    /// 640x480 on 2 cores; the pool sleeps while tracking runs).
    #[arg(long, default_value_t = 2)]
    pub infer_threads: usize,
    /// Where the embedded segmenter finds the people NanoDet misses (measured on real
    /// video in the README).
    #[arg(long, value_enum, default_value_t = PersonFallbackKind::default())]
    pub person_fallback: PersonFallbackKind,
    /// Run the instance networks on every K-th frame only; in between the last instances
    /// are carried along the optical flow (1: every frame, as the paper). A run on a
    /// crowd waits longer: the embedded segmenter's cost grows with the people it
    /// segments. Default: 3 for the embedded models; a folder of precomputed masks is
    /// read every frame
    #[arg(long, value_name = "K")]
    pub segment_every: Option<usize>,
    /// The longest run of frames between network runs: while each run finds the objects
    /// where the flow carried them, the next comes one frame later, up to this; any
    /// disagreement goes back to --segment-every. Default: twice --segment-every (equal
    /// to it: a fixed schedule; --segment-every 1 and a folder of precomputed masks do not
    /// stretch)
    #[arg(long, value_name = "K")]
    pub segment_longest: Option<usize>,
    /// DIS flow on images this many times smaller than the working image (1: the working
    /// size), the flow resized back
    #[arg(long, default_value_t = DEFAULT_FLOW_DOWNSCALE, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub flow_downscale: u32,
    /// Flow, residual and per-pixel decision on images this many times smaller than the
    /// frame, the mask scaled back (1: full size, as the paper); the networks always see
    /// the full image
    #[arg(long, default_value_t = DEFAULT_MASK_DOWNSCALE, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub mask_downscale: u32,
}

impl Default for MotionArgs {
    fn default() -> Self {
        Self {
            variant: Variant::SemanticFlow,
            instances: None,
            flow_direction: FlowDirection::Backward,
            flow_gap: None,
            dis_preset: DisPreset::Fast,
            ratio_threshold: DEFAULT_RATIO_THRESHOLD,
            m_th: None,
            min_residual_px: DEFAULT_MIN_RESIDUAL_PX,
            dilation: DEFAULT_DILATION_PX,
            movable: DEFAULT_MOVABLE.iter().map(|s| s.to_string()).collect(),
            mono_residual: None,
            depth_model: None,
            depth_output: DepthOutput::Inverse,
            depth_shift: 0.0,
            hold: DEFAULT_RELEASE_S,
            carry: DEFAULT_CARRY_S,
            unknown_movers: UnknownMovers::Auto,
            extend_movers: true,
            settle: true,
            noise_sigmas: DEFAULT_NOISE_SIGMAS,
            infer_threads: 2,
            person_fallback: PersonFallbackKind::default(),
            segment_every: None,
            segment_longest: None,
            flow_downscale: DEFAULT_FLOW_DOWNSCALE,
            mask_downscale: DEFAULT_MASK_DOWNSCALE,
        }
    }
}

impl MotionArgs {
    pub fn config(&self) -> MaskConfig {
        MaskConfig {
            variant: self.variant,
            ratio_threshold: self.ratio_threshold,
            fixed_threshold: self.m_th,
            min_residual_px: self.min_residual_px,
            dilation_px: self.dilation,
            movable_classes: self.movable.clone(),
            noise_sigmas: self.noise_sigmas,
            unknown_movers: self.unknown_movers != UnknownMovers::Off,
            // Set with the working resolution (`MotionRemoval::with_downscale`).
            pixel: 1,
        }
    }

    /// The segmenter these options ask for.
    /// Frames per run of the instance networks (see `--segment-every`).
    pub fn segment_every(&self) -> usize {
        let default = if self.instances.is_some() {
            1
        } else {
            DEFAULT_SEGMENT_EVERY
        };
        self.segment_every.unwrap_or(default).max(1)
    }

    /// The longest interval between runs (see `--segment-longest`).
    pub fn segment_longest(&self) -> usize {
        let every = self.segment_every();
        // A folder of precomputed masks costs nothing to read, and K = 1 asks for the
        // paper's every frame: no reason to stretch either.
        let stretch = if self.instances.is_some() || every == 1 {
            1
        } else {
            DEFAULT_SEGMENT_STRETCH
        };
        self.segment_longest.unwrap_or(every * stretch).max(every)
    }

    pub fn segmenter(&self) -> Result<Box<dyn Segmenter>, MotionError> {
        Ok(match &self.instances {
            Some(dir) => Box::new(FolderSegmenter::new(dir)?),
            None => {
                let fallback = match self.person_fallback {
                    PersonFallbackKind::None => PersonFallback::None,
                    PersonFallbackKind::Movenet => {
                        PersonFallback::MoveNet(MoveNet::shipped(self.infer_threads)?)
                    }
                    PersonFallbackKind::Rvm => {
                        PersonFallback::Rvm(Box::new(Rvm::shipped(self.infer_threads)?))
                    }
                };
                Box::new(
                    EmbeddedSegmenter::shipped(self.infer_threads, &self.movable)?
                        .with_fallback(fallback),
                )
            }
        })
    }

    /// A ready [`MotionRemoval`] for a sequence at `fps`; `depth` says where the rigid
    /// flow's depth comes from (`Monocular` is replaced by the chosen depth-free residual).
    pub fn build(
        &self,
        k: Intrinsics,
        depth: DepthSource,
        fps: f64,
    ) -> Result<MotionRemoval, MotionError> {
        let gap = self.flow_gap.unwrap_or_else(|| default_flow_gap(fps));
        let mut config = self.config();
        let segmenter = if config.variant.needs_instances() {
            Some(self.segmenter()?)
        } else {
            None
        };
        let flow: Option<Box<dyn FlowEstimator>> = if config.variant.needs_flow() {
            Some(Box::new(DisFlow::downscaled(
                self.dis_preset,
                self.flow_downscale,
                self.mask_downscale,
            )?))
        } else {
            None
        };
        let (depth, estimator) = match (depth, &self.depth_model) {
            (DepthSource::Monocular(_), Some(path)) => {
                let kind = match self.depth_output {
                    DepthOutput::Inverse => DepthKind::Inverse {
                        scale: 1.0,
                        shift: self.depth_shift,
                    },
                    DepthOutput::Metric => DepthKind::Metric { scale: 1.0 },
                };
                let options = OnnxDepthOptions {
                    kind,
                    ..OnnxDepthOptions::default()
                };
                let model = OnnxDepth::open(path, self.infer_threads, options)?;
                (DepthSource::Estimated, Some(model))
            }
            (DepthSource::Monocular(default), None) => (
                DepthSource::Monocular(self.mono_residual.unwrap_or(default)),
                None,
            ),
            (d, _) => (d, None),
        };
        if self.unknown_movers == UnknownMovers::Auto {
            config.unknown_movers = !matches!(depth, DepthSource::Monocular(_));
        }
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            1.0 / FALLBACK_FRAME_DT_S
        };
        let tracks = TrackConfig {
            release_s: self.hold.max(0.0),
            max_carry_frames: (self.carry.max(0.0) * fps).round().min(f64::from(u16::MAX)) as u16,
            unknown_movers: config.unknown_movers,
            extend_movers: self.extend_movers,
        };
        let mut removal =
            MotionRemoval::new(config, k, depth, self.flow_direction, gap, segmenter, flow)?
                .with_tracks(tracks)
                .with_schedule(SegmentSchedule::stretching(
                    self.segment_every(),
                    self.segment_longest(),
                ))
                .with_downscale(self.mask_downscale);
        if let Some(model) = estimator {
            removal = removal.with_depth_estimator(Box::new(model));
        }
        Ok(removal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_stretches_only_where_the_networks_cost_something() {
        let embedded = MotionArgs::default();
        assert_eq!(
            (embedded.segment_every(), embedded.segment_longest()),
            (3, 6)
        );
        let paper = MotionArgs {
            segment_every: Some(1),
            ..MotionArgs::default()
        };
        assert_eq!(paper.segment_longest(), 1);
        let folder = MotionArgs {
            instances: Some("gt".into()),
            ..MotionArgs::default()
        };
        assert_eq!((folder.segment_every(), folder.segment_longest()), (1, 1));
        // Never below --segment-every.
        let short = MotionArgs {
            segment_longest: Some(2),
            ..MotionArgs::default()
        };
        assert_eq!(short.segment_longest(), 3);
    }
}

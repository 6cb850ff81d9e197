//! Motion removal per frame ([`MotionRemoval`]): flow, depth and camera motion,
//! instances, the residual and its split, the tracks, the mask. The thread that runs it
//! ahead of tracking is `motion::thread`; when the networks run, `motion::schedule`.
//!
//! Causality: the paper pairs frame t with t+1 (forward flow), which delays every mask
//! by one frame. Our default is backward flow (t with t-1): the mask of frame t is ready
//! as soon as frame t is, which is what an online system needs; on a camera moving at
//! constant speed the two see the same residual. The first frame of a sequence (backward)
//! has no flow partner: for `semantic-flow` it falls back to the `semantic` decision, so
//! the map is never initialised on people; for `flow` it is empty. A SLAM run goes
//! further and starts tracking on the first settled mask ([`MaskOutput::settled`]).

use std::collections::VecDeque;
use std::time::Instant;

use image::RgbImage;
use nalgebra::{Isometry3, Matrix3};

use super::flow::{FlowEstimator, FlowField};
use super::fusion::{dilate, flow_mask, fuse, FlowMask, InstanceDecision, MaskConfig, Variant};
use super::instances::InstanceMap;
use super::pose::{estimate_motion, MotionEstimate};
use super::rigid::{
    epipolar_distance, epipolar_residual, homography_residual, level_depth_change,
    oriented_epipolar_residual, visible_rigid_residual, EpipolarMotion, FlowSample, Residual,
};
use super::scale;
use super::schedule::{SegmentSchedule, AGREEMENT_MIN_IOU};
use super::semantic::{SegmentInput, Segmenter};
use super::stereo::{sgbm_disparities, stereo_depth};
use super::tracks::{FrameEvidence, TrackConfig, Tracker};
use super::{Intrinsics, MotionError};
use crate::dataset::{DepthImage, Frame};
use crate::vision::{fit_fundamental, fit_homography};

/// Time between the two frames of a flow pair, by default. At 30 Hz adjacent frames
/// are 33 ms apart and a person walking slowly, or along the line of sight, moves less
/// than DIS's noise; 0.1 s (3 frames at 30 Hz, 1 at KITTI's 10 Hz) makes such motion
/// stand out while keeping displacements within what DIS tracks.
pub const DEFAULT_FLOW_BASELINE_S: f64 = 0.1;

/// The frame gap giving about [`DEFAULT_FLOW_BASELINE_S`] at `fps` (at least 1).
pub fn default_flow_gap(fps: f64) -> usize {
    if fps.is_finite() && fps > 0.0 {
        ((fps * DEFAULT_FLOW_BASELINE_S).round() as usize).max(1)
    } else {
        1
    }
}
/// Seconds between frames when the stamps do not tell (duplicated or decreasing): 30 Hz.
pub const FALLBACK_FRAME_DT_S: f64 = 1.0 / 30.0;
/// RANSAC tolerance of the homography / fundamental fits to the flow, in pixels.
pub const MONO_RANSAC_PX: f64 = 1.0;
/// Fixed seed of the monocular model fits: masks are reproducible run to run.
const MONO_RANSAC_SEED: i32 = 1;
/// Fewest flow samples off the movable instances for a model fit; below it every sample
/// is used (an image filled by people still has a camera motion to find).
pub const MIN_STATIC_SAMPLES: usize = 64;
/// The oriented epipolar residual replaces the plain one only when its motion explains
/// nearly as many static samples as the fundamental matrix does: below that the
/// translation (near zero, or a guessed K) is not known well enough to orient it.
pub const ORIENTED_MIN_SUPPORT: f64 = 0.9;

/// Which frame the flow pairs frame t with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FlowDirection {
    /// t -> t-1: no delay (default).
    #[default]
    Backward,
    /// t -> t+1, as in the paper: one frame of delay.
    Forward,
}

/// The depth-free residual for monocular input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MonoResidual {
    /// Homography fitted to the flow: exact for a still or purely rotating camera.
    #[default]
    Homography,
    /// Distance to the epipolar line of a fundamental matrix fitted to the flow, on the
    /// side of positive depth when K and F give the motion.
    Epipolar,
}

/// Anything that estimates a depth map from one colour image (a monocular depth
/// network): depth known up to one global scale is enough (see [`DepthSource::Estimated`]).
pub trait DepthEstimator: Send {
    fn depth(&mut self, rgb: &RgbImage) -> Result<DepthImage, MotionError>;
}

/// Where depth for the rigid flow comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthSource {
    /// The frame carries a depth map (RGB-D sensor).
    Given,
    /// A [`DepthEstimator`] on each colour frame (monocular input with a depth model):
    /// the paper's rigid-flow residual without a depth sensor. An unknown global scale
    /// does no harm: the camera motion is estimated from the same depth, so its
    /// translation takes that scale and the rigid flow is unchanged.
    Estimated,
    /// SGBM on the rectified pair; `bf` = baseline x fx.
    Stereo { bf: f64 },
    /// No depth: a depth-free residual.
    Monocular(MonoResidual),
}

/// One frame coming out: the input, passed through for tracking, and its mask.
#[derive(Debug, Clone)]
pub struct MaskOutput {
    pub frame: Frame,
    /// 255 on moving pixels (after dilation), 0 elsewhere.
    pub mask: Vec<u8>,
    /// At the working resolution ([`MaskOutput::frame_instances`]: at the frame's): only
    /// the masks command writes them, so tracking does not pay for enlarging them.
    pub instances: Option<InstanceMap>,
    pub decisions: Vec<InstanceDecision>,
    /// The flow-guided mask M^f before fusion, when flow was computed; at the working
    /// resolution as `instances`.
    pub flow_mask: Option<Vec<bool>>,
    /// The working image is the frame shrunk this many times (see [`scale`]).
    pub downscale: u32,
    pub motion: Option<MotionEstimate>,
    /// Wall time of the whole mask, in milliseconds.
    pub ms: f64,
    /// Where that time went.
    pub stages: StageTimes,
    /// The instance networks ran on this frame (else its instances were carried).
    pub segmented: bool,
    /// The mask rests on its full evidence: a flow pair of the whole baseline and, where
    /// the variant uses instances, the networks run on a frame with flow (this one or an
    /// earlier one). Before that, at the start of a sequence, a person the detector
    /// misses has nothing to mask them: see `slam::run`, which starts tracking here.
    pub settled: bool,
}

impl MaskOutput {
    /// The working image's size.
    fn work_size(&self) -> (u32, u32) {
        let (w, h) = self.frame.gray.dimensions();
        scale::working_size(w, h, self.downscale)
    }

    /// [`MaskOutput::instances`] at the frame's size.
    pub fn frame_instances(&self) -> Option<InstanceMap> {
        let (fw, fh) = self.frame.gray.dimensions();
        let inst = self.instances.as_ref()?;
        Some(if self.downscale > 1 {
            scale::enlarge_instances(inst, fw, fh, self.downscale)
        } else {
            inst.clone()
        })
    }

    /// [`MaskOutput::flow_mask`] at the frame's size.
    pub fn frame_flow_mask(&self) -> Option<Vec<bool>> {
        let (fw, fh) = self.frame.gray.dimensions();
        let (w, h) = self.work_size();
        let fm = self.flow_mask.as_ref()?;
        Some(if self.downscale > 1 {
            scale::enlarge(fm, w, h, fw, fh, self.downscale)
        } else {
            fm.clone()
        })
    }
}

/// Milliseconds per stage of one mask: what a schedule or a thread budget acts on.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Instances (the networks, or reading precomputed masks).
    pub segment: f64,
    /// Dense optical flow.
    pub flow: f64,
    /// Depth (stereo, network), camera motion and residual.
    pub residual: f64,
    /// 2-means, fusion, tracks and dilation.
    pub decide: f64,
}

/// Per-frame motion removal with the state it needs across frames.
pub struct MotionRemoval {
    config: MaskConfig,
    /// The working image's intrinsics (see [`scale`]).
    k: Intrinsics,
    /// The frame's own.
    full_k: Intrinsics,
    /// The per-pixel stages run on images this many times smaller.
    downscale: u32,
    depth_source: DepthSource,
    direction: FlowDirection,
    segmenter: Option<Box<dyn Segmenter>>,
    flow: Option<Box<dyn FlowEstimator>>,
    /// Frames apart in a flow pair (1 = adjacent frames, as the paper).
    gap: usize,
    /// The last `gap` frames at working resolution (backward) or the full frames
    /// waiting for their partner (forward).
    history: VecDeque<Frame>,
    /// Forward mode: the last frame whose mask was made.
    previous: Option<Frame>,
    /// Last motion estimate: the constant-velocity prediction for the next one.
    last_motion: Isometry3<f64>,
    /// The depth of [`DepthSource::Estimated`].
    depth_model: Option<Box<dyn DepthEstimator>>,
    /// The decision on instance tracks (semantic-flow).
    tracker: Tracker,
    /// Stamp of the last frame whose mask was made.
    last_stamp: Option<f64>,
    /// When the instance networks run.
    schedule: SegmentSchedule,
    /// The last frame's instances (detected or carried), for the frames between.
    last_instances: Option<InstanceMap>,
    /// A mask so far rested on its full evidence ([`MaskOutput::settled`]).
    settled: bool,
}

/// How many times smaller than the frame the per-pixel stages run by default (see
/// [`scale`]). Measured (walking_xyz seed 301, 300 frames, embedded models, 2 cores):
/// `sfgslam masks` mean 66 -> 52 ms per frame, `run` 1.48x -> 1.04x the wall time of
/// `off`; walker coverage and seated-person flags with ground-truth instances (seeds
/// 200-203 of four walking presets) as at full size. 1 is the paper's full resolution.
pub const DEFAULT_MASK_DOWNSCALE: u32 = 2;

impl MotionRemoval {
    pub fn new(
        config: MaskConfig,
        k: Intrinsics,
        depth_source: DepthSource,
        direction: FlowDirection,
        gap: usize,
        segmenter: Option<Box<dyn Segmenter>>,
        flow: Option<Box<dyn FlowEstimator>>,
    ) -> Result<Self, MotionError> {
        if config.variant.needs_instances() && segmenter.is_none() {
            return Err(MotionError::Pipeline(format!(
                "variant {} needs a segmenter",
                config.variant.name()
            )));
        }
        if config.variant.needs_flow() && flow.is_none() {
            return Err(MotionError::Pipeline(format!(
                "variant {} needs a flow estimator",
                config.variant.name()
            )));
        }
        Ok(Self {
            config,
            k,
            full_k: k,
            downscale: 1,
            depth_source,
            direction,
            segmenter,
            flow,
            gap: gap.max(1),
            history: VecDeque::new(),
            previous: None,
            last_motion: Isometry3::identity(),
            depth_model: None,
            tracker: Tracker::new(TrackConfig::default()),
            last_stamp: None,
            schedule: SegmentSchedule::every(1),
            last_instances: None,
            settled: false,
        })
    }

    /// The depth network of [`DepthSource::Estimated`].
    pub fn with_depth_estimator(mut self, estimator: Box<dyn DepthEstimator>) -> Self {
        self.depth_model = Some(estimator);
        self
    }

    /// Flow, residual and decision on images `downscale` times smaller (see [`scale`];
    /// 1: full size, the default of `new`).
    pub fn with_downscale(mut self, downscale: u32) -> Self {
        self.downscale = downscale.max(1);
        self.k = scale::intrinsics(&self.full_k, self.downscale);
        self.config.pixel = self.downscale;
        self
    }

    /// The frame at working resolution.
    fn shrink(&self, frame: &Frame) -> Frame {
        if self.downscale > 1 {
            scale::shrink_frame(frame, self.downscale)
        } else {
            frame.clone()
        }
    }

    /// When the instance networks run (see [`SegmentSchedule`]).
    pub fn with_schedule(mut self, schedule: SegmentSchedule) -> Self {
        self.schedule = schedule;
        self
    }

    /// How instance tracks decide (see [`super::tracks`]).
    pub fn with_tracks(mut self, config: TrackConfig) -> Self {
        self.tracker = Tracker::new(config);
        self
    }

    pub fn config(&self) -> &MaskConfig {
        &self.config
    }

    /// Feeds a frame; returns the mask that is complete (in forward mode the one of
    /// `gap` frames earlier, none while the window fills).
    pub fn push(&mut self, frame: Frame) -> Result<Option<MaskOutput>, MotionError> {
        if !self.config.variant.needs_flow() {
            let work = self.shrink(&frame);
            return self.compute(frame, &work, None).map(Some);
        }
        match self.direction {
            FlowDirection::Backward => {
                // The frame `gap` back, or the oldest there is at the start (kept then).
                let partner = if self.history.len() >= self.gap {
                    self.history.pop_front()
                } else {
                    self.history.front().cloned()
                };
                let work = self.shrink(&frame);
                let out = self.compute(frame, &work, partner.as_ref())?;
                self.remember(work);
                Ok(Some(out))
            }
            FlowDirection::Forward => {
                self.history.push_back(frame);
                if self.history.len() <= self.gap {
                    return Ok(None);
                }
                let Some(current) = self.history.pop_front() else {
                    return Ok(None);
                };
                let partner = self.history.get(self.gap - 1).map(|p| self.shrink(p));
                let work = self.shrink(&current);
                let out = self.compute(current.clone(), &work, partner.as_ref());
                self.previous = Some(current);
                out.map(Some)
            }
        }
    }

    /// End of the sequence: in forward mode the frames still waiting have no successor
    /// `gap` ahead; each pairs with the last frame, and the last with the one before.
    pub fn finish(&mut self) -> Result<Vec<MaskOutput>, MotionError> {
        let mut out = Vec::new();
        if self.direction == FlowDirection::Forward && self.config.variant.needs_flow() {
            while let Some(current) = self.history.pop_front() {
                let partner = self
                    .history
                    .back()
                    .cloned()
                    .or_else(|| self.previous.take())
                    .map(|p| self.shrink(&p));
                let work = self.shrink(&current);
                out.push(self.compute(current.clone(), &work, partner.as_ref())?);
                self.previous = Some(current);
            }
        }
        self.history.clear();
        self.previous = None;
        Ok(out)
    }

    fn remember(&mut self, frame: Frame) {
        self.history.push_back(frame);
        while self.history.len() > self.gap {
            self.history.pop_front();
        }
    }

    /// The mask of `frame`; `work` is the frame at working resolution, `partner` the
    /// flow partner at working resolution.
    fn compute(
        &mut self,
        frame: Frame,
        work: &Frame,
        partner: Option<&Frame>,
    ) -> Result<MaskOutput, MotionError> {
        let start = Instant::now();
        let mut stages = StageTimes::default();
        let (w, h) = work.gray.dimensions();
        let s = self.downscale;
        let mut full_pair = !self.config.variant.needs_flow();
        // The flow first: between the networks' frames it carries the last instances.
        let flow = match (partner, &mut self.flow) {
            (Some(other), Some(estimator)) if self.config.variant.needs_flow() => {
                if other.gray.dimensions() != (w, h) {
                    return Err(MotionError::Size(format!(
                        "frame {} differs in size from its neighbour",
                        frame.stem
                    )));
                }
                let flow_start = Instant::now();
                let flow = estimator.flow(&work.gray, &other.gray)?;
                stages.flow = ms_since(flow_start);
                // Frames between the pair: the flow over one frame is flow / frames.
                let frames = frame.index as f64 - other.index as f64;
                let per_frame = (frames != 0.0).then_some((1.0 / frames) as f32);
                full_pair = frames.abs() >= self.gap as f64;
                Some((other, flow, per_frame))
            }
            _ => None,
        };
        let per_frame_flow = flow.as_ref().and_then(|(_, f, s)| s.map(|s| (f, s)));
        let mut instances = None;
        let mut segmented = false;
        let mut agreed = None;
        if self.config.variant.needs_instances() {
            let carry_start = Instant::now();
            let carried = self.carried_instances(per_frame_flow);
            stages.segment = ms_since(carry_start);
            if self.schedule.skips() && carried.is_some() {
                instances = carried;
            } else {
                let full = self.segment(&frame, &mut stages)?;
                let fresh = if s > 1 && (full.width, full.height) != (w, h) {
                    scale::shrink_instances(&full, s)
                } else {
                    full
                };
                agreed = carried.map(|c| c.agrees_with(&fresh, AGREEMENT_MIN_IOU));
                instances = Some(fresh);
                segmented = true;
            }
        }
        let movable = self.movable_pixels(instances.as_ref(), w, h);
        let mut flow_m = None;
        let mut motion = None;
        let mut depth_used = None;
        if let Some((other, field, per_frame)) = &flow {
            let residual_start = Instant::now();
            let FrameResidual {
                mut residual,
                depth_change,
                motion: m,
                depth,
            } = self.residual(
                work,
                &frame.rgb,
                other.depth.as_ref(),
                field,
                movable.as_deref(),
            )?;
            if s > 1 {
                // In full-resolution pixels, the unit of --min-residual-px.
                residual.data.iter_mut().for_each(|r| *r *= s as f32);
            }
            stages.residual = ms_since(residual_start);
            motion = m;
            // Metric depth only: a depth network's scale is free (see `motion::tracks`).
            depth_used = depth.filter(|_| self.depth_source != DepthSource::Estimated);
            let mut fm = flow_mask(&residual, &self.config, movable.as_deref());
            // Levelled on the static scene, per frame as the tracks take their evidence.
            fm.depth_change =
                depth_change
                    .zip(*per_frame)
                    .zip(depth_used.as_ref())
                    .map(|((mut dz, f), d)| {
                        level_depth_change(&mut dz, d, &self.k, movable.as_deref());
                        dz.iter_mut().for_each(|z| *z *= f.abs());
                        dz
                    });
            flow_m = Some(fm);
        }
        let variant = self.config.variant;
        let seen = !variant.needs_instances()
            || (segmented && (flow_m.is_some() || !variant.needs_flow()));
        self.settled |= full_pair && seen;
        if segmented {
            let spacing = self.segmenter.as_ref().map_or(1, |s| s.spacing());
            self.schedule.ran(agreed, spacing);
        } else {
            self.schedule.skipped();
        }
        if self.schedule.carries() {
            // Only a schedule that skips frames carries them (a full map per frame).
            self.last_instances = instances.clone();
        }
        let flow = flow.and_then(|(_, f, s)| s.map(|s| (f, s)));
        let config = if flow_m.is_none() && self.config.variant == Variant::SemanticFlow {
            // No flow partner yet: be conservative (see the module docs).
            MaskConfig {
                variant: Variant::Semantic,
                ..self.config.clone()
            }
        } else {
            self.config.clone()
        };
        let (mut moving, mut decisions) = fuse(
            instances.as_ref(),
            flow_m.as_ref(),
            &config,
            (w * h) as usize,
        );
        let dt = self
            .last_stamp
            .map(|last| frame.stamp - last)
            .filter(|dt| dt.is_finite() && *dt > 0.0)
            .unwrap_or(FALLBACK_FRAME_DT_S);
        self.last_stamp = Some(frame.stamp);
        if self.config.variant == Variant::SemanticFlow {
            let evidence = FrameEvidence {
                gray: &work.gray,
                flow: flow.as_ref().map(|(f, s)| (f, *s)),
                flow_mask: flow_m.as_ref(),
                depth: depth_used.as_ref(),
                dt,
            };
            let unexplained = self.tracker.apply(
                instances.as_ref(),
                &mut decisions,
                &mut moving,
                &evidence,
                &config,
            );
            if unexplained > 0 {
                self.schedule.unexplained();
            }
        }
        let moving = dilate(&moving, w, h, self.config.dilation_px.div_ceil(s));
        let mask: Vec<u8> = moving.iter().map(|&m| if m { 255 } else { 0 }).collect();
        let flow_mask = flow_m.map(|f: FlowMask| f.moving);
        let mask = if s > 1 {
            // Back to the frame's size.
            let (fw, fh) = frame.gray.dimensions();
            let area = (s * s) as usize;
            decisions.iter_mut().for_each(|d| {
                d.pixels *= area;
                d.known *= area;
            });
            scale::enlarge(&mask, w, h, fw, fh, s)
        } else {
            mask
        };
        let ms = ms_since(start);
        stages.decide = ms - stages.segment - stages.flow - stages.residual;
        Ok(MaskOutput {
            mask,
            instances,
            decisions,
            flow_mask,
            downscale: s,
            motion,
            ms,
            stages,
            segmented,
            settled: self.settled,
            frame,
        })
    }

    /// The last frame's instances pulled along the flow (on a schedule that carries).
    fn carried_instances(&self, flow: Option<(&FlowField, f32)>) -> Option<InstanceMap> {
        if !self.schedule.carries() {
            return None;
        }
        let (flow, scale) = flow?;
        let last = self.last_instances.as_ref()?;
        if (last.width, last.height) != (flow.width, flow.height) {
            return None;
        }
        let mut carried = InstanceMap {
            width: last.width,
            height: last.height,
            ids: flow.pull_labels(&last.ids, scale),
            classes: last.classes.clone(),
            tentative: last.tentative.clone(),
        };
        carried.retain_present();
        Some(carried)
    }

    fn segment(
        &mut self,
        frame: &Frame,
        stages: &mut StageTimes,
    ) -> Result<InstanceMap, MotionError> {
        let seg = self
            .segmenter
            .as_mut()
            .ok_or_else(|| MotionError::Pipeline(format!("frame {}: no segmenter", frame.stem)))?;
        let start = Instant::now();
        let map = seg.segment(&SegmentInput {
            stem: &frame.stem,
            rgb: &frame.rgb,
            depth: frame.depth.as_ref(),
        })?;
        stages.segment += ms_since(start);
        Ok(map)
    }

    /// Pixels that may move: out of the camera-motion fit and of the noise estimate.
    fn movable_pixels(&self, instances: Option<&InstanceMap>, w: u32, h: u32) -> Option<Vec<bool>> {
        let inst = instances.filter(|inst| inst.ids.len() == (w * h) as usize)?;
        Some(
            inst.ids
                .iter()
                .map(|id| {
                    inst.classes
                        .get(id)
                        .is_some_and(|c| self.config.is_movable(c))
                })
                .collect(),
        )
    }

    /// The residual on the working frame; `rgb` is the full colour image (a depth
    /// model's input).
    fn residual(
        &mut self,
        frame: &Frame,
        rgb: &RgbImage,
        other_depth: Option<&DepthImage>,
        flow: &FlowField,
        movable: Option<&[bool]>,
    ) -> Result<FrameResidual, MotionError> {
        let (w, h) = frame.gray.dimensions();
        let depth = match self.depth_source {
            DepthSource::Given => Some(frame.depth.clone().ok_or_else(|| {
                MotionError::Pipeline(format!("frame {} has no depth", frame.stem))
            })?),
            DepthSource::Stereo { bf } => {
                let right = frame.right.as_ref().ok_or_else(|| {
                    MotionError::Pipeline(format!("frame {} has no right image", frame.stem))
                })?;
                // Disparities shrink with the image, z = (bf / s) / (d / s).
                Some(stereo_depth(
                    &frame.gray,
                    right,
                    bf / f64::from(self.downscale),
                    sgbm_disparities(self.downscale),
                )?)
            }
            DepthSource::Estimated => {
                let model = self.depth_model.as_mut().ok_or_else(|| {
                    MotionError::Pipeline("estimated depth without a depth estimator".into())
                })?;
                let depth = model.depth(rgb)?;
                Some(if depth.dimensions() == (w, h) {
                    depth
                } else {
                    scale::shrink_depth(&depth, self.downscale)
                })
            }
            DepthSource::Monocular(_) => None,
        };
        if let Some(depth) = depth {
            if depth.dimensions() != (w, h) {
                return Err(MotionError::Size(format!(
                    "depth of frame {} is not the image size",
                    frame.stem
                )));
            }
            let est = estimate_motion(
                flow,
                &depth,
                &self.k,
                self.last_motion,
                self.downscale as f32,
            )?;
            self.last_motion = est.t_other_from_this;
            // The partner's depth is the sensor's (given); SGBM or a network on the
            // partner would double the depth cost, so only the view test runs there.
            let other_depth = other_depth.filter(|_| self.depth_source == DepthSource::Given);
            let rigid =
                visible_rigid_residual(flow, &depth, other_depth, &self.k, &est.t_other_from_this);
            return Ok(FrameResidual {
                residual: rigid.residual,
                depth_change: rigid.depth_change,
                motion: Some(est),
                depth: Some(depth),
            });
        }
        let DepthSource::Monocular(kind) = self.depth_source else {
            return Err(MotionError::Pipeline("no depth".into()));
        };
        // The camera's motion is fitted to what can be static: movable instances (people
        // may fill a third of the view) would otherwise pull the model onto their motion.
        let (mut from, mut to) = flow_samples(flow, movable);
        if from.len() / 2 < MIN_STATIC_SAMPLES {
            (from, to) = flow_samples(flow, None);
        }
        let fit = match kind {
            MonoResidual::Homography => {
                fit_homography(&from, &to, MONO_RANSAC_PX, MONO_RANSAC_SEED)?
            }
            MonoResidual::Epipolar => {
                fit_fundamental(&from, &to, MONO_RANSAC_PX, MONO_RANSAC_SEED)?
            }
        };
        let Some(fit) = fit else {
            // No model fits: no flow evidence this frame.
            let residual = Residual {
                width: w,
                height: h,
                data: vec![f32::NAN; (w * h) as usize],
            };
            return Ok(FrameResidual::depth_free(residual));
        };
        let m = Matrix3::from_row_slice(&fit);
        let r = match kind {
            MonoResidual::Homography => homography_residual(flow, &m),
            MonoResidual::Epipolar => match self.oriented(&m, &from, &to) {
                Some(motion) => oriented_epipolar_residual(flow, &motion),
                None => epipolar_residual(flow, &m),
            },
        };
        Ok(FrameResidual::depth_free(r))
    }

    /// The motion behind the fundamental matrix `f`, when it explains the samples
    /// nearly as well as `f` itself (see [`ORIENTED_MIN_SUPPORT`]).
    fn oriented(&self, f: &Matrix3<f64>, from: &[f32], to: &[f32]) -> Option<EpipolarMotion> {
        let samples: Vec<FlowSample> = from
            .chunks_exact(2)
            .zip(to.chunks_exact(2))
            .map(|(a, b)| {
                (
                    (f64::from(a[0]), f64::from(a[1])),
                    (f64::from(b[0]), f64::from(b[1])),
                )
            })
            .collect();
        let plain = samples
            .iter()
            .filter(|&&((x, y), (u, v))| {
                epipolar_distance(f, x, y, u, v).is_some_and(|d| d <= MONO_RANSAC_PX)
            })
            .count();
        let (motion, support) = EpipolarMotion::candidates(f, &self.k, &samples, MONO_RANSAC_PX)
            .into_iter()
            .next()?;
        (support as f64 >= ORIENTED_MIN_SUPPORT * plain as f64).then_some(motion)
    }
}

/// What [`MotionRemoval::residual`] found on a frame.
struct FrameResidual {
    residual: Residual,
    /// Depth change over the pair (RGB-D: the partner's depth is the sensor's).
    depth_change: Option<Vec<f32>>,
    /// The camera motion, when depth gave it (the monocular fits give none).
    motion: Option<MotionEstimate>,
    /// The depth it used, at the working size.
    depth: Option<DepthImage>,
}

impl FrameResidual {
    fn depth_free(residual: Residual) -> Self {
        Self {
            residual,
            depth_change: None,
            motion: None,
            depth: None,
        }
    }
}

fn ms_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// Grid samples of the flow as (from, to) point lists for model fitting, leaving out
/// the pixels `skip` marks.
fn flow_samples(flow: &FlowField, skip: Option<&[bool]>) -> (Vec<f32>, Vec<f32>) {
    use super::pose::{SAMPLE_BORDER, SAMPLE_STEP};
    let (mut from, mut to) = (Vec::new(), Vec::new());
    let mut y = SAMPLE_BORDER;
    while y + SAMPLE_BORDER < flow.height {
        let mut x = SAMPLE_BORDER;
        while x + SAMPLE_BORDER < flow.width {
            if skip.is_some_and(|s| s[(y * flow.width + x) as usize]) {
                x += SAMPLE_STEP;
                continue;
            }
            let (dx, dy) = flow.at(x, y);
            from.extend([x as f32, y as f32]);
            to.extend([x as f32 + dx, y as f32 + dy]);
            x += SAMPLE_STEP;
        }
        y += SAMPLE_STEP;
    }
    (from, to)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::GrayImage;

    /// Records which frames each flow pair joined (by their first pixel value).
    struct PairLog(std::sync::Arc<std::sync::Mutex<Vec<(u8, u8)>>>);

    impl FlowEstimator for PairLog {
        fn flow(&mut self, from: &GrayImage, to: &GrayImage) -> Result<FlowField, MotionError> {
            if let Ok(mut log) = self.0.lock() {
                log.push((from.as_raw()[0], to.as_raw()[0]));
            }
            Ok(FlowField::zeros(from.width(), from.height()))
        }
    }

    fn frame(i: usize) -> Frame {
        let rgb = image::RgbImage::from_pixel(16, 12, image::Rgb([i as u8; 3]));
        Frame::from_rgb(i, format!("{i:06}"), i as f64, rgb)
    }

    fn run(direction: FlowDirection, gap: usize, n: usize) -> (Vec<usize>, Vec<(u8, u8)>) {
        let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let config = MaskConfig {
            variant: Variant::Flow,
            ..MaskConfig::default()
        };
        let k = Intrinsics::guess(16, 12);
        let mut m = MotionRemoval::new(
            config,
            k,
            DepthSource::Monocular(MonoResidual::Homography),
            direction,
            gap,
            None,
            Some(Box::new(PairLog(log.clone()))),
        )
        .unwrap();
        let mut order = Vec::new();
        for i in 0..n {
            if let Some(out) = m.push(frame(i)).unwrap() {
                order.push(out.frame.index);
            }
        }
        order.extend(m.finish().unwrap().into_iter().map(|o| o.frame.index));
        let pairs = log.lock().unwrap().clone();
        (order, pairs)
    }

    #[test]
    fn backward_pairs_each_frame_with_the_one_gap_before() {
        let (order, pairs) = run(FlowDirection::Backward, 2, 5);
        assert_eq!(order, vec![0, 1, 2, 3, 4]);
        // Frame 0 has no partner; frame 1 pairs with 0 (the oldest there is).
        assert_eq!(pairs, vec![(1, 0), (2, 0), (3, 1), (4, 2)]);
    }

    #[test]
    fn forward_delays_by_the_gap_and_flushes_in_order() {
        let (order, pairs) = run(FlowDirection::Forward, 2, 5);
        assert_eq!(order, vec![0, 1, 2, 3, 4]);
        assert_eq!(pairs, vec![(0, 2), (1, 3), (2, 4), (3, 4), (4, 3)]);
    }

    /// The flow of a sideways camera motion over a corrugated wall, with a square that
    /// moves by `.0` px on its own (static flow: +2.5..8.7 px in x).
    struct SceneFlow((f32, f32));

    const SCENE_W: u32 = 160;
    const SCENE_H: u32 = 120;
    const OBJECT: std::ops::Range<u32> = 50..80;

    impl FlowEstimator for SceneFlow {
        fn flow(&mut self, from: &GrayImage, _to: &GrayImage) -> Result<FlowField, MotionError> {
            let k = Intrinsics::guess(from.width(), from.height());
            let t = nalgebra::Isometry3::translation(0.06, 0.0, 0.01);
            let mut flow = FlowField::zeros(from.width(), from.height());
            for y in 0..from.height() {
                for x in 0..from.width() {
                    // Not a plane: a plane's flow fits many fundamental matrices.
                    let z = wall_depth(x, y);
                    let (u, v) =
                        super::super::rigid::rigid_target(&k, &t, f64::from(x), f64::from(y), z)
                            .ok_or_else(|| MotionError::Pipeline("behind the camera".into()))?;
                    let i = 2 * (y * from.width() + x) as usize;
                    flow.data[i] = (u - f64::from(x)) as f32;
                    flow.data[i + 1] = (v - f64::from(y)) as f32;
                    if OBJECT.contains(&x) && OBJECT.contains(&y) {
                        flow.data[i] += self.0 .0;
                        flow.data[i + 1] += self.0 .1;
                    }
                }
            }
            Ok(flow)
        }
    }

    #[test]
    fn monocular_epipolar_mask_covers_the_moving_object_only() {
        // Across the epipolar lines (in y).
        epipolar_mask_covers_the_object_only((0.0, 4.0));
        // Along them against the parallax (negative depth): the plain epipolar distance
        // is blind to it, the oriented residual is not.
        epipolar_mask_covers_the_object_only((-14.0, 0.0));
    }

    /// The corrugated wall's depth (see [`SceneFlow`]).
    fn wall_depth(x: u32, y: u32) -> f64 {
        2.5 + 0.8 * (0.15 * f64::from(x)).sin() + 0.6 * (0.2 * f64::from(y)).cos()
    }

    /// A depth network that knows the wall up to a scale it cannot know.
    struct ScaledWall(f32);

    impl DepthEstimator for ScaledWall {
        fn depth(&mut self, rgb: &image::RgbImage) -> Result<DepthImage, MotionError> {
            let (w, h) = rgb.dimensions();
            let data = (0..w * h)
                .map(|i| self.0 * wall_depth(i % w, i / w) as f32)
                .collect();
            DepthImage::from_raw(w, h, data).ok_or_else(|| MotionError::Size("depth".into()))
        }
    }

    /// The flow mask of the second frame of the scene, the square moving by `shift`.
    fn scene_mask(
        shift: (f32, f32),
        depth: DepthSource,
        estimator: Option<Box<dyn DepthEstimator>>,
    ) -> Vec<u8> {
        let config = MaskConfig {
            variant: Variant::Flow,
            dilation_px: 0,
            ..MaskConfig::default()
        };
        let mut m = MotionRemoval::new(
            config,
            Intrinsics::guess(SCENE_W, SCENE_H),
            depth,
            FlowDirection::Backward,
            1,
            None,
            Some(Box::new(SceneFlow(shift))),
        )
        .unwrap();
        if let Some(e) = estimator {
            m = m.with_depth_estimator(e);
        }
        let image = |i: usize| {
            let rgb = image::RgbImage::from_pixel(SCENE_W, SCENE_H, image::Rgb([i as u8; 3]));
            Frame::from_rgb(i, format!("{i:06}"), i as f64, rgb)
        };
        let mut outs: Vec<MaskOutput> = (0..2).filter_map(|i| m.push(image(i)).unwrap()).collect();
        outs.extend(m.finish().unwrap());
        outs.pop().unwrap().mask
    }

    /// Pixels masked on the square, and masked elsewhere.
    fn square_and_static_masked(mask: &[u8]) -> (bool, usize) {
        let at = |x: u32, y: u32| mask[(y * SCENE_W + x) as usize];
        let static_masked = (0..SCENE_H)
            .flat_map(|y| (0..SCENE_W).map(move |x| (x, y)))
            .filter(|&(x, y)| !(OBJECT.contains(&x) && OBJECT.contains(&y)))
            .filter(|&(x, y)| at(x, y) != 0)
            .count();
        (at(65, 65) == 255, static_masked)
    }

    const STATIC_BUDGET: usize = (SCENE_W * SCENE_H / 50) as usize;

    fn epipolar_mask_covers_the_object_only(shift: (f32, f32)) {
        let mask = scene_mask(shift, DepthSource::Monocular(MonoResidual::Epipolar), None);
        let (square, static_masked) = square_and_static_masked(&mask);
        assert!(square, "the square moving by {shift:?} is masked");
        assert!(
            static_masked < STATIC_BUDGET,
            "{static_masked} static pixels masked"
        );
    }

    #[test]
    fn estimated_depth_sees_a_slide_with_the_parallax_that_no_depth_free_residual_can() {
        // With the parallax along the epipolar line: a nearer static point would move so.
        let shift = (10.0, 0.0);
        let depth_free = scene_mask(shift, DepthSource::Monocular(MonoResidual::Epipolar), None);
        assert!(!square_and_static_masked(&depth_free).0);
        // The depth network's scale (0.37 of the truth) is absorbed by the camera motion.
        let mask = scene_mask(
            shift,
            DepthSource::Estimated,
            Some(Box::new(ScaledWall(0.37))),
        );
        let (square, static_masked) = square_and_static_masked(&mask);
        assert!(square, "the square is masked through the rigid flow");
        assert!(
            static_masked < STATIC_BUDGET,
            "{static_masked} static pixels masked"
        );
        // Estimated depth without an estimator is an error, not a silent fallback.
        let config = MaskConfig {
            variant: Variant::Flow,
            ..MaskConfig::default()
        };
        let mut m = MotionRemoval::new(
            config,
            Intrinsics::guess(SCENE_W, SCENE_H),
            DepthSource::Estimated,
            FlowDirection::Backward,
            1,
            None,
            Some(Box::new(SceneFlow(shift))),
        )
        .unwrap();
        let rgb = image::RgbImage::new(SCENE_W, SCENE_H);
        m.push(Frame::from_rgb(0, "a".into(), 0.0, rgb.clone()))
            .unwrap();
        assert!(m.push(Frame::from_rgb(1, "b".into(), 0.1, rgb)).is_err());
    }

    /// A person-sized square that moves `SQUARE_STEP` px right per frame; logs which
    /// frames it was asked to segment.
    struct SlidingSquare(std::sync::Arc<std::sync::Mutex<Vec<usize>>>);

    const SQUARE_STEP: u32 = 4;
    const SQUARE_SIDE: u32 = 20;

    fn square_x(frame: usize) -> u32 {
        10 + SQUARE_STEP * frame as u32
    }

    impl Segmenter for SlidingSquare {
        fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
            let frame: usize = input
                .stem
                .parse()
                .map_err(|_| MotionError::Pipeline("stem".into()))?;
            if let Ok(mut log) = self.0.lock() {
                log.push(frame);
            }
            let (w, h) = input.rgb.dimensions();
            let mut map = InstanceMap::empty(w, h);
            let x0 = square_x(frame);
            map.add(
                "person",
                |_, _| true,
                [x0, 20, x0 + SQUARE_SIDE, 20 + SQUARE_SIDE],
            );
            Ok(map)
        }
    }

    /// Frame `i` of the square scene (its grey level tells the flow which frame it is).
    fn square_frame(i: usize) -> Frame {
        let rgb = image::RgbImage::from_pixel(120, 80, image::Rgb([i as u8; 3]));
        Frame::from_rgb(i, format!("{i}"), i as f64 / 30.0, rgb)
    }

    /// Motion removal on the 120x80 square scene (still background, homography residual).
    fn square_scene(segmenter: Box<dyn Segmenter>, flow: Box<dyn FlowEstimator>) -> MotionRemoval {
        MotionRemoval::new(
            MaskConfig::default(),
            Intrinsics::guess(120, 80),
            DepthSource::Monocular(MonoResidual::Homography),
            FlowDirection::Backward,
            1,
            Some(segmenter),
            Some(flow),
        )
        .unwrap()
    }

    /// The square's flow back to the previous frame (the background stands still).
    struct SquareFlow;

    impl FlowEstimator for SquareFlow {
        fn flow(&mut self, from: &GrayImage, _to: &GrayImage) -> Result<FlowField, MotionError> {
            let mut flow = FlowField::zeros(from.width(), from.height());
            let frame = usize::from(from.as_raw()[0]);
            let x0 = square_x(frame);
            for y in 20..20 + SQUARE_SIDE {
                for x in x0..x0 + SQUARE_SIDE {
                    flow.data[2 * (y * from.width() + x) as usize] = -(SQUARE_STEP as f32);
                }
            }
            Ok(flow)
        }
    }

    #[test]
    fn masks_settle_on_a_full_flow_pair_and_networks_run_with_flow() {
        // Flow pairs two frames apart: frame 1 pairs with frame 0, one apart.
        let settled = |every: usize| {
            let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
            let mut m = MotionRemoval::new(
                MaskConfig::default(),
                Intrinsics::guess(120, 80),
                DepthSource::Monocular(MonoResidual::Homography),
                FlowDirection::Backward,
                2,
                Some(Box::new(SlidingSquare(log))),
                Some(Box::new(SquareFlow)),
            )
            .unwrap()
            .with_schedule(SegmentSchedule::every(every));
            (0..6)
                .map(|i| m.push(square_frame(i)).unwrap().unwrap().settled)
                .collect::<Vec<_>>()
        };
        // Networks on every frame: settled at the first full pair, frame 2.
        assert_eq!(settled(1), [false, false, true, true, true, true]);
        // Networks on frames 0 and 3: frame 2's instances were carried, not seen with flow.
        assert_eq!(settled(3), [false, false, false, true, true, true]);
    }

    #[test]
    fn scheduled_networks_run_every_kth_frame_and_the_flow_carries_instances_between() {
        let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let mut m = square_scene(Box::new(SlidingSquare(log.clone())), Box::new(SquareFlow))
            .with_schedule(SegmentSchedule::every(3));
        let mut segmented = Vec::new();
        for i in 0..8 {
            let out = m.push(square_frame(i)).unwrap().unwrap();
            segmented.push(out.segmented);
            // The square where it is in this frame, detected or carried.
            let inst = out.instances.unwrap();
            let at = |x: u32, y: u32| inst.ids[(y * 120 + x) as usize];
            let x0 = square_x(i);
            assert_ne!(at(x0 + 1, 30), 0, "frame {i}: square's left edge");
            assert_ne!(at(x0 + SQUARE_SIDE - 2, 30), 0, "frame {i}: right edge");
            // Behind the square the pulled labels trail by at most a step per carried
            // frame (the background there has no flow of the square's to pull).
            assert_eq!(at(x0 - 2 * SQUARE_STEP - 1, 30), 0, "frame {i}: trail");
            assert_eq!(at(x0 + SQUARE_SIDE + 1, 30), 0, "frame {i}: ahead");
            assert_eq!(
                inst.classes.values().next().map(String::as_str),
                Some("person")
            );
        }
        assert_eq!(*log.lock().unwrap(), vec![0, 3, 6]);
        assert_eq!(
            segmented,
            vec![true, false, false, true, false, false, true, false]
        );
    }

    /// A segmenter whose runs cost as much as five frames of budget.
    struct Crowd(SlidingSquare);

    impl Segmenter for Crowd {
        fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
            self.0.segment(input)
        }

        fn spacing(&self) -> usize {
            5
        }
    }

    /// Which frames the networks ran on, for 12 frames at `every`.
    fn network_frames(segmenter: Box<dyn Segmenter>, every: usize) -> Vec<usize> {
        scheduled_frames(segmenter, SegmentSchedule::every(every), 12)
    }

    fn scheduled_frames(
        segmenter: Box<dyn Segmenter>,
        schedule: SegmentSchedule,
        frames: usize,
    ) -> Vec<usize> {
        let mut m = square_scene(segmenter, Box::new(SquareFlow)).with_schedule(schedule);
        (0..frames)
            .filter(|&i| {
                m.push(square_frame(i))
                    .ok()
                    .flatten()
                    .is_some_and(|out| out.segmented)
            })
            .collect()
    }

    #[test]
    fn an_expensive_run_spreads_over_the_frames_its_segmenter_asks_for() {
        let log = || SlidingSquare(std::sync::Arc::new(std::sync::Mutex::new(Vec::new())));
        assert_eq!(network_frames(Box::new(log()), 3), vec![0, 3, 6, 9]);
        assert_eq!(network_frames(Box::new(Crowd(log())), 3), vec![0, 5, 10]);
        // Every frame stays every frame (the paper's schedule, precomputed masks).
        assert_eq!(
            network_frames(Box::new(Crowd(log())), 1),
            (0..12).collect::<Vec<_>>()
        );
    }

    /// The sliding square, and from frame `from` on a second, still one (someone who
    /// comes into view).
    struct Newcomer(SlidingSquare, usize);

    impl Segmenter for Newcomer {
        fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
            let mut map = self.0.segment(input)?;
            if input.stem.parse::<usize>().is_ok_and(|i| i >= self.1) {
                map.add("person", |_, _| true, [90, 50, 110, 70]);
            }
            Ok(map)
        }
    }

    #[test]
    fn agreement_stretches_the_networks_interval_and_a_newcomer_resets_it() {
        let log = || SlidingSquare(std::sync::Arc::new(std::sync::Mutex::new(Vec::new())));
        let schedule = SegmentSchedule::stretching(2, 4);
        // The flow carries the square exactly where the networks find it: 2, 3, 4, 4.
        assert_eq!(
            scheduled_frames(Box::new(log()), schedule, 16),
            vec![0, 2, 5, 9, 13]
        );
        // A second person in frame 5: the carry missed them, back to 2, then stretching
        // again once both are carried.
        assert_eq!(
            scheduled_frames(Box::new(Newcomer(log(), 5)), schedule, 16),
            vec![0, 2, 5, 7, 10, 14]
        );
        // A fixed schedule does not stretch.
        assert_eq!(
            scheduled_frames(Box::new(log()), SegmentSchedule::every(2), 9),
            vec![0, 2, 4, 6, 8]
        );
    }

    #[test]
    fn a_shrunk_working_image_gives_the_full_size_mask_of_the_same_object() {
        // The square moves 4 px per frame on a still background; at half size the mask
        // is scaled back to the frame and covers the square.
        let mut m = square_scene(
            Box::new(SlidingSquare(Default::default())),
            Box::new(HalvedSquareFlow),
        )
        .with_downscale(2);
        for i in 0..4 {
            let out = m.push(square_frame(i)).unwrap().unwrap();
            assert_eq!(out.mask.len(), 120 * 80);
            assert_eq!(out.frame_instances().map(|i| i.ids.len()), Some(120 * 80));
            if i == 0 {
                continue; // no flow partner: the semantic decision
            }
            let x0 = square_x(i);
            let at = |x: u32, y: u32| out.mask[(y * 120 + x) as usize];
            assert_eq!(at(x0 + 10, 30), 255, "frame {i}: square");
            assert_eq!(
                at(x0 + SQUARE_SIDE + 8, 30),
                0,
                "frame {i}: beside the square"
            );
            assert_eq!(at(5, 70), 0, "frame {i}: background");
            let d = &out.decisions[0];
            assert!(d.moving, "frame {i}: {d:?}");
            // Pixel counts are reported in frame pixels.
            assert!(d.pixels.abs_diff(400) <= 40, "frame {i}: {} px", d.pixels);
        }
    }

    /// [`SquareFlow`] on the half-size image.
    struct HalvedSquareFlow;

    impl FlowEstimator for HalvedSquareFlow {
        fn flow(&mut self, from: &GrayImage, _to: &GrayImage) -> Result<FlowField, MotionError> {
            let mut flow = FlowField::zeros(from.width(), from.height());
            let frame = usize::from(from.as_raw()[0]);
            let x0 = square_x(frame) / 2;
            for y in 10..10 + SQUARE_SIDE / 2 {
                for x in x0..x0 + SQUARE_SIDE / 2 {
                    flow.data[2 * (y * from.width() + x) as usize] = -(SQUARE_STEP as f32) / 2.0;
                }
            }
            Ok(flow)
        }
    }

    #[test]
    fn flow_gap_is_about_a_tenth_of_a_second() {
        assert_eq!(default_flow_gap(30.0), 3);
        assert_eq!(default_flow_gap(10.0), 1);
        assert_eq!(default_flow_gap(20.0), 2);
        assert_eq!(default_flow_gap(0.0), 1);
    }
}

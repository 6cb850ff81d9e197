//! Motion removal per frame ([`MotionRemoval`]) and the thread that runs it ahead of
//! tracking ([`spawn`]), so that a frame's wall time approaches max(mask, tracking)
//! rather than their sum.
//!
//! Causality: the paper pairs frame t with t+1 (forward flow), which delays every mask
//! by one frame. Our default is backward flow (t with t-1): the mask of frame t is ready
//! as soon as frame t is, which is what an online system needs; on a camera moving at
//! constant speed the two see the same residual. The first frame of a sequence (backward)
//! has no flow partner: for `semantic-flow` it falls back to the `semantic` decision, so
//! the map is never initialised on people; for `flow` it is empty.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

use image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Matrix3};

use super::flow::{FlowEstimator, FlowField};
use super::fusion::{dilate, flow_mask, fuse, FlowMask, InstanceDecision, MaskConfig, Variant};
use super::instances::InstanceMap;
use super::pose::{estimate_motion, MotionEstimate};
use super::rigid::{epipolar_residual, homography_residual, rigid_residual, DepthMap, Residual};
use super::semantic::{SegmentInput, Segmenter};
use super::{Intrinsics, MotionError};
use crate::bridge::vision::ffi;

/// Frames queued between the reader, the mask thread and tracking.
pub const QUEUE_CAPACITY: usize = 2;
/// RANSAC tolerance of the homography / fundamental fits to the flow, in pixels.
pub const MONO_RANSAC_PX: f64 = 1.0;
/// SGBM settings for stereo depth: 128 disparities covers KITTI down to ~3 m.
pub const SGBM_DISPARITIES: i32 = 128;
pub const SGBM_BLOCK: i32 = 5;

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
    /// Distance to the epipolar line of a fundamental matrix fitted to the flow.
    Epipolar,
}

/// Where depth for the rigid flow comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthSource {
    /// The frame carries a depth map (RGB-D sensor or an ONNX depth model upstream).
    Given,
    /// SGBM on the rectified pair; `bf` = baseline x fx.
    Stereo { bf: f64 },
    /// No depth: a depth-free residual.
    Monocular(MonoResidual),
}

/// One frame going into the pipeline.
#[derive(Debug, Clone)]
pub struct FrameInput {
    pub index: usize,
    pub stem: String,
    pub stamp: f64,
    pub rgb: RgbImage,
    pub gray: GrayImage,
    pub right: Option<GrayImage>,
    pub depth: Option<DepthMap>,
}

/// One frame coming out: the input, passed through for tracking, and its mask.
#[derive(Debug, Clone)]
pub struct MaskOutput {
    pub frame: FrameInput,
    /// 255 on moving pixels (after dilation), 0 elsewhere.
    pub mask: Vec<u8>,
    pub instances: Option<InstanceMap>,
    pub decisions: Vec<InstanceDecision>,
    /// The flow-guided mask M^f before fusion, when flow was computed.
    pub flow_mask: Option<Vec<bool>>,
    pub motion: Option<MotionEstimate>,
    pub ms: f64,
}

/// Per-frame motion removal with the state it needs across frames.
pub struct MotionRemoval {
    config: MaskConfig,
    k: Intrinsics,
    depth_source: DepthSource,
    direction: FlowDirection,
    segmenter: Option<Box<dyn Segmenter>>,
    flow: Option<Box<dyn FlowEstimator>>,
    /// The frame waiting for its partner (forward) or the previous one (backward).
    held: Option<FrameInput>,
    /// Last motion estimate: the constant-velocity prediction for the next one.
    last_motion: Isometry3<f64>,
}

impl MotionRemoval {
    pub fn new(
        config: MaskConfig,
        k: Intrinsics,
        depth_source: DepthSource,
        direction: FlowDirection,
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
            depth_source,
            direction,
            segmenter,
            flow,
            held: None,
            last_motion: Isometry3::identity(),
        })
    }

    pub fn config(&self) -> &MaskConfig {
        &self.config
    }

    /// Feeds a frame; returns the frames whose masks are complete (none, one, or, in
    /// forward mode, the held one).
    pub fn push(&mut self, frame: FrameInput) -> Result<Option<MaskOutput>, MotionError> {
        let uses_pair = self.config.variant.needs_flow();
        match (self.direction, uses_pair) {
            (_, false) => self.compute(frame, None).map(Some),
            (FlowDirection::Backward, true) => {
                let prev = self.held.take();
                let out = self.compute(frame.clone(), prev.as_ref())?;
                self.held = Some(frame);
                Ok(Some(out))
            }
            (FlowDirection::Forward, true) => match self.held.replace(frame) {
                None => Ok(None),
                Some(current) => {
                    let next = self.held.take();
                    let out = self.compute(current, next.as_ref());
                    self.held = next;
                    out.map(Some)
                }
            },
        }
    }

    /// End of the sequence: in forward mode the last frame pairs with the one before
    /// it (a backward pair), since it has no successor.
    pub fn finish(&mut self) -> Result<Option<MaskOutput>, MotionError> {
        if self.direction == FlowDirection::Forward && self.config.variant.needs_flow() {
            if let Some(last) = self.held.take() {
                return self.compute(last, None).map(Some);
            }
        }
        self.held = None;
        Ok(None)
    }

    fn compute(
        &mut self,
        frame: FrameInput,
        partner: Option<&FrameInput>,
    ) -> Result<MaskOutput, MotionError> {
        let start = Instant::now();
        let (w, h) = frame.gray.dimensions();
        let instances = match (&mut self.segmenter, self.config.variant.needs_instances()) {
            (Some(seg), true) => Some(seg.segment(&SegmentInput {
                stem: &frame.stem,
                rgb: &frame.rgb,
                depth: frame.depth.as_ref(),
            })?),
            _ => None,
        };
        let (flow_m, motion) = match (partner, &mut self.flow) {
            (Some(other), Some(estimator)) if self.config.variant.needs_flow() => {
                if other.gray.dimensions() != (w, h) {
                    return Err(MotionError::Size(format!(
                        "frame {} differs in size from its neighbour",
                        frame.stem
                    )));
                }
                let flow = estimator.flow(&frame.gray, &other.gray)?;
                let (residual, motion) = self.residual(&frame, &flow)?;
                (Some(flow_mask(&residual, &self.config)), motion)
            }
            _ => (None, None),
        };
        let config = if flow_m.is_none() && self.config.variant == Variant::SemanticFlow {
            // No flow partner yet: be conservative (see the module docs).
            MaskConfig {
                variant: Variant::Semantic,
                ..self.config.clone()
            }
        } else {
            self.config.clone()
        };
        let (moving, decisions) = fuse(
            instances.as_ref(),
            flow_m.as_ref(),
            &config,
            (w * h) as usize,
        );
        let moving = dilate(&moving, w, h, self.config.dilation_px);
        Ok(MaskOutput {
            mask: moving.iter().map(|&m| if m { 255 } else { 0 }).collect(),
            instances,
            decisions,
            flow_mask: flow_m.map(|f: FlowMask| f.moving),
            motion,
            ms: start.elapsed().as_secs_f64() * 1e3,
            frame,
        })
    }

    fn residual(
        &mut self,
        frame: &FrameInput,
        flow: &FlowField,
    ) -> Result<(Residual, Option<MotionEstimate>), MotionError> {
        let (w, h) = frame.gray.dimensions();
        let depth = match self.depth_source {
            DepthSource::Given => Some(frame.depth.clone().ok_or_else(|| {
                MotionError::Pipeline(format!("frame {} has no depth", frame.stem))
            })?),
            DepthSource::Stereo { bf } => {
                let right = frame.right.as_ref().ok_or_else(|| {
                    MotionError::Pipeline(format!("frame {} has no right image", frame.stem))
                })?;
                Some(stereo_depth(&frame.gray, right, bf)?)
            }
            DepthSource::Monocular(_) => None,
        };
        if let Some(depth) = depth {
            if (depth.width, depth.height) != (w, h) {
                return Err(MotionError::Size(format!(
                    "depth of frame {} is not the image size",
                    frame.stem
                )));
            }
            let est = estimate_motion(flow, &depth, &self.k, self.last_motion)?;
            self.last_motion = est.t_other_from_this;
            return Ok((
                rigid_residual(flow, &depth, &self.k, &est.t_other_from_this),
                Some(est),
            ));
        }
        let DepthSource::Monocular(kind) = self.depth_source else {
            return Err(MotionError::Pipeline("no depth".into()));
        };
        let (from, to) = flow_samples(flow);
        let fit = match kind {
            MonoResidual::Homography => ffi::fit_homography(&from, &to, MONO_RANSAC_PX, 1)?,
            MonoResidual::Epipolar => ffi::fit_fundamental(&from, &to, MONO_RANSAC_PX, 1)?,
        };
        if fit.len() != 9 {
            // No model fits: no flow evidence this frame.
            return Ok((
                Residual {
                    width: w,
                    height: h,
                    data: vec![f32::NAN; (w * h) as usize],
                },
                None,
            ));
        }
        let m = Matrix3::from_row_slice(&fit);
        let r = match kind {
            MonoResidual::Homography => homography_residual(flow, &m),
            MonoResidual::Epipolar => epipolar_residual(flow, &m),
        };
        Ok((r, None))
    }
}

/// Grid samples of the flow as (from, to) point lists for model fitting.
fn flow_samples(flow: &FlowField) -> (Vec<f32>, Vec<f32>) {
    use super::pose::{SAMPLE_BORDER, SAMPLE_STEP};
    let (mut from, mut to) = (Vec::new(), Vec::new());
    let mut y = SAMPLE_BORDER;
    while y + SAMPLE_BORDER < flow.height {
        let mut x = SAMPLE_BORDER;
        while x + SAMPLE_BORDER < flow.width {
            let (dx, dy) = flow.at(x, y);
            from.extend([x as f32, y as f32]);
            to.extend([x as f32 + dx, y as f32 + dy]);
            x += SAMPLE_STEP;
        }
        y += SAMPLE_STEP;
    }
    (from, to)
}

/// Depth from SGBM disparity: z = bf / d.
pub fn stereo_depth(left: &GrayImage, right: &GrayImage, bf: f64) -> Result<DepthMap, MotionError> {
    let (w, h) = left.dimensions();
    if right.dimensions() != (w, h) {
        return Err(MotionError::Size(
            "left and right images differ in size".into(),
        ));
    }
    let mut disp = vec![0f32; (w * h) as usize];
    ffi::stereo_disparity(
        left.as_raw(),
        right.as_raw(),
        w,
        h,
        SGBM_DISPARITIES,
        SGBM_BLOCK,
        &mut disp,
    )?;
    let data = disp
        .iter()
        .map(|&d| {
            if d > 0.5 {
                (bf / f64::from(d)) as f32
            } else {
                0.0
            }
        })
        .collect();
    Ok(DepthMap {
        width: w,
        height: h,
        data,
    })
}

/// The mask thread: frames in through a bounded queue, masks out in order.
pub struct Pipeline {
    input: Option<SyncSender<FrameInput>>,
    output: Receiver<Result<MaskOutput, MotionError>>,
    worker: Option<JoinHandle<()>>,
}

/// Starts `removal` in its own thread.
pub fn spawn(mut removal: MotionRemoval) -> Pipeline {
    let (in_tx, in_rx) = sync_channel::<FrameInput>(QUEUE_CAPACITY);
    let (out_tx, out_rx) = sync_channel(QUEUE_CAPACITY);
    let worker = std::thread::Builder::new()
        .name("motion-removal".into())
        .spawn(move || {
            for frame in in_rx {
                match removal.push(frame) {
                    Ok(Some(out)) => {
                        if out_tx.send(Ok(out)).is_err() {
                            return;
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        let _ = out_tx.send(Err(e));
                        return;
                    }
                }
            }
            match removal.finish() {
                Ok(Some(out)) => {
                    let _ = out_tx.send(Ok(out));
                }
                Ok(None) => {}
                Err(e) => {
                    let _ = out_tx.send(Err(e));
                }
            }
        })
        .ok();
    Pipeline {
        input: Some(in_tx),
        output: out_rx,
        worker,
    }
}

impl Pipeline {
    /// Queues a frame (blocks while the queue is full). Fails when the thread stopped.
    pub fn send(&self, frame: FrameInput) -> Result<(), MotionError> {
        let input = self
            .input
            .as_ref()
            .ok_or_else(|| MotionError::Pipeline("input already closed".into()))?;
        input
            .send(frame)
            .map_err(|_| MotionError::Pipeline("the mask thread has stopped".into()))
    }

    /// No more frames: the thread flushes what it holds and ends.
    pub fn close(&mut self) {
        self.input = None;
    }

    /// Next mask, in frame order; `None` after the last one.
    pub fn recv(&self) -> Option<Result<MaskOutput, MotionError>> {
        self.output.recv().ok()
    }

    /// A mask if one is ready, without blocking.
    pub fn try_recv(&self) -> Option<Result<MaskOutput, MotionError>> {
        self.output.try_recv().ok()
    }
}

/// Runs `frames` through the mask thread and hands each result to `sink` in order.
/// The caller's thread reads frames and runs `sink` (tracking, writing) while the mask
/// thread works on the next frame.
pub fn process_stream<E, I, F>(removal: MotionRemoval, frames: I, mut sink: F) -> Result<(), E>
where
    E: From<MotionError>,
    I: IntoIterator<Item = Result<FrameInput, E>>,
    F: FnMut(MaskOutput) -> Result<(), E>,
{
    let mut pipe = spawn(removal);
    for frame in frames {
        pipe.send(frame?)?;
        while let Some(out) = pipe.try_recv() {
            sink(out?)?;
        }
    }
    pipe.close();
    while let Some(out) = pipe.recv() {
        sink(out?)?;
    }
    Ok(())
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.input = None;
        // Drain so the worker is not blocked on a full output queue, then join it.
        while self.output.recv().is_ok() {}
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

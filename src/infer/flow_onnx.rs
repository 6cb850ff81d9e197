//! Optical flow from RAFT / PWC-Net style ONNX exports: two images `[1, 3, H, W]` in
//! (first the source frame, then the target), flow `[1, 2, H, W]` (dx, dy) out.
//!
//! The pipeline works on grey frames, replicated here to the three channels. Exports
//! differ in value range (RAFT takes 0..255 and normalises inside, PWC-Net 0..1) and in
//! whether the size is fixed; a fixed size, or a dynamic one rounded up to the
//! network's downsampling factor, means resizing the frames, so the flow is resampled
//! back to the frame and its vectors rescaled by frame size / input size. Vectors are
//! taken to be in pixels of the network input (true for RAFT's final `flow_up` and for
//! full-resolution exports), times [`OnnxFlowOptions::flow_scale`] for exports that
//! keep a training-time factor (raw PWC-Net outputs are flow / 20).

use std::path::Path;

use image::imageops::FilterType;
use image::GrayImage;
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef};

use super::adapter_io::{input_size, planar_grey3, resize_plane, PixelNorm, Signature, TensorInfo};
use super::runtime::load_session;
use super::InferError;
use crate::motion::flow::{FlowEstimator, FlowField};
use crate::motion::MotionError;

/// RAFT pads its input to a multiple of 8 (its 1/8-resolution correlation volume).
pub const RAFT_SIZE_MULTIPLE: u32 = 8;
/// PWC-Net's six-level pyramid needs a multiple of 64.
pub const PWC_SIZE_MULTIPLE: u32 = 64;

const EXPECTED: &str = "a two-frame flow export: two f32 image inputs [1, 3, H, W] \
     (the same size), an f32 flow output [1, 2, H, W]";

/// How frames go into an export and how its flow comes out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnnxFlowOptions {
    pub norm: PixelNorm,
    /// Factor from output values to pixels of the network input.
    pub flow_scale: f32,
    /// A dynamic input size is the frame's rounded up to a multiple of this.
    pub size_multiple: u32,
}

impl OnnxFlowOptions {
    /// RAFT (`torchvision.models.optical_flow.raft_*`, princeton-vl RAFT): 0..255 in.
    pub const RAFT: OnnxFlowOptions = OnnxFlowOptions {
        norm: PixelNorm::BYTE,
        flow_scale: 1.0,
        size_multiple: RAFT_SIZE_MULTIPLE,
    };
    /// PWC-Net exports that output flow in pixels: 0..1 in.
    pub const PWC: OnnxFlowOptions = OnnxFlowOptions {
        norm: PixelNorm::UNIT,
        flow_scale: 1.0,
        size_multiple: PWC_SIZE_MULTIPLE,
    };
}

impl Default for OnnxFlowOptions {
    fn default() -> Self {
        Self::RAFT
    }
}

pub struct OnnxFlow {
    session: Session,
    sig: Signature,
    output: String,
    options: OnnxFlowOptions,
}

impl OnnxFlow {
    pub fn open(path: &Path, threads: usize, options: OnnxFlowOptions) -> Result<Self, InferError> {
        let session = load_session(path, threads)?;
        let sig = Signature::of(&session, path);
        let image_input = |i: &TensorInfo| {
            i.is(TensorElementType::Float32, 4) && i.allows(0, 1) && i.allows(1, 3)
        };
        let same_size = sig.inputs.len() == 2
            && (2..4).all(|a| match (sig.inputs[0].fixed(a), sig.inputs[1].fixed(a)) {
                (Some(p), Some(q)) => p == q,
                _ => true,
            });
        if !same_size || !sig.inputs.iter().all(image_input) {
            return Err(sig.mismatch(EXPECTED));
        }
        // RAFT exports may list the 1/8-resolution flow before the final one: the last
        // flow-shaped output is the estimate.
        let output = sig
            .outputs
            .iter()
            .rev()
            .find(|o| o.is(TensorElementType::Float32, 4) && o.allows(0, 1) && o.allows(1, 2))
            .map(|o| o.name.clone())
            .ok_or_else(|| sig.mismatch(EXPECTED))?;
        Ok(Self {
            session,
            sig,
            output,
            options,
        })
    }

    /// Flow from `from` to `to` (same size) in frame pixels.
    pub fn estimate(&mut self, from: &GrayImage, to: &GrayImage) -> Result<FlowField, InferError> {
        let (w, h) = from.dimensions();
        if w == 0 || h == 0 || to.dimensions() != (w, h) {
            return Err(InferError::Input(format!(
                "flow between {:?} and {:?}",
                from.dimensions(),
                to.dimensions()
            )));
        }
        let (mw, mh) = input_size(&self.sig.inputs[0], 2, (w, h), self.options.size_multiple);
        let prepare = |img: &GrayImage| {
            if (mw, mh) == (w, h) {
                planar_grey3(img, &self.options.norm)
            } else {
                let resized = image::imageops::resize(img, mw, mh, FilterType::Triangle);
                planar_grey3(&resized, &self.options.norm)
            }
        };
        let (a, b) = (prepare(from), prepare(to));
        let shape = [1, 3, i64::from(mh), i64::from(mw)];
        let (ta, tb) = (
            TensorRef::from_array_view((shape, a.as_slice()))?,
            TensorRef::from_array_view((shape, b.as_slice()))?,
        );
        let (na, nb) = (
            self.sig.inputs[0].name.as_str(),
            self.sig.inputs[1].name.as_str(),
        );
        let outputs = self.session.run(ort::inputs![na => ta, nb => tb])?;
        let (dims, data) = self.sig.tensor::<f32>(&outputs, &self.output)?;
        let &[1, 2, fh, fw] = dims.as_slice() else {
            return Err(self
                .sig
                .error(format!("flow has shape {dims:?}, expected [1, 2, H, W]")));
        };
        let plane = fh * fw;
        let size = (fw as u32, fh as u32);
        let dx = resize_plane(&data[..plane], size, (w, h))?;
        let dy = resize_plane(&data[plane..2 * plane], size, (w, h))?;
        let gain = self.options.flow_scale;
        let (sx, sy) = (gain * w as f32 / mw as f32, gain * h as f32 / mh as f32);
        let mut field = FlowField::zeros(w, h);
        for (i, (x, y)) in dx.iter().zip(&dy).enumerate() {
            field.data[2 * i] = x * sx;
            field.data[2 * i + 1] = y * sy;
        }
        Ok(field)
    }
}

impl FlowEstimator for OnnxFlow {
    fn flow(&mut self, from: &GrayImage, to: &GrayImage) -> Result<FlowField, MotionError> {
        if from.dimensions() != to.dimensions() {
            return Err(MotionError::Size(format!(
                "flow between {:?} and {:?}",
                from.dimensions(),
                to.dimensions()
            )));
        }
        Ok(self.estimate(from, to)?)
    }
}

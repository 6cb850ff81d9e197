//! Monocular depth from ONNX exports (Monodepth2, MiDaS / DPT and the like): one image
//! `[1, 3, H, W]` in, one map `[1, 1, H, W]` or `[1, H, W]` out, resampled to the frame.
//!
//! What the map holds differs per network, so it is an option ([`DepthKind`]):
//! - `Metric { scale }`: depth = scale * value (scale 1 for metres, 0.001 for mm).
//! - `Inverse { scale, shift }`: depth = scale / (value + shift), for disparity or
//!   inverse-depth outputs. Monodepth2's sigmoid `disp` with its `disp_to_depth(min,
//!   max)`, depth = 1 / (1/max + (1/min - 1/max) * disp), is `scale = 1 / (1/min -
//!   1/max)`, `shift = scale / max`; MiDaS' affine-invariant inverse depth needs a
//!   per-scene scale and shift.
//!
//! The default is `Inverse { scale: 1, shift: 0 }`: the exports users have are mostly
//! inverse depth, and depth known only up to one global scale still gives the right
//! rigid flow, because the PnP camera motion is estimated from that same depth and its
//! translation takes the same scale. Values that give no positive finite depth become
//! 0 (invalid), as in [`DepthImage`].

use std::path::Path;

use image::imageops::FilterType;
use image::RgbImage;
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef};

use super::adapter_io::{input_size, planar_rgb, resize_plane, PixelNorm, Signature, TensorInfo};
use super::runtime::load_session;
use super::InferError;
use crate::dataset::DepthImage;

/// Monodepth2's and MiDaS' encoders downsample by 32.
pub const DEPTH_SIZE_MULTIPLE: u32 = 32;

const EXPECTED: &str = "a monocular depth export: one f32 image input [1, 3, H, W], \
     an f32 output [1, 1, H, W] or [1, H, W]";

/// What the network's output map holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthKind {
    /// depth = scale * value.
    Metric { scale: f32 },
    /// depth = scale / (value + shift).
    Inverse { scale: f32, shift: f32 },
}

impl DepthKind {
    /// Depth in metres of one output value, 0 when it gives none.
    #[inline]
    pub fn depth(self, value: f32) -> f32 {
        let z = match self {
            DepthKind::Metric { scale } => scale * value,
            DepthKind::Inverse { scale, shift } => scale / (value + shift),
        };
        if z.is_finite() && z > 0.0 {
            z
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnnxDepthOptions {
    pub kind: DepthKind,
    /// Input normalisation: 0..1 for Monodepth2; MiDaS takes ImageNet mean and std.
    pub norm: PixelNorm,
    /// A dynamic input size is the frame's rounded up to a multiple of this.
    pub size_multiple: u32,
}

impl Default for OnnxDepthOptions {
    fn default() -> Self {
        Self {
            kind: DepthKind::Inverse {
                scale: 1.0,
                shift: 0.0,
            },
            norm: PixelNorm::UNIT,
            size_multiple: DEPTH_SIZE_MULTIPLE,
        }
    }
}

pub struct OnnxDepth {
    session: Session,
    sig: Signature,
    output: String,
    options: OnnxDepthOptions,
}

impl OnnxDepth {
    pub fn open(
        path: &Path,
        threads: usize,
        options: OnnxDepthOptions,
    ) -> Result<Self, InferError> {
        let session = load_session(path, threads)?;
        let sig = Signature::of(&session, path);
        let image_input = |i: &TensorInfo| {
            i.is(TensorElementType::Float32, 4) && i.allows(0, 1) && i.allows(1, 3)
        };
        if sig.inputs.len() != 1 || !image_input(&sig.inputs[0]) {
            return Err(sig.mismatch(EXPECTED));
        }
        // Multi-scale decoders list several maps; the first is taken.
        let output = sig
            .outputs
            .iter()
            .find(|o| {
                o.allows(0, 1)
                    && (o.is(TensorElementType::Float32, 3)
                        || (o.is(TensorElementType::Float32, 4) && o.allows(1, 1)))
            })
            .map(|o| o.name.clone())
            .ok_or_else(|| sig.mismatch(EXPECTED))?;
        Ok(Self {
            session,
            sig,
            output,
            options,
        })
    }

    /// Depth in metres over the frame (0 = invalid).
    pub fn depth(&mut self, rgb: &RgbImage) -> Result<DepthImage, InferError> {
        let (w, h) = rgb.dimensions();
        if w == 0 || h == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let (mw, mh) = input_size(&self.sig.inputs[0], 2, (w, h), self.options.size_multiple);
        let resized;
        let src = if (mw, mh) == (w, h) {
            rgb
        } else {
            resized = image::imageops::resize(rgb, mw, mh, FilterType::Triangle);
            &resized
        };
        let data = planar_rgb(src, &self.options.norm);
        let shape = [1, 3, i64::from(mh), i64::from(mw)];
        let tensor = TensorRef::from_array_view((shape, data.as_slice()))?;
        let outputs = self
            .session
            .run(ort::inputs![self.sig.inputs[0].name.as_str() => tensor])?;
        let (dims, map) = self.sig.tensor::<f32>(&outputs, &self.output)?;
        let (oh, ow) = match dims.as_slice() {
            &[1, 1, oh, ow] | &[1, oh, ow] => (oh, ow),
            _ => {
                return Err(self.sig.error(format!(
                    "depth output has shape {dims:?}, expected [1, 1, H, W] or [1, H, W]"
                )))
            }
        };
        let values = resize_plane(map, (ow as u32, oh as u32), (w, h))?;
        let kind = self.options.kind;
        DepthImage::from_raw(w, h, values.into_iter().map(|v| kind.depth(v)).collect())
            .ok_or_else(|| InferError::Run("depth buffer size".into()))
    }
}

impl crate::motion::pipeline::DepthEstimator for OnnxDepth {
    fn depth(&mut self, rgb: &RgbImage) -> Result<DepthImage, crate::motion::MotionError> {
        Ok(OnnxDepth::depth(self, rgb)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_kinds_convert_and_reject_invalid_values() {
        let metric = DepthKind::Metric { scale: 0.001 };
        assert!((metric.depth(2500.0) - 2.5).abs() < 1e-6);
        assert_eq!(metric.depth(-1.0), 0.0);
        let inverse = DepthKind::Inverse {
            scale: 2.0,
            shift: 0.0,
        };
        assert!((inverse.depth(0.5) - 4.0).abs() < 1e-6);
        assert_eq!(inverse.depth(0.0), 0.0);
        assert_eq!(inverse.depth(f32::NAN), 0.0);
        // Monodepth2's disp_to_depth(0.1, 100): disp 1 -> 0.1 m, disp 0 -> 100 m.
        let (min, max) = (0.1f32, 100.0f32);
        let scale = 1.0 / (1.0 / min - 1.0 / max);
        let mono = DepthKind::Inverse {
            scale,
            shift: scale / max,
        };
        assert!((mono.depth(1.0) - min).abs() < 1e-4);
        assert!((mono.depth(0.0) - max).abs() < 1e-2);
    }
}

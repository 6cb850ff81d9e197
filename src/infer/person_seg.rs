//! Person silhouettes from MediaPipe Selfie Segmentation (`selfie_segmentation.onnx`,
//! see `third_party/models/README.md`): input `[1, 256, 256, 3]` NHWC RGB in 0..1,
//! output `[1, 256, 256, 1]` person probability. It works best on a crop around one
//! person, so callers run it per detected person box.

use std::path::Path;

use image::RgbImage;
use ndarray::Array4;
use ort::session::Session;
use ort::value::TensorRef;

use super::resample::resize_unit_rgb;
use super::runtime::{load_session, shipped_model, InferError};

/// The model's square input and output side, in pixels.
pub const SEG_SIZE: u32 = 256;
/// File name of the shipped model.
pub const SEG_MODEL: &str = "selfie_segmentation.onnx";

/// Person probability over an image of `width x height`, held at the model's
/// resolution and sampled bilinearly (resizing the whole map back costs more than the
/// lookups a caller makes).
#[derive(Debug, Clone)]
pub struct ProbabilityMap {
    pub width: u32,
    pub height: u32,
    /// `SEG_SIZE x SEG_SIZE` values in 0..1, row-major.
    pub data: Vec<f32>,
}

impl ProbabilityMap {
    /// Probability at image pixel (x, y).
    pub fn get(&self, x: u32, y: u32) -> f32 {
        let side = SEG_SIZE as usize;
        let max = (side - 1) as f32;
        let sx = ((x as f32 + 0.5) * SEG_SIZE as f32 / self.width as f32 - 0.5).clamp(0.0, max);
        let sy = ((y as f32 + 0.5) * SEG_SIZE as f32 / self.height as f32 - 0.5).clamp(0.0, max);
        let (x0, y0) = (sx as usize, sy as usize);
        let (x1, y1) = ((x0 + 1).min(side - 1), (y0 + 1).min(side - 1));
        let (fx, fy) = (sx - x0 as f32, sy - y0 as f32);
        let at = |xx: usize, yy: usize| self.data[yy * side + xx];
        let top = at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx;
        let bottom = at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

pub struct PersonSegmenter {
    session: Session,
}

impl PersonSegmenter {
    /// Opens the shipped model.
    pub fn shipped(threads: usize) -> Result<Self, InferError> {
        Self::open(&shipped_model(SEG_MODEL), threads)
    }

    pub fn open(path: &Path, threads: usize) -> Result<Self, InferError> {
        Ok(Self {
            session: load_session(path, threads)?,
        })
    }

    /// Person probability over `image`.
    pub fn probability(&mut self, image: &RgbImage) -> Result<ProbabilityMap, InferError> {
        if image.width() == 0 || image.height() == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let side = SEG_SIZE as usize;
        // NHWC: the interleaved samples as they are.
        let data = resize_unit_rgb(image, SEG_SIZE, SEG_SIZE);
        let input = Array4::from_shape_vec((1, side, side, 3), data)
            .map_err(|e| InferError::Input(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![TensorRef::from_array_view(&input)?])?;
        let (shape, data) = outputs[0].try_extract_tensor::<f32>()?;
        if data.len() != side * side {
            return Err(InferError::Run(format!(
                "unexpected output shape {shape:?}"
            )));
        }
        Ok(ProbabilityMap {
            width: image.width(),
            height: image.height(),
            data: data.to_vec(),
        })
    }
}

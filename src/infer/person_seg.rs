//! Person silhouettes from MediaPipe Selfie Segmentation (`selfie_segmentation.onnx`,
//! see `third_party/models/README.md`): input `[1, 256, 256, 3]` NHWC RGB in 0..1,
//! output `[1, 256, 256, 1]` person probability. It works best on a crop around one
//! person, so callers run it per detected person box.

use std::path::Path;

use image::imageops::FilterType;
use image::RgbImage;
use ndarray::Array4;
use ort::session::Session;
use ort::value::TensorRef;

use super::runtime::{load_session, shipped_model, InferError};

/// The model's square input and output side, in pixels.
pub const SEG_SIZE: u32 = 256;
/// File name of the shipped model.
pub const SEG_MODEL: &str = "selfie_segmentation.onnx";

/// A person-probability map of `width x height` values in 0..1, row-major.
#[derive(Debug, Clone)]
pub struct ProbabilityMap {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl ProbabilityMap {
    pub fn get(&self, x: u32, y: u32) -> f32 {
        self.data[(y * self.width + x) as usize]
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

    /// Person probability over `image`, resized back to the image's size.
    pub fn probability(&mut self, image: &RgbImage) -> Result<ProbabilityMap, InferError> {
        if image.width() == 0 || image.height() == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let resized = image::imageops::resize(image, SEG_SIZE, SEG_SIZE, FilterType::Triangle);
        let side = SEG_SIZE as usize;
        let mut input = Array4::<f32>::zeros((1, side, side, 3));
        for (x, y, px) in resized.enumerate_pixels() {
            for c in 0..3 {
                input[[0, y as usize, x as usize, c]] = f32::from(px.0[c]) / 255.0;
            }
        }
        let outputs = self
            .session
            .run(ort::inputs![TensorRef::from_array_view(&input)?])?;
        let (shape, data) = outputs[0].try_extract_tensor::<f32>()?;
        if data.len() != side * side {
            return Err(InferError::Run(format!(
                "unexpected output shape {shape:?}"
            )));
        }
        let small = image::ImageBuffer::<image::Luma<f32>, Vec<f32>>::from_raw(
            SEG_SIZE,
            SEG_SIZE,
            data.to_vec(),
        )
        .ok_or_else(|| InferError::Run("output buffer size".into()))?;
        let full =
            image::imageops::resize(&small, image.width(), image.height(), FilterType::Triangle);
        Ok(ProbabilityMap {
            width: image.width(),
            height: image.height(),
            data: full.into_raw(),
        })
    }
}

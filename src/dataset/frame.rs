//! A loaded frame (images, depth, stamp): what travels from the reader through the
//! motion pipeline to tracking.

use image::{DynamicImage, GrayImage, RgbImage};

use super::{DatasetError, DepthImage, FrameRecord};

#[derive(Debug, Clone)]
pub struct Frame {
    pub index: usize,
    /// File stem of the image: the key of per-frame masks (`<stem>.png`).
    pub stem: String,
    pub stamp: f64,
    /// Colour image (grey replicated for grey sequences: segmenters want RGB).
    pub rgb: RgbImage,
    pub gray: GrayImage,
    pub right: Option<GrayImage>,
    /// Metres, 0 = no measurement.
    pub depth: Option<DepthImage>,
}

impl Frame {
    /// Builds a frame from images already in memory (video, synthetic data).
    pub fn from_rgb(index: usize, stem: String, stamp: f64, rgb: RgbImage) -> Frame {
        let gray = DynamicImage::ImageRgb8(rgb.clone()).into_luma8();
        Frame {
            index,
            stem,
            stamp,
            rgb,
            gray,
            right: None,
            depth: None,
        }
    }
}

impl FrameRecord {
    /// Loads every image the record names; `depth_factor` is `DepthMapFactor`.
    pub fn load(&self, depth_factor: f64) -> Result<Frame, DatasetError> {
        let rgb = self.load_rgb()?;
        let mut frame = Frame::from_rgb(self.index, self.stem.clone(), self.stamp, rgb);
        if self.right.is_some() {
            frame.right = Some(self.load_right_gray()?);
        }
        if self.depth.is_some() {
            frame.depth = Some(self.load_depth_m(depth_factor)?);
        }
        Ok(frame)
    }
}

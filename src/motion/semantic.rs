//! The semantic-guided mask (eq. 1): instances of potentially moving classes.
//!
//! A [`Segmenter`] turns a frame into an [`InstanceMap`] with COCO class names. Backends:
//! the embedded NanoDet + person segmentation ([`crate::infer::EmbeddedSegmenter`]),
//! precomputed masks from a folder ([`FolderSegmenter`]), and adapters for users' Mask
//! R-CNN and YOLO-seg ONNX exports ([`crate::infer::maskrcnn`], [`crate::infer::yolo_seg`]).

use std::path::{Path, PathBuf};

use image::RgbImage;

use super::instances::{read_folder, FolderFormat, InstanceMap};
use super::MotionError;
use crate::dataset::DepthImage;

/// What a segmenter sees of a frame.
pub struct SegmentInput<'a> {
    /// File stem of the frame's image (the key of precomputed masks).
    pub stem: &'a str,
    pub rgb: &'a RgbImage,
    pub depth: Option<&'a DepthImage>,
}

pub trait Segmenter: Send {
    fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError>;

    /// Frames the last call's cost should be spread over: a schedule that skips frames
    /// waits at least this long before the next call (see `schedule::SegmentSchedule`).
    /// 1 for a segmenter whose cost does not grow with the scene.
    fn spacing(&self) -> usize {
        1
    }
}

/// Precomputed masks: `DIR/<stem>.png` (+ `DIR/<stem>.json` for instances).
pub struct FolderSegmenter {
    dir: PathBuf,
    format: FolderFormat,
}

impl FolderSegmenter {
    pub fn new(dir: &Path) -> Result<Self, MotionError> {
        if !dir.is_dir() {
            return Err(MotionError::File {
                path: dir.to_path_buf(),
                message: "instance mask folder not found".into(),
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            format: FolderFormat::detect(dir),
        })
    }

    pub fn with_format(dir: &Path, format: FolderFormat) -> Result<Self, MotionError> {
        let mut s = Self::new(dir)?;
        s.format = format;
        Ok(s)
    }
}

impl Segmenter for FolderSegmenter {
    fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
        let map = read_folder(&self.dir, input.stem, self.format)?;
        if (map.width, map.height) != input.rgb.dimensions() {
            return Err(MotionError::File {
                path: self.dir.join(format!("{}.png", input.stem)),
                message: format!(
                    "mask is {}x{}, the image {}x{}",
                    map.width,
                    map.height,
                    input.rgb.width(),
                    input.rgb.height()
                ),
            });
        }
        Ok(map)
    }
}

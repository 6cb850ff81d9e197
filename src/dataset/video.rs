//! Any video file OpenCV reads, as monocular frames named by their zero-padded index.

use std::path::{Path, PathBuf};

use image::RgbImage;

use crate::vision::VideoReader;

/// Digits of the frame-index stems (`000000`, `000001`, ...).
pub const STEM_DIGITS: usize = 6;

#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct VideoError {
    pub path: PathBuf,
    pub message: String,
}

pub struct VideoFrames {
    path: PathBuf,
    reader: VideoReader,
    next_index: usize,
}

impl VideoFrames {
    pub fn open(path: &Path) -> Result<Self, VideoError> {
        let err = |message: String| VideoError {
            path: path.to_path_buf(),
            message,
        };
        if !path.is_file() {
            return Err(err("video file not found".into()));
        }
        let reader = VideoReader::open(&path.to_string_lossy()).map_err(|e| err(e.to_string()))?;
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            next_index: 0,
        })
    }

    /// Frames per second from the container, if it says.
    pub fn fps(&self) -> Option<f64> {
        Some(self.reader.fps()).filter(|f| *f > 0.0)
    }

    /// Next frame: (index, stem, time stamp in seconds, image).
    pub fn next_frame(&mut self) -> Result<Option<(usize, String, f64, RgbImage)>, VideoError> {
        let err = |message: String| VideoError {
            path: self.path.clone(),
            message,
        };
        let Some(image) = self
            .reader
            .next_frame()
            .map_err(|e| err(format!("frame {}: {e}", self.next_index)))?
        else {
            return Ok(None);
        };
        let index = self.next_index;
        self.next_index += 1;
        let stamp = index as f64 / self.fps().unwrap_or(1.0);
        Ok(Some((
            index,
            format!("{index:0STEM_DIGITS$}"),
            stamp,
            image,
        )))
    }
}

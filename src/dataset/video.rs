//! Any video file OpenCV reads, as monocular frames named by their zero-padded index.

use std::path::{Path, PathBuf};

use cxx::UniquePtr;
use image::RgbImage;

use crate::bridge::vision::ffi;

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
    reader: UniquePtr<ffi::VideoReader>,
    next_index: usize,
    buffer: Vec<u8>,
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
        let reader =
            ffi::open_video(&path.to_string_lossy()).map_err(|e| err(e.what().to_string()))?;
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            next_index: 0,
            buffer: Vec::new(),
        })
    }

    /// Frames per second from the container, if it says.
    pub fn fps(&self) -> Option<f64> {
        self.reader.as_ref().map(|r| r.fps()).filter(|f| *f > 0.0)
    }

    /// Next frame: (index, stem, time stamp in seconds, image).
    pub fn next_frame(&mut self) -> Result<Option<(usize, String, f64, RgbImage)>, VideoError> {
        let err = |message: String| VideoError {
            path: self.path.clone(),
            message,
        };
        let Some(reader) = self.reader.as_mut() else {
            return Err(err("video reader not open".into()));
        };
        if !reader
            .next_frame(&mut self.buffer)
            .map_err(|e| err(e.what().to_string()))?
        {
            return Ok(None);
        }
        let (w, h) = (self.reader.width() as u32, self.reader.height() as u32);
        let image = RgbImage::from_raw(w, h, std::mem::take(&mut self.buffer))
            .ok_or_else(|| err(format!("frame {} is not {w}x{h} RGB", self.next_index)))?;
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

//! Robust Video Matting (`rvm.onnx`, MobileNetV3, see `third_party/models/README.md`): a
//! full-frame person alpha matte for video, with recurrent state.
//!
//! Why: it sees every person in the frame at once, with no boxes to miss, and its state
//! carries a person through frames where a single-image detector loses them (blur, an
//! odd pose). It has no instance ids, so the embedded segmenter cuts its matte into
//! connected blobs and adds those no detected person covers
//! ([`super::embedded::PersonFallback`]). The state needs a few frames to build up (a
//! single image gives the people only 0.02-0.35 alpha) and must be reset when the image
//! size changes.

use std::path::Path;

use image::RgbImage;
use ndarray::{Array0, Array4, ArrayD, IxDyn};
use ort::session::Session;
use ort::value::TensorRef;

use super::resample::resize_unit_rgb;
use super::runtime::{load_session, shipped_model, InferError};

pub const RVM_MODEL: &str = "rvm.onnx";
/// The network sees the frame shrunk to about this many pixels on its long side (models
/// note: "frame times the ratio about 256-512 px", 0.4 for 640x480-768x576).
pub const TARGET_LONG_SIDE: f32 = 320.0;
/// Default largest source side (see [`Rvm::max_side`]): 640x480 and 768x576 go in
/// whole; at 320 the 70 px tall walkers of `vtest.avi` faded to alpha 0.08 and the
/// person recall on its blurred 16:9 crop fell from 0.77 (512) to 0.72.
pub const DEFAULT_MAX_SIDE: u32 = 768;
/// Alpha above which a pixel is a person (models note).
pub const ALPHA_THRESHOLD: f32 = 0.5;
/// Recurrent state names, in and out, in the model's order.
const STATE_IN: [&str; 4] = ["r1i", "r2i", "r3i", "r4i"];
const STATE_OUT: [&str; 4] = ["r1o", "r2o", "r3o", "r4o"];

/// Person alpha over the frame.
#[derive(Debug, Clone)]
pub struct Matte {
    pub width: u32,
    pub height: u32,
    /// Row-major alpha in 0..1.
    pub alpha: Vec<f32>,
}

/// One connected person region of a matte.
#[derive(Debug, Clone)]
pub struct Blob {
    /// x0, y0, x1, y1 (exclusive) in image pixels.
    pub bbox: [u32; 4],
    pub pixels: usize,
}

impl Matte {
    /// The 4-connected person regions of at least `min_pixels`, and a label image
    /// (row-major, `u32::MAX` off every kept blob, else the blob's index).
    pub fn blobs(&self, min_pixels: usize) -> (Vec<Blob>, Vec<u32>) {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut label = vec![u32::MAX; w * h];
        let mut seen = vec![false; w * h];
        let mut blobs = Vec::new();
        let mut members = Vec::new();
        for start in 0..w * h {
            if seen[start] || self.alpha[start] <= ALPHA_THRESHOLD {
                continue;
            }
            seen[start] = true;
            members.clear();
            let mut stack = vec![start];
            let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
            while let Some(i) = stack.pop() {
                members.push(i);
                let (x, y) = (i % w, i / w);
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                let neighbours = [
                    (x > 0).then(|| i - 1),
                    (x + 1 < w).then_some(i + 1),
                    (y > 0).then(|| i - w),
                    (y + 1 < h).then_some(i + w),
                ];
                for j in neighbours.into_iter().flatten() {
                    if !seen[j] && self.alpha[j] > ALPHA_THRESHOLD {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
            if members.len() >= min_pixels {
                let id = blobs.len() as u32;
                for &i in &members {
                    label[i] = id;
                }
                blobs.push(Blob {
                    bbox: [x0 as u32, y0 as u32, x1 as u32, y1 as u32],
                    pixels: members.len(),
                });
            }
        }
        (blobs, label)
    }
}

pub struct Rvm {
    session: Session,
    state: Option<[ArrayD<f32>; 4]>,
    /// Size the state belongs to.
    state_size: (u32, u32),
    /// Largest source side given to the network: the frame is shrunk to this first
    /// (the matte is sampled back), since its cost grows with the source size even at a
    /// fixed downsample ratio.
    pub max_side: u32,
}

impl Rvm {
    pub fn shipped(threads: usize) -> Result<Self, InferError> {
        Self::open(&shipped_model(RVM_MODEL), threads)
    }

    pub fn open(path: &Path, threads: usize) -> Result<Self, InferError> {
        Ok(Self {
            session: load_session(path, threads)?,
            state: None,
            state_size: (0, 0),
            max_side: DEFAULT_MAX_SIDE,
        })
    }

    /// Forgets the recurrent state (after a cut).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The matte of the next frame of the video.
    pub fn matte(&mut self, image: &RgbImage) -> Result<Matte, InferError> {
        let (w, h) = image.dimensions();
        if w == 0 || h == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let shrink = (w.max(h) as f32 / self.max_side as f32).max(1.0);
        let (sw, sh) = (
            ((w as f32 / shrink).round() as u32).max(1),
            ((h as f32 / shrink).round() as u32).max(1),
        );
        if self.state_size != (sw, sh) {
            self.reset();
            self.state_size = (sw, sh);
        }
        let src = Array4::from_shape_vec(
            (1, sh as usize, sw as usize, 3),
            resize_unit_rgb(image, sw, sh),
        )
        .map_err(|e| InferError::Input(e.to_string()))?;
        // Must be < 1 (the converted graph dropped the ratio == 1 branch).
        let ratio = Array0::from_elem((), (TARGET_LONG_SIDE / sw.max(sh) as f32).min(0.99));
        let zeros = || ArrayD::<f32>::zeros(IxDyn(&[1, 1, 1, 1]));
        let state = self
            .state
            .take()
            .unwrap_or_else(|| [zeros(), zeros(), zeros(), zeros()]);
        let outputs = self.session.run(ort::inputs![
            "src" => TensorRef::from_array_view(&src)?,
            STATE_IN[0] => TensorRef::from_array_view(&state[0])?,
            STATE_IN[1] => TensorRef::from_array_view(&state[1])?,
            STATE_IN[2] => TensorRef::from_array_view(&state[2])?,
            STATE_IN[3] => TensorRef::from_array_view(&state[3])?,
            "downsample_ratio" => TensorRef::from_array_view(&ratio)?,
        ])?;
        let mut next: Vec<ArrayD<f32>> = Vec::with_capacity(4);
        for name in STATE_OUT {
            let value = outputs
                .get(name)
                .ok_or_else(|| InferError::Run(format!("RVM output {name} missing")))?;
            next.push(value.try_extract_array::<f32>()?.to_owned());
        }
        let pha = outputs
            .get("pha")
            .ok_or_else(|| InferError::Run("RVM output pha missing".into()))?;
        let (_, small) = pha.try_extract_tensor::<f32>()?;
        if small.len() != (sw * sh) as usize {
            return Err(InferError::Run("unexpected RVM pha shape".into()));
        }
        let [a, b, c, d]: [ArrayD<f32>; 4] = next
            .try_into()
            .map_err(|_| InferError::Run("RVM state outputs".into()))?;
        self.state = Some([a, b, c, d]);
        // Nearest sample back to the frame.
        let mut alpha = vec![0f32; (w * h) as usize];
        for y in 0..h {
            let yy = ((y as u64 * sh as u64) / h as u64) as u32;
            for x in 0..w {
                let xx = ((x as u64 * sw as u64) / w as u64) as u32;
                alpha[(y * w + x) as usize] = small[(yy * sw + xx) as usize];
            }
        }
        Ok(Matte {
            width: w,
            height: h,
            alpha,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blobs_are_the_connected_regions_above_the_threshold() {
        // 6x3: a 2x2 blob at the left, a 1-pixel speck at the right.
        let mut alpha = vec![0f32; 18];
        for i in [0, 1, 6, 7, 5] {
            alpha[i] = 0.9;
        }
        alpha[2] = 0.5; // not above the threshold
        let m = Matte {
            width: 6,
            height: 3,
            alpha,
        };
        let (blobs, label) = m.blobs(2);
        assert_eq!(blobs.len(), 1);
        assert_eq!(blobs[0].bbox, [0, 0, 2, 2]);
        assert_eq!(blobs[0].pixels, 4);
        assert_eq!(label[7], 0);
        assert_eq!(label[5], u32::MAX);
    }
}

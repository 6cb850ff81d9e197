//! MoveNet MultiPose Lightning (`movenet_multipose.onnx`, see `third_party/models/README.md`):
//! up to 6 people per image, each a box, 17 keypoints and a score.
//!
//! Why a second person detector: NanoDet squashes the whole frame into 416x416 and, on
//! real video, misses sharp, fully visible people for runs of frames (motion blur, odd
//! poses, widescreen frames squeezed 2.3x horizontally). MoveNet was trained on people in
//! motion and sees the frame padded to a square, aspect kept; its misses are not
//! NanoDet's, so the embedded segmenter adds the people only MoveNet finds
//! ([`super::embedded::PersonFallback`]).

use std::path::Path;

use image::RgbImage;
use ndarray::Array4;
use ort::session::Session;
use ort::value::TensorRef;

use super::nanodet::Detection;
use super::resample::{fit_in_square, resize_unit_rgb};
use super::runtime::{load_session, shipped_model, InferError};

pub const MOVENET_MODEL: &str = "movenet_multipose.onnx";
/// Input side: 256 is the model's native size; the models note measured 512 finding
/// 70-80 px tall people that 256 misses, at about 6x the cost. 384 is the middle
/// (`--person-fallback movenet` measured in the README).
pub const DEFAULT_INPUT_SIZE: u32 = 384;
/// Candidates per image (fixed by the model).
pub const CANDIDATES: usize = 6;
/// Values per candidate: 17 x (y, x, score), box (ymin, xmin, ymax, xmax), score.
pub const CANDIDATE_LEN: usize = 56;
/// Person score threshold (models note: "keep the rows with score > about 0.2"; the
/// people of vtest.avi frame 100 scored 0.21-0.42 at 512).
pub const DEFAULT_SCORE_THRESHOLD: f32 = 0.2;
/// Offset of the box and the person score within a candidate's row.
const BOX_OFFSET: usize = 51;
const SCORE_OFFSET: usize = 55;

pub struct MoveNet {
    session: Session,
    /// Square input side, a multiple of 32.
    pub input_size: u32,
    pub score_threshold: f32,
}

impl MoveNet {
    pub fn shipped(threads: usize) -> Result<Self, InferError> {
        Self::open(&shipped_model(MOVENET_MODEL), threads)
    }

    pub fn open(path: &Path, threads: usize) -> Result<Self, InferError> {
        Ok(Self {
            session: load_session(path, threads)?,
            input_size: DEFAULT_INPUT_SIZE,
            score_threshold: DEFAULT_SCORE_THRESHOLD,
        })
    }

    /// Person boxes in image pixels (class `person`).
    pub fn detect(&mut self, image: &RgbImage) -> Result<Vec<Detection>, InferError> {
        let (w, h) = image.dimensions();
        if w == 0 || h == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        if self.input_size == 0 || !self.input_size.is_multiple_of(32) {
            return Err(InferError::Input(format!(
                "MoveNet input side {} is not a positive multiple of 32",
                self.input_size
            )));
        }
        let side = self.input_size as usize;
        let long = w.max(h);
        // Pad right/bottom to a square (aspect kept): resize the image into the top-left
        // part of the input and leave the rest zero.
        let (rw, rh) = fit_in_square(w, h, self.input_size);
        let resized = resize_unit_rgb(image, rw, rh);
        let mut data = vec![0i32; side * side * 3];
        for y in 0..rh as usize {
            for x in 0..rw as usize {
                for c in 0..3 {
                    let v = resized[(y * rw as usize + x) * 3 + c];
                    data[(y * side + x) * 3 + c] = (v * 255.0).round() as i32;
                }
            }
        }
        let input = Array4::from_shape_vec((1, side, side, 3), data)
            .map_err(|e| InferError::Input(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![TensorRef::from_array_view(&input)?])?;
        let (shape, out) = outputs[0].try_extract_tensor::<f32>()?;
        if out.len() != CANDIDATES * CANDIDATE_LEN {
            return Err(InferError::Run(format!(
                "unexpected MoveNet output shape {shape:?}"
            )));
        }
        Ok(decode(
            out,
            long as f32,
            w as f32,
            h as f32,
            self.score_threshold,
        ))
    }
}

/// Candidates above `threshold` as person detections; coordinates are normalised to
/// the padded square of side `scale` px, clamped to the `w x h` image.
fn decode(out: &[f32], scale: f32, w: f32, h: f32, threshold: f32) -> Vec<Detection> {
    out.chunks_exact(CANDIDATE_LEN)
        .filter(|row| row[SCORE_OFFSET] >= threshold)
        .filter_map(|row| {
            let b = &row[BOX_OFFSET..BOX_OFFSET + 4];
            let (y0, x0) = ((b[0] * scale).clamp(0.0, h), (b[1] * scale).clamp(0.0, w));
            let (y1, x1) = ((b[2] * scale).clamp(0.0, h), (b[3] * scale).clamp(0.0, w));
            (x1 > x0 && y1 > y0).then_some(Detection {
                class_id: 0,
                class: "person",
                score: row[SCORE_OFFSET],
                bbox: [x0, y0, x1, y1],
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decoding_scales_by_the_padded_square_and_drops_low_scores() {
        let mut out = vec![0f32; CANDIDATES * CANDIDATE_LEN];
        // Candidate 0: box (0.1, 0.2)-(0.5, 0.4) in (y, x), score 0.6.
        out[BOX_OFFSET..BOX_OFFSET + 4].copy_from_slice(&[0.1, 0.2, 0.5, 0.4]);
        out[SCORE_OFFSET] = 0.6;
        // Candidate 1: below the threshold.
        out[CANDIDATE_LEN + SCORE_OFFSET] = 0.1;
        // Candidate 2: reaches below the image (the padding), clamped.
        let r = 2 * CANDIDATE_LEN;
        out[r + BOX_OFFSET..r + BOX_OFFSET + 4].copy_from_slice(&[0.6, 0.0, 0.9, 0.1]);
        out[r + SCORE_OFFSET] = 0.3;
        let dets = decode(&out, 640.0, 640.0, 480.0, 0.2);
        assert_eq!(dets.len(), 2);
        assert_eq!(dets[0].bbox, [128.0, 64.0, 256.0, 320.0]);
        assert_eq!(dets[1].bbox, [0.0, 384.0, 64.0, 480.0]);
    }
}

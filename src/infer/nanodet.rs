//! NanoDet-m (COCO-80, 416x416), the embedded detector. Decoding as documented in
//! `third_party/models/README.md`: for strides 8, 16, 32 a `[1, N, 80]` score tensor
//! (sigmoid applied) and a `[1, N, 44]` box tensor (4 sides x 11 bins of a generalised
//! focal loss distribution: softmax, expectation, times the stride = distance from the
//! cell centre to each edge in input pixels); then per-class non-maximum suppression.
//! The cell centre, not its corner: the corner (an earlier reading of the models note)
//! shifts every box up and left by half a cell, 4-16 input px, and RVM, MoveNet and a
//! CenterNet agree with the centred boxes.

use std::path::Path;

use image::RgbImage;
use ndarray::Array4;
use ort::session::Session;
use ort::value::TensorRef;

use super::resample::{fit_in_square, resize_unit_rgb};
use super::runtime::{load_session, shipped_model, InferError};

pub const NANODET_MODEL: &str = "nanodet.onnx";
/// Input side of the network.
pub const INPUT_SIZE: u32 = 416;
/// Feature strides and their grid sides (416 / stride).
pub const STRIDES: [u32; 3] = [8, 16, 32];
/// Bins per box side (reg_max + 1 in NanoDet).
pub const BOX_BINS: usize = 11;
/// Score threshold: the README's check on a real frame found people at 0.46-0.72.
pub const DEFAULT_SCORE_THRESHOLD: f32 = 0.35;
/// Per-class NMS overlap.
pub const NMS_IOU: f32 = 0.5;

/// COCO-80 class names in NanoDet's (0-based) order.
pub const COCO_CLASSES: [&str; 80] = [
    "person",
    "bicycle",
    "car",
    "motorcycle",
    "airplane",
    "bus",
    "train",
    "truck",
    "boat",
    "traffic light",
    "fire hydrant",
    "stop sign",
    "parking meter",
    "bench",
    "bird",
    "cat",
    "dog",
    "horse",
    "sheep",
    "cow",
    "elephant",
    "bear",
    "zebra",
    "giraffe",
    "backpack",
    "umbrella",
    "handbag",
    "tie",
    "suitcase",
    "frisbee",
    "skis",
    "snowboard",
    "sports ball",
    "kite",
    "baseball bat",
    "baseball glove",
    "skateboard",
    "surfboard",
    "tennis racket",
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
    "chair",
    "couch",
    "potted plant",
    "bed",
    "dining table",
    "toilet",
    "tv",
    "laptop",
    "mouse",
    "remote",
    "keyboard",
    "cell phone",
    "microwave",
    "oven",
    "toaster",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "scissors",
    "teddy bear",
    "hair drier",
    "toothbrush",
];

/// A detection in image pixels.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Detection {
    pub class_id: usize,
    pub class: &'static str,
    pub score: f32,
    /// x0, y0, x1, y1
    pub bbox: [f32; 4],
}

impl Detection {
    pub fn iou(&self, other: &Detection) -> f32 {
        box_iou(&self.bbox, &other.bbox)
    }
}

/// Intersection over union of two `x0, y0, x1, y1` boxes (0 for empty ones).
pub fn box_iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let [ax0, ay0, ax1, ay1] = *a;
    let [bx0, by0, bx1, by1] = *b;
    let iw = (ax1.min(bx1) - ax0.max(bx0)).max(0.0);
    let ih = (ay1.min(by1) - ay0.max(by0)).max(0.0);
    let inter = iw * ih;
    let union = (ax1 - ax0) * (ay1 - ay0) + (bx1 - bx0) * (by1 - by0) - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

pub struct NanoDet {
    session: Session,
    pub score_threshold: f32,
    /// Pad the frame to a square (right and bottom) before the resize instead of
    /// squashing it (the default): a 16:9 frame squashed into 416x416 makes people 1.8x
    /// thinner than the network saw them in training. On `vtest.avi` cropped to 16:9 at
    /// 960x540 with a camera-shake blur, person recall 0.57 -> 0.93 and frames with a
    /// person found 0.75 -> 1.00; at its own 4:3, 0.979 -> 0.985, same cost
    /// (`benches/person_recall.rs`).
    pub keep_aspect: bool,
}

impl NanoDet {
    pub fn shipped(threads: usize) -> Result<Self, InferError> {
        Self::open(&shipped_model(NANODET_MODEL), threads)
    }

    pub fn open(path: &Path, threads: usize) -> Result<Self, InferError> {
        Ok(Self {
            session: load_session(path, threads)?,
            score_threshold: DEFAULT_SCORE_THRESHOLD,
            keep_aspect: true,
        })
    }

    pub fn detect(&mut self, image: &RgbImage) -> Result<Vec<Detection>, InferError> {
        let (w, h) = image.dimensions();
        if w == 0 || h == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let side = INPUT_SIZE as usize;
        let (rw, rh) = if self.keep_aspect {
            fit_in_square(w, h, INPUT_SIZE)
        } else {
            (INPUT_SIZE, INPUT_SIZE)
        };
        let resized = resize_unit_rgb(image, rw, rh);
        // NCHW planes from the interleaved samples; padding stays zero.
        let plane = side * side;
        let mut data = vec![0f32; 3 * plane];
        for (y, row) in resized.chunks_exact(3 * rw as usize).enumerate() {
            for (x, px) in row.chunks_exact(3).enumerate() {
                for c in 0..3 {
                    data[c * plane + y * side + x] = px[c];
                }
            }
        }
        let input = Array4::from_shape_vec((1, 3, side, side), data)
            .map_err(|e| InferError::Input(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![TensorRef::from_array_view(&input)?])?;
        // Pair score and box tensors by their cell count N.
        let mut scores: Vec<(usize, Vec<f32>)> = Vec::new();
        let mut boxes: Vec<(usize, Vec<f32>)> = Vec::new();
        for (_, value) in outputs.iter() {
            let (shape, data) = value.try_extract_tensor::<f32>()?;
            let dims: Vec<i64> = shape.iter().copied().collect();
            match dims.as_slice() {
                [1, n, 80] => scores.push((*n as usize, data.to_vec())),
                [1, n, 44] => boxes.push((*n as usize, data.to_vec())),
                other => {
                    return Err(InferError::Run(format!(
                        "unexpected NanoDet output shape {other:?}"
                    )))
                }
            }
        }
        let (sx, sy) = (w as f32 / rw as f32, h as f32 / rh as f32);
        let mut dets = Vec::new();
        for stride in STRIDES {
            let g = (INPUT_SIZE / stride) as usize;
            let n = g * g;
            let s = scores.iter().find(|(m, _)| *m == n);
            let b = boxes.iter().find(|(m, _)| *m == n);
            let (Some((_, s)), Some((_, b))) = (s, b) else {
                return Err(InferError::Run(format!(
                    "NanoDet outputs for stride {stride} missing"
                )));
            };
            decode_level(
                s,
                b,
                g,
                stride as f32,
                self.score_threshold,
                sx,
                sy,
                &mut dets,
            );
        }
        Ok(nms(dets, NMS_IOU))
    }
}

/// Decodes one stride level into detections in image pixels.
#[allow(clippy::too_many_arguments)]
fn decode_level(
    scores: &[f32],
    boxes: &[f32],
    g: usize,
    stride: f32,
    threshold: f32,
    sx: f32,
    sy: f32,
    out: &mut Vec<Detection>,
) {
    for i in 0..g * g {
        let row = &scores[i * 80..(i + 1) * 80];
        let (class_id, &score) = row
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((0, &0.0));
        if score < threshold {
            continue;
        }
        let mut dist = [0f32; 4];
        for (side, d) in dist.iter_mut().enumerate() {
            let bins = &boxes[i * 44 + side * BOX_BINS..i * 44 + (side + 1) * BOX_BINS];
            let m = bins.iter().copied().fold(f32::MIN, f32::max);
            let e: Vec<f32> = bins.iter().map(|v| (v - m).exp()).collect();
            let z: f32 = e.iter().sum();
            *d = e
                .iter()
                .enumerate()
                .map(|(k, p)| k as f32 * p / z)
                .sum::<f32>()
                * stride;
        }
        let cx = ((i % g) as f32 + 0.5) * stride;
        let cy = ((i / g) as f32 + 0.5) * stride;
        out.push(Detection {
            class_id,
            class: COCO_CLASSES[class_id],
            score,
            bbox: [
                (cx - dist[0]) * sx,
                (cy - dist[1]) * sy,
                (cx + dist[2]) * sx,
                (cy + dist[3]) * sy,
            ],
        });
    }
}

/// Per-class greedy non-maximum suppression, highest score first.
pub fn nms(mut dets: Vec<Detection>, iou: f32) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Detection> = Vec::new();
    for d in dets {
        if kept
            .iter()
            .all(|k| k.class_id != d.class_id || k.iou(&d) < iou)
        {
            kept.push(d);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(class_id: usize, score: f32, bbox: [f32; 4]) -> Detection {
        Detection {
            class_id,
            class: COCO_CLASSES[class_id],
            score,
            bbox,
        }
    }

    #[test]
    fn nms_is_per_class() {
        let d = vec![
            det(0, 0.9, [0.0, 0.0, 10.0, 10.0]),
            det(0, 0.8, [1.0, 1.0, 11.0, 11.0]),
            det(2, 0.7, [1.0, 1.0, 11.0, 11.0]),
            det(0, 0.6, [50.0, 50.0, 60.0, 60.0]),
        ];
        let k = nms(d, 0.5);
        assert_eq!(k.len(), 3);
        assert_eq!(k[0].score, 0.9);
        assert_eq!(k[1].class_id, 2);
    }

    #[test]
    fn decoding_takes_the_expectation_of_the_bins() {
        // One cell (g = 1, centre (4, 4) at stride 8) with all bin mass on bin 2 for every
        // side: distance 2 * stride = 16 from the centre, then x scaled by 2.
        let mut scores = vec![0.0; 80];
        scores[2] = 0.9;
        let mut boxes = vec![-50.0; 44];
        for side in 0..4 {
            boxes[side * BOX_BINS + 2] = 50.0;
        }
        let mut out = Vec::new();
        decode_level(&scores, &boxes, 1, 8.0, 0.3, 2.0, 1.0, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].class, "car");
        let b = out[0].bbox;
        assert!(
            (b[0] + 24.0).abs() < 1e-3 && (b[2] - 40.0).abs() < 1e-3,
            "{b:?}"
        );
        assert!(
            (b[1] + 12.0).abs() < 1e-3 && (b[3] - 20.0).abs() < 1e-3,
            "{b:?}"
        );
    }
}

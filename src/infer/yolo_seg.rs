//! Ultralytics YOLOv8-seg / YOLO11-seg exports (`yolo export format=onnx`).
//!
//! Input `images` `[1, 3, S, S]` (S = 640 unless exported otherwise; rectangular sizes
//! work too), RGB 0..1, the frame letterboxed: resized by one factor to fit, centred,
//! padded with grey 114 as ultralytics' `LetterBox` does. `output0` `[1, 4 + 80 + 32, N]`
//! holds per anchor the box (cx, cy, w, h in input pixels), 80 class scores (sigmoid
//! already applied) and 32 mask coefficients; `output1` `[1, 32, S/4, S/4]` the mask
//! prototypes. Decoding follows ultralytics' predictor: best class per anchor, score
//! threshold, per-class NMS, then mask = sigmoid(coefficients . prototypes), upsampled
//! bilinearly, cropped to the box and mapped back through the letterbox to the frame.

use std::path::Path;

use image::imageops::FilterType;
use image::{Rgb, RgbImage};
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef};

use super::adapter_io::{
    add_instance, bilinear, pixel_box, planar_rgb, PixelNorm, Signature, TensorInfo,
};
use super::nanodet::{nms, Detection, COCO_CLASSES};
use super::runtime::load_session;
use super::InferError;
use crate::motion::instances::InstanceMap;
use crate::motion::semantic::{SegmentInput, Segmenter};
use crate::motion::MotionError;

/// Ultralytics' default `conf` for prediction.
pub const DEFAULT_SCORE_THRESHOLD: f32 = 0.25;
/// Ultralytics' default NMS `iou`.
pub const DEFAULT_NMS_IOU: f32 = 0.45;
/// Ultralytics binarises upsampled masks at 0.5 (`gt_(0.5)`).
pub const DEFAULT_MASK_THRESHOLD: f32 = 0.5;
/// Ultralytics' default `max_det`.
pub const MAX_DETECTIONS: usize = 300;
/// Input side used when the export leaves it dynamic (ultralytics' default `imgsz`).
pub const DEFAULT_INPUT_SIDE: u32 = 640;
/// Grey level of the letterbox padding (ultralytics' `LetterBox`).
pub const PAD_GREY: u8 = 114;
/// Box values (cx, cy, w, h) at the head of each anchor's column.
const BOX_VALUES: usize = 4;

const EXPECTED: &str = "an ultralytics YOLO-seg export: one f32 input images [1, 3, S, S], \
     outputs output0 f32 [1, 4 + 80 + 32, N] and output1 f32 [1, 32, S/4, S/4]";

/// Where the frame lies in the network input.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Letterbox {
    /// Input pixels per frame pixel, per axis (they differ by rounding only).
    scale: (f32, f32),
    /// Top-left corner of the frame in the input.
    offset: (u32, u32),
    /// Size of the frame in the input.
    size: (u32, u32),
}

impl Letterbox {
    fn fit((w, h): (u32, u32), (sw, sh): (u32, u32)) -> Self {
        let r = (sw as f32 / w as f32).min(sh as f32 / h as f32);
        let nw = ((w as f32 * r).round() as u32).clamp(1, sw);
        let nh = ((h as f32 * r).round() as u32).clamp(1, sh);
        Self {
            scale: (nw as f32 / w as f32, nh as f32 / h as f32),
            offset: ((sw - nw) / 2, (sh - nh) / 2),
            size: (nw, nh),
        }
    }

    fn apply(&self, image: &RgbImage, (sw, sh): (u32, u32)) -> RgbImage {
        let mut canvas = RgbImage::from_pixel(sw, sh, Rgb([PAD_GREY; 3]));
        let resized =
            image::imageops::resize(image, self.size.0, self.size.1, FilterType::Triangle);
        image::imageops::replace(
            &mut canvas,
            &resized,
            i64::from(self.offset.0),
            i64::from(self.offset.1),
        );
        canvas
    }

    /// Input coordinates of frame coordinates.
    #[inline]
    fn to_input(self, x: f32, y: f32) -> (f32, f32) {
        (
            x * self.scale.0 + self.offset.0 as f32,
            y * self.scale.1 + self.offset.1 as f32,
        )
    }

    /// Frame coordinates of input coordinates.
    #[inline]
    fn to_frame(self, u: f32, v: f32) -> (f32, f32) {
        (
            (u - self.offset.0 as f32) / self.scale.0,
            (v - self.offset.1 as f32) / self.scale.1,
        )
    }
}

pub struct YoloSeg {
    session: Session,
    sig: Signature,
    output0: String,
    output1: String,
    movable: Vec<String>,
    /// Network input (width, height).
    input_size: (u32, u32),
    /// Detections whose best class scores below this are dropped.
    pub score_threshold: f32,
    /// Per-class NMS overlap.
    pub nms_iou: f32,
    /// Mask probability threshold.
    pub mask_threshold: f32,
}

impl YoloSeg {
    /// Opens an export; `movable` are the classes whose instances are reported. A
    /// dynamic input size becomes [`DEFAULT_INPUT_SIDE`] square.
    pub fn open(path: &Path, threads: usize, movable: &[String]) -> Result<Self, InferError> {
        let session = load_session(path, threads)?;
        let sig = Signature::of(&session, path);
        let image_input = |i: &TensorInfo| {
            i.is(TensorElementType::Float32, 4) && i.allows(0, 1) && i.allows(1, 3)
        };
        if sig.inputs.len() != 1 || !image_input(&sig.inputs[0]) {
            return Err(sig.mismatch(EXPECTED));
        }
        let output0 = sig.pick_output("output0", |o| {
            o.is(TensorElementType::Float32, 3) && o.allows(0, 1)
        });
        let output1 = sig.pick_output("output1", |o| {
            o.is(TensorElementType::Float32, 4) && o.allows(0, 1)
        });
        let (Some(output0), Some(output1)) = (output0, output1) else {
            return Err(sig.mismatch(EXPECTED));
        };
        let side = |axis| {
            sig.inputs[0]
                .fixed(axis)
                .and_then(|d| u32::try_from(d).ok())
                .unwrap_or(DEFAULT_INPUT_SIDE)
        };
        let input_size = (side(3), side(2));
        let model = Self {
            session,
            output0,
            output1,
            movable: movable.to_vec(),
            input_size,
            score_threshold: DEFAULT_SCORE_THRESHOLD,
            nms_iou: DEFAULT_NMS_IOU,
            mask_threshold: DEFAULT_MASK_THRESHOLD,
            sig,
        };
        // Where the export fixes the channel counts, check them now rather than per frame.
        let fixed = |name: &str| {
            model
                .sig
                .outputs
                .iter()
                .find(|o| o.name == name)
                .and_then(|o| o.fixed(1))
        };
        if let (Some(c), Some(nm)) = (fixed(&model.output0), fixed(&model.output1)) {
            check_channels(&model.sig, &model.output0, c, nm)?;
        }
        Ok(model)
    }

    /// Instances of the movable classes in `rgb` and their detections (frame pixels),
    /// most confident first; detections whose mask is empty are left out.
    pub fn instances(
        &mut self,
        rgb: &RgbImage,
    ) -> Result<(InstanceMap, Vec<Detection>), InferError> {
        let (w, h) = rgb.dimensions();
        if w == 0 || h == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let (sw, sh) = self.input_size;
        let lb = Letterbox::fit((w, h), (sw, sh));
        let data = planar_rgb(&lb.apply(rgb, (sw, sh)), &PixelNorm::UNIT);
        let shape = [1, 3, i64::from(sh), i64::from(sw)];
        let tensor = TensorRef::from_array_view((shape, data.as_slice()))?;
        let outputs = self
            .session
            .run(ort::inputs![self.sig.inputs[0].name.as_str() => tensor])?;
        let (d0, out0) = self.sig.tensor::<f32>(&outputs, &self.output0)?;
        let (d1, protos) = self.sig.tensor::<f32>(&outputs, &self.output1)?;
        let (&[1, c, n], &[1, nm, ph, pw]) = (d0.as_slice(), d1.as_slice()) else {
            return Err(self.sig.error(format!(
                "outputs have shapes {d0:?} and {d1:?}, expected [1, 4 + 80 + 32, N] and \
                 [1, 32, S/4, S/4]"
            )));
        };
        check_channels(&self.sig, &self.output0, c, nm)?;
        if ph * pw == 0 {
            return Err(self.sig.error("empty mask prototypes"));
        }

        // Candidates: best class per anchor above the threshold, movable classes only
        // (NMS is per class, so dropping other classes first changes nothing).
        let at = |row: usize, anchor: usize| out0[row * n + anchor];
        // Best class per anchor, row by row (each row is contiguous over the anchors).
        let mut best = vec![(0usize, f32::NEG_INFINITY); n];
        for k in 0..COCO_CLASSES.len() {
            let row = &out0[(BOX_VALUES + k) * n..(BOX_VALUES + k + 1) * n];
            for (b, &score) in best.iter_mut().zip(row) {
                if score > b.1 {
                    *b = (k, score);
                }
            }
        }
        let mut candidates: Vec<(Detection, usize)> = Vec::new();
        for (anchor, &(class_id, score)) in best.iter().enumerate() {
            let class = COCO_CLASSES[class_id];
            if score < self.score_threshold || !self.movable.iter().any(|m| m == class) {
                continue;
            }
            let (cx, cy, bw, bh) = (at(0, anchor), at(1, anchor), at(2, anchor), at(3, anchor));
            let detection = Detection {
                class_id,
                class,
                score,
                bbox: [cx - bw / 2.0, cy - bh / 2.0, cx + bw / 2.0, cy + bh / 2.0],
            };
            candidates.push((detection, anchor));
        }
        let mut kept = nms(
            candidates.iter().map(|c| c.0.clone()).collect(),
            self.nms_iou,
        );
        kept.truncate(MAX_DETECTIONS);

        let mut map = InstanceMap::empty(w, h);
        let mut detections = Vec::with_capacity(kept.len());
        // Least confident first, so that the most confident wins overlaps.
        for d in kept.into_iter().rev() {
            // `nms` returns copies: find the anchor (and so the coefficients) again.
            let Some(&(_, anchor)) = candidates.iter().find(|c| c.0 == d) else {
                continue;
            };
            let coefs: Vec<f32> = (0..nm)
                .map(|k| at(BOX_VALUES + COCO_CLASSES.len() + k, anchor))
                .collect();
            let prob = mask_probability(&coefs, protos, ph * pw);
            let [u0, v0, u1, v1] = d.bbox;
            let (x0, y0) = lb.to_frame(u0, v0);
            let (x1, y1) = lb.to_frame(u1, v1);
            let frame_box = pixel_box([x0, y0, x1, y1], w, h);
            let (gx, gy) = (pw as f32 / sw as f32, ph as f32 / sh as f32);
            let added = add_instance(&mut map, d.class, frame_box, |x, y| {
                let (u, v) = lb.to_input(x as f32 + 0.5, y as f32 + 0.5);
                // Cropped to the box in input pixels, as ultralytics' `crop_mask`.
                let inside = u >= u0 && u < u1 && v >= v0 && v < v1;
                inside && bilinear(&prob, pw, ph, u * gx - 0.5, v * gy - 0.5) > self.mask_threshold
            });
            if !added {
                continue;
            }
            detections.push(Detection {
                bbox: [
                    x0.clamp(0.0, w as f32),
                    y0.clamp(0.0, h as f32),
                    x1.clamp(0.0, w as f32),
                    y1.clamp(0.0, h as f32),
                ],
                ..d
            });
        }
        detections.reverse();
        Ok((map, detections))
    }
}

/// `output0` must hold 4 box values, the 80 COCO class scores and `nm` coefficients.
fn check_channels(sig: &Signature, output0: &str, c: usize, nm: usize) -> Result<(), InferError> {
    if c == BOX_VALUES + COCO_CLASSES.len() + nm {
        Ok(())
    } else {
        Err(sig.error(format!(
            "{output0} has {c} values per anchor, expected 4 box + {} COCO classes + {nm} mask \
             coefficients",
            COCO_CLASSES.len()
        )))
    }
}

/// sigmoid(coefs . protos) over the prototype grid of `plane` cells.
fn mask_probability(coefs: &[f32], protos: &[f32], plane: usize) -> Vec<f32> {
    let mut logit = vec![0.0f32; plane];
    for (k, &c) in coefs.iter().enumerate() {
        for (l, &p) in logit.iter_mut().zip(&protos[k * plane..(k + 1) * plane]) {
            *l += c * p;
        }
    }
    logit.iter().map(|&l| 1.0 / (1.0 + (-l).exp())).collect()
}

impl Segmenter for YoloSeg {
    fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
        Ok(self.instances(input.rgb)?.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letterbox_centres_and_inverts() {
        // 320 x 200 into 128 x 128: factor 0.4, 128 x 80 centred with 24 rows above.
        let lb = Letterbox::fit((320, 200), (128, 128));
        assert_eq!(lb.size, (128, 80));
        assert_eq!(lb.offset, (0, 24));
        let (u, v) = lb.to_input(100.0, 40.0);
        assert!((u - 40.0).abs() < 1e-4 && (v - 40.0).abs() < 1e-4);
        let (x, y) = lb.to_frame(u, v);
        assert!((x - 100.0).abs() < 1e-3 && (y - 40.0).abs() < 1e-3);
        let img = lb.apply(
            &RgbImage::from_pixel(320, 200, Rgb([255, 0, 0])),
            (128, 128),
        );
        assert_eq!(img.get_pixel(64, 10).0, [PAD_GREY; 3]);
        assert_eq!(img.get_pixel(64, 64).0, [255, 0, 0]);
    }

    #[test]
    fn mask_probability_is_the_sigmoid_of_the_dot_product() {
        let p = mask_probability(&[1.0, -1.0], &[2.0, 0.0, 2.0, 0.0], 2);
        assert!((p[0] - 0.5).abs() < 1e-6 && (p[1] - 0.5).abs() < 1e-6);
    }
}

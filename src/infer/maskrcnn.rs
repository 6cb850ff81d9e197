//! torchvision Mask R-CNN exports (`maskrcnn_resnet50_fpn` through `torch.onnx`).
//!
//! The export takes one image `[3, H, W]` (no batch; some exporters add one), RGB in
//! 0..1, and does its own resizing and normalisation inside the graph; it returns
//! `boxes` `[N, 4]` (x0, y0, x1, y1 in input pixels), `labels` `[N]` int64 with
//! torchvision's 91-index COCO category ids, `scores` `[N]` and `masks` `[N, 1, H, W]`
//! probabilities pasted into the input frame. `torch.onnx` names outputs by number
//! unless the user passed `output_names`, so each output is found by name first and by
//! element type and rank second (boxes f32 rank 2, labels i64 rank 1, scores f32 rank 1,
//! masks f32 rank 4 are all different). A model with a fixed input size gets the image
//! resized to it and its boxes and masks mapped back.

use std::path::Path;

use image::imageops::FilterType;
use image::RgbImage;
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef};

use super::adapter_io::{
    add_instance, input_size, pixel_box, planar_rgb, PixelNorm, Signature, TensorInfo,
};
use super::nanodet::{Detection, COCO_CLASSES};
use super::runtime::load_session;
use super::InferError;
use crate::motion::instances::InstanceMap;
use crate::motion::semantic::{SegmentInput, Segmenter};
use crate::motion::MotionError;

/// torchvision's default `box_score_thresh` for showing results (its detection
/// tutorial keeps scores above 0.5).
pub const DEFAULT_SCORE_THRESHOLD: f32 = 0.5;
/// Mask probability threshold of torchvision's reference evaluation (`masks > 0.5`).
pub const DEFAULT_MASK_THRESHOLD: f32 = 0.5;

/// torchvision pastes each 28 x 28 mask into its box grown by one mask cell per side
/// (`expand_masks`, 30 / 28): beyond 1/28 of the box size per side masks are zero.
/// The painted region keeps a little more.
pub const PASTE_MARGIN: f32 = 0.05;

/// COCO category ids that the 2017 annotations leave unused; torchvision keeps them in
/// its 91-entry list as "N/A", so its label ids are the original category ids.
pub const COCO91_GAPS: [usize; 10] = [12, 26, 29, 30, 45, 66, 68, 69, 71, 83];
/// Placeholder name of an unused category id.
pub const UNUSED_CATEGORY: &str = "N/A";
/// Name of label 0.
pub const BACKGROUND: &str = "__background__";
/// torchvision's label id -> class name: the 80 COCO classes in order, with the gaps.
pub const COCO91_CLASSES: [&str; 91] = coco91_classes();

const fn coco91_classes() -> [&'static str; 91] {
    let mut out = [UNUSED_CATEGORY; 91];
    out[0] = BACKGROUND;
    let (mut id, mut next) = (1, 0);
    while id < out.len() {
        let mut gap = false;
        let mut g = 0;
        while g < COCO91_GAPS.len() {
            gap |= COCO91_GAPS[g] == id;
            g += 1;
        }
        if !gap {
            out[id] = COCO_CLASSES[next];
            next += 1;
        }
        id += 1;
    }
    out
}

/// What this adapter expects, for signature errors.
const EXPECTED: &str = "a torchvision Mask R-CNN export: one f32 image input [3, H, W], \
     outputs boxes f32 [N, 4], labels i64 [N], scores f32 [N], masks f32 [N, 1, H, W]";

/// The output names of one export.
struct Outputs {
    boxes: String,
    labels: String,
    scores: String,
    masks: String,
}

pub struct MaskRcnn {
    session: Session,
    sig: Signature,
    outputs: Outputs,
    movable: Vec<String>,
    /// Detections below this score are dropped.
    pub score_threshold: f32,
    /// A pixel belongs to an instance when its mask probability is above this.
    pub mask_threshold: f32,
}

impl MaskRcnn {
    /// Opens an export; `movable` are the classes whose instances are reported.
    pub fn open(path: &Path, threads: usize, movable: &[String]) -> Result<Self, InferError> {
        let session = load_session(path, threads)?;
        let sig = Signature::of(&session, path);
        let image_input = |i: &TensorInfo| {
            let rank = i.shape.len();
            i.ty == Some(TensorElementType::Float32)
                && (rank == 3 || (rank == 4 && i.allows(0, 1)))
                && i.allows(rank - 3, 3)
        };
        if sig.inputs.len() != 1 || !image_input(&sig.inputs[0]) {
            return Err(sig.mismatch(EXPECTED));
        }
        let f32_rank = |rank| move |o: &TensorInfo| o.is(TensorElementType::Float32, rank);
        let found = (
            sig.pick_output("boxes", |o| f32_rank(2)(o) && o.allows(1, 4)),
            sig.pick_output("labels", |o| o.is(TensorElementType::Int64, 1)),
            sig.pick_output("scores", f32_rank(1)),
            sig.pick_output("masks", |o| f32_rank(4)(o) && o.allows(1, 1)),
        );
        let (Some(boxes), Some(labels), Some(scores), Some(masks)) = found else {
            return Err(sig.mismatch(EXPECTED));
        };
        Ok(Self {
            session,
            sig,
            outputs: Outputs {
                boxes,
                labels,
                scores,
                masks,
            },
            movable: movable.to_vec(),
            score_threshold: DEFAULT_SCORE_THRESHOLD,
            mask_threshold: DEFAULT_MASK_THRESHOLD,
        })
    }

    /// Instances of the movable classes in `rgb` and their detections (image pixels,
    /// `class_id` = torchvision label), most confident first; detections whose mask is
    /// empty are left out.
    pub fn instances(
        &mut self,
        rgb: &RgbImage,
    ) -> Result<(InstanceMap, Vec<Detection>), InferError> {
        let (w, h) = rgb.dimensions();
        if w == 0 || h == 0 {
            return Err(InferError::Input("empty image".into()));
        }
        let input = &self.sig.inputs[0];
        let batched = input.shape.len() == 4;
        let (mw, mh) = input_size(input, input.shape.len() - 2, (w, h), 1);
        let resized;
        let src = if (mw, mh) == (w, h) {
            rgb
        } else {
            resized = image::imageops::resize(rgb, mw, mh, FilterType::Triangle);
            &resized
        };
        let data = planar_rgb(src, &PixelNorm::UNIT);
        let mut shape = vec![3, i64::from(mh), i64::from(mw)];
        if batched {
            shape.insert(0, 1);
        }
        let tensor = TensorRef::from_array_view((shape, data.as_slice()))?;
        let outputs = self
            .session
            .run(ort::inputs![input.name.as_str() => tensor])?;
        let sig = &self.sig;
        let (_, boxes) = sig.tensor::<f32>(&outputs, &self.outputs.boxes)?;
        let (_, labels) = sig.tensor::<i64>(&outputs, &self.outputs.labels)?;
        let (_, scores) = sig.tensor::<f32>(&outputs, &self.outputs.scores)?;
        let (mdims, masks) = sig.tensor::<f32>(&outputs, &self.outputs.masks)?;
        let n = scores.len();
        let &[mn, 1, ph, pw] = mdims.as_slice() else {
            return Err(sig.error(format!("masks have shape {mdims:?}, expected [N, 1, H, W]")));
        };
        if boxes.len() != 4 * n || labels.len() != n || mn != n || ph * pw == 0 {
            return Err(sig.error(format!(
                "{n} scores but {} boxes, {} labels and {mn} masks",
                boxes.len() / 4,
                labels.len()
            )));
        }
        // Boxes are in model-input pixels, masks in their own grid: both to the image.
        let (sx, sy) = (w as f32 / mw as f32, h as f32 / mh as f32);
        let mut kept: Vec<(Detection, usize)> = Vec::new();
        for i in 0..n {
            if scores[i] < self.score_threshold {
                continue;
            }
            let (class_id, class) = usize::try_from(labels[i])
                .ok()
                .and_then(|l| Some((l, *COCO91_CLASSES.get(l)?)))
                .ok_or_else(|| {
                    sig.error(format!(
                        "label {} is not one of torchvision's 91 COCO ids",
                        labels[i]
                    ))
                })?;
            if !self.movable.iter().any(|c| c == class) {
                continue;
            }
            let b = &boxes[4 * i..4 * i + 4];
            let detection = Detection {
                class_id,
                class,
                score: scores[i],
                bbox: [b[0] * sx, b[1] * sy, b[2] * sx, b[3] * sy],
            };
            kept.push((detection, i));
        }
        // Paint the least confident first so that the most confident wins overlaps.
        kept.sort_by(|a, b| a.0.score.total_cmp(&b.0.score));
        let mut map = InstanceMap::empty(w, h);
        let mut detections = Vec::with_capacity(kept.len());
        let plane = ph * pw;
        for (d, i) in kept {
            let mask = &masks[i * plane..(i + 1) * plane];
            let [x0, y0, x1, y1] = d.bbox;
            let (gx, gy) = (
                (x1 - x0) * PASTE_MARGIN + 1.0,
                (y1 - y0) * PASTE_MARGIN + 1.0,
            );
            let region = pixel_box([x0 - gx, y0 - gy, x1 + gx, y1 + gy], w, h);
            let added = add_instance(&mut map, d.class, region, |x, y| {
                let mx = (((x as f32 + 0.5) * pw as f32 / w as f32) as usize).min(pw - 1);
                let my = (((y as f32 + 0.5) * ph as f32 / h as f32) as usize).min(ph - 1);
                mask[my * pw + mx] > self.mask_threshold
            });
            if added {
                detections.push(d);
            }
        }
        detections.reverse();
        Ok((map, detections))
    }
}

impl Segmenter for MaskRcnn {
    fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
        Ok(self.instances(input.rgb)?.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_91_ids_are_the_coco_category_ids() {
        let expect = [
            (0, BACKGROUND),
            (1, "person"),
            (2, "bicycle"),
            (3, "car"),
            (4, "motorcycle"),
            (6, "bus"),
            (8, "truck"),
            (11, "fire hydrant"),
            (12, UNUSED_CATEGORY),
            (13, "stop sign"),
            (62, "chair"),
            (83, UNUSED_CATEGORY),
            (84, "book"),
            (90, "toothbrush"),
        ];
        for (id, name) in expect {
            assert_eq!(COCO91_CLASSES[id], name, "id {id}");
        }
        let unused = COCO91_CLASSES
            .iter()
            .filter(|&&c| c == UNUSED_CATEGORY)
            .count();
        assert_eq!(unused, COCO91_GAPS.len());
    }
}

//! The embedded segmenter, built from the two models we can ship: NanoDet boxes of
//! movable classes; inside each person box (grown a little) the person-segmentation
//! model's silhouette; for other classes (cars, bicycles, ...) the box cut down to its
//! foreground by depth where depth exists, the whole box otherwise.
//!
//! A second person source ([`PersonFallback`]) adds the people NanoDet misses: MoveNet
//! boxes that overlap no NanoDet person (segmented like NanoDet's), or blobs of RVM's
//! video matte that no detected person covers (masked as the blob). Why: on real video
//! NanoDet misses sharp, visible people for runs of frames, and a frame without an
//! instance has no flow decision at all.

use image::RgbImage;

use super::movenet::MoveNet;
use super::nanodet::{Detection, NanoDet};
use super::person_seg::PersonSegmenter;
use super::rvm::Rvm;
use super::InferError;
use crate::dataset::DepthImage;
use crate::motion::instances::InstanceMap;
use crate::motion::semantic::{SegmentInput, Segmenter};
use crate::motion::MotionError;

/// Person boxes are grown by this share per side before segmentation: the model works
/// best with a little context around the person (models README).
pub const PERSON_BOX_GROWTH: f32 = 0.1;
/// Person probability threshold (models README).
pub const PERSON_THRESHOLD: f32 = 0.5;
/// A pixel of a non-person box is foreground when its depth is within this share of
/// the box's median depth (or `DEPTH_BAND_MIN_M`, whichever is larger).
pub const DEPTH_BAND_SHARE: f32 = 0.15;
pub const DEPTH_BAND_MIN_M: f32 = 0.3;

/// Detections scoring between this and the detector's threshold are kept as
/// tentative instances: masked only on their own flow evidence (ByteTrack's low
/// threshold, 0.1 there; higher here, where a tentative silhouette is masked whole).
pub const TENTATIVE_SCORE: f32 = 0.2;

/// The detector's cost in person crops: NanoDet at 416x416 on 2 threads took about 40 ms,
/// one 256x256 crop of the person segmenter on 1 thread about 11 ms (this machine,
/// `vtest.avi` at 960x540).
pub const DETECTOR_COST_IN_CROPS: f32 = 4.0;
/// Network work a frame may carry on average, in person crops (about 38 ms here): a run
/// on a crowd is spread over more frames than the schedule's K, so the mask thread's
/// cost is bounded by the budget and not by the number of people (a scene of up to 6
/// people keeps K = 3; `vtest.avi`'s 8-10 get 4).
pub const CROPS_PER_FRAME: f32 = 3.5;

/// A fallback person's box overlapping a detected person's at least this much is the
/// same person (the overlap at which independent models' boxes of one person meet on
/// `vtest.avi`, `benches/person_recall.rs`).
pub const SAME_PERSON_IOU: f32 = 0.3;
/// Share of an RVM blob's box inside detected person boxes above which the blob is
/// already covered (a blob can merge two people who walk side by side).
pub const BLOB_COVERED_SHARE: f32 = 0.5;
/// RVM blobs smaller than this share of the frame are specks, not people (a 20x40 px
/// person in a 640x480 frame is 0.26%).
pub const MIN_BLOB_SHARE: f32 = 0.0005;
/// MoveNet-only people scoring below this are tentative (masked only on their own flow
/// evidence): the people of `vtest.avi` score 0.2-0.45 there.
pub const MOVENET_CONFIDENT: f32 = 0.3;
/// The fallbacks' cost in person crops (see [`DETECTOR_COST_IN_CROPS`]).
pub const MOVENET_COST_IN_CROPS: f32 = 2.0;
pub const RVM_COST_IN_CROPS: f32 = 4.0;

/// Where the people NanoDet misses come from.
pub enum PersonFallback {
    None,
    MoveNet(MoveNet),
    Rvm(Box<Rvm>),
}

impl PersonFallback {
    fn cost_in_crops(&self) -> f32 {
        match self {
            Self::None => 0.0,
            Self::MoveNet(_) => MOVENET_COST_IN_CROPS,
            Self::Rvm(_) => RVM_COST_IN_CROPS,
        }
    }
}

pub struct EmbeddedSegmenter {
    detector: NanoDet,
    person: PersonSegmenter,
    fallback: PersonFallback,
    movable: Vec<String>,
    /// Scores at or above this are confident; between [`TENTATIVE_SCORE`] and it,
    /// tentative.
    confident: f32,
    /// Person crops segmented by the last call.
    last_crops: usize,
}

impl EmbeddedSegmenter {
    /// The shipped models; `movable` are the classes whose instances are reported.
    pub fn shipped(threads: usize, movable: &[String]) -> Result<Self, InferError> {
        let mut detector = NanoDet::shipped(threads)?;
        let confident = detector.score_threshold;
        detector.score_threshold = confident.min(TENTATIVE_SCORE);
        Ok(Self {
            detector,
            person: PersonSegmenter::shipped(1)?,
            fallback: PersonFallback::None,
            movable: movable.to_vec(),
            confident,
            last_crops: 0,
        })
    }

    /// With a second person source (see [`PersonFallback`]).
    pub fn with_fallback(mut self, fallback: PersonFallback) -> Self {
        self.fallback = fallback;
        self
    }

    /// Instances of the movable classes in `rgb`.
    pub fn instances(
        &mut self,
        rgb: &RgbImage,
        depth: Option<&DepthImage>,
    ) -> Result<(InstanceMap, Vec<Detection>), InferError> {
        let (w, h) = rgb.dimensions();
        let mut dets = self.detector.detect(rgb)?;
        dets.retain(|d| self.movable.iter().any(|c| c == d.class));
        let persons_movable = self.movable.iter().any(|c| c == "person");
        let mut matte = None;
        if persons_movable {
            match &mut self.fallback {
                PersonFallback::None => {}
                PersonFallback::MoveNet(net) => {
                    for p in net.detect(rgb)? {
                        let known = dets
                            .iter()
                            .any(|d| d.class == "person" && d.iou(&p) >= SAME_PERSON_IOU);
                        if !known {
                            let score = if p.score >= MOVENET_CONFIDENT {
                                self.confident
                            } else {
                                TENTATIVE_SCORE
                            };
                            dets.push(Detection { score, ..p });
                        }
                    }
                }
                PersonFallback::Rvm(net) => matte = Some(net.matte(rgb)?),
            }
        }
        // Paint far objects first so nearer (usually larger, lower) ones win overlaps.
        dets.sort_by(|a, b| a.bbox[3].total_cmp(&b.bbox[3]));
        let mut map = InstanceMap::empty(w, h);
        self.last_crops = 0;
        for d in &dets {
            let clamp = |v: f32, hi: u32| (v.max(0.0) as u32).min(hi);
            let [x0, y0, x1, y1] = d.bbox;
            let (bx0, by0, bx1, by1) = (
                clamp(x0, w),
                clamp(y0, h),
                clamp(x1.ceil(), w),
                clamp(y1.ceil(), h),
            );
            if bx1 <= bx0 + 1 || by1 <= by0 + 1 {
                continue;
            }
            let id = if d.class == "person" {
                let gx = ((x1 - x0) * PERSON_BOX_GROWTH).max(2.0);
                let gy = ((y1 - y0) * PERSON_BOX_GROWTH).max(2.0);
                let (cx0, cy0, cx1, cy1) = (
                    clamp(x0 - gx, w),
                    clamp(y0 - gy, h),
                    clamp(x1 + gx, w),
                    clamp(y1 + gy, h),
                );
                let crop =
                    image::imageops::crop_imm(rgb, cx0, cy0, cx1 - cx0, cy1 - cy0).to_image();
                let prob = self.person.probability(&crop)?;
                self.last_crops += 1;
                map.add(
                    "person",
                    |x, y| prob.get(x - cx0, y - cy0) >= PERSON_THRESHOLD,
                    [cx0, cy0, cx1, cy1],
                )
            } else {
                let band = depth.and_then(|dm| box_depth_band(dm, [bx0, by0, bx1, by1]));
                map.add(
                    d.class,
                    |x, y| match (band, depth) {
                        (Some((lo, hi)), Some(dm)) => {
                            let z = dm.get_pixel(x, y).0[0];
                            z > 0.0 && z >= lo && z <= hi
                        }
                        _ => true,
                    },
                    [bx0, by0, bx1, by1],
                )
            };
            if d.score < self.confident {
                map.tentative.insert(id);
            }
        }
        if let Some(matte) = matte {
            let min_px = (MIN_BLOB_SHARE * (w * h) as f32) as usize;
            let (blobs, label) = matte.blobs(min_px);
            let person_boxes: Vec<[f32; 4]> = dets
                .iter()
                .filter(|d| d.class == "person")
                .map(|d| d.bbox)
                .collect();
            for (k, blob) in blobs.iter().enumerate() {
                let bbox = blob.bbox.map(|v| v as f32);
                if covered_share(&bbox, &person_boxes) > BLOB_COVERED_SHARE {
                    continue;
                }
                map.add(
                    "person",
                    |x, y| label[(y * w + x) as usize] == k as u32,
                    blob.bbox,
                );
                dets.push(Detection {
                    class_id: 0,
                    class: "person",
                    score: self.confident,
                    bbox,
                });
            }
        }
        Ok((map, dets))
    }
}

/// Share of `b`'s area inside the union of `boxes` (upper bound: overlaps counted once
/// per box, capped at 1).
fn covered_share(b: &[f32; 4], boxes: &[[f32; 4]]) -> f32 {
    let area = ((b[2] - b[0]) * (b[3] - b[1])).max(f32::MIN_POSITIVE);
    let inside: f32 = boxes
        .iter()
        .map(|o| {
            let iw = (b[2].min(o[2]) - b[0].max(o[0])).max(0.0);
            let ih = (b[3].min(o[3]) - b[1].max(o[1])).max(0.0);
            iw * ih
        })
        .sum();
    (inside / area).min(1.0)
}

/// Depth interval of a box's foreground: around the median depth of its central half.
fn box_depth_band(depth: &DepthImage, [x0, y0, x1, y1]: [u32; 4]) -> Option<(f32, f32)> {
    let (qx, qy) = ((x1 - x0) / 4, (y1 - y0) / 4);
    let mut zs: Vec<f32> = Vec::new();
    for y in y0 + qy..y1 - qy {
        for x in x0 + qx..x1 - qx {
            let z = depth.get_pixel(x, y).0[0];
            if z > 0.0 && z.is_finite() {
                zs.push(z);
            }
        }
    }
    if zs.is_empty() {
        return None;
    }
    let mid = zs.len() / 2;
    let median = *zs.select_nth_unstable_by(mid, f32::total_cmp).1;
    let band = (median * DEPTH_BAND_SHARE).max(DEPTH_BAND_MIN_M);
    Some((median - band, median + band))
}

impl Segmenter for EmbeddedSegmenter {
    fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
        Ok(self.instances(input.rgb, input.depth)?.0)
    }

    /// The detector, the fallback and one crop per person, over [`CROPS_PER_FRAME`].
    fn spacing(&self) -> usize {
        let crops = DETECTOR_COST_IN_CROPS + self.fallback.cost_in_crops() + self.last_crops as f32;
        (crops / CROPS_PER_FRAME).ceil() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covered_share_is_the_part_of_a_box_inside_the_others() {
        let b = [0.0, 0.0, 10.0, 10.0];
        assert_eq!(covered_share(&b, &[]), 0.0);
        // The left half, then the left half twice (capped by the union bound at 1).
        assert!((covered_share(&b, &[[-5.0, -5.0, 5.0, 15.0]]) - 0.5).abs() < 1e-6);
        let twice = [
            [-5.0, -5.0, 5.0, 15.0],
            [-5.0, -5.0, 5.0, 15.0],
            [0.0, 0.0, 10.0, 10.0],
        ];
        assert_eq!(covered_share(&b, &twice), 1.0);
        // A blob of two walkers side by side, one of them detected: not covered.
        let pair = [0.0, 0.0, 20.0, 10.0];
        assert!(covered_share(&pair, &[[0.0, 0.0, 10.0, 10.0]]) <= BLOB_COVERED_SHARE);
    }
}

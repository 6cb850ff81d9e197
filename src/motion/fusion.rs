//! From residual and instances to the final mask: the flow-guided mask (eqs. 3-4), the
//! instance ratio rule (eqs. 5-6) and the variants compared in the paper's tables.

use std::str::FromStr;

use super::instances::{InstanceMap, DEFAULT_MOVABLE};
use super::kmeans::{two_means, TwoMeans};
use super::rigid::Residual;
use super::MotionError;

/// The paper's r_th: an instance is moving when at least half its pixels move.
pub const DEFAULT_RATIO_THRESHOLD: f32 = 0.5;
/// Floor under the 2-means split, in pixels of residual. 2-means always splits in two,
/// even when nothing moves; a residual below ~1 px is within DIS's accuracy on static
/// texture, so it is never called motion. (Our addition to the paper; `0` disables it.)
pub const DEFAULT_MIN_RESIDUAL_PX: f32 = 1.0;
/// Dilation of the final mask: keypoints on an object's silhouette carry its motion
/// while their pixel may fall just outside a tight mask. Kept small so masks stay
/// accurate (DynaSLAM dilates by 15 px).
pub const DEFAULT_DILATION_PX: u32 = 3;

/// Which mask the core receives.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// No motion removal: the ORB-SLAM2 baseline.
    Off,
    /// Every instance of a movable class, moving or not.
    Semantic,
    /// The flow-guided mask alone.
    Flow,
    /// Movable instances whose flow ratio reaches r_th (the paper's method).
    SemanticFlow,
}

impl Variant {
    pub fn name(self) -> &'static str {
        match self {
            Variant::Off => "off",
            Variant::Semantic => "semantic",
            Variant::Flow => "flow",
            Variant::SemanticFlow => "semantic-flow",
        }
    }
    pub fn needs_instances(self) -> bool {
        matches!(self, Variant::Semantic | Variant::SemanticFlow)
    }
    pub fn needs_flow(self) -> bool {
        matches!(self, Variant::Flow | Variant::SemanticFlow)
    }
}

impl FromStr for Variant {
    type Err = MotionError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "off" => Ok(Variant::Off),
            "semantic" => Ok(Variant::Semantic),
            "flow" => Ok(Variant::Flow),
            "semantic-flow" => Ok(Variant::SemanticFlow),
            _ => Err(MotionError::Unknown {
                what: "motion-removal variant",
                value: s.to_string(),
                expected: "off, semantic, flow, semantic-flow",
            }),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct MaskConfig {
    pub variant: Variant,
    pub ratio_threshold: f32,
    /// A fixed m_th on the normalised residual instead of 2-means.
    pub fixed_threshold: Option<f32>,
    pub min_residual_px: f32,
    pub dilation_px: u32,
    pub movable_classes: Vec<String>,
}

impl Default for MaskConfig {
    fn default() -> Self {
        Self {
            variant: Variant::SemanticFlow,
            ratio_threshold: DEFAULT_RATIO_THRESHOLD,
            fixed_threshold: None,
            min_residual_px: DEFAULT_MIN_RESIDUAL_PX,
            dilation_px: DEFAULT_DILATION_PX,
            movable_classes: DEFAULT_MOVABLE.iter().map(|s| s.to_string()).collect(),
        }
    }
}

impl MaskConfig {
    pub fn is_movable(&self, class: &str) -> bool {
        self.movable_classes.iter().any(|c| c == class)
    }
}

/// The flow-guided mask M^f (1 = moving) and the split that produced it.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowMask {
    pub moving: Vec<bool>,
    pub known: Vec<bool>,
    /// Normalised split (2-means or the fixed m_th), and the normaliser in pixels.
    pub threshold: f32,
    pub max_residual_px: f32,
    pub clusters: Option<TwoMeans>,
}

/// Eqs. 3-4: normalise the residual by its maximum, split by 2-means (or `m_th`).
pub fn flow_mask(residual: &Residual, config: &MaskConfig) -> FlowMask {
    let max = residual.max();
    let known: Vec<bool> = residual.data.iter().map(|v| v.is_finite()).collect();
    if max <= 0.0 {
        return FlowMask {
            moving: vec![false; residual.data.len()],
            known,
            threshold: 1.0,
            max_residual_px: 0.0,
            clusters: None,
        };
    }
    let clusters = match config.fixed_threshold {
        Some(_) => None,
        None => two_means(residual.known().map(|v| v / max)),
    };
    let threshold = config
        .fixed_threshold
        .or(clusters.map(|c| c.threshold))
        .unwrap_or(1.0);
    let floor = config.min_residual_px / max;
    let cut = threshold.max(floor);
    let moving = residual
        .data
        .iter()
        .map(|&v| v.is_finite() && v / max > cut)
        .collect();
    FlowMask {
        moving,
        known,
        threshold,
        max_residual_px: max,
        clusters,
    }
}

/// The decision about one instance (eq. 6).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InstanceDecision {
    pub id: u16,
    pub class: String,
    pub pixels: usize,
    /// r_q over the instance's pixels with a known residual (None without flow).
    pub ratio: Option<f32>,
    pub moving: bool,
    /// Moving because the flow saw it move within the hold (see [`hold`]), not this frame.
    pub held: bool,
}

/// Builds the final mask (true = moving) for `config.variant`, plus the per-instance
/// decisions.
pub fn fuse(
    instances: Option<&InstanceMap>,
    flow: Option<&FlowMask>,
    config: &MaskConfig,
    len: usize,
) -> (Vec<bool>, Vec<InstanceDecision>) {
    let mut decisions = Vec::new();
    let mut mask = vec![false; len];
    if let Some(inst) = instances {
        let n_ids = inst
            .classes
            .keys()
            .next_back()
            .map_or(0, |&k| k as usize + 1);
        let (mut area, mut known, mut moving) = (
            vec![0usize; n_ids],
            vec![0usize; n_ids],
            vec![0usize; n_ids],
        );
        for (i, &id) in inst.ids.iter().enumerate() {
            let id = id as usize;
            if id == 0 || id >= n_ids {
                continue;
            }
            area[id] += 1;
            if let Some(f) = flow {
                if f.known[i] {
                    known[id] += 1;
                    moving[id] += usize::from(f.moving[i]);
                }
            }
        }
        let mut is_moving = vec![false; n_ids];
        for (&id, class) in &inst.classes {
            let i = id as usize;
            if area[i] == 0 {
                continue;
            }
            let movable = config.is_movable(class);
            let ratio = flow.map(|_| {
                if known[i] > 0 {
                    moving[i] as f32 / known[i] as f32
                } else {
                    0.0
                }
            });
            let decided = match config.variant {
                Variant::Semantic => movable,
                Variant::SemanticFlow => {
                    movable && ratio.is_some_and(|r| r >= config.ratio_threshold)
                }
                Variant::Off | Variant::Flow => false,
            };
            is_moving[i] = decided;
            decisions.push(InstanceDecision {
                id,
                class: class.clone(),
                pixels: area[i],
                ratio,
                moving: decided,
                held: false,
            });
        }
        if config.variant.needs_instances() {
            for (m, &id) in mask.iter_mut().zip(&inst.ids) {
                *m = is_moving.get(id as usize).copied().unwrap_or(false);
            }
        }
    }
    if config.variant == Variant::Flow {
        if let Some(f) = flow {
            mask.clone_from(&f.moving);
        }
    }
    (mask, decisions)
}

/// Overlap (intersection over union) at which an instance is taken for the one of the
/// previous frame: a walking person moves a few pixels a frame (IoU ~0.8), while a
/// seated person uncovered by a passer-by barely overlaps the passer-by's silhouette.
pub const HOLD_MIN_IOU: f32 = 0.5;

/// Keeps a movable instance moving for up to `hold_frames` frames after the flow last
/// saw it move, following it from frame to frame by overlap ([`HOLD_MIN_IOU`]).
///
/// Why: a single flow pair is blind to some motions (without depth, to a walk along the
/// epipolar lines), and one frame in which a walking person is taken for static is
/// enough to put points on them into the map.
#[derive(Debug, Clone, Default)]
pub struct Hold {
    /// The previous frame's moving instances: label per pixel (0 none, i+1 = region i).
    labels: Vec<u16>,
    /// Per region: pixel count and frames since the flow last saw it move (1 = fresh).
    regions: Vec<(usize, u16)>,
}

impl Hold {
    /// Marks held instances moving in `decisions` and `mask`, then remembers this
    /// frame's moving instances.
    pub fn apply(
        &mut self,
        instances: &InstanceMap,
        decisions: &mut [InstanceDecision],
        mask: &mut [bool],
        config: &MaskConfig,
        hold_frames: u16,
    ) {
        let len = instances.ids.len();
        if self.labels.len() != len {
            self.labels = vec![0; len];
            self.regions.clear();
        }
        let n_ids = instances
            .classes
            .keys()
            .next_back()
            .map_or(0, |&k| k as usize + 1);
        // Overlap of each current id with each previous region.
        let mut overlap = vec![vec![0usize; self.regions.len()]; n_ids];
        for (&id, &label) in instances.ids.iter().zip(&self.labels) {
            let id = id as usize;
            if id > 0 && id < n_ids && label > 0 {
                overlap[id][label as usize - 1] += 1;
            }
        }
        let mut age = vec![0u16; n_ids];
        for d in decisions.iter_mut() {
            let i = d.id as usize;
            if i >= n_ids {
                continue;
            }
            if d.moving {
                age[i] = 1;
                continue;
            }
            if !config.is_movable(&d.class) {
                continue;
            }
            let best = self
                .regions
                .iter()
                .zip(&overlap[i])
                .filter(|((_, a), _)| *a <= hold_frames)
                .map(|(&(area, a), &inter)| {
                    let union = (d.pixels + area).saturating_sub(inter).max(1);
                    (inter as f32 / union as f32, a)
                })
                .max_by(|x, y| x.0.total_cmp(&y.0));
            if let Some((iou, a)) = best {
                if iou >= HOLD_MIN_IOU {
                    d.moving = true;
                    d.held = true;
                    age[i] = a + 1;
                }
            }
        }
        // Remember this frame's moving instances as the next frame's regions.
        let mut region_of = vec![0u16; n_ids];
        self.regions.clear();
        for d in decisions
            .iter()
            .filter(|d| d.moving && (d.id as usize) < n_ids)
        {
            self.regions.push((d.pixels, age[d.id as usize].max(1)));
            region_of[d.id as usize] = self.regions.len() as u16;
        }
        for ((label, m), &id) in self
            .labels
            .iter_mut()
            .zip(mask.iter_mut())
            .zip(&instances.ids)
        {
            *label = region_of.get(id as usize).copied().unwrap_or(0);
            *m |= *label > 0;
        }
    }
}

/// Square dilation by `r` pixels (separable running maximum).
pub fn dilate(mask: &[bool], width: u32, height: u32, r: u32) -> Vec<bool> {
    if r == 0 {
        return mask.to_vec();
    }
    let (w, h, r) = (width as usize, height as usize, r as usize);
    let run = |src: &[bool],
               dst: &mut [bool],
               len: usize,
               stride: usize,
               lines: usize,
               line_stride: usize| {
        for l in 0..lines {
            let base = l * line_stride;
            // Distance to the nearest set pixel to the left, then to the right.
            let mut last: Option<usize> = None;
            for i in 0..len {
                if src[base + i * stride] {
                    last = Some(i);
                }
                dst[base + i * stride] = last.is_some_and(|j| i - j <= r);
            }
            last = None;
            for i in (0..len).rev() {
                if src[base + i * stride] {
                    last = Some(i);
                }
                if last.is_some_and(|j| j - i <= r) {
                    dst[base + i * stride] = true;
                }
            }
        }
    };
    let mut tmp = vec![false; w * h];
    run(mask, &mut tmp, w, 1, h, w);
    let mut out = vec![false; w * h];
    run(&tmp, &mut out, h, w, w, 1);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_people() -> InstanceMap {
        // 10x4 image: person 1 on columns 0-3, person 2 on columns 5-8, chair column 9.
        let mut m = InstanceMap::empty(10, 4);
        m.add("person", |x, _| x < 4, [0, 0, 10, 4]);
        m.add("person", |x, _| (5..9).contains(&x), [0, 0, 10, 4]);
        m.add("chair", |x, _| x == 9, [0, 0, 10, 4]);
        m
    }

    fn flow_with(moving_cols: impl Fn(u32, u32) -> bool) -> FlowMask {
        let moving: Vec<bool> = (0..40).map(|i| moving_cols(i % 10, i / 10)).collect();
        FlowMask {
            moving,
            known: vec![true; 40],
            threshold: 0.5,
            max_residual_px: 5.0,
            clusters: None,
        }
    }

    /// 20x4 image: a person on columns `c..c + 4`, a seated person on 14..18 and a chair
    /// on column 19.
    fn walker_at(c: u32) -> InstanceMap {
        let mut m = InstanceMap::empty(20, 4);
        m.add("person", |x, _| (c..c + 4).contains(&x), [0, 0, 20, 4]);
        m.add("person", |x, _| (14..18).contains(&x), [0, 0, 20, 4]);
        m.add("chair", |x, _| x == 19, [0, 0, 20, 4]);
        m
    }

    /// One frame through fuse and the hold; the flow sees `fresh` columns moving.
    fn held_frame(hold: &mut Hold, c: u32, fresh: impl Fn(u32) -> bool) -> Vec<InstanceDecision> {
        let inst = walker_at(c);
        let flow = FlowMask {
            moving: (0..80).map(|i| fresh(i % 20)).collect(),
            known: vec![true; 80],
            threshold: 0.5,
            max_residual_px: 5.0,
            clusters: None,
        };
        let cfg = MaskConfig::default();
        let (mut mask, mut dec) = fuse(Some(&inst), Some(&flow), &cfg, 80);
        hold.apply(&inst, &mut dec, &mut mask, &cfg, 3);
        for (i, &id) in inst.ids.iter().enumerate() {
            let moving = dec.iter().any(|d| d.id == id && d.moving);
            assert_eq!(
                mask[i],
                id > 0 && moving,
                "mask and decisions disagree at {i}"
            );
        }
        dec
    }

    #[test]
    fn a_walker_the_flow_stops_seeing_is_held_for_the_hold_then_released() {
        let mut hold = Hold::default();
        // Frame 0: the flow sees the walker (columns 0-3) and the chair move.
        let d = held_frame(&mut hold, 0, |x| x < 4 || x == 19);
        assert!(d[0].moving && !d[0].held);
        // Frames 1-3: the walker steps one column a frame (IoU 0.6), the flow sees nothing.
        for c in 1..=3 {
            let d = held_frame(&mut hold, c, |_| false);
            assert!(d[0].moving && d[0].held, "frame {c}: walker held");
            assert!(
                !d[1].moving,
                "frame {c}: the seated person was never seen moving"
            );
            assert!(
                !d[2].moving,
                "frame {c}: chairs are not movable, so never held"
            );
        }
        // Frame 4: three frames without fresh evidence are the hold: released.
        let d = held_frame(&mut hold, 4, |_| false);
        assert!(!d[0].moving);
        // Fresh evidence starts a new hold; a jump to a new place (IoU 0) is not followed.
        held_frame(&mut hold, 4, |x| (4..8).contains(&x));
        let d = held_frame(&mut hold, 9, |_| false);
        assert!(!d[0].moving, "no overlap with the last moving silhouette");
    }

    #[test]
    fn ratio_rule_at_the_threshold() {
        let inst = two_people();
        // Person 1: exactly half its pixels moving (r = 0.5 -> moving, as r >= r_th).
        // Person 2: 3 of 16 moving (r < 0.5 -> static). Chair moves but is not movable.
        let flow = flow_with(|x, y| (x < 2) || (x == 5 && y < 3) || x == 9);
        let cfg = MaskConfig::default();
        let (mask, dec) = fuse(Some(&inst), Some(&flow), &cfg, 40);
        assert_eq!(dec[0].ratio, Some(0.5));
        assert!(dec[0].moving);
        assert!(!dec[1].moving);
        assert!(!dec[2].moving, "chairs are not in the movable set");
        // The whole first instance is masked (not only its moving pixels).
        assert!((0..4).all(|x| mask[x] && mask[30 + x]));
        assert!(!mask[5] && !mask[9]);
    }

    #[test]
    fn variants() {
        let inst = two_people();
        let flow = flow_with(|x, _| x == 9);
        let mut cfg = MaskConfig {
            variant: Variant::Semantic,
            ..MaskConfig::default()
        };
        let (mask, _) = fuse(Some(&inst), Some(&flow), &cfg, 40);
        assert_eq!(mask.iter().filter(|&&m| m).count(), 32);
        cfg.variant = Variant::Flow;
        let (mask, _) = fuse(Some(&inst), Some(&flow), &cfg, 40);
        assert_eq!(mask.iter().filter(|&&m| m).count(), 4);
        cfg.variant = Variant::Off;
        let (mask, _) = fuse(Some(&inst), Some(&flow), &cfg, 40);
        assert!(mask.iter().all(|&m| !m));
    }

    #[test]
    fn flow_mask_floor_keeps_noise_static() {
        // Only sub-pixel noise: 2-means splits it, the 1 px floor rejects the split.
        let res = Residual {
            width: 10,
            height: 1,
            data: vec![0.1, 0.2, 0.1, 0.3, 0.9, 0.8, 0.1, 0.2, f32::NAN, 0.1],
        };
        let fm = flow_mask(&res, &MaskConfig::default());
        assert!(fm.moving.iter().all(|&m| !m));
        assert!(!fm.known[8]);
        let res = Residual {
            width: 4,
            height: 1,
            data: vec![0.2, 0.3, 6.0, 5.5],
        };
        let fm = flow_mask(&res, &MaskConfig::default());
        assert_eq!(fm.moving, vec![false, false, true, true]);
    }

    #[test]
    fn dilation_grows_by_r() {
        let mut m = vec![false; 49];
        m[24] = true; // centre of 7x7
        let d = dilate(&m, 7, 7, 2);
        assert_eq!(d.iter().filter(|&&v| v).count(), 25);
        assert!(d[8] && !d[0]);
    }
}

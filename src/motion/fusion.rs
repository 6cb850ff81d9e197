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
/// Multiples of the static scene's residual spread (1.4826 MAD, a robust sigma) above
/// its median at which a residual is motion whatever the 2-means split says. Why: the
/// paper's split is made on the residual normalised by its maximum, so one large mover
/// near the camera (30 px of residual) pulls the split above a second, farther walker
/// (3-5 px) and hides it. Anchored on the static scene's own noise, the split can only be
/// lowered to what the static scene cannot produce; with nothing moving, 2-means splits
/// the noise below this anchor and decides as before. 4 sigma leaves 1 static pixel in
/// ~16k for Gaussian noise; the residual's heavy tails (depth edges) stay well under r_th.
pub const DEFAULT_NOISE_SIGMAS: f32 = 4.0;
/// MAD to a Gaussian's standard deviation.
/// A normal distribution's sigma over its median absolute deviation.
pub(super) const MAD_TO_SIGMA: f64 = 1.4826;

/// The median of `v` (reorders it), `None` when empty.
pub(super) fn median(v: &mut [f32]) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, f32::total_cmp).1)
}
/// Every n-th pixel enters the noise estimate (a median of ~20k samples at 640x480).
const NOISE_SAMPLE_STEP: usize = 16;

/// Width of the band in which DIS's flow carries a mover's motion across an occlusion
/// boundary (its 8 px patches plus the variational smoothing: 10-20 px seen on the
/// synthetic walking rooms). Within this band of another movable instance, an
/// instance's pixels say nothing about its own motion: the slivers of a seated person
/// seen between a passer-by's legs take the legs' flow. (Into the background, a fast
/// mover drags the halo as far again as it moves: [`FlowMask::halo_px`].)
pub const FLOW_HALO_PX: u32 = 16;
/// Share of an instance's known pixels that must lie outside the halo band for its
/// ratio to be its own; below it the ratio over all its pixels is reported, marked
/// `contested`: the paper's rule uses it, the instance tracks do not.
pub const MIN_CLEAN_SHARE: f32 = 0.25;
/// Share of an instance's pixels that must have a known residual for its ratio to be
/// evidence. Why: the few pixels of an object seen in both frames of the pair when most
/// of it was hidden at the other frame (uncovered by a passer-by, brought into view by a
/// camera roll) lie on the boundary of what was hidden, where DIS's patches straddle it
/// and the flow is the occluder's: on `walking_rpy` a seated person re-entering the view
/// beside a walker read r_q 0.5-1.0 from 8-750 known pixels of 500-11000 (2-27%), while
/// walkers in view have 30% or more known in 95% of their frames. Below it a contested
/// ratio is unknown and a track's history decides; an uncontested one stands (a walker
/// entering the view has few known pixels too, and they are its own).
pub const MIN_KNOWN_SHARE: f32 = 0.3;
/// Bound on the halo band (a frame-wide failure of the motion estimate is not a mover).
pub const FLOW_HALO_MAX_PX: u32 = 64;
/// The movers' displacement in the halo: this quantile of the residual over the moving
/// pixels (the fast end of the movers, not the single fastest pixel).
const HALO_QUANTILE: f64 = 0.9;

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
    /// Noise anchor of the split in robust sigmas ([`DEFAULT_NOISE_SIGMAS`]; 0 = off).
    pub noise_sigmas: f32,
    /// Mask movers of unknown class found by the flow alone (see [`super::tracks`]).
    pub unknown_movers: bool,
    /// Full-resolution pixels per pixel of the images the decision runs on (see
    /// `motion::scale`; set by `MotionRemoval::with_downscale`): the pixel constants
    /// (halo, clearances, cells) are full-resolution pixels, divided by it.
    pub pixel: u32,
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
            noise_sigmas: DEFAULT_NOISE_SIGMAS,
            unknown_movers: true,
            pixel: 1,
        }
    }
}

impl MaskConfig {
    pub fn is_movable(&self, class: &str) -> bool {
        self.movable_classes.iter().any(|c| c == class)
    }

    /// `px` full-resolution pixels in pixels of the working image (at least 1).
    pub fn working_px(&self, px: u32) -> u32 {
        px.div_ceil(self.pixel.max(1)).max(1)
    }

    /// Every n-th pixel of the working image for the noise and halo estimates: the same
    /// sample count as [`NOISE_SAMPLE_STEP`] at full resolution.
    fn sample_step(&self) -> usize {
        let area = (self.pixel.max(1) * self.pixel.max(1)) as usize;
        (NOISE_SAMPLE_STEP / area).max(1)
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
    /// The cut applied, in pixels of residual (after the noise anchor and the floor).
    pub cut_px: f32,
    /// How far the flow carries the movers' motion into their neighbours:
    /// [`FLOW_HALO_PX`] plus the movers' residual ([`HALO_QUANTILE`]), at most
    /// [`FLOW_HALO_MAX_PX`].
    pub halo_px: u32,
    /// Per pixel, the depth change per frame (metres; see
    /// [`super::rigid::RigidResidual::depth_change`]); RGB-D only.
    pub depth_change: Option<Vec<f32>>,
}

/// [`FlowMask::halo_px`] of a residual (full-resolution pixels) and its moving pixels,
/// in working pixels: DIS's own band ([`FLOW_HALO_PX`]) stays as it is, its patches
/// having a fixed size in pixels of the image it ran on; the movers' displacement is
/// converted.
fn halo(residual: &Residual, moving: &[bool], config: &MaskConfig) -> u32 {
    let mut v: Vec<f32> = residual
        .data
        .iter()
        .zip(moving)
        .step_by(config.sample_step())
        .filter(|&(_, &m)| m)
        .map(|(&r, _)| r)
        .collect();
    if v.is_empty() {
        return FLOW_HALO_PX;
    }
    let k = ((v.len() - 1) as f64 * HALO_QUANTILE) as usize;
    let fast = *v.select_nth_unstable_by(k, f32::total_cmp).1;
    (FLOW_HALO_PX + (fast.max(0.0).ceil() as u32).div_ceil(config.pixel.max(1)))
        .min(FLOW_HALO_MAX_PX)
}

/// Median + `sigmas` robust sigmas of the residual over the pixels `exclude` leaves
/// (those that can be static), in pixels; `None` without samples.
pub fn noise_anchor(
    residual: &Residual,
    exclude: Option<&[bool]>,
    sigmas: f32,
    step: usize,
) -> Option<f32> {
    let mut v: Vec<f32> = residual
        .data
        .iter()
        .enumerate()
        .step_by(step.max(1))
        .filter(|&(i, r)| r.is_finite() && exclude.is_none_or(|e| e.get(i) != Some(&true)))
        .map(|(_, &r)| r)
        .collect();
    if v.len() < 2 {
        return None;
    }
    let centre = median(&mut v)?;
    for x in &mut v {
        *x = (*x - centre).abs();
    }
    let mad = median(&mut v)?;
    Some(centre + sigmas * MAD_TO_SIGMA as f32 * mad)
}

/// Eqs. 3-4: normalise the residual by its maximum, split by 2-means (or `m_th`); the
/// split is lowered to the static scene's noise anchor ([`DEFAULT_NOISE_SIGMAS`]) where
/// it lies above it, and never below `min_residual_px`. `exclude` marks pixels that may
/// move (movable instances), left out of the noise estimate.
pub fn flow_mask(residual: &Residual, config: &MaskConfig, exclude: Option<&[bool]>) -> FlowMask {
    let max = residual.max();
    let known: Vec<bool> = residual.data.iter().map(|v| v.is_finite()).collect();
    if max <= 0.0 {
        return FlowMask {
            moving: vec![false; residual.data.len()],
            known,
            threshold: 1.0,
            max_residual_px: 0.0,
            clusters: None,
            cut_px: 0.0,
            halo_px: FLOW_HALO_PX,
            depth_change: None,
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
    let mut cut_px = threshold * max;
    if config.noise_sigmas > 0.0 && config.fixed_threshold.is_none() {
        if let Some(anchor) =
            noise_anchor(residual, exclude, config.noise_sigmas, config.sample_step())
        {
            cut_px = cut_px.min(anchor);
        }
    }
    let cut_px = cut_px.max(config.min_residual_px);
    let moving: Vec<bool> = residual
        .data
        .iter()
        .map(|&v| v.is_finite() && v > cut_px)
        .collect();
    FlowMask {
        halo_px: halo(residual, &moving, config),
        depth_change: None,
        moving,
        known,
        threshold,
        max_residual_px: max,
        clusters,
        cut_px,
    }
}

/// Why an instance is in the mask (or would be).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Decided on this frame's detection and flow (the paper's rule).
    #[default]
    Detected,
    /// Detected, static in this frame's flow, moving by its track's history.
    Held,
    /// Detected, static in this frame's flow, its depth changing (RGB-D: a person rising
    /// from a chair, a walker coming straight at the camera; see `motion::tracks`).
    Depth,
    /// Not detected this frame: the track's last mask carried by the flow.
    Carried,
    /// An instance of a class outside the movable set (a pushed box, a rolled chair),
    /// masked by its track once the flow has shown it moving for more than one frame.
    Moved,
    /// Found by the flow alone, outside every movable instance.
    Unknown,
    /// The moving cluster around a masked mover, beyond what its instance mask covers.
    Extended,
}

/// The decision about one instance (eq. 6).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InstanceDecision {
    pub id: u16,
    pub class: String,
    pub pixels: usize,
    /// Pixels with a known residual: seen in both frames of the flow pair, with depth.
    pub known: usize,
    /// r_q over the instance's pixels with a known residual (None without flow, or when
    /// contested with too few known pixels: [`MIN_KNOWN_SHARE`]).
    pub ratio: Option<f32>,
    pub moving: bool,
    pub source: Source,
    /// A low-confidence detection (see `InstanceMap::tentative`).
    pub tentative: bool,
    /// `ratio` comes from pixels in the halo band where the instance touches another
    /// movable one ([`FlowMask::halo_px`]): too few of its own to judge it by.
    pub contested: bool,
    /// The track the decision was made on (see [`super::tracks`]).
    pub track: Option<u32>,
    /// The track's moving probability after this frame.
    pub p_moving: Option<f32>,
    /// Median depth change per frame over the instance's pixels (metres; RGB-D, with
    /// [`MIN_DEPTH_CHANGE_SHARE`] of its pixels known; see `motion::tracks`).
    pub depth_change_m: Option<f32>,
}

/// Share of an instance's pixels with a known depth change for its median to count: a
/// mover's wake and its occluders leave the rest unknown.
pub const MIN_DEPTH_CHANGE_SHARE: f32 = 0.3;
/// Fewest pixels with a known depth change for the median to count (full-resolution
/// pixels): a sliver of a seated person coming out from behind a passer-by (200-300 px
/// on walking_varied s200) has medians of +-5 mm a frame, its edge pixels' noise.
pub const MIN_DEPTH_CHANGE_PX: u32 = 1000;

/// The median of an instance's depth changes, when enough of its `area` has one.
fn median_change(changes: &mut [f32], area: usize, min_px: usize) -> Option<f32> {
    if changes.len() < min_px.max(1)
        || (changes.len() as f32) < MIN_DEPTH_CHANGE_SHARE * area as f32
    {
        return None;
    }
    median(changes)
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
        // Known and moving pixels per id: all of them, and those outside the halo band
        // where two movable instances touch (their own motion, not a neighbour's).
        let (mut area, mut known, mut moving, mut clean_known, mut clean_moving) = (
            vec![0usize; n_ids],
            vec![0usize; n_ids],
            vec![0usize; n_ids],
            vec![0usize; n_ids],
            vec![0usize; n_ids],
        );
        let contested = flow.and_then(|f| contact_band(inst, config, f.halo_px));
        let depth_change = flow.and_then(|f| f.depth_change.as_deref());
        let min_change_px =
            (MIN_DEPTH_CHANGE_PX / (config.pixel.max(1) * config.pixel.max(1))) as usize;
        let mut changes = vec![Vec::new(); if depth_change.is_some() { n_ids } else { 0 }];
        for (i, &id) in inst.ids.iter().enumerate() {
            let id = id as usize;
            if id == 0 || id >= n_ids {
                continue;
            }
            area[id] += 1;
            if let Some(dz) = depth_change.map(|d| d[i]).filter(|z| z.is_finite()) {
                changes[id].push(dz);
            }
            if let Some(f) = flow {
                if f.known[i] {
                    let m = usize::from(f.moving[i]);
                    known[id] += 1;
                    moving[id] += m;
                    if !contested.as_ref().is_some_and(|c| c[i]) {
                        clean_known[id] += 1;
                        clean_moving[id] += m;
                    }
                }
            }
        }
        let mut is_moving = vec![false; n_ids];
        for (&id, class) in &inst.classes {
            let i = id as usize;
            if area[i] == 0 {
                continue;
            }
            // A tentative detection decides nothing alone (the tracks may take it up).
            let movable = config.is_movable(class) && !inst.tentative.contains(&id);
            let clean = (clean_known[i] > 0
                && clean_known[i] as f32 >= MIN_CLEAN_SHARE * known[i] as f32)
                .then(|| clean_moving[i] as f32 / clean_known[i] as f32);
            let full = (known[i] > 0).then(|| moving[i] as f32 / known[i] as f32);
            let contested = flow.is_some() && clean.is_none() && full.is_some();
            let supported = known[i] as f32 >= MIN_KNOWN_SHARE * area[i] as f32;
            let ratio = flow.and(clean.or(full.filter(|_| supported || !contested)));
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
                known: known[i],
                ratio,
                moving: decided,
                source: Source::Detected,
                tentative: inst.tentative.contains(&id),
                contested,
                track: None,
                p_moving: None,
                depth_change_m: changes
                    .get_mut(i)
                    .and_then(|c| median_change(c, area[i], min_change_px)),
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

/// Pixels of an instance within `r` of another, movable instance (see [`FLOW_HALO_PX`]):
/// the flow there may carry the other's motion, touching or not. Instances of any class
/// are judged (the tracks mask any instance the flow shows moving, a chair beside a
/// walker must not be one), only movable ones cast the band. `None` when no movable
/// instance has another beside it.
pub fn contact_band(inst: &InstanceMap, config: &MaskConfig, r: u32) -> Option<Vec<bool>> {
    let (w, h) = (inst.width as usize, inst.height as usize);
    if inst.ids.len() != w * h {
        return None;
    }
    let n_ids = inst
        .classes
        .keys()
        .next_back()
        .map_or(0, |&k| k as usize + 1);
    let mut movable = vec![false; n_ids];
    for (&id, c) in &inst.classes {
        movable[id as usize] = config.is_movable(c);
    }
    if !movable.contains(&true) || inst.classes.len() < 2 {
        return None;
    }
    let is_movable = |id: u16| movable.get(id as usize).copied().unwrap_or(false);
    // Bounding box of each movable instance (a dense table: this runs on every pixel).
    let mut boxes: Vec<Option<[usize; 4]>> = vec![None; n_ids];
    for (y, row) in inst.ids.chunks_exact(w).enumerate() {
        for (x, &id) in row.iter().enumerate() {
            if is_movable(id) {
                let b = boxes[id as usize].get_or_insert([x, y, x, y]);
                *b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
            }
        }
    }
    let r = r as usize;
    let mut band = vec![false; w * h];
    for (id, b) in boxes
        .iter()
        .enumerate()
        .filter_map(|(id, b)| Some((id as u16, (*b)?)))
    {
        // The instance dilated by r inside its box grown by r.
        let (x0, y0) = (b[0].saturating_sub(r), b[1].saturating_sub(r));
        let (x1, y1) = ((b[2] + r).min(w - 1), (b[3] + r).min(h - 1));
        let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut local = vec![false; bw * bh];
        for (yy, dst) in local.chunks_exact_mut(bw).enumerate() {
            let start = (y0 + yy) * w + x0;
            for (d, &src) in dst.iter_mut().zip(&inst.ids[start..start + bw]) {
                *d = src == id;
            }
        }
        let grown = dilate(&local, bw as u32, bh as u32, r as u32);
        for (yy, g_row) in grown.chunks_exact(bw).enumerate() {
            let start = (y0 + yy) * w + x0;
            for (xx, _) in g_row.iter().enumerate().filter(|(_, &g)| g) {
                let other = inst.ids[start + xx];
                if other != id && other != 0 {
                    band[start + xx] = true;
                }
            }
        }
    }
    Some(band)
}

/// Square dilation by `r` pixels (separable running maximum).
///
/// Each pass keeps, per row or per column, the distance to the last set pixel, capped
/// at `r + 1`: a branch-free update the compiler vectorises (the mask thread dilates
/// full frames several times per frame).
pub fn dilate(mask: &[bool], width: u32, height: u32, r: u32) -> Vec<bool> {
    if r == 0 {
        return mask.to_vec();
    }
    let (w, h) = (width as usize, height as usize);
    let cap = r.saturating_add(1);
    let step = |d: u32, set: bool| if set { 0 } else { (d + 1).min(cap) };
    // Rows: distance to the nearest set pixel to the left, then to the right.
    let mut tmp = vec![false; w * h];
    for (src, dst) in mask.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
        if !src.contains(&true) {
            continue;
        }
        let mut d = cap;
        for (s, o) in src.iter().zip(dst.iter_mut()) {
            d = step(d, *s);
            *o = d <= r;
        }
        d = cap;
        for (s, o) in src.iter().zip(dst.iter_mut()).rev() {
            d = step(d, *s);
            *o |= d <= r;
        }
    }
    // Columns, a row at a time (a strided column walk misses the cache on every pixel):
    // per column the rows since the last set one above, then below.
    let mut out = vec![false; w * h];
    let mut near = vec![cap; w];
    for (src, dst) in tmp.chunks_exact(w).zip(out.chunks_exact_mut(w)) {
        for ((s, o), d) in src.iter().zip(dst.iter_mut()).zip(near.iter_mut()) {
            *d = step(*d, *s);
            *o = *d <= r;
        }
    }
    near.fill(cap);
    for (src, dst) in tmp.chunks_exact(w).zip(out.chunks_exact_mut(w)).rev() {
        for ((s, o), d) in src.iter().zip(dst.iter_mut()).zip(near.iter_mut()) {
            *d = step(*d, *s);
            *o |= *d <= r;
        }
    }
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
            cut_px: 2.5,
            halo_px: FLOW_HALO_PX,
            depth_change: None,
        }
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
        let fm = flow_mask(&res, &MaskConfig::default(), None);
        assert!(fm.moving.iter().all(|&m| !m));
        assert!(!fm.known[8]);
        let res = Residual {
            width: 4,
            height: 1,
            data: vec![0.2, 0.3, 6.0, 5.5],
        };
        let fm = flow_mask(&res, &MaskConfig::default(), None);
        assert_eq!(fm.moving, vec![false, false, true, true]);
    }

    #[test]
    fn one_big_mover_does_not_hide_another() {
        // 100x100 residual: static noise 0.1-0.5 px, a near walker at 30 px on rows
        // 0-29, a far walker at 3 px on rows 90-94.
        let data: Vec<f32> = (0..10_000)
            .map(|i| match i / 100 {
                0..=29 => 30.0,
                90..=94 => 3.0,
                _ => 0.1 + 0.4 * ((i * 37 % 101) as f32 / 100.0),
            })
            .collect();
        let res = Residual {
            width: 100,
            height: 100,
            data,
        };
        let far = |fm: &FlowMask| (9000..9500).filter(|&i| fm.moving[i]).count();
        let plain = MaskConfig {
            noise_sigmas: 0.0,
            ..MaskConfig::default()
        };
        let fm = flow_mask(&res, &plain, None);
        assert_eq!(
            far(&fm),
            0,
            "max-normalised 2-means: the far walker is hidden"
        );
        let fm = flow_mask(&res, &MaskConfig::default(), None);
        assert_eq!(far(&fm), 500, "anchored on the static noise: seen");
        assert!(fm.cut_px >= 1.0 && fm.cut_px < 3.0, "{}", fm.cut_px);
        let static_moving = (3000..9000).filter(|&i| fm.moving[i]).count();
        assert_eq!(static_moving, 0);
    }

    #[test]
    fn a_contested_ratio_needs_known_pixels() {
        // 60x10 image: a walker on columns 0-19, a person beside it on columns 20-29 (all
        // within the walker's halo band), a lone person on columns 45-54.
        let (w, h) = (60u32, 10u32);
        let mut inst = InstanceMap::empty(w, h);
        let full = [0, 0, w, h];
        inst.add("person", |x, _| x < 20, full);
        inst.add("person", |x, _| (20..30).contains(&x), full);
        inst.add("person", |x, _| (45..55).contains(&x), full);
        // Only `seen` columns of the two persons have a known residual (the rest was out
        // of the other frame's view), and those are moving, as the walker is.
        let flow = |seen: u32| {
            let known: Vec<bool> = (0..w * h)
                .map(|i| {
                    let x = i % w;
                    x < 20 || (20..20 + seen).contains(&x) || (45..45 + seen).contains(&x)
                })
                .collect();
            FlowMask {
                moving: known.clone(),
                known,
                threshold: 0.5,
                max_residual_px: 5.0,
                clusters: None,
                cut_px: 2.5,
                halo_px: FLOW_HALO_PX,
                depth_change: None,
            }
        };
        let cfg = MaskConfig::default();
        let len = (w * h) as usize;
        // 2 of 10 columns known: the neighbour's ratio is no evidence, the lone one's is.
        let (_, dec) = fuse(Some(&inst), Some(&flow(2)), &cfg, len);
        assert!(dec[0].moving);
        assert!(dec[1].contested);
        assert_eq!(dec[1].ratio, None);
        assert!(!dec[1].moving);
        assert!(!dec[2].contested);
        assert_eq!(dec[2].ratio, Some(1.0));
        assert!(dec[2].moving);
        assert_eq!(dec[1].known, 20);
        // 4 of 10 known: the contested ratio stands (the paper's rule decides).
        let (_, dec) = fuse(Some(&inst), Some(&flow(4)), &cfg, len);
        assert_eq!(dec[1].ratio, Some(1.0));
        assert!(dec[1].moving);
    }

    #[test]
    fn dilation_grows_by_r() {
        let mut m = vec![false; 49];
        m[24] = true; // centre of 7x7
        let d = dilate(&m, 7, 7, 2);
        assert_eq!(d.iter().filter(|&&v| v).count(), 25);
        assert!(d[8] && !d[0]);
    }

    #[test]
    fn dilation_is_the_square_neighbourhood_maximum() {
        // Against the definition, on a pseudo-random sparse mask with set pixels on the
        // borders (a 31x17 frame, radii 1 to 4).
        let (w, h) = (31usize, 17usize);
        let mut state = 12345u32;
        let m: Vec<bool> = (0..w * h)
            .map(|_| {
                state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                (state >> 16).is_multiple_of(23)
            })
            .collect();
        for r in 1..=4usize {
            let d = dilate(&m, w as u32, h as u32, r as u32);
            for y in 0..h {
                for x in 0..w {
                    let expected = (y.saturating_sub(r)..=(y + r).min(h - 1)).any(|yy| {
                        (x.saturating_sub(r)..=(x + r).min(w - 1)).any(|xx| m[yy * w + xx])
                    });
                    assert_eq!(d[y * w + x], expected, "r {r} at ({x}, {y})");
                }
            }
        }
    }
}

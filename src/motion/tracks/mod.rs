//! Instance tracks: the mask decision made on an object followed over time, not on one
//! frame's flow pair.
//!
//! Why: a single flow pair is blind at times to a walker who is plainly walking (a pause,
//! a turn, a walk along the camera's own rigid flow, a walk along the epipolar lines
//! without depth), and the detector misses people for runs of frames on real video. One
//! frame in which a walker is taken for static, or not detected at all, is enough to put
//! points on them into the map. So every instance is followed from frame to frame and
//! the decision is the track's:
//!
//! - **Association** by mask IoU after warping the previous frame's track masks by the
//!   optical flow ([`TRACK_MIN_IOU`]): a fast mover overlaps its own warped silhouette,
//!   while a seated person uncovered by a passer-by barely overlaps the passer-by's.
//! - **Moving probability** as clamped log-odds (a binary Bayes filter, as occupancy
//!   grids keep theirs): every frame with a known ratio r_q adds evidence, strong for
//!   r_q >= r_th (the paper's rule), weak and per second for r_q < r_th. Why Bayes with
//!   clamps rather than a plain counter: the clamp at [`LOG_ODDS_MAX`] turns "moved for a
//!   long time" into a bounded memory, and the per-second static rate makes the release
//!   time ([`DEFAULT_RELEASE_S`]) a property of time, not of the frame rate. A track is
//!   masked in a frame when r_q >= r_th there (the paper's decision, unchanged) or when
//!   its probability is above one half.
//! - **Missed detections** (Dynamic-SLAM's compensation): a moving track the detector
//!   does not report is carried forward by the flow for up to
//!   [`DEFAULT_MAX_CARRY_FRAMES`] frames, while the residual inside the carried mask
//!   still says moving ([`CARRY_MIN_RATIO`]), counted on the pixels no other instance
//!   covers (a passer-by in front moves with the passer-by).
//! - **Occlusion**: a still track with nothing left in view is remembered for
//!   [`OCCLUDED_MEMORY_S`] by the box it was last seen whole in, and a detection no track
//!   took inside that box continues it: a seated person uncovered by a passer-by keeps
//!   its still history instead of starting a new track that the passer-by's flow decides.
//!   The box serves also while a sliver of it is in view (its warped mask drifts off with
//!   the halo), and a lost still track takes only static evidence from its warped mask.
//! - **Movers hidden by a passer-by**: a moving track that goes undetected while most
//!   of its warped mask lies on another instance remembers that instance as its occluder
//!   (and keeps its history for [`OCCLUDED_MEMORY_S`]); a new detection of its class
//!   that comes out beside the occluder at the track's depth continues it. A walker
//!   passing behind the near one comes out still a walker (on walking_varied it came out
//!   as a new track, contested by the near walker's halo, for up to 23 frames); metric
//!   depth only, the guard that keeps a seated person uncovered by the same passer-by
//!   from taking a walker's history.
//! - **Movers of unknown class**: large, compact, textured regions of the moving cluster
//!   outside every movable or masked instance become tracks of class [`UNKNOWN_CLASS`], masked once
//!   they have persisted [`UNKNOWN_CONFIRM_FRAMES`] frames (a pushed chair, a carried box,
//!   a door). The guards keep static rooms clean: texture-less walls (flow there is a
//!   guess), depth holes (no residual), occlusion boundaries (thin: removed by an
//!   opening) and a frame-wide failure of the motion estimate (too large).
//! - **Instances of other classes** (a box or a chair in an instance folder that names
//!   every object's class): no single frame's ratio masks them, as the paper's rule does
//!   only for movable classes, but their tracks do once two frames have shown them moving
//!   (the prior's latch), and a long still history does not delay that (their log-odds
//!   never fall below the prior: `Source::Moved`). A chair beside a walker takes no
//!   evidence from the walker's halo (`fusion::contact_band` covers every class).
//! - **Movers cut short**: a masked track grows through the moving cluster's cells at its
//!   own depth, where the segmentation stopped short of the body the flow sees move (see
//!   `extend_movers`); the flow's halo behind a mover lies at another depth.

use std::collections::BTreeMap;

use image::GrayImage;

use super::flow::FlowField;
use super::fusion::{dilate, FlowMask, InstanceDecision, MaskConfig, Source};
use super::instances::InstanceMap;
use crate::dataset::DepthImage;

mod extend;
mod extent;
mod unknown;
mod update;

use extent::Extent;

/// IoU between an instance and a track's flow-warped mask at which they are the same
/// object. Detections of one walker in consecutive frames overlap at 0.6-0.9 after the
/// warp (segmentation jitter, limbs); 0.3 tolerates that and a partial occlusion, while
/// a neighbour's warped silhouette rarely covers a third of another person.
pub const TRACK_MIN_IOU: f32 = 0.3;
/// Share of the smaller of an instance and a warped track that must lie in the other for
/// them to be associated when their IoU is too low: an object nearly hidden by a
/// passer-by (a sliver of 20 px) and the same object uncovered again (2000 px).
pub const TRACK_MIN_CONTAINMENT: f32 = 0.8;
/// Default time a track that has moved stays masked while the flow shows it static: a
/// person who pauses (to look, to turn, to wait) for a second or two is still a walker.
/// Holding a paused person costs the map a few static points; releasing a walker too
/// early puts points on them into it (on `walking_varied`, pauses of 0.5-1.5 s: 1 s
/// left runs of up to 35 unmasked frames, 2 s none).
pub const DEFAULT_RELEASE_S: f64 = 2.0;
/// Log-odds added by a frame with r_q >= r_th.
pub const LOG_ODDS_MOVING_STEP: f32 = 2.0;
/// Log-odds of a new track: two frames at r_q >= r_th within a short time are needed to
/// latch it (one frame still masks it in that frame, by the paper's rule), so that one
/// noisy frame of a seated person does not mask them for a second.
pub const LOG_ODDS_PRIOR: f32 = -1.5 * LOG_ODDS_MOVING_STEP;
/// Frames of its own evidence after which a track's contested frames (see
/// [`super::fusion::MIN_CLEAN_SHARE`]) are decided by its history; before, by the
/// paper's rule. Contested ratios never enter the moving probability.
pub const MIN_CLEAN_HISTORY: u16 = 3;
/// Frames a track keeps its last frame decision while its ratio is unknown (too few
/// known pixels: [`super::fusion::MIN_KNOWN_SHARE`]). Why: a walker coming out from
/// behind another, masked by the paper's rule on contested frames that its track takes
/// no evidence from, has a frame or two with its visible part unseen in the partner
/// frame; with no evidence either way, the last decision is the better guess. As long as
/// the longest run of misses the masks issue tolerates.
pub const UNKNOWN_RATIO_HOLD_FRAMES: u16 = 3;
/// Clamp of the log-odds: the memory of a long walk. Static evidence arrives at
/// `LOG_ODDS_MAX / release_s` per second, so a saturated track is released after
/// `release_s` seconds of sustained static flow.
pub const LOG_ODDS_MAX: f32 = 3.0 * LOG_ODDS_MOVING_STEP;
pub const LOG_ODDS_MIN: f32 = -LOG_ODDS_MAX;
/// Consecutive frames of a track's own flow evidence (an uncontested ratio >= r_th)
/// after which it has moved: its log-odds saturates, so it is held for the whole release
/// time whatever came before. Why: the hold must not depend on how long a walker was
/// seen walking before it paused (a walker whose sequence opens at the end of a walk, 3
/// moving frames then a 1.1 s pause, was released after 1 s at p 0.95: tuning seed
/// walking_varied s201). On the tuning seeds (20 sequences, 72 still objects) a still
/// object's own ratio said moving in 2 single frames, never twice in a row: their flags
/// come from contested frames, which never count. Not the depth change: a seated
/// person's median depth drifted 2.5-4.3 mm a frame for 8 frames (walking_varied s403),
/// which the depth rule masks for those frames and must not hold for 2 s.
pub const SUSTAINED_MOTION_FRAMES: u16 = 3;
/// Default bound on missed-detection compensation: half a second at 30 Hz, longer than
/// the detector dropouts measured on real footage (up to ~10 frames on vtest.avi).
pub const DEFAULT_MAX_CARRY_FRAMES: u16 = 15;
/// Share of a carried mask's known pixels that must be moving for the carry to go on.
/// Lower than r_th: the warped silhouette drifts off the person by a few pixels a frame.
pub const CARRY_MIN_RATIO: f32 = 0.3;
/// A carried mask keeps only the warped pixels within this distance of the moving
/// cluster. Why: the warp pulls labels along the flow, so the static background a mover
/// uncovers pulls its own (labelled) position and would leave a growing trail.
pub const CARRY_CLEARANCE_PX: u32 = 8;
/// Class of the movers found by the flow alone.
pub const UNKNOWN_CLASS: &str = "unknown";
/// Cell size of the grid on which unknown movers are found (px): coarse enough that an
/// opening of one cell removes the thin strips of occlusion boundaries.
pub const UNKNOWN_CELL: u32 = 8;
/// Smallest unknown mover, as a share of the image (1536 px at 640x480: about the size
/// below which the acceptance of the masks issue stops counting walkers).
pub const UNKNOWN_MIN_AREA_SHARE: f64 = 0.005;
/// Largest unknown mover: above this share of the image, a "mover" is the camera-motion
/// estimate failing, not an object.
pub const UNKNOWN_MAX_AREA_SHARE: f64 = 0.3;
/// Cells of a component over the cells of its bounding box: objects are compact,
/// occlusion boundaries and flow streaks are not.
pub const UNKNOWN_MIN_FILL: f32 = 0.45;
/// A cell votes moving when this share of its known pixels moves.
pub const UNKNOWN_CELL_MOVING: f32 = 0.5;
/// A cell counts only when this share of its pixels has a known residual (depth holes).
pub const UNKNOWN_CELL_KNOWN: f32 = 0.8;
/// Share of a component's pixels with an image gradient of at least
/// [`TEXTURE_GRADIENT`]: on a texture-less wall DIS's flow is a guess.
pub const UNKNOWN_MIN_TEXTURED: f32 = 0.15;
/// Central-difference gradient (grey levels per pixel, |dx| + |dy|) of a textured pixel.
pub const TEXTURE_GRADIENT: i32 = 16;
/// A moving cell is part of a masked mover it touches when its depth is within this
/// share of the mover's, or [`MOVER_DEPTH_BAND_MIN_M`] (see `extend_movers`). A person
/// is about half a metre deep front to back (synthetic walkers at 1.2-2.5 m: 5-95% of
/// their pixels from 0.2 m before to 0.5 m behind their median); what the flow drags
/// along lies behind, a wall or a seated person a metre and more further. Metric depth
/// only (RGB-D, stereo): with a depth network's free scale, no extension.
pub const MOVER_DEPTH_BAND_SHARE: f32 = 0.2;
pub const MOVER_DEPTH_BAND_MIN_M: f32 = 0.5;
/// Share of its pixels with a known residual that an instance of a class outside the
/// movable set needs for its ratio to be evidence (movable ones: `fusion::MIN_KNOWN_SHARE`,
/// and only when contested). Why stricter: no frame's own ratio masks such an instance,
/// its track does, and an object coming into view (a camera roll, a passer-by moving on)
/// is seen in both frames of the pair only along what hid it, where DIS's patches
/// straddle the boundary (walking_rpy s303: a chair at r_q 0.6 and 0.78 on 33-36% known
/// pixels, two frames, then masked for 11).
pub const MOVED_MIN_KNOWN_SHARE: f32 = 0.5;
/// Consecutive frames an unknown mover must persist before it is masked (and a track
/// started by a faint detection before it is confirmed).
pub const UNKNOWN_CONFIRM_FRAMES: u16 = 3;
/// Time a still track is remembered while nothing of it is in view (a seated person fully
/// hidden by a passer-by): a detection that comes back where it was continues its history. As long as a pause ([`DEFAULT_RELEASE_S`]):
/// a passer-by close to the camera hides a seated person for 10-40 frames on the walking
/// rooms, and without a history the slivers seen beside the passer-by take its flow.
pub const OCCLUDED_MEMORY_S: f64 = DEFAULT_RELEASE_S;
/// Half-life of a track's peak pixel count: its extent follows it in the frames that
/// show at least the decayed peak, so an object that shrinks slower than this (walking
/// away, a camera moving back) keeps its extent current, while one that is being hidden
/// keeps the extent it was seen whole in (a passer-by hides a seated person in 0.1-0.5 s).
pub const EXTENT_PEAK_HALF_LIFE_S: f64 = 1.0;

/// Speed along the line of sight (m/s, the median of a movable instance's depth change
/// levelled on the static scene: `rigid::level_depth_change`) at which its frame counts
/// as moving whatever its flow ratio. Why: a person rising from a chair or walking
/// straight at the camera moves a few pixels in the image for half a second (r_q under
/// 0.35 for 15 frames on walking_varied) while its depth changes by 5-15 mm a frame. On
/// the tuning seeds (walking_varied 200-211, 6393 still-object frames) static objects'
/// median changes stay under 1.9 mm a frame (99%; the largest 3.4 mm, a chair), a
/// riser's pass 3 mm a frame 2-5 frames after it starts rising: 0.09 m/s (2.7 mm at
/// 30 Hz) splits them.
pub const DEPTH_MOVING_SPEED_M_S: f64 = 0.09;
/// Consecutive frames over [`DEPTH_MOVING_SPEED_M_S`] before depth alone decides: the
/// static objects' largest changes are single frames.
pub const DEPTH_CONFIRM_FRAMES: u16 = 2;

/// A detection comes out from behind an occluder when its box, grown by this (px), meets
/// the occluder's: it is uncovered along the occluder's silhouette.
pub const HIDDEN_MOVER_MARGIN_PX: u32 = 16;

/// How the tracks decide.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackConfig {
    /// Seconds of sustained static flow after which a track that moved is released
    /// (0: the paper's per-frame decision only).
    pub release_s: f64,
    /// Frames a moving track the detector misses is carried by the flow (0: off).
    pub max_carry_frames: u16,
    /// Find movers of unknown class in the moving cluster.
    pub unknown_movers: bool,
    /// Grow masked movers through the moving cluster at their depth (metric depth only).
    pub extend_movers: bool,
}

impl Default for TrackConfig {
    fn default() -> Self {
        Self {
            release_s: DEFAULT_RELEASE_S,
            max_carry_frames: DEFAULT_MAX_CARRY_FRAMES,
            unknown_movers: true,
            extend_movers: true,
        }
    }
}

#[derive(Debug, Clone)]
struct Track {
    id: u32,
    class: String,
    log_odds: f32,
    /// Consecutive frames without a detection (or, for unknown movers, a component).
    missed: u16,
    /// Consecutive frames with one.
    seen: u16,
    /// Detections are real objects from the start; unknown movers once they persisted.
    confirmed: bool,
    /// Frames with evidence of its own: an uncontested ratio, or a depth change (also in
    /// a contested frame: a walker beside a nearer one is contested for as long as they
    /// are side by side, and its depth change is still its own).
    clean_frames: u16,
    /// The last frame decision made on a known ratio (the paper's rule), and the frames
    /// since without one: see [`UNKNOWN_RATIO_HOLD_FRAMES`].
    last_moving: bool,
    frames_unknown: u16,
    /// Where it was last seen whole (see [`EXTENT_PEAK_HALF_LIFE_S`]): a hidden track is
    /// found again by a detection inside it.
    extent: Option<Extent>,
    /// Its decaying peak pixel count ([`EXTENT_PEAK_HALF_LIFE_S`]).
    peak_pixels: f32,
    /// Consecutive frames its depth changed faster than [`DEPTH_MOVING_SPEED_M_S`].
    depth_frames: u16,
    /// Consecutive frames its own ratio said moving ([`SUSTAINED_MOTION_FRAMES`]).
    moving_run: u16,
    /// Median depth of its pixels the last frame it was detected (metric depth only).
    depth_m: Option<f32>,
    /// The track in front of it since it went undetected (see `remembered_behind`).
    occluder: Option<u32>,
    /// Latched the last frame it was detected.
    latched_when_seen: bool,
}

impl Track {
    /// Masked on its history alone.
    fn latched(&self) -> bool {
        self.confirmed && self.log_odds > 0.0
    }

    /// Found again by its extent once nothing of it is in view: a still object. Not a
    /// mover: it comes back elsewhere, and its history passed on to a seated person
    /// coming into view there would mask them (walking_rpy, a camera roll bringing one
    /// back where a walker left).
    fn remembered_by_extent(&self) -> bool {
        self.extent.is_some() && !self.latched() && self.class != UNKNOWN_CLASS
    }

    /// A mover hidden by `occluder`: found again by a detection that comes out beside
    /// that occluder at its depth. Only a track with a detected history of its own
    /// ([`MIN_CLEAN_HISTORY`]): a sliver's track latched on a passer-by's halo would
    /// pass that on to the seated person it was a sliver of (walking_rpy s200).
    /// A seated person's track that took a passer-by's halo as evidence while hidden
    /// (latched now, not when last detected) is no mover either; nor is a chair's track
    /// latched on a sliver's noise (movable classes only: it would mask the chair for as
    /// long as it is seen again).
    fn hidden_behind(&self, occluder: Option<u32>, config: &MaskConfig) -> bool {
        occluder.is_some()
            && self.latched()
            && self.latched_when_seen
            && self.clean_frames >= MIN_CLEAN_HISTORY
            && self.class != UNKNOWN_CLASS
            && config.is_movable(&self.class)
    }

    fn p_moving(&self) -> f32 {
        1.0 / (1.0 + (-self.log_odds).exp())
    }

    /// A masked region the track adds to a frame that is no instance of its own (id 0).
    fn decision(
        &self,
        source: Source,
        pixels: usize,
        known: usize,
        ratio: Option<f32>,
    ) -> InstanceDecision {
        InstanceDecision {
            id: 0,
            class: self.class.clone(),
            pixels,
            known,
            ratio,
            moving: true,
            source,
            tentative: false,
            contested: false,
            track: Some(self.id),
            p_moving: Some(self.p_moving()),
            depth_change_m: None,
        }
    }

    /// Whether a frame's own ratio (not a neighbour's halo) says moving: after
    /// [`SUSTAINED_MOTION_FRAMES`] in a row the track has moved and is held in full.
    fn note_moving(&mut self, moving: bool) {
        self.moving_run = if moving {
            self.moving_run.saturating_add(1)
        } else {
            0
        };
        if self.moving_run >= SUSTAINED_MOTION_FRAMES {
            self.log_odds = LOG_ODDS_MAX;
        }
    }

    /// [`Self::observe`] on evidence of the track's own (see `clean_frames`).
    fn observe_own(&mut self, ratio: f32, r_th: f32, dt: f64, release_s: f64) {
        self.observe(ratio, r_th, dt, release_s);
        self.clean_frames = self.clean_frames.saturating_add(1);
    }

    /// One frame's evidence: r_q against r_th, static evidence per second.
    fn observe(&mut self, ratio: f32, r_th: f32, dt: f64, release_s: f64) {
        let step = if ratio >= r_th {
            LOG_ODDS_MOVING_STEP
        } else if release_s > 0.0 {
            -(LOG_ODDS_MAX as f64 * dt / release_s) as f32
        } else {
            LOG_ODDS_MIN
        };
        self.log_odds = (self.log_odds + step).clamp(LOG_ODDS_MIN, LOG_ODDS_MAX);
    }
}

/// What the image and the flow say about this frame, for [`Tracker::apply`].
pub struct FrameEvidence<'a> {
    pub gray: &'a GrayImage,
    /// The flow of this frame's pair and the factor that turns it into the displacement
    /// to the previous frame (1 / gap backward, -1 / gap forward).
    pub flow: Option<(&'a FlowField, f32)>,
    pub flow_mask: Option<&'a FlowMask>,
    /// The depth the residual used (metres, 0 unknown; none for depth-free residuals).
    pub depth: Option<&'a DepthImage>,
    /// Seconds since the previous frame.
    pub dt: f64,
}

/// The tracks of a sequence.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    config: TrackConfig,
    tracks: Vec<Track>,
    /// The previous frame's track masks: slot + 1 per pixel (0 none); slot i is tracks[i].
    labels: Vec<u16>,
    next_id: u32,
}

impl Tracker {
    pub fn new(config: TrackConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    pub fn config(&self) -> &TrackConfig {
        &self.config
    }

    fn new_track(&mut self, class: &str, confirmed: bool) -> Track {
        self.next_id += 1;
        Track {
            id: self.next_id,
            class: class.to_string(),
            log_odds: LOG_ODDS_PRIOR,
            missed: 0,
            seen: 0,
            confirmed,
            clean_frames: 0,
            last_moving: false,
            frames_unknown: 0,
            extent: None,
            peak_pixels: 0.0,
            depth_frames: 0,
            moving_run: 0,
            depth_m: None,
            occluder: None,
            latched_when_seen: false,
        }
    }

    /// The previous frame's labels pulled into this frame along the flow.
    fn warp(&self, w: u32, h: u32, flow: Option<(&FlowField, f32)>) -> Vec<u16> {
        match flow.filter(|(f, _)| f.width == w && f.height == h) {
            Some((flow, scale)) => flow.pull_labels(&self.labels, scale),
            None => self.labels.clone(),
        }
    }
}

/// One-to-one matches of (score, object, track slot) candidates, best score first;
/// `matched` marks the slots taken (and is left marked for later rounds).
fn greedy_match(mut pairs: Vec<(f32, u16, usize)>, matched: &mut [bool]) -> BTreeMap<u16, usize> {
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut slot_of: BTreeMap<u16, usize> = BTreeMap::new();
    for (_, id, slot) in pairs {
        if !matched[slot] && !slot_of.contains_key(&id) {
            matched[slot] = true;
            slot_of.insert(id, slot);
        }
    }
    slot_of
}

/// How well an instance of `a` pixels and a warped track of `b` pixels with `inter` in
/// common match, `None` when they do not: IoU matches (scores above 1) come before
/// containment matches ([`TRACK_MIN_CONTAINMENT`], scores up to 1).
fn association_score(inter: usize, a: usize, b: usize) -> Option<f32> {
    let union = (a + b).saturating_sub(inter).max(1);
    let iou = inter as f32 / union as f32;
    let contained = inter as f32 / a.min(b).max(1) as f32;
    if iou >= TRACK_MIN_IOU {
        Some(1.0 + iou)
    } else {
        (contained >= TRACK_MIN_CONTAINMENT).then_some(contained)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::fusion::fuse;

    const W: u32 = 160;
    const H: u32 = 120;
    const FPS: f64 = 30.0;

    /// A textured image (a checkerboard of 4 px cells).
    fn textured() -> GrayImage {
        GrayImage::from_fn(W, H, |x, y| {
            image::Luma([if (x / 4 + y / 4) % 2 == 0 { 40 } else { 200 }])
        })
    }

    /// A 20x40 walker at column `x`, a seated person at columns 120-139 (rows 60-99).
    fn scene(walker_x: Option<u32>) -> InstanceMap {
        let mut m = InstanceMap::empty(W, H);
        if let Some(x0) = walker_x {
            m.add(
                "person",
                |x, y| (x0..x0 + 20).contains(&x) && (40..80).contains(&y),
                [0, 0, W, H],
            );
        }
        m.add(
            "person",
            |x, y| (120..140).contains(&x) && (60..100).contains(&y),
            [0, 0, W, H],
        );
        m
    }

    fn flow_mask(moving: impl Fn(u32, u32) -> bool) -> FlowMask {
        FlowMask {
            moving: (0..W * H).map(|i| moving(i % W, i / W)).collect(),
            known: vec![true; (W * H) as usize],
            threshold: 0.5,
            max_residual_px: 5.0,
            clusters: None,
            cut_px: 1.0,
            halo_px: crate::motion::fusion::FLOW_HALO_PX,
            depth_change: None,
        }
    }

    /// Flow of a frame pair: `dx` px per frame on the block at `x0..x0 + 20` (backward:
    /// to where it was), zero elsewhere.
    fn flow(block: Option<(u32, f32)>) -> FlowField {
        let mut f = FlowField::zeros(W, H);
        if let Some((x0, dx)) = block {
            for y in 40..80 {
                for x in x0..(x0 + 20).min(W) {
                    f.data[2 * (y * W + x) as usize] = dx;
                }
            }
        }
        f
    }

    struct Run {
        tracker: Tracker,
        gray: GrayImage,
        depth: Option<DepthImage>,
    }

    impl Run {
        fn new(config: TrackConfig) -> Self {
            Self {
                tracker: Tracker::new(config),
                gray: textured(),
                depth: None,
            }
        }

        /// One frame; returns the final mask and decisions.
        fn frame(
            &mut self,
            inst: &InstanceMap,
            fm: &FlowMask,
            flow: &FlowField,
        ) -> (Vec<bool>, Vec<InstanceDecision>) {
            let cfg = MaskConfig::default();
            let (mut mask, mut dec) = fuse(Some(inst), Some(fm), &cfg, (W * H) as usize);
            let ev = FrameEvidence {
                gray: &self.gray,
                flow: Some((flow, 1.0)),
                flow_mask: Some(fm),
                depth: self.depth.as_ref(),
                dt: 1.0 / FPS,
            };
            self.tracker
                .apply(Some(inst), &mut dec, &mut mask, &ev, &cfg);
            (mask, dec)
        }
    }

    fn masked_share(mask: &[bool], x0: u32) -> f32 {
        let n = (40..80)
            .flat_map(|y| (x0..x0 + 20).map(move |x| (x, y)))
            .filter(|&(x, y)| mask[(y * W + x) as usize])
            .count();
        n as f32 / 800.0
    }

    /// A walker walks 20 frames (2 px a frame), stands still for `pause` frames, walks on.
    fn walker_who_pauses(config: TrackConfig, pause: usize) -> Vec<f32> {
        walker_who_walks_then_pauses(config, 20, pause)
    }

    fn walker_who_walks_then_pauses(config: TrackConfig, walk: usize, pause: usize) -> Vec<f32> {
        let mut run = Run::new(config);
        let mut x = 10u32;
        let mut shares = Vec::new();
        for f in 0..walk + pause + 5 {
            let walking = !(walk..walk + pause).contains(&f);
            if walking {
                x += 2;
            }
            let inst = scene(Some(x));
            let fm =
                flow_mask(|px, py| walking && (x..x + 20).contains(&px) && (40..80).contains(&py));
            let fl = flow(walking.then_some((x, -2.0)));
            let (mask, _) = run.frame(&inst, &fm, &fl);
            shares.push(masked_share(&mask, x));
            // The seated person is never masked.
            assert!(
                !mask[(80 * W + 130) as usize],
                "frame {f}: seated person masked"
            );
        }
        shares
    }

    #[test]
    fn a_walker_who_stops_for_half_a_second_stays_masked() {
        let pause = (0.5 * FPS) as usize;
        let shares = walker_who_pauses(TrackConfig::default(), pause);
        assert!(shares.iter().all(|&s| s == 1.0), "{shares:?}");
        // The paper's per-frame decision unmasks the paused walker at once.
        let per_frame = TrackConfig {
            release_s: 0.0,
            ..TrackConfig::default()
        };
        let shares = walker_who_pauses(per_frame, pause);
        assert!(
            shares[20..20 + pause].iter().all(|&s| s == 0.0),
            "{shares:?}"
        );
    }

    #[test]
    fn a_walker_who_stays_still_is_released_after_the_release_time() {
        let pause = (1.5 * DEFAULT_RELEASE_S * FPS) as usize;
        let shares = walker_who_pauses(TrackConfig::default(), pause);
        let still = &shares[20..20 + pause];
        let released_at = still.iter().position(|&s| s == 0.0).unwrap_or(pause);
        let release_frames = (DEFAULT_RELEASE_S * FPS) as usize;
        assert!(
            released_at.abs_diff(release_frames) <= 2,
            "released after {released_at} frames still"
        );
        assert!(still[released_at..].iter().all(|&s| s == 0.0));
        assert_eq!(shares.last(), Some(&1.0), "walking again: masked again");
    }

    #[test]
    fn a_walker_seen_walking_three_frames_is_held_the_whole_release_time() {
        // A sequence that opens on the last steps of a walk, then a 1.5 s pause.
        let pause = (0.75 * DEFAULT_RELEASE_S * FPS) as usize;
        let walk = SUSTAINED_MOTION_FRAMES as usize;
        let shares = walker_who_walks_then_pauses(TrackConfig::default(), walk, pause);
        assert!(shares.iter().all(|&s| s == 1.0), "{shares:?}");
        // Two moving frames latch a track only briefly (a seated person's noise).
        let shares = walker_who_walks_then_pauses(TrackConfig::default(), walk - 1, pause);
        let released_at = shares[walk - 1..].iter().position(|&s| s == 0.0);
        assert!(
            released_at.is_some_and(|k| (k as f64) < 0.5 * FPS),
            "{shares:?}"
        );
    }

    /// A seated person (columns 100-139, rows 50-99: more pixels than
    /// `fusion::MIN_DEPTH_CHANGE_PX`) still in the flow for 20 frames, its depth changing
    /// by `dz` metres a frame from frame 10 on (`None`: no depth change known); which
    /// frames mask it.
    fn seated_person_rising(dz: Option<f32>) -> Vec<bool> {
        let mut run = Run::new(TrackConfig::default());
        let seated = |x: u32, y: u32| (100..140).contains(&x) && (50..100).contains(&y);
        let mut inst = InstanceMap::empty(W, H);
        inst.add("person", seated, [0, 0, W, H]);
        (0..20)
            .map(|f| {
                let mut fm = flow_mask(|_, _| false);
                fm.depth_change = dz.map(|dz| {
                    // The still frames carry a pixel's worth of noise, alternating.
                    let still = if f % 2 == 0 { 0.0005 } else { -0.0005 };
                    let change = if f >= 10 { dz } else { still };
                    (0..W * H)
                        .map(|i| if seated(i % W, i / W) { change } else { still })
                        .collect()
                });
                let (mask, _) = run.frame(&inst, &fm, &flow(None));
                mask[(80 * W + 130) as usize]
            })
            .collect()
    }

    #[test]
    fn a_person_rising_in_place_is_masked_by_its_depth_change() {
        // 5 mm a frame (0.15 m/s): masked from the second such frame on, never before.
        let masked = seated_person_rising(Some(0.005));
        assert!(!masked[..11].iter().any(|&m| m), "{masked:?}");
        assert!(masked[11..].iter().all(|&m| m), "{masked:?}");
        // A still person's depth noise (1.5 mm a frame) masks nothing, and the flow alone
        // (no depth change known) never sees the rise.
        assert!(!seated_person_rising(Some(0.0015)).iter().any(|&m| m));
        assert!(!seated_person_rising(None).iter().any(|&m| m));
    }

    #[test]
    fn an_unknown_ratio_keeps_the_last_decision_for_a_few_frames() {
        // Two walkers side by side (columns 40-59 and 60-79): each lies in the other's
        // halo band, so both are contested, masked by the paper's rule and taking no
        // evidence into their tracks. From frame 5 on, only 2 of the right one's 20
        // columns are seen in the partner frame: its ratio is unknown.
        let mut inst = InstanceMap::empty(W, H);
        let rows = |y: u32| (40..80).contains(&y);
        inst.add(
            "person",
            |x, y| (40..60).contains(&x) && rows(y),
            [0, 0, W, H],
        );
        inst.add(
            "person",
            |x, y| (60..80).contains(&x) && rows(y),
            [0, 0, W, H],
        );
        let mut run = Run::new(TrackConfig::default());
        let fl = flow(None);
        let mut right_masked = Vec::new();
        for f in 0..12 {
            let mut fm = flow_mask(|x, y| (40..80).contains(&x) && rows(y));
            if f >= 5 {
                for (i, k) in fm.known.iter_mut().enumerate() {
                    let (x, y) = (i as u32 % W, i as u32 / W);
                    *k &= !((62..80).contains(&x) && rows(y));
                }
            }
            let (mask, dec) = run.frame(&inst, &fm, &fl);
            assert!(dec[1].contested, "frame {f}");
            assert_eq!(dec[1].ratio.is_none(), f >= 5, "frame {f}");
            right_masked.push(mask[(60 * W + 70) as usize]);
        }
        let held = 5 + UNKNOWN_RATIO_HOLD_FRAMES as usize;
        assert!(right_masked[..held].iter().all(|&m| m), "{right_masked:?}");
        assert!(right_masked[held..].iter().all(|&m| !m), "{right_masked:?}");
    }

    #[test]
    fn a_faint_detection_is_masked_on_its_own_flow_evidence() {
        // The detector scores the walker only faintly in every frame; the seated person
        // (static) is faint too.
        let mut run = Run::new(TrackConfig::default());
        let mut x = 10u32;
        for f in 0..12 {
            x += 2;
            let mut inst = scene(Some(x));
            inst.tentative.extend(inst.classes.keys().copied());
            let fm = flow_mask(|px, py| (x..x + 20).contains(&px) && (40..80).contains(&py));
            let fl = flow(Some((x, -2.0)));
            let (mask, dec) = run.frame(&inst, &fm, &fl);
            assert_eq!(masked_share(&mask, x), 1.0, "frame {f}: walker unmasked");
            assert!(dec.iter().all(|d| d.track.is_some()), "frame {f}");
            assert!(
                !mask[(80 * W + 130) as usize],
                "frame {f}: seated person masked"
            );
        }
    }

    /// The walker walks at 3 px a frame; the detector misses it in frames 10..10+gap.
    fn dropout(config: TrackConfig, gap: usize, still_in_gap: bool) -> Vec<f32> {
        let mut run = Run::new(config);
        let mut x = 5u32;
        let mut shares = Vec::new();
        for f in 0..10 + gap + 3 {
            let missed = (10..10 + gap).contains(&f);
            let walking = !(missed && still_in_gap);
            if walking {
                x += 3;
            }
            let inst = scene((!missed).then_some(x));
            let fm =
                flow_mask(|px, py| walking && (x..x + 20).contains(&px) && (40..80).contains(&py));
            let fl = flow(walking.then_some((x, -3.0)));
            let (mask, dec) = run.frame(&inst, &fm, &fl);
            let carried = dec.iter().any(|d| d.source == Source::Carried && d.moving);
            assert_eq!(carried, mask.iter().any(|&m| m) && missed, "frame {f}");
            shares.push(masked_share(&mask, x));
        }
        shares
    }

    #[test]
    fn a_detector_dropout_of_ten_frames_is_carried_by_the_flow() {
        let shares = dropout(TrackConfig::default(), 10, false);
        // The carried mask lags the walker by at most a pixel a frame (rounding).
        assert!(shares[10..20].iter().all(|&s| s >= 0.8), "{shares:?}");
        let off = TrackConfig {
            max_carry_frames: 0,
            ..TrackConfig::default()
        };
        let shares = dropout(off, 10, false);
        assert!(shares[10..20].iter().all(|&s| s == 0.0), "{shares:?}");
        // Carried only while the residual still says moving.
        let shares = dropout(TrackConfig::default(), 10, true);
        assert!(shares[10..20].iter().all(|&s| s == 0.0), "{shares:?}");
        // Bounded: a dropout longer than the bound ends the carry.
        let shares = dropout(TrackConfig::default(), 25, false);
        let bound = DEFAULT_MAX_CARRY_FRAMES as usize;
        assert!(
            shares[10..10 + bound].iter().all(|&s| s >= 0.5),
            "{shares:?}"
        );
        assert!(
            shares[10 + bound + 1..35].iter().all(|&s| s == 0.0),
            "{shares:?}"
        );
    }

    /// A 40x40 region of no instance moving by 2 px a frame, over `gray`.
    fn pushed_box(gray: GrayImage, frames: usize, thin: bool) -> Vec<Vec<InstanceDecision>> {
        let mut run = Run::new(TrackConfig::default());
        run.gray = gray;
        let (w, hgt) = if thin { (60, 6) } else { (40, 40) };
        (0..frames)
            .map(|f| {
                let x0 = 10 + 2 * f as u32;
                let inst = scene(None);
                let fm = flow_mask(|x, y| (x0..x0 + w).contains(&x) && (30..30 + hgt).contains(&y));
                run.frame(&inst, &fm, &FlowField::zeros(W, H)).1
            })
            .collect()
    }

    #[test]
    fn a_pushed_box_of_no_known_class_is_masked_once_it_persists() {
        let decisions = pushed_box(textured(), 6, false);
        let unknown = |d: &Vec<InstanceDecision>| {
            d.iter()
                .any(|d| d.source == Source::Unknown && d.class == UNKNOWN_CLASS && d.moving)
        };
        let confirm = UNKNOWN_CONFIRM_FRAMES as usize;
        assert!(
            decisions[..confirm - 1].iter().all(|d| !unknown(d)),
            "not before it persisted"
        );
        assert!(
            decisions[confirm - 1..].iter().all(unknown),
            "masked once it has"
        );
        // Guards: a texture-less region (flow there is a guess) and a thin strip (an
        // occlusion boundary) are never movers.
        let flat = GrayImage::from_pixel(W, H, image::Luma([128]));
        assert!(pushed_box(flat, 6, false).iter().all(|d| !unknown(d)));
        assert!(pushed_box(textured(), 6, true).iter().all(|d| !unknown(d)));
    }

    /// A 40x40 instance of class `box` at rows 30-69, still for `still` frames, then slid
    /// 2 px a frame for `moving` frames. Per frame: the box's masked share and whether
    /// its decision says `Moved`.
    fn box_instance(still: usize, moving: usize) -> Vec<(f32, bool)> {
        let mut run = Run::new(TrackConfig::default());
        (0..still + moving)
            .map(|f| {
                let x0 = 10 + 2 * f.saturating_sub(still) as u32;
                let in_box = |x: u32, y: u32| (x0..x0 + 40).contains(&x) && (30..70).contains(&y);
                let mut inst = InstanceMap::empty(W, H);
                inst.add("box", in_box, [0, 0, W, H]);
                let fm = flow_mask(|x, y| f >= still && in_box(x, y));
                let (mask, dec) = run.frame(&inst, &fm, &FlowField::zeros(W, H));
                let n = (0..W * H)
                    .filter(|&i| in_box(i % W, i / W) && mask[i as usize])
                    .count();
                let moved = dec
                    .iter()
                    .any(|d| d.class == "box" && d.source == Source::Moved);
                (n as f32 / 1600.0, moved)
            })
            .collect()
    }

    #[test]
    fn an_instance_of_a_class_outside_the_movable_set_is_masked_once_it_moves() {
        // Still for a second: never masked. Then pushed: not on one frame's flow (no
        // movable class), masked from the second moving frame on, however long its
        // still history.
        let frames = box_instance(30, 6);
        assert!(frames[..31].iter().all(|&(s, _)| s == 0.0), "{frames:?}");
        assert!(
            frames[31..].iter().all(|&(s, m)| s == 1.0 && m),
            "{frames:?}"
        );
        // A still chair whose pixels all lie in a walker's halo band (moving in the flow,
        // as DIS drags a mover's motion) is no mover: that motion is the walker's.
        let mut run = Run::new(TrackConfig::default());
        for f in 0..20 {
            let chair = |x: u32, y: u32| (60..72).contains(&x) && (40..80).contains(&y);
            let walker = |x: u32, y: u32| (40..60).contains(&x) && (40..80).contains(&y);
            let mut inst = InstanceMap::empty(W, H);
            inst.add("person", walker, [0, 0, W, H]);
            inst.add("chair", chair, [0, 0, W, H]);
            let fm = flow_mask(|x, y| walker(x, y) || chair(x, y));
            let (mask, dec) = run.frame(&inst, &fm, &FlowField::zeros(W, H));
            assert!(
                !mask[(60 * W + 70) as usize],
                "frame {f}: the chair is masked"
            );
            assert!(dec.iter().any(|d| d.class == "chair" && d.contested));
        }
    }

    /// One frame of a 40x56 walker at columns 40-79, rows 32-87, moving all over in the
    /// flow (plus a band of `halo` px around it) and segmented down to row `cut`; the
    /// seated person of [`scene`] beside it, static. Returns the walker's masked share and
    /// the pixels masked outside it.
    fn walker_cut_short(config: TrackConfig, cut: u32, halo: u32) -> (f32, usize) {
        let walker = |x: u32, y: u32| (40..80).contains(&x) && (32..88).contains(&y);
        let band = |x: u32, y: u32| {
            (40 - halo..80 + halo).contains(&x) && (32 - halo..88 + halo).contains(&y)
        };
        let mut inst = scene(None);
        inst.add("person", |x, y| walker(x, y) && y < cut, [0, 0, W, H]);
        let fm = flow_mask(band);
        let mut run = Run::new(config);
        // The walker 2 m away, the room behind at 4 m.
        run.depth = Some(DepthImage::from_fn(W, H, |x, y| {
            image::Luma([if walker(x, y) { 2.0 } else { 4.0 }])
        }));
        let (mask, _) = run.frame(&inst, &fm, &FlowField::zeros(W, H));
        let on = |f: &dyn Fn(u32, u32) -> bool| {
            (0..W * H)
                .filter(|&i| mask[i as usize] && f(i % W, i / W))
                .count()
        };
        let share = on(&walker) as f32 / (40.0 * 56.0);
        (share, on(&|x, y| !walker(x, y)))
    }

    /// A seated person (columns 120-139, rows 60-99) hidden for a while by a passer-by
    /// close to the camera (30 px wide, rows 50-109, 2 px a frame leftwards from column
    /// `start`, `frames` frames), whose motion spills 16 px into whatever it passes
    /// (DIS's halo): in the moving cluster, and with `halo_flow` in the flow too (a mask
    /// warped there drifts with the passer-by). Returns, per frame, the masked share of
    /// the seated person's visible pixels more than `margin` px from the passer-by, and
    /// the frames it was hidden.
    fn seated_behind_a_passer_by(
        start: u32,
        frames: u32,
        margin: u32,
        halo_flow: bool,
    ) -> (Vec<f32>, usize) {
        let mut run = Run::new(TrackConfig::default());
        let halo = crate::motion::fusion::FLOW_HALO_PX;
        let (mut shares, mut hidden) = (Vec::new(), 0);
        let walker =
            |x0: u32| move |x: u32, y: u32| (x0..x0 + 30).contains(&x) && (50..110).contains(&y);
        let seated = |x: u32, y: u32| (120..140).contains(&x) && (60..100).contains(&y);
        for f in 0..frames {
            let x0 = start - 2 * f;
            let mut inst = InstanceMap::empty(W, H);
            inst.add("person", walker(x0), [0, 0, W, H]);
            let visible = move |x: u32, y: u32| seated(x, y) && !walker(x0)(x, y);
            inst.add("person", visible, [0, 0, W, H]);
            let fm = flow_mask(|x, y| {
                (50..110).contains(&y) && (x0.saturating_sub(halo)..x0 + 30 + halo).contains(&x)
            });
            let mut fl = FlowField::zeros(W, H);
            let reach = if halo_flow { halo } else { 0 };
            for y in 50..110 {
                for x in x0.saturating_sub(reach)..(x0 + 30 + reach).min(W) {
                    fl.data[2 * (y * W + x) as usize] = 2.0;
                }
            }
            let (mask, _) = run.frame(&inst, &fm, &fl);
            assert!(
                x0 + 10 >= W || mask[(80 * W + x0 + 10) as usize],
                "frame {f}: passer-by unmasked"
            );
            let far = |x: u32| x + margin < x0 || x >= x0 + 30 + margin;
            let px: Vec<usize> = (0..W * H)
                .filter(|&i| visible(i % W, i / W) && far(i % W))
                .map(|i| i as usize)
                .collect();
            hidden += usize::from(!(0..W * H).any(|i| visible(i % W, i / W)));
            shares.push(px.iter().filter(|&&i| mask[i]).count() as f32 / px.len().max(1) as f32);
        }
        (shares, hidden)
    }

    /// A walker (columns x0..x0 + 20, 3 m away) walks right behind a person standing near
    /// the camera (columns 60-99, rows 20-109, 1.5 m), comes out on the other side (within
    /// the near person's halo band, where a new track takes no evidence) and stops there
    /// for 20 frames. `metric` gives the tracks the depth. `beside`: the walker starts
    /// touching the near person (every frame it is seen contested by the near person's
    /// halo), taller (rows 20-99) and slower (this many px a frame), its depth changing by
    /// `dz` a frame until it is hidden; else it starts clear of the halo (rows 40-79, 3 px
    /// a frame). Returns the walker's masked share in the frames it stands.
    fn walker_out_from_behind(metric: bool, beside: Option<u32>, dz: Option<f32>) -> Vec<f32> {
        let mut run = Run::new(TrackConfig::default());
        let near = |x: u32, y: u32| (60..100).contains(&x) && (20..110).contains(&y);
        let (mut x0, step, rows, walk) = match beside {
            Some(step) => (40 - step, step, 20..100u32, 62 / step),
            None => (20, 3, 40..80, 25),
        };
        let mut stood = Vec::new();
        for f in 0..walk + 20 {
            let walking = f < walk;
            if walking {
                x0 += step;
            }
            let rows = rows.clone();
            let walker = move |x: u32, y: u32| {
                (x0..x0 + 20).contains(&x) && rows.contains(&y) && !near(x, y)
            };
            let mut inst = InstanceMap::empty(W, H);
            inst.add("person", near, [0, 0, W, H]);
            inst.add("person", walker.clone(), [0, 0, W, H]);
            let mut fm = flow_mask(|x, y| walking && walker(x, y));
            fm.depth_change = dz.map(|dz| {
                (0..W * H)
                    .map(|i| {
                        // Its depth changes while it walks, until it goes behind.
                        if walking && x0 < 60 && walker(i % W, i / W) {
                            dz
                        } else {
                            0.0
                        }
                    })
                    .collect()
            });
            let mut fl = FlowField::zeros(W, H);
            for i in (0..W * H).filter(|&i| walking && walker(i % W, i / W)) {
                fl.data[2 * i as usize] = -(step as f32);
            }
            run.depth = metric.then(|| {
                DepthImage::from_fn(W, H, |x, y| {
                    image::Luma([if near(x, y) {
                        1.5
                    } else if walker(x, y) {
                        3.0
                    } else {
                        5.0
                    }])
                })
            });
            let (mask, _) = run.frame(&inst, &fm, &fl);
            if !walking {
                let px: Vec<u32> = (0..W * H).filter(|&i| walker(i % W, i / W)).collect();
                let masked = px.iter().filter(|&&i| mask[i as usize]).count();
                stood.push(masked as f32 / px.len().max(1) as f32);
            }
        }
        stood
    }

    #[test]
    fn a_walker_out_from_behind_a_passer_by_keeps_its_history() {
        // Hidden for frames 14-20, out in pieces from frame 21, standing from frame 25:
        // its track continues through the occlusion and holds it.
        let stood = walker_out_from_behind(true, None, None);
        assert!(stood.iter().all(|&s| s == 1.0), "{stood:?}");
        // Without depth no detection continues a hidden mover: the walker comes out as a
        // new track, and standing, it is unmasked.
        let stood = walker_out_from_behind(false, None, None);
        assert!(stood.iter().all(|&s| s == 0.0), "{stood:?}");
    }

    #[test]
    fn a_walker_contested_until_hidden_keeps_its_history_by_its_depth_change() {
        // Seen only beside the near person, its depth changing 5 mm a frame (0.15 m/s):
        // the depth change is its own evidence, so its history carries it through,
        // hidden for 10 frames and for 20 (longer than the carry's bound).
        for step in [2, 1] {
            let stood = walker_out_from_behind(true, Some(step), Some(-0.005));
            assert!(
                stood.iter().all(|&s| s == 1.0),
                "{step} px a frame: {stood:?}"
            );
        }
        // With no evidence of its own (its ratio always contested, no depth change) its
        // track is no mover's: a sliver in a passer-by's halo must not pass one on.
        let stood = walker_out_from_behind(true, Some(2), None);
        assert!(stood.iter().all(|&s| s == 0.0), "{stood:?}");
    }

    #[test]
    fn a_seated_person_hidden_by_a_passer_by_keeps_its_history() {
        let (shares, hidden) = seated_behind_a_passer_by(150, 45, 6, false);
        assert!(hidden >= 5, "hidden {hidden} frames");
        // Without the memory the person comes back as a new track, and the paper's rule
        // decides its slivers in the passer-by's halo on the passer-by's flow.
        assert!(shares.iter().all(|&s| s == 0.0), "{shares:?}");
    }

    #[test]
    fn a_seated_person_seen_still_comes_out_from_behind_a_passer_by_still() {
        // Seen alone first (a history of its own), then passed by: the sliver last seen
        // drifts off with the halo's flow, and the part that comes out on the far side
        // does not meet it; as a new track the paper's rule masked it on the
        // passer-by's flow.
        let (shares, hidden) = seated_behind_a_passer_by(190, 60, 4, true);
        assert!(hidden >= 5, "hidden {hidden} frames");
        assert!(shares.iter().all(|&s| s == 0.0), "{shares:?}");
    }

    #[test]
    fn a_mover_its_instance_cuts_short_is_masked_where_the_flow_moves() {
        // Segmented down to row 48 only (the top 16 of 56 rows: a near walker come out as
        // a head); the flow's moving region is the rest of it.
        let (share, outside) = walker_cut_short(TrackConfig::default(), 48, 0);
        assert!(
            share > 0.95 && outside == 0,
            "extended: {share}, {outside} px outside"
        );
        let off = TrackConfig {
            extend_movers: false,
            ..TrackConfig::default()
        };
        let (share, _) = walker_cut_short(off, 48, 0);
        assert!(share < 0.3, "share without extension {share}");
        // A complete silhouette grows nothing into the flow's band around it.
        let (share, outside) = walker_cut_short(TrackConfig::default(), 88, 8);
        assert!(
            share == 1.0 && outside == 0,
            "complete: {share}, {outside} px outside"
        );
    }

    /// A seated person (columns 120-139, rows 60-99) beside a walker (columns 96-119,
    /// rows 50-109) whose halo covers its left 12 columns, so it is contested and has no
    /// history of its own; the detector misses it in frames 6-8; from frame 9 the walker
    /// is gone and it is seen still. Returns per frame whether it is masked.
    fn undetected_beside_a_walker() -> Vec<bool> {
        let seated = |x: u32, y: u32| (120..140).contains(&x) && (60..100).contains(&y);
        let walker = |x: u32, y: u32| (96..120).contains(&x) && (50..110).contains(&y);
        let mut run = Run::new(TrackConfig::default());
        (0..16)
            .map(|f| {
                let mut inst = InstanceMap::empty(W, H);
                if f < 9 {
                    inst.add("person", walker, [0, 0, W, H]);
                }
                if !(6..9).contains(&f) {
                    inst.add("person", seated, [0, 0, W, H]);
                }
                let fm = flow_mask(|x, y| f < 9 && (walker(x, y) || (seated(x, y) && x < 132)));
                let (mask, _) = run.frame(&inst, &fm, &FlowField::zeros(W, H));
                mask[(80 * W + 136) as usize]
            })
            .collect()
    }

    #[test]
    fn an_undetected_still_track_takes_no_motion_from_a_halo() {
        // Frames 6-8 read the walker's halo on the remembered mask: taken as evidence,
        // they latched the track, held once the person is seen still again.
        let run = undetected_beside_a_walker();
        assert!(run[9..].iter().all(|&m| !m), "{run:?}");
    }
}

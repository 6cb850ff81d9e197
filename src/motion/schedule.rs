//! When the instance networks run: their cost is most of the mask thread's, and between
//! their runs the flow carries the last instances well enough (see [`SegmentSchedule`]).

/// Frames per run of the embedded instance networks (see [`SegmentSchedule`]). Measured
/// (embedded models, 150 frames, seeds 321-324 of walking_xyz / rpy / static): the mask
/// thread's mean 125 -> 81 -> 63 ms per frame for K = 1, 2, 3, and the lowest walker
/// coverage over the 12 sequences 0.77-0.89 (K = 1), 0.69-0.92 (2), 0.71-0.92 (3): the
/// flow-carried instances are as good as the detector's own flickering ones.
pub const DEFAULT_SEGMENT_EVERY: usize = 3;

/// How far agreement may stretch the networks' interval by default, as a multiple of
/// [`DEFAULT_SEGMENT_EVERY`] (see [`SegmentSchedule`]).
pub const DEFAULT_SEGMENT_STRETCH: usize = 2;

/// When the instance networks run: every `every`-th frame, and up to every `longest`-th
/// while the networks keep finding what the flow carried. Between runs, the last
/// instances are pulled along the optical flow (the tracks' own warp), so a walker stays
/// covered and the flow decision still runs on it every frame; a person coming in is found
/// at most `longest - 1` frames late, while a track's missed-detection carry and the
/// unknown-mover components cover them meanwhile.
///
/// The rule that stretches the interval: at each run, the fresh instances are compared
/// with the carried ones ([`InstanceMap::agrees_with`](super::instances::InstanceMap::agrees_with), IoU >= [`AGREEMENT_MIN_IOU`]
/// per object, both ways). Agreement means the carry alone would have done: the next
/// interval is one frame longer, up to `longest`. Any disagreement (someone new, someone
/// gone, a carried silhouette that drifted) resets it to `every`. So a scene whose people
/// keep walking where the flow takes them costs fewer network runs, and a scene that
/// changes gets the short interval back at its next run. Between runs, a moving region
/// outside every instance and track (a new unknown-mover candidate of [`Tracker`](super::tracks::Tracker), with
/// its guards against walls and halos) also brings the short interval back: someone the
/// networks have not seen is looked for within `every` frames. Why not "run when the flow
/// shows motion no instance covers": on the walking scenes the moving cluster holds
/// 15-75k pixels outside the people every frame (halos, texture-less walls), so that
/// trigger fired on 100 of 100 frames.
///
/// A segmenter whose last run was expensive (the embedded one on a crowd: one person
/// crop per person) asks for a longer wait ([`Segmenter::spacing`](super::semantic::Segmenter::spacing)); a schedule that
/// skips frames honours it, so the mask thread's mean cost stays bounded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SegmentSchedule {
    /// 1 = every frame (the paper).
    pub every: usize,
    /// The longest interval agreement may stretch to (`every`: a fixed schedule).
    pub longest: usize,
    /// The interval now, in `every..=longest`.
    interval: usize,
    since_segment: usize,
    /// The segmenter's [`Segmenter::spacing`](super::semantic::Segmenter::spacing) after its last run.
    spacing: usize,
}

/// IoU between a fresh instance and its flow-carried self at which the carry is taken
/// to have held (see [`SegmentSchedule`]). Stricter than the tracks' association
/// ([`super::tracks::TRACK_MIN_IOU`]): a silhouette carried over a few frames that
/// still overlaps its detection by half has not drifted off the person.
pub const AGREEMENT_MIN_IOU: f32 = 0.5;

impl SegmentSchedule {
    /// A fixed interval.
    pub fn every(every: usize) -> Self {
        Self::stretching(every, every)
    }

    /// `every`, stretched up to `longest` while the carry agrees with the networks.
    pub fn stretching(every: usize, longest: usize) -> Self {
        let every = every.max(1);
        Self {
            every,
            longest: longest.max(every),
            interval: every,
            since_segment: 0,
            spacing: 1,
        }
    }

    /// This frame can do with carried instances.
    pub(super) fn skips(&self) -> bool {
        self.interval > 1 && self.since_segment + 1 < self.interval.max(self.spacing)
    }

    /// Carried instances are kept for the frames between runs.
    pub(super) fn carries(&self) -> bool {
        self.longest > 1
    }

    /// A frame without a run.
    pub(super) fn skipped(&mut self) {
        self.since_segment += 1;
    }

    /// Motion no instance explains was seen: the short interval again.
    pub(super) fn unexplained(&mut self) {
        self.interval = self.every;
    }

    /// After a run: `agreed` when the carried instances matched the fresh ones (None:
    /// nothing was carried to compare).
    pub(super) fn ran(&mut self, agreed: Option<bool>, spacing: usize) {
        self.since_segment = 0;
        self.spacing = spacing;
        self.interval = match agreed {
            Some(true) => (self.interval + 1).min(self.longest),
            _ => self.every,
        };
    }
}

//! One frame's update of the tracks, step by step: associate this frame's instances
//! with the tracks, decide the detected ones, find movers of unknown class, carry or
//! remember the tracks nobody detected, and paint the track masks into the frame's.
//!
//! Why steps over one pass: each rule of the module's list lives in one step, and the
//! state the steps hand on (`Association`, `NextTracks`) says what each one reads.

use std::cell::OnceCell;
use std::collections::BTreeMap;

use super::extend::{depth_band, extend_movers, valid_depth};
use super::extent::Extent;
use super::unknown::unknown_components;
use super::{
    association_score, greedy_match, FrameEvidence, Track, Tracker, CARRY_CLEARANCE_PX,
    CARRY_MIN_RATIO, DEPTH_CONFIRM_FRAMES, DEPTH_MOVING_SPEED_M_S, EXTENT_PEAK_HALF_LIFE_S,
    HIDDEN_MOVER_MARGIN_PX, LOG_ODDS_PRIOR, MIN_CLEAN_HISTORY, MOVED_MIN_KNOWN_SHARE,
    OCCLUDED_MEMORY_S, TRACK_MIN_CONTAINMENT, TRACK_MIN_IOU, UNKNOWN_CELL, UNKNOWN_CLASS,
    UNKNOWN_CONFIRM_FRAMES, UNKNOWN_RATIO_HOLD_FRAMES,
};
use crate::motion::fusion::{dilate, median, InstanceDecision, MaskConfig, Source};
use crate::motion::instances::InstanceMap;

/// The previous frame's tracks seen from this frame: their masks warped here, and which
/// of this frame's instances continue which track.
struct Association {
    width: u32,
    height: u32,
    /// The previous track masks pulled along the flow (slot + 1 per pixel, 0 none).
    warped: Vec<u16>,
    /// Pixels per slot in `warped`.
    warped_area: Vec<usize>,
    /// Instance id -> index of its decision.
    tracked: BTreeMap<u16, usize>,
    /// Per instance id: it has a decision, and of a movable class.
    is_tracked: Vec<bool>,
    is_movable: Vec<bool>,
    /// Slots a detection (or, later, an unknown component) took.
    matched: Vec<bool>,
    /// Instance id -> the slot it continues.
    slot_of_inst: BTreeMap<u16, usize>,
    /// Per slot no detection took before the hidden movers' round, the track in front
    /// of it (see `Tracker::occluders`).
    occluder: Vec<Option<u32>>,
}

impl Association {
    fn ids(&self) -> usize {
        self.is_tracked.len()
    }
}

/// The boxes of the instances `is_tracked` marks (empty for the others).
fn instance_boxes(inst: &InstanceMap, is_tracked: &[bool]) -> Vec<Extent> {
    let mut boxes = vec![Extent::empty(); is_tracked.len()];
    for (i, &id) in inst.ids.iter().enumerate() {
        if is_tracked.get(id as usize) == Some(&true) {
            boxes[id as usize].add(i as u32 % inst.width, i as u32 / inst.width);
        }
    }
    boxes
}

/// The tracks this frame keeps, in the order they are made, and where their pixels
/// come from.
struct NextTracks {
    tracks: Vec<Track>,
    /// Per new track: masked in this frame.
    masked: Vec<bool>,
    /// Instance id -> new track.
    new_of_inst: BTreeMap<u16, usize>,
    /// Old slot -> new track (undetected tracks carried or remembered).
    new_of_old: Vec<Option<usize>>,
    /// Per old slot: carried by the flow this frame.
    carried: Vec<bool>,
    /// Unknown-mover components (label per pixel, 0 none) and their new tracks.
    comp_labels: Vec<u16>,
    new_of_comp: Vec<usize>,
}

impl NextTracks {
    fn new(slots: usize) -> Self {
        Self {
            tracks: Vec::new(),
            masked: Vec::new(),
            new_of_inst: BTreeMap::new(),
            new_of_old: vec![None; slots],
            carried: vec![false; slots],
            comp_labels: Vec::new(),
            new_of_comp: Vec::new(),
        }
    }

    fn push(&mut self, track: Track, masked: bool) -> usize {
        self.masked.push(masked);
        self.tracks.push(track);
        self.tracks.len() - 1
    }
}

impl Tracker {
    /// Decides on tracks: marks held instances moving in `decisions`, appends carried and
    /// unknown movers, and sets their pixels in `mask`. Returns how many moving regions
    /// outside every instance and track started an unknown-mover track in this frame:
    /// motion that nothing known explains (someone the networks have not seen yet).
    pub fn apply(
        &mut self,
        instances: Option<&InstanceMap>,
        decisions: &mut Vec<InstanceDecision>,
        mask: &mut [bool],
        evidence: &FrameEvidence,
        config: &MaskConfig,
    ) -> usize {
        let (w, h) = evidence.gray.dimensions();
        let len = (w * h) as usize;
        if mask.len() != len {
            return 0;
        }
        if self.labels.len() != len {
            self.labels = vec![0; len];
            self.tracks.clear();
        }
        let empty = InstanceMap::empty(w, h);
        let inst = instances.filter(|i| i.ids.len() == len).unwrap_or(&empty);
        let mut a = self.associate(inst, decisions, evidence, config);
        let mut next = NextTracks::new(self.tracks.len());
        self.decide_detected(&a, inst, decisions, evidence, config, &mut next);
        let unexplained =
            self.find_unknown_movers(&mut a, inst, decisions, evidence, config, &mut next);
        self.keep_undetected(&a, inst, decisions, evidence, config, &mut next);
        self.paint(&a, inst, decisions, mask, evidence, config, next);
        unexplained
    }

    /// Association of this frame's instances with the tracks, warped by the flow
    /// (movers) or where they were (a still object whose pixels lie in a passer-by's
    /// halo gets dragged along by the warp). Instances of every class are tracked:
    /// movable ones decide by the paper's rule and their history, the others only by
    /// their history (see `Source::Moved`).
    fn associate(
        &self,
        inst: &InstanceMap,
        decisions: &[InstanceDecision],
        evidence: &FrameEvidence,
        config: &MaskConfig,
    ) -> Association {
        let (w, h) = evidence.gray.dimensions();
        let warped = self.warp(w, h, evidence.flow);
        let n_slots = self.tracks.len();
        let mut warped_area = vec![0usize; n_slots];
        for &l in warped.iter().filter(|&&l| l > 0) {
            warped_area[l as usize - 1] += 1;
        }
        let mut last_area = vec![0usize; n_slots];
        for &l in self.labels.iter().filter(|&&l| l > 0) {
            last_area[l as usize - 1] += 1;
        }
        let tracked: BTreeMap<u16, usize> = decisions
            .iter()
            .enumerate()
            .filter(|(_, d)| d.id > 0)
            .map(|(i, d)| (d.id, i))
            .collect();
        // Per-pixel lookups by id into dense tables: these loops run over every pixel.
        let n_ids = inst.ids.iter().copied().max().map_or(0, |m| m as usize + 1);
        let mut is_tracked = vec![false; n_ids];
        let mut is_movable = vec![false; n_ids];
        for (&id, &di) in &tracked {
            if let Some(t) = is_tracked.get_mut(id as usize) {
                *t = true;
                is_movable[id as usize] = config.is_movable(&decisions[di].class);
            }
        }
        let mut pairs: Vec<(f32, u16, usize)> = Vec::new();
        for (labels, area) in [(&warped, &warped_area), (&self.labels, &last_area)] {
            let mut dense = vec![0usize; n_ids * (n_slots + 1)];
            for (&id, &l) in inst.ids.iter().zip(labels) {
                if l > 0 && is_tracked[id as usize] {
                    dense[id as usize * (n_slots + 1) + l as usize] += 1;
                }
            }
            let inter: BTreeMap<(u16, u16), usize> = dense
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(k, &n)| (((k / (n_slots + 1)) as u16, (k % (n_slots + 1)) as u16), n))
                .collect();
            pairs.extend(inter.iter().filter_map(|(&(id, l), &n)| {
                let slot = l as usize - 1;
                let d = &decisions[tracked[&id]];
                let t = &self.tracks[slot];
                let compatible = t.class == d.class || t.class == UNKNOWN_CLASS;
                (compatible)
                    .then(|| association_score(n, d.pixels, area[slot]))
                    .flatten()
                    .map(|score| (score, id, slot))
            }));
        }
        let mut matched = vec![false; n_slots];
        let mut slot_of_inst = greedy_match(pairs, &mut matched);
        // Still tracks no detection took: a detection that no track took, inside where one
        // was last seen whole, continues it (a mover comes back elsewhere). Also while a
        // sliver of it is left in view: the sliver's warped mask drifts off with a
        // passer-by's halo, and the part that comes out again does not meet it (seated
        // people on walking_xyz came back as new tracks, for the paper's rule to decide
        // on the passer-by's flow for up to 40 frames).
        let hidden: Vec<usize> = (0..n_slots)
            .filter(|&s| !matched[s] && self.tracks[s].remembered_by_extent())
            .collect();
        // The tracked instances' boxes, for the hidden tracks' rounds (one pass, when one
        // of them runs).
        let boxes = OnceCell::new();
        let boxes_of = || boxes.get_or_init(|| instance_boxes(inst, &is_tracked));
        if !hidden.is_empty() && slot_of_inst.len() < tracked.len() {
            let mut pairs = Vec::new();
            for (&id, &di) in tracked
                .iter()
                .filter(|(id, _)| !slot_of_inst.contains_key(id))
            {
                let b = &boxes_of()[id as usize];
                for &slot in hidden.iter().filter(|_| b.pixels > 0) {
                    let t = &self.tracks[slot];
                    let inside = t.extent.map_or(0.0, |e| b.inside(&e));
                    if t.class == decisions[di].class && inside >= TRACK_MIN_CONTAINMENT {
                        pairs.push((inside, id, slot));
                    }
                }
            }
            slot_of_inst.extend(greedy_match(pairs, &mut matched));
        }
        let occluder = self.occluders(&matched, &slot_of_inst, inst, boxes_of, config);
        let behind: Vec<usize> = (0..n_slots)
            .filter(|&s| {
                let t = &self.tracks[s];
                !matched[s] && t.hidden_behind(t.occluder.or(occluder[s]), config)
            })
            .collect();
        let depth = evidence
            .depth
            .map(|d| d.as_raw().as_slice())
            .filter(|z| z.len() == inst.ids.len());
        if let (Some(z), false) = (
            depth,
            behind.is_empty() || slot_of_inst.len() == tracked.len(),
        ) {
            let pairs = self.behind_pairs(
                inst,
                decisions,
                z,
                &tracked,
                boxes_of(),
                &slot_of_inst,
                &behind,
                &occluder,
                config.working_px(HIDDEN_MOVER_MARGIN_PX),
            );
            slot_of_inst.extend(greedy_match(pairs, &mut matched));
        }
        Association {
            width: w,
            height: h,
            warped,
            warped_area,
            tracked,
            is_tracked,
            is_movable,
            matched,
            slot_of_inst,
            occluder,
        }
    }

    /// (score, instance, slot) candidates for the movers hidden behind another object
    /// (`behind`): a detection no track took that comes out beside the occluder's
    /// instance (boxes within `margin`) at the mover's last depth; the nearer in depth,
    /// the better.
    #[allow(clippy::too_many_arguments)]
    fn behind_pairs(
        &self,
        inst: &InstanceMap,
        decisions: &[InstanceDecision],
        z: &[f32],
        tracked: &BTreeMap<u16, usize>,
        boxes: &[Extent],
        slot_of_inst: &BTreeMap<u16, usize>,
        behind: &[usize],
        occluder: &[Option<u32>],
        margin: u32,
    ) -> Vec<(f32, u16, usize)> {
        // The depths of the detections no track took.
        let mut depths: Vec<Vec<f32>> = vec![Vec::new(); boxes.len()];
        for (i, &id) in inst.ids.iter().enumerate() {
            let untaken = boxes.get(id as usize).is_some_and(|b| b.pixels > 0)
                && !slot_of_inst.contains_key(&id);
            if untaken && valid_depth(z[i]) {
                depths[id as usize].push(z[i]);
            }
        }
        // Which instance each track taken so far is in this frame.
        let inst_of_track: BTreeMap<u32, u16> = slot_of_inst
            .iter()
            .map(|(&id, &slot)| (self.tracks[slot].id, id))
            .collect();
        let mut pairs = Vec::new();
        for (&id, &di) in tracked
            .iter()
            .filter(|(id, _)| !slot_of_inst.contains_key(id))
        {
            let Some(z_now) = median(&mut depths[id as usize]) else {
                continue;
            };
            let came_out = boxes[id as usize].grown(margin);
            for &slot in behind {
                let t = &self.tracks[slot];
                let occluder = occluder[slot]
                    .or(t.occluder)
                    .and_then(|o| inst_of_track.get(&o));
                let (Some(&o), Some(tz)) = (occluder, t.depth_m) else {
                    continue;
                };
                let off = (z_now - tz).abs() / depth_band(tz);
                if t.class == decisions[di].class
                    && off <= 1.0
                    && came_out.meets(&boxes[o as usize])
                {
                    pairs.push((1.0 - off, id, slot));
                }
            }
        }
        pairs
    }

    /// Per track slot the detection nobody took, the track (id) of the detected instance
    /// in front of it: the one whose box overlaps most of where it was last frame (grown
    /// by [`HIDDEN_MOVER_MARGIN_PX`]), nearer than it. Metric depth only (`depth_m`).
    fn occluders<'b>(
        &self,
        matched: &[bool],
        slot_of_inst: &BTreeMap<u16, usize>,
        inst: &InstanceMap,
        boxes_of: impl FnOnce() -> &'b Vec<Extent>,
        config: &MaskConfig,
    ) -> Vec<Option<u32>> {
        let n_slots = self.tracks.len();
        let mut out = vec![None; n_slots];
        let lost: Vec<usize> = (0..n_slots)
            .filter(|&s| !matched[s] && self.tracks[s].depth_m.is_some())
            .collect();
        if lost.is_empty() {
            return out;
        }
        let w = inst.width;
        let mut last = vec![Extent::empty(); n_slots];
        for (i, &l) in self.labels.iter().enumerate() {
            if l > 0 {
                last[l as usize - 1].add(i as u32 % w, i as u32 / w);
            }
        }
        let boxes = boxes_of();
        let margin = config.working_px(HIDDEN_MOVER_MARGIN_PX);
        for slot in lost {
            let (t, was) = (&self.tracks[slot], last[slot].grown(margin));
            let Some(tz) = t.depth_m.filter(|_| last[slot].pixels > 0) else {
                continue;
            };
            out[slot] = slot_of_inst
                .iter()
                .filter(|(_, &s)| {
                    self.tracks[s]
                        .depth_m
                        .is_some_and(|z| z + depth_band(z) < tz)
                })
                .filter_map(|(&id, &s)| {
                    let overlap = boxes.get(id as usize)?.overlap(&was);
                    (overlap > 0).then_some((overlap, self.tracks[s].id))
                })
                .max()
                .map(|(_, id)| id);
        }
        out
    }

    /// The detected instances' tracks: their evidence and their decisions.
    fn decide_detected(
        &mut self,
        a: &Association,
        inst: &InstanceMap,
        decisions: &mut [InstanceDecision],
        evidence: &FrameEvidence,
        config: &MaskConfig,
        next: &mut NextTracks,
    ) {
        let r_th = config.ratio_threshold;
        let release = self.config.release_s;
        let supported =
            |d: &InstanceDecision| d.known as f32 >= MOVED_MIN_KNOWN_SHARE * d.pixels as f32;
        for (&id, &di) in &a.tracked {
            let d = &mut decisions[di];
            let movable = a.is_movable.get(id as usize).copied().unwrap_or(false);
            let tentative = inst.tentative.contains(&id);
            // A faint detection starts a track too, unconfirmed (it holds nothing) until a
            // confident detection continues it or it persists: the detector scores a
            // person near the camera, cut by the image border, as faintly as a poster.
            // Its frames are masked only on the flow's own evidence (below).
            let mut track = match a.slot_of_inst.get(&id) {
                Some(&slot) => {
                    let mut t = self.tracks[slot].clone();
                    t.class.clone_from(&d.class);
                    t
                }
                None => self.new_track(&d.class, false),
            };
            track.missed = 0;
            track.occluder = None;
            track.seen = track.seen.saturating_add(1);
            track.confirmed |= !tentative || track.seen >= UNKNOWN_CONFIRM_FRAMES;
            // The depth change is the instance's own evidence, also where a neighbour's
            // halo contests its flow ratio (its pixels that land on the neighbour are
            // hidden there, left out). Movable classes only: a chair's depth is as noisy
            // as a person's, and the paper's rule masks no single frame of it either.
            if let Some(dz) = d.depth_change_m.filter(|_| movable) {
                let fast = f64::from(dz.abs()) >= DEPTH_MOVING_SPEED_M_S * evidence.dt;
                track.depth_frames = if fast {
                    track.depth_frames.saturating_add(1)
                } else {
                    0
                };
            }
            let by_depth = movable && track.depth_frames >= DEPTH_CONFIRM_FRAMES;
            if by_depth && !d.moving {
                d.moving = true;
                d.source = Source::Depth;
            }
            if d.contested {
                // A neighbour's halo is no evidence: a history of the track's own decides
                // (a seated person half hidden by a passer-by stays static, a walker
                // beside another stays moving); without one, the paper's rule alone.
                if by_depth {
                    track.observe_own(r_th, r_th, evidence.dt, release);
                } else if track.clean_frames >= MIN_CLEAN_HISTORY && release > 0.0 {
                    d.moving = false;
                }
            } else if let Some(r) = d.ratio.filter(|_| movable || supported(d)) {
                track.observe_own(if by_depth { r_th } else { r }, r_th, evidence.dt, release);
                track.note_moving(r >= r_th);
                if !movable {
                    // No frame's own ratio masks it, so a long still history must not
                    // delay it further: two moving frames latch it, as a new track.
                    track.log_odds = track.log_odds.max(LOG_ODDS_PRIOR);
                }
                // A faint detection decides as a confident one would, on its own evidence.
                d.moving |= tentative && r >= r_th;
            }
            // Without evidence this frame, the last frame decision stands for a while.
            let keeps_last = if d.ratio.is_some() {
                track.last_moving = d.moving;
                track.frames_unknown = 0;
                false
            } else if evidence.flow_mask.is_some() {
                track.frames_unknown = track.frames_unknown.saturating_add(1);
                track.last_moving && track.frames_unknown <= UNKNOWN_RATIO_HOLD_FRAMES
            } else {
                false
            };
            let on = if movable {
                d.moving || (release > 0.0 && (track.latched() || keeps_last))
            } else {
                release > 0.0 && track.latched()
            };
            if on && !d.moving {
                d.moving = true;
                d.source = if movable { Source::Held } else { Source::Moved };
            }
            d.track = Some(track.id);
            d.p_moving = Some(track.p_moving());
            track.latched_when_seen = track.latched();
            let t = next.push(track, on);
            next.new_of_inst.insert(id, t);
        }
    }

    /// Moving regions outside every instance and track: continued or new tracks of
    /// class [`UNKNOWN_CLASS`]. Returns how many new ones started.
    fn find_unknown_movers(
        &mut self,
        a: &mut Association,
        inst: &InstanceMap,
        decisions: &mut Vec<InstanceDecision>,
        evidence: &FrameEvidence,
        config: &MaskConfig,
        next: &mut NextTracks,
    ) -> usize {
        let Some(fm) = evidence
            .flow_mask
            .filter(|_| self.config.unknown_movers && config.unknown_movers)
        else {
            return 0;
        };
        let (w, h) = (a.width, a.height);
        let (r_th, release) = (config.ratio_threshold, self.config.release_s);
        // Movable instances, and those of other classes once their tracks mask them.
        let mut explains = a.is_movable.clone();
        for (&id, &t) in &next.new_of_inst {
            if let Some(e) = explains.get_mut(id as usize) {
                *e |= next.masked[t];
            }
        }
        let covered: Vec<bool> = inst
            .ids
            .iter()
            .zip(&a.warped)
            .map(|(&id, &l)| {
                explains[id as usize]
                    || (l > 0
                        && !a.matched[l as usize - 1]
                        && self.tracks[l as usize - 1].class != UNKNOWN_CLASS)
            })
            .collect();
        // No unknown mover starts within the flow's halo around movable instances and
        // tracks: the flow carries their motion that far into the background.
        let covered = dilate(&covered, w, h, fm.halo_px);
        let cell = config.working_px(UNKNOWN_CELL);
        let (labels, comps) = unknown_components(evidence.gray, fm, &covered, cell);
        // Match each component with an unknown track by warped IoU.
        let mut inter: BTreeMap<(u16, u16), usize> = BTreeMap::new();
        for (&c, &l) in labels.iter().zip(&a.warped) {
            if c > 0 && l > 0 && !a.matched[l as usize - 1] {
                *inter.entry((c, l)).or_insert(0) += 1;
            }
        }
        let pairs: Vec<(f32, u16, usize)> = inter
            .iter()
            .filter_map(|(&(c, l), &n)| {
                let slot = l as usize - 1;
                let union = (comps[c as usize - 1] + a.warped_area[slot])
                    .saturating_sub(n)
                    .max(1);
                let iou = n as f32 / union as f32;
                (self.tracks[slot].class == UNKNOWN_CLASS && iou >= TRACK_MIN_IOU)
                    .then_some((iou, c, slot))
            })
            .collect();
        let slot_of_comp = greedy_match(pairs, &mut a.matched);
        let mut unexplained = 0;
        for (ci, &pixels) in comps.iter().enumerate() {
            let c = ci as u16 + 1;
            let mut track = match slot_of_comp.get(&c) {
                Some(&slot) => self.tracks[slot].clone(),
                None => {
                    unexplained += 1;
                    self.new_track(UNKNOWN_CLASS, false)
                }
            };
            track.missed = 0;
            track.occluder = None;
            track.seen = track.seen.saturating_add(1);
            track.observe(1.0, r_th, evidence.dt, release);
            track.confirmed |= track.seen >= UNKNOWN_CONFIRM_FRAMES;
            let on = track.latched();
            if on {
                decisions.push(track.decision(Source::Unknown, pixels, pixels, Some(1.0)));
            }
            let t = next.push(track, on);
            next.new_of_comp.push(t);
        }
        next.comp_labels = labels;
        unexplained
    }

    /// Tracks nobody detected: carried while moving, else kept unmasked for a while so
    /// that a redetection finds its history.
    fn keep_undetected(
        &self,
        a: &Association,
        inst: &InstanceMap,
        decisions: &mut Vec<InstanceDecision>,
        evidence: &FrameEvidence,
        config: &MaskConfig,
        next: &mut NextTracks,
    ) {
        let Some(fm) = evidence.flow_mask else {
            return;
        };
        let (r_th, release) = (config.ratio_threshold, self.config.release_s);
        let n_slots = self.tracks.len();
        let mut known = vec![0usize; n_slots];
        let mut moving = vec![0usize; n_slots];
        // Pixels another instance covers move with it (a passer-by in front of a
        // seated person's remembered mask): no evidence of the remembered track's own.
        for (i, &l) in a.warped.iter().enumerate() {
            if l > 0 && fm.known[i] && inst.ids[i] == 0 {
                known[l as usize - 1] += 1;
                moving[l as usize - 1] += usize::from(fm.moving[i]);
            }
        }

        for slot in (0..n_slots).filter(|&s| !a.matched[s]) {
            let mut track = self.tracks[slot].clone();
            track.missed = track.missed.saturating_add(1);
            track.seen = 0;
            if let Some(o) = a.occluder[slot] {
                track.occluder = Some(o);
            }
            // A still one with nothing of it in view is remembered, without pixels, and a
            // mover hidden behind another (its warped mask lies on the occluder, which
            // says nothing of it) for as long; the rest for the carry's bound.
            let memory = (OCCLUDED_MEMORY_S / evidence.dt.max(f64::EPSILON)).ceil();
            let remembered = (track.hidden_behind(track.occluder, config)
                || (a.warped_area[slot] == 0 && track.remembered_by_extent()))
                && f64::from(track.missed) <= memory;
            let within_carry = track.missed <= self.config.max_carry_frames.max(1);
            if !(remembered || (within_carry && a.warped_area[slot] > 0)) {
                continue;
            }
            let ratio = (known[slot] > 0).then(|| moving[slot] as f32 / known[slot] as f32);
            let carry = self.config.max_carry_frames > 0
                && within_carry
                && track.latched()
                && ratio.is_some_and(|r| r >= CARRY_MIN_RATIO);
            if carry {
                // The residual still says moving: evidence as if detected.
                track.observe(1.0, r_th, evidence.dt, release);
                decisions.push(track.decision(
                    Source::Carried,
                    a.warped_area[slot],
                    known[slot],
                    ratio,
                ));
            } else if track.class == UNKNOWN_CLASS {
                continue;
            } else if let Some(r) = ratio.filter(|&r| track.latched() || r < r_th) {
                // A still track's warped mask lies where the object was, often in an
                // occluder's halo now: static evidence only (moving evidence latched a
                // seated person on a walker's flow while it was hidden, to be held once
                // it came out).
                track.observe(r, r_th, evidence.dt, release);
            }
            next.new_of_old[slot] = Some(next.push(track, carry));
            next.carried[slot] = carry;
        }
    }

    /// This frame's track masks into `mask` (detections, then unknown components, then
    /// carried and remembered tracks' warped masks), the movers grown through the
    /// moving cluster, and the tracks and labels the next frame starts from.
    #[allow(clippy::too_many_arguments)]
    fn paint(
        &mut self,
        a: &Association,
        inst: &InstanceMap,
        decisions: &mut Vec<InstanceDecision>,
        mask: &mut [bool],
        evidence: &FrameEvidence,
        config: &MaskConfig,
        next: NextTracks,
    ) {
        let (w, h) = (a.width, a.height);
        let NextTracks {
            mut tracks,
            masked,
            new_of_inst,
            new_of_old,
            carried,
            comp_labels,
            new_of_comp,
        } = next;
        let near_moving = match evidence.flow_mask {
            Some(fm) if carried.iter().any(|&c| c) => Some(dilate(
                &fm.moving,
                w,
                h,
                config.working_px(CARRY_CLEARANCE_PX),
            )),
            _ => None,
        };
        let mut track_of_id: Vec<Option<usize>> = vec![None; a.ids()];
        for (&id, &t) in &new_of_inst {
            if let Some(slot) = track_of_id.get_mut(id as usize) {
                *slot = Some(t);
            }
        }
        let mut labels = vec![0u16; mask.len()];
        // Where each detected track is seen this frame (its extent, below), and its
        // depths (metric depth only).
        let mut seen = vec![Extent::empty(); tracks.len()];
        let z = evidence
            .depth
            .map(|d| d.as_raw().as_slice())
            .filter(|z| z.len() == mask.len());
        let mut depths: Vec<Vec<f32>> =
            vec![Vec::new(); if z.is_some() { tracks.len() } else { 0 }];
        for i in 0..mask.len() {
            let id = inst.ids[i] as usize;
            if let Some(t) = track_of_id.get(id).copied().flatten() {
                // The track's decision replaces the frame's own (fuse painted it).
                labels[i] = t as u16 + 1;
                mask[i] = masked[t];
                seen[t].add(i as u32 % w, i as u32 / w);
                if let Some(z) = z.map(|z| z[i]).filter(|&z| valid_depth(z)) {
                    depths[t].push(z);
                }
                continue;
            }
            let new = comp_labels
                .get(i)
                .filter(|&&c| c > 0)
                .map(|&c| new_of_comp[c as usize - 1])
                .or_else(|| {
                    let slot = (a.warped[i] as usize).checked_sub(1)?;
                    let near = near_moving.as_ref().is_none_or(|n| n[i]);
                    new_of_old[slot].filter(|_| !carried[slot] || near)
                });
            if let Some(t) = new {
                labels[i] = t as u16 + 1;
                mask[i] |= masked[t];
            }
        }
        if self.config.extend_movers {
            let cell = config.working_px(UNKNOWN_CELL);
            for (t, pixels) in extend_movers(evidence, inst, mask, &labels, cell) {
                decisions.push(tracks[t].decision(Source::Extended, pixels, pixels, None));
            }
        }
        // Extents follow detected tracks while they are seen whole.
        let decay = 0.5f64.powf(evidence.dt / EXTENT_PEAK_HALF_LIFE_S) as f32;
        for &t in new_of_inst.values() {
            if let Some(d) = depths.get_mut(t) {
                tracks[t].depth_m = median(d);
            }
            let (track, e) = (&mut tracks[t], seen[t]);
            let pixels = e.pixels as f32;
            track.peak_pixels *= decay;
            if pixels > 0.0 && pixels >= track.peak_pixels {
                track.extent = Some(e);
            }
            track.peak_pixels = track.peak_pixels.max(pixels);
        }
        // u16 labels bound the track count; a frame with more objects forgets the rest.
        tracks.truncate(u16::MAX as usize - 1);
        self.tracks = tracks;
        self.labels = labels;
    }
}

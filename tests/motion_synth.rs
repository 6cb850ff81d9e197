//! Motion masks on the synthetic walking sequences against their ground truth: the
//! flow-guided mask alone, and semantic-flow with the ground-truth instances; static
//! objects of movable classes (the seated person) must not be flagged. The monocular
//! masks (no depth: the oriented epipolar residual and the hold) are held to the walkers
//! being masked in most frames.

use std::collections::BTreeMap;

use sfgslam::dataset::frame::Frame;
use sfgslam::dataset::tum;
use sfgslam::motion::flow::{DisFlow, DisPreset};
use sfgslam::motion::pipeline::{
    default_flow_gap, DepthSource, FlowDirection, MonoResidual, MotionRemoval,
    DEFAULT_MASK_DOWNSCALE,
};
use sfgslam::motion::semantic::FolderSegmenter;
use sfgslam::motion::tracks::TrackConfig;
use sfgslam::motion::{Intrinsics, MaskConfig, Variant};
use sfgslam::settings::Settings;
use sfgslam::synth::{render_tum, SynthSummary, TumPreset};

const FRAMES: usize = 30;

struct Scores {
    ious: Vec<f64>,
    /// Per static movable object: frames seen, frames flagged moving.
    static_flags: BTreeMap<u16, (usize, usize)>,
}

fn iou(a: &[bool], b: &[bool]) -> Option<f64> {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.iter().zip(b) {
        inter += usize::from(x && y);
        union += usize::from(x || y);
    }
    (union > 0).then(|| inter as f64 / union as f64)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn score(summary: &SynthSummary, variant: Variant, downscale: u32) -> Scores {
    score_with(
        summary,
        variant,
        DepthSource::Given,
        TrackConfig::default(),
        |_| {},
        downscale,
    )
}

fn score_with(
    summary: &SynthSummary,
    variant: Variant,
    depth: DepthSource,
    tracks: TrackConfig,
    edit: fn(&mut Frame),
    downscale: u32,
) -> Scores {
    let settings = Settings::load(&summary.settings).unwrap();
    let seq = tum::open_associations(
        &summary.sequence_dir,
        &summary.sequence_dir.join("associations.txt"),
    )
    .unwrap();
    let k = Intrinsics::from_settings(&settings);
    let config = MaskConfig {
        variant,
        ..MaskConfig::default()
    };
    let instances = summary.gt_dir.join("instances");
    let mut removal = MotionRemoval::new(
        config,
        k,
        depth,
        FlowDirection::Backward,
        default_flow_gap(settings.camera.fps),
        Some(Box::new(FolderSegmenter::new(&instances).unwrap())),
        // As the command line builds it for a shrunk working image.
        Some(Box::new(
            DisFlow::downscaled(DisPreset::Fast, 1, downscale).unwrap(),
        )),
    )
    .unwrap()
    .with_tracks(tracks)
    .with_downscale(downscale);
    let static_movable: Vec<u16> = summary
        .objects
        .iter()
        .filter(|o| !o.moving && MaskConfig::default().is_movable(&o.class))
        .map(|o| o.id)
        .collect();
    let mut scores = Scores {
        ious: Vec::new(),
        static_flags: BTreeMap::new(),
    };
    for rec in &seq.frames {
        let mut frame = rec.load(settings.depth_map_factor).unwrap();
        edit(&mut frame);
        let out = removal.push(frame).unwrap().unwrap();
        if rec.index == 0 {
            continue; // no flow partner yet
        }
        let gt = image::open(
            summary
                .gt_dir
                .join("dynamic")
                .join(format!("{}.png", rec.stem)),
        )
        .unwrap()
        .to_luma8();
        let gt: Vec<bool> = gt.as_raw().iter().map(|&v| v != 0).collect();
        let ours: Vec<bool> = out.mask.iter().map(|&v| v != 0).collect();
        if gt.iter().any(|&g| g) {
            if let Some(v) = iou(&ours, &gt) {
                scores.ious.push(v);
            }
        }
        for d in &out.decisions {
            if static_movable.contains(&d.id) {
                let e = scores.static_flags.entry(d.id).or_insert((0, 0));
                e.0 += 1;
                e.1 += usize::from(d.moving);
            }
        }
    }
    scores
}

fn check_preset(preset: TumPreset, seed: u64, downscale: u32) {
    let dir = tempfile::tempdir().unwrap();
    let summary = render_tum(preset, FRAMES, seed, dir.path()).unwrap();
    let flow = score(&summary, Variant::Flow, downscale);
    let sf = score(&summary, Variant::SemanticFlow, downscale);
    let (f, s) = (median(flow.ious.clone()), median(sf.ious.clone()));
    eprintln!(
        "{preset:?} at 1/{downscale}: median IoU flow {f:.3}, semantic-flow {s:.3}; static movable {:?}",
        sf.static_flags
    );
    assert!(
        flow.ious.len() >= FRAMES / 2,
        "moving objects visible in too few frames"
    );
    assert!(f >= 0.5, "{preset:?}: flow IoU {f}");
    assert!(s >= 0.85, "{preset:?}: semantic-flow IoU {s}");
    for (id, (seen, flagged)) in &sf.static_flags {
        assert!(
            (*flagged as f64) < 0.05 * *seen as f64,
            "{preset:?}: static object {id} flagged in {flagged}/{seen} frames"
        );
    }
}

#[test]
fn walking_xyz_masks_match_ground_truth() {
    check_preset(TumPreset::WalkingXyz, 11, 1);
}

/// The default working resolution (flow, residual and decision at half size, the mask
/// scaled back) holds the same bounds against the full-resolution ground truth.
#[test]
fn walking_xyz_masks_match_ground_truth_at_the_working_resolution() {
    check_preset(TumPreset::WalkingXyz, 11, DEFAULT_MASK_DOWNSCALE);
}

#[test]
fn walking_halfsphere_masks_match_ground_truth_at_the_working_resolution() {
    check_preset(TumPreset::WalkingHalfsphere, 13, DEFAULT_MASK_DOWNSCALE);
}

#[test]
fn walking_rpy_masks_match_ground_truth() {
    check_preset(TumPreset::WalkingRpy, 12, 1);
}

#[test]
fn walking_halfsphere_masks_match_ground_truth() {
    check_preset(TumPreset::WalkingHalfsphere, 13, 1);
}

#[test]
fn walking_static_masks_match_ground_truth() {
    check_preset(TumPreset::WalkingStatic, 14, 1);
}

/// NaN, +Inf and -Inf depth (bands at the image's sides and top) are no depth: the
/// pipeline does not fail, the walkers are still masked and the seated person is not.
#[test]
fn non_finite_depth_is_no_depth() {
    let dir = tempfile::tempdir().unwrap();
    let summary = render_tum(TumPreset::WalkingXyz, FRAMES, 7, dir.path()).unwrap();
    let poison = |frame: &mut Frame| {
        let depth = frame.depth.as_mut().unwrap();
        let (w, _) = depth.dimensions();
        for (x, y, d) in depth.enumerate_pixels_mut() {
            if x < 60 {
                d.0[0] = f32::NAN;
            } else if x >= w - 60 {
                d.0[0] = f32::INFINITY;
            } else if y < 40 {
                d.0[0] = f32::NEG_INFINITY;
            }
        }
    };
    let clean = score(&summary, Variant::SemanticFlow, 1);
    let poisoned = score_with(
        &summary,
        Variant::SemanticFlow,
        DepthSource::Given,
        TrackConfig::default(),
        poison,
        1,
    );
    let (c, p) = (median(clean.ious), median(poisoned.ious.clone()));
    eprintln!("walking_xyz median IoU: clean depth {c:.3}, non-finite bands {p:.3}");
    assert!(poisoned.ious.len() >= FRAMES / 2);
    assert!(
        p >= 0.8 * c,
        "median IoU {p} with non-finite depth, {c} without"
    );
    for (id, (seen, flagged)) in &poisoned.static_flags {
        assert!(
            (*flagged as f64) < 0.1 * *seen as f64,
            "static object {id} flagged in {flagged}/{seen} frames"
        );
    }
}

/// Monocular: walkers masked (IoU >= 0.5 with the moving ground truth) in most frames,
/// the seated person rarely; the instance tracks are what makes the difference.
#[test]
fn monocular_walking_xyz_masks_follow_the_walkers() {
    const MONO_FRAMES: usize = 60;
    let dir = tempfile::tempdir().unwrap();
    let summary = render_tum(TumPreset::WalkingXyz, MONO_FRAMES, 14, dir.path()).unwrap();
    let depth_free = DepthSource::Monocular(MonoResidual::Epipolar);
    let share = |s: &Scores| {
        s.ious.iter().filter(|&&v| v >= 0.5).count() as f64 / s.ious.len().max(1) as f64
    };
    let held = score_with(
        &summary,
        Variant::SemanticFlow,
        depth_free,
        TrackConfig::default(),
        |_| {},
        1,
    );
    let per_frame = TrackConfig {
        release_s: 0.0,
        max_carry_frames: 0,
        unknown_movers: false,
        extend_movers: false,
    };
    let fresh = score_with(
        &summary,
        Variant::SemanticFlow,
        depth_free,
        per_frame,
        |_| {},
        1,
    );
    eprintln!(
        "monocular walking_xyz: walkers masked in {:.2} of frames with the hold, {:.2} without; \
         static movable {:?}",
        share(&held),
        share(&fresh),
        held.static_flags
    );
    assert!(held.ious.len() >= MONO_FRAMES / 2);
    assert!(share(&held) >= 0.8, "walkers masked in {:.2}", share(&held));
    assert!(share(&held) > share(&fresh), "the tracks add frames");
    for (id, (seen, flagged)) in &held.static_flags {
        assert!(
            (*flagged as f64) < 0.25 * *seen as f64,
            "static object {id} flagged in {flagged}/{seen} frames"
        );
    }
}

//! Instance tracks through the whole mask pipeline (RGB-D, rendered rooms, DIS flow):
//! a detector dropout is carried by the flow, and the static room stays clean with every
//! track mechanism on (unknown movers included). Each test also runs the pipeline with
//! the mechanism off, so that it fails where the mechanism does nothing.

use sfgslam::dataset::tum;
use sfgslam::eval::masks::{read_objects, MaskScorer};
use sfgslam::motion::flow::{DisFlow, DisPreset};
use sfgslam::motion::fusion::Source;
use sfgslam::motion::instances::InstanceMap;
use sfgslam::motion::pipeline::{
    default_flow_gap, DepthSource, FlowDirection, MaskOutput, MotionRemoval,
};
use sfgslam::motion::semantic::{FolderSegmenter, SegmentInput, Segmenter};
use sfgslam::motion::tracks::TrackConfig;
use sfgslam::motion::{Intrinsics, MaskConfig, MotionError};
use sfgslam::settings::Settings;
use sfgslam::synth::{render_tum, SynthSummary, TumPreset};

/// The ground-truth instances with the movers' detections dropped in `frames`: a
/// detector that misses people for a run of frames, as NanoDet does on real video.
struct Dropout {
    inner: FolderSegmenter,
    frames: std::ops::Range<usize>,
    drop_ids: Vec<u16>,
    index: usize,
}

impl Segmenter for Dropout {
    fn segment(&mut self, input: &SegmentInput<'_>) -> Result<InstanceMap, MotionError> {
        let mut map = self.inner.segment(input)?;
        if self.frames.contains(&self.index) {
            for id in map.ids.iter_mut() {
                if self.drop_ids.contains(id) {
                    *id = 0;
                }
            }
            for id in &self.drop_ids {
                map.classes.remove(id);
            }
        }
        self.index += 1;
        Ok(map)
    }
}

/// Runs the RGB-D mask pipeline over the sequence; `sink` sees every output.
fn run(
    summary: &SynthSummary,
    segmenter: Box<dyn Segmenter>,
    tracks: TrackConfig,
    mut sink: impl FnMut(usize, &MaskOutput),
) {
    let settings = Settings::load(&summary.settings).unwrap();
    let seq = tum::open_associations(
        &summary.sequence_dir,
        &summary.sequence_dir.join("associations.txt"),
    )
    .unwrap();
    let mut removal = MotionRemoval::new(
        MaskConfig::default(),
        Intrinsics::from_settings(&settings),
        DepthSource::Given,
        FlowDirection::Backward,
        default_flow_gap(settings.camera.fps),
        Some(segmenter),
        Some(Box::new(DisFlow::new(DisPreset::Fast).unwrap())),
    )
    .unwrap()
    .with_tracks(tracks);
    for rec in &seq.frames {
        let frame = rec.load(settings.depth_map_factor).unwrap();
        let out = removal.push(frame).unwrap().unwrap();
        sink(rec.index, &out);
    }
}

fn gt_ids(summary: &SynthSummary, stem: &str) -> Vec<u16> {
    image::open(summary.gt_dir.join("instances").join(format!("{stem}.png")))
        .unwrap()
        .into_luma16()
        .into_raw()
}

const DROPOUT: std::ops::Range<usize> = 12..22;

/// Per dropped frame: the share of the movers' visible pixels that is masked.
fn dropout_coverage(summary: &SynthSummary, tracks: TrackConfig) -> Vec<f64> {
    let movers: Vec<u16> = summary
        .objects
        .iter()
        .filter(|o| o.moving)
        .map(|o| o.id)
        .collect();
    let seg = Dropout {
        inner: FolderSegmenter::new(&summary.gt_dir.join("instances")).unwrap(),
        frames: DROPOUT,
        drop_ids: movers.clone(),
        index: 0,
    };
    let mut shares = Vec::new();
    run(summary, Box::new(seg), tracks, |i, out| {
        if DROPOUT.contains(&i) {
            let ids = gt_ids(summary, &out.frame.stem);
            let (mut px, mut masked) = (0usize, 0usize);
            for (id, &m) in ids.iter().zip(&out.mask) {
                if movers.contains(id) {
                    px += 1;
                    masked += usize::from(m != 0);
                }
            }
            shares.push(masked as f64 / px.max(1) as f64);
            if px > 0 {
                assert!(
                    out.decisions.iter().all(|d| d.source != Source::Detected
                        || !d.moving
                        || !movers.contains(&d.id)),
                    "frame {i}: the dropped walkers were not detected"
                );
            }
        }
    });
    shares
}

#[test]
fn a_detector_dropout_of_ten_frames_is_carried_by_the_flow() {
    let dir = tempfile::tempdir().unwrap();
    let summary = render_tum(TumPreset::WalkingXyz, DROPOUT.end + 2, 41, dir.path()).unwrap();
    let carried = dropout_coverage(&summary, TrackConfig::default());
    let no_carry = TrackConfig {
        max_carry_frames: 0,
        ..TrackConfig::default()
    };
    let unknown_only = dropout_coverage(&summary, no_carry.clone());
    let off = dropout_coverage(
        &summary,
        TrackConfig {
            unknown_movers: false,
            ..no_carry
        },
    );
    eprintln!(
        "walkers masked during the dropout: carried {carried:.2?}, by the unknown-mover \
         fallback alone {unknown_only:.2?}, with neither {off:.2?}"
    );
    assert!(
        carried.iter().all(|&s| s >= 0.6),
        "carried masks cover the walkers: {carried:.2?}"
    );
    assert!(
        off.iter().all(|&s| s < 0.2),
        "nothing masks them otherwise: {off:.2?}"
    );
    // Undetected walkers are also movers of unknown class once they have persisted (a
    // frame or two later than the confirmation while they leave the other's halo).
    let confirm = sfgslam::motion::tracks::UNKNOWN_CONFIRM_FRAMES as usize;
    assert!(
        unknown_only[confirm + 2..].iter().all(|&s| s >= 0.5),
        "{unknown_only:.2?}"
    );
}

#[test]
fn the_static_room_stays_clean_with_every_track_mechanism_on() {
    const FRAMES: usize = 40;
    let dir = tempfile::tempdir().unwrap();
    let summary = render_tum(TumPreset::Static, FRAMES, 43, dir.path()).unwrap();
    let mut scorer = MaskScorer::new(read_objects(&summary.gt_dir).unwrap());
    let mut masked_share: f64 = 0.0;
    let mut unknown = 0;
    let (w, _) = (640u32, 480u32);
    run(
        &summary,
        Box::new(FolderSegmenter::new(&summary.gt_dir.join("instances")).unwrap()),
        TrackConfig::default(),
        |i, out| {
            if i == 0 {
                return; // no flow partner: the semantic fallback masks the seated person
            }
            let masked = out.mask.iter().filter(|&&m| m != 0).count();
            masked_share = masked_share.max(masked as f64 / out.mask.len() as f64);
            unknown += out
                .decisions
                .iter()
                .filter(|d| matches!(d.source, Source::Unknown | Source::Moved))
                .count();
            let ids = gt_ids(&summary, &out.frame.stem);
            let mask: Vec<bool> = out.mask.iter().map(|&m| m != 0).collect();
            scorer.add(i as f64 / 30.0, w, &ids, &mask);
        },
    );
    let report = scorer.report();
    eprintln!(
        "static room: most masked {:.4} of a frame, {unknown} unknown or moved, statics flagged {:.3}",
        masked_share, report.max_static_share
    );
    assert!(report
        .objects
        .iter()
        .any(|o| o.kind == "static" && o.frames > 0));
    assert_eq!(report.max_static_share, 0.0, "a static object was flagged");
    assert_eq!(
        unknown, 0,
        "a mover of unknown or static class in a static room"
    );
    assert!(masked_share < 0.005, "{masked_share} of a frame masked");
}

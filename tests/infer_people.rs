//! The embedded person detectors on real footage (`vtest.avi`, Debian's `opencv-doc`):
//! the positions the models note gives for frame 100, and the two conditions handheld
//! footage adds (a 16:9 frame, camera-shake blur) under which NanoDet squashed into its
//! square input lost people.

#[path = "support/footage.rs"]
mod footage;

use footage::{handheld_frames, video_frames, VTEST};
use sfgslam::infer::embedded::PersonFallback;
use sfgslam::infer::movenet::MoveNet;
use sfgslam::infer::nanodet::NanoDet;
use sfgslam::infer::rvm::Rvm;
use sfgslam::infer::EmbeddedSegmenter;

/// Walkers of frame 100 as the models note gives them (x0, y0, x1, y1).
const WALKERS_100: [[f32; 4]; 3] = [
    [588.0, 154.0, 618.0, 233.0],
    [347.0, 199.0, 381.0, 273.0],
    [492.0, 146.0, 520.0, 221.0],
];

fn centre_inside(b: &[f32; 4], r: &[f32; 4]) -> bool {
    let (cx, cy) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
    cx > r[0] && cx < r[2] && cy > r[1] && cy < r[3]
}

#[test]
fn nanodet_with_the_aspect_kept_finds_more_people_in_blurred_widescreen_frames() {
    let frames = handheld_frames(VTEST, 40..52);
    let mut kept = NanoDet::shipped(2).unwrap();
    let mut squashed = NanoDet::shipped(2).unwrap();
    squashed.keep_aspect = false;
    let count = |det: &mut NanoDet| -> usize {
        frames
            .iter()
            .map(|f| {
                det.detect(f)
                    .unwrap()
                    .iter()
                    .filter(|d| d.class == "person")
                    .count()
            })
            .sum()
    };
    let (k, s) = (count(&mut kept), count(&mut squashed));
    eprintln!("persons over 12 frames: aspect kept {k}, squashed {s}");
    // About 5 people are in view in every frame.
    assert!(k >= 40, "aspect kept: {k}");
    assert!(k as f64 >= 1.3 * s as f64, "aspect kept {k}, squashed {s}");
}

#[test]
fn movenet_at_512_finds_the_walkers_of_frame_100() {
    let frame = &video_frames(VTEST, 100..101)[0];
    let mut net = MoveNet::shipped(2).unwrap();
    net.input_size = 512;
    let dets = net.detect(frame).unwrap();
    for w in &WALKERS_100 {
        assert!(
            dets.iter().any(|d| centre_inside(&d.bbox, w)),
            "walker {w:?} not found in {dets:#?}"
        );
    }
    // Nothing at the parked van.
    let van = [653.0, 45.0, 722.0, 98.0];
    assert!(
        !dets.iter().any(|d| centre_inside(&d.bbox, &van)),
        "{dets:#?}"
    );
}

#[test]
fn rvm_mattes_the_walkers_and_not_the_van_once_its_state_builds_up() {
    let mut net = Rvm::shipped(2).unwrap();
    let mut matte = None;
    for f in video_frames(VTEST, 88..101) {
        matte = Some(net.matte(&f).unwrap());
    }
    let matte = matte.unwrap();
    let mean = |r: [f32; 4]| {
        let mut sum = 0.0;
        let mut n = 0;
        for y in r[1] as u32..r[3] as u32 {
            for x in r[0] as u32..r[2] as u32 {
                sum += matte.alpha[(y * matte.width + x) as usize];
                n += 1;
            }
        }
        sum / n as f32
    };
    for w in WALKERS_100 {
        assert!(mean(w) > 0.2, "walker {w:?}: mean alpha {}", mean(w));
    }
    let van = mean([653.0, 45.0, 722.0, 98.0]);
    assert!(van < 0.05, "van: mean alpha {van}");
}

#[test]
fn the_rvm_fallback_adds_people_nanodet_misses() {
    let frames = handheld_frames(VTEST, 130..142);
    let movable = vec!["person".to_string()];
    let persons = |seg: &mut EmbeddedSegmenter| -> usize {
        frames
            .iter()
            .map(|f| seg.instances(f, None).unwrap().0.classes.len())
            .sum()
    };
    let alone = persons(&mut EmbeddedSegmenter::shipped(2, &movable).unwrap());
    let with_rvm = persons(
        &mut EmbeddedSegmenter::shipped(2, &movable)
            .unwrap()
            .with_fallback(PersonFallback::Rvm(Box::new(Rvm::shipped(2).unwrap()))),
    );
    eprintln!("person instances over 12 frames: NanoDet {alone}, with RVM {with_rvm}");
    assert!(with_rvm > alone, "NanoDet {alone}, with RVM {with_rvm}");
}

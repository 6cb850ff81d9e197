//! Real footage: `vtest.avi` from Debian's `opencv-doc` (static camera, people walking,
//! a parked van). With the embedded backends the walking people are flagged as moving
//! and the van is not.

use sfgslam::dataset::Frame;
use sfgslam::infer::nanodet::NanoDet;
use sfgslam::infer::EmbeddedSegmenter;
use sfgslam::motion::flow::{DisFlow, DisPreset};
use sfgslam::motion::pipeline::{DepthSource, FlowDirection, MonoResidual, MotionRemoval};
use sfgslam::motion::{Intrinsics, MaskConfig};
use sfgslam::vision::VideoReader;

const VIDEO: &str = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

fn frames(range: std::ops::Range<usize>) -> Vec<image::RgbImage> {
    let mut reader =
        VideoReader::open(VIDEO).unwrap_or_else(|e| panic!("{VIDEO}: {e} (run `make setup`)"));
    let mut out = Vec::new();
    for i in 0..range.end {
        let frame = reader.next_frame().unwrap();
        let frame = frame.unwrap_or_else(|| panic!("video ended at {i}"));
        if i >= range.start {
            out.push(frame);
        }
    }
    out
}

#[test]
fn nanodet_finds_the_people_and_the_van_of_frame_100() {
    let frame = &frames(100..101)[0];
    let mut det = NanoDet::shipped(2).unwrap();
    let dets = det.detect(frame).unwrap();
    let persons = dets.iter().filter(|d| d.class == "person").count();
    assert!(persons >= 4, "{dets:#?}");
    // The models README: the van as class 7 (truck) at about (653,45)-(722,98).
    let van = dets
        .iter()
        .find(|d| d.class == "truck")
        .expect("van detected");
    let [x0, y0, x1, y1] = van.bbox;
    assert!(
        (x0 - 653.0).abs() < 8.0 && (y0 - 45.0).abs() < 8.0,
        "{van:?}"
    );
    assert!(
        (x1 - 722.0).abs() < 8.0 && (y1 - 98.0).abs() < 8.0,
        "{van:?}"
    );
}

#[test]
fn walking_people_are_flagged_and_the_van_is_not() {
    let config = MaskConfig::default();
    let seg = EmbeddedSegmenter::shipped(2, &config.movable_classes).unwrap();
    let first = &frames(0..1)[0];
    let k = Intrinsics::guess(first.width(), first.height());
    let mut removal = MotionRemoval::new(
        config,
        k,
        DepthSource::Monocular(MonoResidual::Homography),
        FlowDirection::Backward,
        sfgslam::motion::pipeline::default_flow_gap(10.0),
        Some(Box::new(seg)),
        Some(Box::new(DisFlow::new(DisPreset::Fast).unwrap())),
    )
    .unwrap();
    let (mut persons, mut persons_moving, mut vans, mut vans_moving) = (0, 0, 0, 0);
    for (i, rgb) in frames(90..110).into_iter().enumerate() {
        let out = removal
            .push(Frame::from_rgb(i, format!("{i:06}"), i as f64 / 10.0, rgb))
            .unwrap()
            .unwrap();
        if i == 0 {
            continue; // no flow partner yet
        }
        for d in &out.decisions {
            match d.class.as_str() {
                "person" => {
                    persons += 1;
                    persons_moving += usize::from(d.moving);
                }
                "truck" | "car" | "bus" => {
                    vans += 1;
                    vans_moving += usize::from(d.moving);
                }
                _ => {}
            }
        }
    }
    eprintln!("persons {persons_moving}/{persons} moving, vans {vans_moving}/{vans} moving");
    assert!(persons > 40, "people detected in 19 frames: {persons}");
    assert!(
        persons_moving as f64 >= 0.6 * persons as f64,
        "{persons_moving}/{persons}"
    );
    assert!(vans >= 10, "van detected: {vans}");
    assert!(
        vans_moving as f64 <= 0.05 * vans as f64,
        "{vans_moving}/{vans}"
    );
}

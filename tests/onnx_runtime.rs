//! ONNX Runtime is found where set-up put it and runs the shipped person-segmentation
//! model on a real photograph (`messi5.jpg` from Debian's `opencv-doc`).

use sfgslam::infer::PersonSegmenter;

const PHOTO: &str = "/usr/share/doc/opencv-doc/examples/data/messi5.jpg";

fn mean_over(
    p: &sfgslam::infer::person_seg::ProbabilityMap,
    x0: f32,
    x1: f32,
    y0: f32,
    y1: f32,
) -> f32 {
    let (w, h) = (p.width as f32, p.height as f32);
    let (mut sum, mut n) = (0.0, 0);
    for y in (y0 * h) as u32..(y1 * h) as u32 {
        for x in (x0 * w) as u32..(x1 * w) as u32 {
            sum += p.get(x, y);
            n += 1;
        }
    }
    sum / n as f32
}

#[test]
fn person_segmentation_finds_the_player_not_the_stands() {
    let img = image::open(PHOTO)
        .unwrap_or_else(|e| panic!("{PHOTO}: {e} (run `make setup` to install opencv-doc)"))
        .to_rgb8();
    let mut seg = PersonSegmenter::shipped(1).expect("ONNX Runtime and the shipped model load");
    let p = seg.probability(&img).unwrap();
    assert_eq!((p.width, p.height), img.dimensions());
    assert!(p.data.iter().all(|v| (0.0..=1.0).contains(v)));
    // The player stands in the middle of the frame; the top-left is crowd and pitch.
    let player = mean_over(&p, 0.44, 0.58, 0.40, 0.75);
    let corner = mean_over(&p, 0.0, 0.25, 0.0, 0.25);
    assert!(player > 0.6, "player {player}");
    assert!(corner < 0.1, "corner {corner}");
}

#[test]
fn missing_model_is_a_clear_error() {
    let err = PersonSegmenter::open(std::path::Path::new("/nonexistent/model.onnx"), 1)
        .err()
        .expect("must fail");
    assert!(err.to_string().contains("/nonexistent/model.onnx"), "{err}");
}

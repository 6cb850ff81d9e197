//! The ONNX adapters on small models generated here with the signatures of the real
//! exports, whose outputs depend on the input image: Mask R-CNN masks are the image's
//! colour channels, YOLO-seg prototypes its pooled brightness, flow and depth scaled
//! channel means. Bright shapes in the test frames must come out as the instances,
//! flow vectors and depths the models imply.

#[path = "support/onnx_builder.rs"]
mod onnx_builder;

use std::path::{Path, PathBuf};

use image::{GrayImage, Luma, Rgb, RgbImage};
use onnx_builder::{Attr, Elem, Fixed, Graph, Named};
use sfgslam::infer::adapter_io::PixelNorm;
use sfgslam::infer::depth_onnx::{DepthKind, OnnxDepth, OnnxDepthOptions};
use sfgslam::infer::flow_onnx::{OnnxFlow, OnnxFlowOptions};
use sfgslam::infer::maskrcnn::MaskRcnn;
use sfgslam::infer::yolo_seg::YoloSeg;
use sfgslam::motion::flow::FlowEstimator;
use sfgslam::motion::instances::{InstanceMap, DEFAULT_MOVABLE};
use sfgslam::motion::semantic::{SegmentInput, Segmenter};

fn movable() -> Vec<String> {
    DEFAULT_MOVABLE.iter().map(|s| s.to_string()).collect()
}

/// `[x0, y0, x1, y1)` in pixels.
type Rect = [u32; 4];

fn fill(img: &mut RgbImage, [x0, y0, x1, y1]: Rect, colour: [u8; 3]) {
    for y in y0..y1 {
        for x in x0..x1 {
            img.put_pixel(x, y, Rgb(colour));
        }
    }
}

/// IoU of the pixels of the (only) instance of `class` with a rectangle.
fn iou_with(map: &InstanceMap, class: &str, rect: Rect) -> f64 {
    let ids: Vec<u16> = map
        .classes
        .iter()
        .filter(|(_, c)| c.as_str() == class)
        .map(|(&id, _)| id)
        .collect();
    assert_eq!(ids.len(), 1, "one {class} instance in {:?}", map.classes);
    iou_with_id(map, ids[0], rect)
}

/// IoU of the pixels of instance `id` with a rectangle.
fn iou_with_id(map: &InstanceMap, id: u16, [x0, y0, x1, y1]: Rect) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for y in 0..map.height {
        for x in 0..map.width {
            let a = map.ids[(y * map.width + x) as usize] == id;
            let b = x >= x0 && x < x1 && y >= y0 && y < y1;
            inter += usize::from(a && b);
            union += usize::from(a || b);
        }
    }
    inter as f64 / union as f64
}

fn class_names(map: &InstanceMap) -> Vec<&str> {
    map.classes.values().map(String::as_str).collect()
}

// ---------------------------------------------------------------- Mask R-CNN

/// Red and green rectangles of the Mask R-CNN frame (160 x 120).
const RED: Rect = [20, 30, 70, 90];
const GREEN: Rect = [100, 10, 150, 60];

fn two_colour_frame() -> RgbImage {
    let mut img = RgbImage::new(160, 120);
    fill(&mut img, RED, [255, 0, 0]);
    fill(&mut img, GREEN, [0, 255, 0]);
    img
}

/// A torchvision-like export: masks = the image's R, G, B, R, G, B channels
/// (`[6, 1, H, W]`), boxes / labels / scores constant. `scale` maps frame boxes to the
/// model input; `names` are boxes, labels, scores, masks.
fn maskrcnn_model(path: &Path, hw: [onnx_builder::Dim; 2], scale: f32, names: [&str; 4]) {
    // (box in frame pixels, label, score) per mask channel R, G, B, R, G, B.
    let dets: [(Rect, i64, f32); 6] = [
        (RED, 1, 0.9),              // person on the red rectangle
        (GREEN, 3, 0.8),            // car on the green one
        ([0, 0, 160, 120], 6, 0.7), // bus with an empty (blue) mask
        (RED, 62, 0.95),            // chair: not a movable class
        (GREEN, 8, 0.3),            // truck below the score threshold
        ([0, 0, 160, 120], 1, 0.2), // low-score person, empty mask
    ];
    let boxes: Vec<f32> = dets
        .iter()
        .flat_map(|(b, _, _)| b.map(|v| v as f32 * scale))
        .collect();
    let labels: Vec<i64> = dets.iter().map(|d| d.1).collect();
    let scores: Vec<f32> = dets.iter().map(|d| d.2).collect();
    let [boxes_out, labels_out, scores_out, masks_out] = names;
    let mut g = Graph::default();
    g.input("image", Elem::F32, &[Fixed(3), hw[0], hw[1]])
        .constant_f32("boxes_c", &[6, 4], &boxes)
        .constant_i64("labels_c", &[6], &labels)
        .constant_f32("scores_c", &[6], &scores)
        .node(
            "Unsqueeze",
            &["image"],
            &["planes"],
            &[Attr::Ints("axes", vec![1])],
        )
        .node(
            "Concat",
            &["planes", "planes"],
            &[masks_out],
            &[Attr::Int("axis", 0)],
        )
        .node("Identity", &["boxes_c"], &[boxes_out], &[])
        .node("Identity", &["labels_c"], &[labels_out], &[])
        .node("Identity", &["scores_c"], &[scores_out], &[])
        // Declared in another order than torchvision's, to exercise the look-up.
        .output(masks_out, Elem::F32, &[Named("N"), Fixed(1), hw[0], hw[1]])
        .output(scores_out, Elem::F32, &[Named("N")])
        .output(boxes_out, Elem::F32, &[Named("N"), Fixed(4)])
        .output(labels_out, Elem::I64, &[Named("N")]);
    g.save(path);
}

const TORCHVISION_NAMES: [&str; 4] = ["boxes", "labels", "scores", "masks"];

#[test]
fn maskrcnn_masks_classes_and_filters() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("maskrcnn.onnx");
    maskrcnn_model(&path, [Named("H"), Named("W")], 1.0, TORCHVISION_NAMES);
    let mut seg = MaskRcnn::open(&path, 1, &movable()).unwrap();
    let frame = two_colour_frame();
    let (map, dets) = seg.instances(&frame).unwrap();
    // Chair (not movable), truck and person (scores) and bus (empty mask) are gone.
    let found: Vec<(&str, f32)> = dets.iter().map(|d| (d.class, d.score)).collect();
    assert_eq!(found, vec![("person", 0.9), ("car", 0.8)]);
    assert_eq!(class_names(&map), vec!["car", "person"]);
    assert!(iou_with(&map, "person", RED) > 0.9);
    assert!(iou_with(&map, "car", GREEN) > 0.9);
    assert_eq!(dets[0].bbox, [20.0, 30.0, 70.0, 90.0]);

    // A lower threshold lets the truck in; a chair-only filter keeps just the chair.
    seg.score_threshold = 0.25;
    let (_, dets) = seg.instances(&frame).unwrap();
    assert!(dets.iter().any(|d| d.class == "truck" && d.class_id == 8));
    let mut chairs = MaskRcnn::open(&path, 1, &["chair".to_string()]).unwrap();
    let map = chairs
        .segment(&SegmentInput {
            stem: "f",
            rgb: &frame,
            depth: None,
        })
        .unwrap();
    assert_eq!(class_names(&map), vec!["chair"]);
    assert!(iou_with(&map, "chair", RED) > 0.9);
}

#[test]
fn maskrcnn_numbered_outputs_and_fixed_input_size() {
    // torch.onnx without output_names numbers the outputs; the model takes 80 x 60, the
    // frame is 160 x 120, so boxes and masks come back at twice their size.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("numbered.onnx");
    maskrcnn_model(
        &path,
        [Fixed(60), Fixed(80)],
        0.5,
        ["3230", "3231", "3232", "3233"],
    );
    let mut seg = MaskRcnn::open(&path, 1, &movable()).unwrap();
    let (map, dets) = seg.instances(&two_colour_frame()).unwrap();
    assert_eq!(class_names(&map), vec!["car", "person"]);
    assert!(iou_with(&map, "person", RED) > 0.9);
    assert!(iou_with(&map, "car", GREEN) > 0.9);
    let b = dets[0].bbox;
    assert!(
        (b[0] - 20.0).abs() < 1e-3 && (b[3] - 90.0).abs() < 1e-3,
        "{b:?}"
    );
}

// ---------------------------------------------------------------- YOLO-seg

/// Network input side of the YOLO test model.
const S: i64 = 128;
/// Classes and mask coefficients of ultralytics' COCO export.
const NC: usize = 80;
const NM: usize = 32;
/// White rectangles of the 320 x 200 YOLO frame.
const BRIGHT_A: Rect = [100, 40, 200, 120];
const BRIGHT_B: Rect = [240, 140, 300, 190];
const BRIGHT_C: Rect = [20, 150, 60, 190];

/// Anchors: (cx, cy, w, h) in input pixels, class, score. The frame is letterboxed
/// at 0.4 with 24 rows of padding above: A is at u 40..80, v 40..72; B at u 96..120,
/// v 80..100; C at u 8..24, v 84..100.
const ANCHORS: [([f32; 4], usize, f32); 6] = [
    ([60.0, 56.0, 48.0, 40.0], 0, 0.9),  // person around A
    ([62.0, 56.0, 48.0, 40.0], 0, 0.7),  // the same person, shifted: NMS drops it
    ([108.0, 90.0, 32.0, 28.0], 2, 0.8), // car around B
    ([16.0, 92.0, 24.0, 24.0], 2, 0.1),  // car around C, below the score threshold
    ([60.0, 56.0, 48.0, 40.0], 56, 0.9), // chair: not movable
    ([15.0, 45.0, 30.0, 30.0], 1, 0.5),  // bicycle over the dark background: empty mask
];

/// An ultralytics-like export: `output1` = 4x4-average-pooled channel mean minus 0.5,
/// expanded to 32 prototypes; `output0` constant with [`ANCHORS`], all coefficients
/// 20 / 32, so a mask's logit is 20 * (brightness - 0.5).
fn yolo_model(path: &Path, classes: usize) {
    yolo_model_sized(path, classes, S, ANCHORS.len());
}

/// [`yolo_model`] with input side `side` (boxes scaled by side / [`S`]) and `n` anchors,
/// those after [`ANCHORS`] empty.
fn yolo_model_sized(path: &Path, classes: usize, side: i64, n: usize) {
    let rows = 4 + classes + NM;
    let zoom = side as f32 / S as f32;
    let mut out0 = vec![0.0f32; rows * n];
    for (a, (b, class, score)) in ANCHORS.iter().enumerate() {
        for k in 0..4 {
            out0[k * n + a] = b[k] * zoom;
        }
        out0[(4 + (*class).min(classes - 1)) * n + a] = *score;
        for k in 0..NM {
            out0[(4 + classes + k) * n + a] = 20.0 / NM as f32;
        }
    }
    let p = side / 4;
    let mut g = Graph::default();
    g.input(
        "images",
        Elem::F32,
        &[Fixed(1), Fixed(3), Fixed(side), Fixed(side)],
    )
    .constant_f32("half", &[1], &[0.5])
    .constant_i64("proto_shape", &[4], &[1, NM as i64, 1, 1])
    .constant_f32("dets", &[1, rows as i64, n as i64], &out0)
    .node(
        "ReduceMean",
        &["images"],
        &["grey"],
        &[Attr::Ints("axes", vec![1]), Attr::Int("keepdims", 1)],
    )
    .node(
        "AveragePool",
        &["grey"],
        &["pooled"],
        &[
            Attr::Ints("kernel_shape", vec![4, 4]),
            Attr::Ints("strides", vec![4, 4]),
        ],
    )
    .node("Sub", &["pooled", "half"], &["centred"], &[])
    .node("Expand", &["centred", "proto_shape"], &["output1"], &[])
    .node("Identity", &["dets"], &["output0"], &[])
    .output(
        "output0",
        Elem::F32,
        &[Fixed(1), Fixed(rows as i64), Fixed(n as i64)],
    )
    .output(
        "output1",
        Elem::F32,
        &[Fixed(1), Fixed(NM as i64), Fixed(p), Fixed(p)],
    );
    g.save(path);
}

fn yolo_frame() -> RgbImage {
    let mut img = RgbImage::new(320, 200);
    fill(&mut img, BRIGHT_A, [255; 3]);
    fill(&mut img, BRIGHT_B, [255; 3]);
    fill(&mut img, BRIGHT_C, [255; 3]);
    img
}

#[test]
fn yolo_seg_unletterboxes_masks_on_a_wide_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("yolo.onnx");
    yolo_model(&path, NC);
    let mut seg = YoloSeg::open(&path, 1, &movable()).unwrap();
    let frame = yolo_frame();
    let (map, dets) = seg.instances(&frame).unwrap();
    let found: Vec<(&str, f32)> = dets.iter().map(|d| (d.class, d.score)).collect();
    assert_eq!(found, vec![("person", 0.9), ("car", 0.8)]);
    assert_eq!(class_names(&map), vec!["car", "person"]);
    // Each mask is its own rectangle: both are bright, the box crop separates them.
    assert!(iou_with(&map, "person", BRIGHT_A) > 0.9);
    assert!(iou_with(&map, "car", BRIGHT_B) > 0.9);
    // The person's box u 36..84, v 36..76 in the input is x 90..210, y 30..130.
    let b = dets[0].bbox;
    let expect = [90.0, 30.0, 210.0, 130.0];
    assert!(
        b.iter().zip(expect).all(|(v, e)| (v - e).abs() < 0.5),
        "{b:?}"
    );
    // Without suppression the shifted duplicate survives; a lower threshold admits
    // the faint car on C. The bicycle's mask over the dark background stays empty.
    seg.nms_iou = 1.0;
    seg.score_threshold = 0.05;
    let (map, dets) = seg.instances(&frame).unwrap();
    let scores: Vec<f32> = dets.iter().map(|d| d.score).collect();
    assert_eq!(scores, vec![0.9, 0.8, 0.7, 0.1]);
    assert!(
        iou_with_id(&map, 1, BRIGHT_C) > 0.9,
        "faint car painted first"
    );
    let mut seg = YoloSeg::open(&path, 1, &movable()).unwrap();
    let map = seg
        .segment(&SegmentInput {
            stem: "f",
            rgb: &frame,
            depth: None,
        })
        .unwrap();
    assert_eq!(map.classes.len(), 2);
}

// ---------------------------------------------------------------- flow

/// A RAFT-like export: dx = `a` * channel mean of the first image, dy = `b` * that of
/// the second, at every pixel; a 1/8-resolution copy in 1/8-resolution pixels is
/// listed first, as RAFT's `flow_low`.
fn flow_model(path: &Path, hw: [onnx_builder::Dim; 2], a: f32, b: f32) {
    let mean = || [Attr::Ints("axes", vec![1]), Attr::Int("keepdims", 1)];
    let mut g = Graph::default();
    g.input("image1", Elem::F32, &[Fixed(1), Fixed(3), hw[0], hw[1]])
        .input("image2", Elem::F32, &[Fixed(1), Fixed(3), hw[0], hw[1]])
        .constant_f32("a", &[1], &[a])
        .constant_f32("b", &[1], &[b])
        .node("ReduceMean", &["image1"], &["m1"], &mean())
        .node("ReduceMean", &["image2"], &["m2"], &mean())
        .node("Mul", &["m1", "a"], &["dx"], &[])
        .node("Mul", &["m2", "b"], &["dy"], &[])
        .node(
            "Concat",
            &["dx", "dy"],
            &["flow_up"],
            &[Attr::Int("axis", 1)],
        )
        .constant_f32("eighth", &[1], &[0.125])
        .node(
            "AveragePool",
            &["flow_up"],
            &["pooled"],
            &[
                Attr::Ints("kernel_shape", vec![8, 8]),
                Attr::Ints("strides", vec![8, 8]),
            ],
        )
        .node("Mul", &["pooled", "eighth"], &["flow_low"], &[])
        .output(
            "flow_low",
            Elem::F32,
            &[Fixed(1), Fixed(2), Named("h8"), Named("w8")],
        )
        .output("flow_up", Elem::F32, &[Fixed(1), Fixed(2), hw[0], hw[1]]);
    g.save(path);
}

fn half_white(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, _| Luma([if x < w / 2 { 255 } else { 0 }]))
}

fn assert_near(v: f32, want: f32, what: &str) {
    assert!((v - want).abs() < 1e-3, "{what}: {v} vs {want}");
}

#[test]
fn flow_from_a_fixed_size_raft_export_is_rescaled_to_the_frame() {
    // Model 64 x 48, frame 128 x 96: vectors double.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("raft.onnx");
    flow_model(&path, [Fixed(48), Fixed(64)], 0.01, 0.01);
    let mut flow = OnnxFlow::open(&path, 1, OnnxFlowOptions::RAFT).unwrap();
    let to = GrayImage::from_pixel(128, 96, Luma([100]));
    let f = flow.flow(&half_white(128, 96), &to).unwrap();
    assert_eq!((f.width, f.height), (128, 96));
    // RAFT takes 0..255: dx = 2 * 0.01 * 255 on the white half, dy = 2 * 0.01 * 100.
    assert_near(f.at(20, 48).0, 5.1, "dx on white");
    assert_near(f.at(110, 48).0, 0.0, "dx on black");
    assert!(f.data.chunks(2).all(|d| (d[1] - 2.0).abs() < 1e-3));
    let err = flow
        .flow(&to, &GrayImage::new(64, 48))
        .unwrap_err()
        .to_string();
    assert!(err.contains("(128, 96)"), "{err}");
}

#[test]
fn flow_from_a_dynamic_pwc_export_rounds_the_size_up() {
    // Frame 100 x 60 runs at 104 x 64 (multiple of 8): vectors shrink by 100/104, 60/64.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pwc.onnx");
    flow_model(&path, [Named("H"), Named("W")], 10.0, 10.0);
    let options = OnnxFlowOptions {
        norm: PixelNorm::UNIT,
        flow_scale: 2.0,
        size_multiple: 8,
    };
    let mut flow = OnnxFlow::open(&path, 1, options).unwrap();
    let to = GrayImage::from_pixel(100, 60, Luma([102]));
    let f = flow.estimate(&half_white(100, 60), &to).unwrap();
    assert_eq!((f.width, f.height), (100, 60));
    assert_near(f.at(10, 30).0, 2.0 * 10.0 * 100.0 / 104.0, "dx on white");
    assert_near(f.at(90, 30).0, 0.0, "dx on black");
    assert_near(f.at(50, 30).1, 2.0 * 10.0 * 0.4 * 60.0 / 64.0, "dy");
}

// ---------------------------------------------------------------- depth

/// A depth export: output = `k` * channel mean, `[1, 1, H, W]` or (`keepdims` 0)
/// `[1, H, W]`.
fn depth_model(path: &Path, hw: [onnx_builder::Dim; 2], k: f32, keepdims: bool) {
    let out_dims = if keepdims {
        vec![Fixed(1), Fixed(1), hw[0], hw[1]]
    } else {
        vec![Fixed(1), hw[0], hw[1]]
    };
    let mut g = Graph::default();
    g.input("image", Elem::F32, &[Fixed(1), Fixed(3), hw[0], hw[1]])
        .constant_f32("k", &[1], &[k])
        .node(
            "ReduceMean",
            &["image"],
            &["m"],
            &[
                Attr::Ints("axes", vec![1]),
                Attr::Int("keepdims", i64::from(keepdims)),
            ],
        )
        .node("Mul", &["m", "k"], &["disp"], &[])
        .output("disp", Elem::F32, &out_dims);
    g.save(path);
}

/// 96 x 64: black left half, grey 204 (0.8) right half.
fn depth_frame() -> RgbImage {
    RgbImage::from_fn(96, 64, |x, _| Rgb([if x < 48 { 0 } else { 204 }; 3]))
}

fn open_depth(path: &Path, kind: DepthKind, norm: PixelNorm) -> OnnxDepth {
    let options = OnnxDepthOptions {
        kind,
        norm,
        ..OnnxDepthOptions::default()
    };
    OnnxDepth::open(path, 1, options).unwrap()
}

#[test]
fn depth_metric_and_inverse_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth.onnx");
    depth_model(&path, [Named("H"), Named("W")], 2.0, true);
    let frame = depth_frame();
    let probe =
        |d: &sfgslam::dataset::DepthImage| (d.get_pixel(10, 32).0[0], d.get_pixel(80, 32).0[0]);
    // Output 0 on black, 1.6 on grey.
    let mut m = open_depth(&path, DepthKind::Metric { scale: 1.5 }, PixelNorm::UNIT);
    let d = m.depth(&frame).unwrap();
    assert_eq!(d.dimensions(), (96, 64));
    let (left, right) = probe(&d);
    assert_eq!(left, 0.0, "zero depth is invalid");
    assert_near(right, 2.4, "metric");
    let inverse = DepthKind::Inverse {
        scale: 4.0,
        shift: 0.0,
    };
    let (left, right) = probe(
        &open_depth(&path, inverse, PixelNorm::UNIT)
            .depth(&frame)
            .unwrap(),
    );
    assert_eq!(left, 0.0, "zero disparity is invalid");
    assert_near(right, 2.5, "inverse");
    let shifted = DepthKind::Inverse {
        scale: 4.0,
        shift: 0.4,
    };
    let (left, right) = probe(
        &open_depth(&path, shifted, PixelNorm::UNIT)
            .depth(&frame)
            .unwrap(),
    );
    assert_near(left, 10.0, "shifted inverse, black");
    assert_near(right, 2.0, "shifted inverse, grey");
    // Mean / std normalisation: (0.8 - 0.5) / 0.25 = 1.2 -> 2.4; black goes negative.
    let norm = PixelNorm {
        max: 1.0,
        mean: [0.5; 3],
        std: [0.25; 3],
    };
    let (left, right) = probe(
        &open_depth(&path, DepthKind::Metric { scale: 1.0 }, norm)
            .depth(&frame)
            .unwrap(),
    );
    assert_eq!(left, 0.0);
    assert_near(right, 2.4, "normalised input");
}

/// `--depth-model` on a monocular input: masks come from the rigid flow (a camera
/// motion is estimated from the network's depth), not from a depth-free residual.
#[test]
fn a_depth_model_puts_monocular_masks_on_the_rigid_flow() {
    use sfgslam::cli::motion_args::{DepthOutput, MotionArgs};
    use sfgslam::dataset::Frame;
    use sfgslam::motion::pipeline::{DepthSource, MonoResidual};
    use sfgslam::motion::{Intrinsics, Variant};

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth.onnx");
    depth_model(&path, [Named("H"), Named("W")], 2.0, true);
    // Texture in 150..250 grey: depth 1.2-2 everywhere.
    let textured = |shift: u32| {
        RgbImage::from_fn(96, 64, |x, y| {
            let v = 150 + ((x + shift) * 37 + y * 91) % 100;
            Rgb([v as u8; 3])
        })
    };
    let mono = DepthSource::Monocular(MonoResidual::Epipolar);
    let k = Intrinsics::guess(96, 64);
    let mut args = MotionArgs {
        variant: Variant::Flow,
        depth_model: Some(path),
        depth_output: DepthOutput::Metric,
        ..MotionArgs::default()
    };
    let mut removal = args.build(k, mono, 30.0).unwrap();
    let mut last = None;
    for i in 0..2u32 {
        let frame = Frame::from_rgb(i as usize, format!("{i}"), f64::from(i), textured(i));
        last = removal.push(frame).unwrap();
    }
    assert!(
        last.unwrap().motion.is_some(),
        "the rigid path estimates the camera motion"
    );
    // Without the model the same input takes the depth-free residual (no motion).
    args.depth_model = None;
    let mut removal = args.build(k, mono, 30.0).unwrap();
    let mut last = None;
    for i in 0..2u32 {
        let frame = Frame::from_rgb(i as usize, format!("{i}"), f64::from(i), textured(i));
        last = removal.push(frame).unwrap();
    }
    assert!(last.unwrap().motion.is_none());
    // A missing model is an error naming the file.
    args.depth_model = Some(dir.path().join("missing.onnx"));
    let err = args.build(k, mono, 30.0).err().unwrap().to_string();
    assert!(err.contains("missing.onnx"), "{err}");
}

#[test]
fn depth_from_a_fixed_size_export_without_channel_axis() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth_fixed.onnx");
    depth_model(&path, [Fixed(32), Fixed(48)], 2.0, false);
    let mut m = open_depth(&path, DepthKind::Metric { scale: 1.0 }, PixelNorm::UNIT);
    let d = m.depth(&depth_frame()).unwrap();
    assert_eq!(d.dimensions(), (96, 64));
    assert_eq!(d.get_pixel(10, 32).0[0], 0.0);
    assert_near(d.get_pixel(80, 32).0[0], 1.6, "resized back");
}

// ---------------------------------------------------------------- wrong models

fn models(dir: &Path) -> [PathBuf; 4] {
    let p = |n: &str| dir.join(n);
    let [a, b, c, d] = [
        p("maskrcnn.onnx"),
        p("yolo.onnx"),
        p("flow.onnx"),
        p("depth.onnx"),
    ];
    maskrcnn_model(&a, [Named("H"), Named("W")], 1.0, TORCHVISION_NAMES);
    yolo_model(&b, NC);
    flow_model(&c, [Named("H"), Named("W")], 1.0, 1.0);
    depth_model(&d, [Named("H"), Named("W")], 1.0, true);
    [a, b, c, d]
}

fn assert_names(err: &str, path: &Path, expected: &str) {
    assert!(err.contains(&path.display().to_string()), "{err}");
    assert!(err.contains(expected), "{err}");
}

#[test]
fn wrong_signatures_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let [maskrcnn, yolo, flow, depth] = models(dir.path());
    let m = movable();
    let err = MaskRcnn::open(&yolo, 1, &m).err().unwrap().to_string();
    assert_names(&err, &yolo, "labels i64 [N]");
    let err = YoloSeg::open(&maskrcnn, 1, &m).err().unwrap().to_string();
    assert_names(&err, &maskrcnn, "output0 f32 [1, 4 + 80 + 32, N]");
    let err = OnnxFlow::open(&depth, 1, OnnxFlowOptions::RAFT)
        .err()
        .unwrap()
        .to_string();
    assert_names(&err, &depth, "two f32 image inputs");
    let err = OnnxDepth::open(&flow, 1, OnnxDepthOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert_names(&err, &flow, "one f32 image input");
    // What the model has is listed too.
    assert!(err.contains("image2: f32[1, 3, ?, ?]"), "{err}");
    // A YOLO export with a custom class count cannot be named with COCO classes.
    let custom = dir.path().join("yolo_3_classes.onnx");
    yolo_model(&custom, 3);
    let err = YoloSeg::open(&custom, 1, &m).err().unwrap().to_string();
    assert_names(&err, &custom, "39 values per anchor");
    let missing = dir.path().join("absent.onnx");
    let err = MaskRcnn::open(&missing, 1, &m).err().unwrap().to_string();
    assert_names(&err, &missing, "not found");
}

// ---------------------------------------------------------------- timings

/// Mean milliseconds of `f` over `runs` runs after one warm-up.
fn time_ms(runs: u32, mut f: impl FnMut()) -> f64 {
    f();
    let start = std::time::Instant::now();
    for _ in 0..runs {
        f();
    }
    start.elapsed().as_secs_f64() * 1e3 / f64::from(runs)
}

/// What the adapters add around a network at 640 x 480 (the test networks themselves
/// cost next to nothing). Timing only: `cargo test --release --test infer_adapters --
/// --ignored --nocapture`.
#[test]
#[ignore]
fn adapter_overhead_timings() {
    let dir = tempfile::tempdir().unwrap();
    let m = movable();
    let frame = image::imageops::resize(
        &yolo_frame(),
        640,
        480,
        image::imageops::FilterType::Nearest,
    );
    let yolo_path = dir.path().join("yolo640.onnx");
    // Ultralytics' 640 input: 80x80 + 40x40 + 20x20 = 8400 anchors.
    yolo_model_sized(&yolo_path, NC, 640, 8400);
    let mut yolo = YoloSeg::open(&yolo_path, 1, &m).unwrap();
    let ms = time_ms(10, || {
        assert_eq!(yolo.instances(&frame).unwrap().1.len(), 2)
    });
    println!("YOLO-seg 640 letterbox + decode + masks, 640x480: {ms:.1} ms");

    let rcnn_path = dir.path().join("maskrcnn.onnx");
    maskrcnn_model(&rcnn_path, [Named("H"), Named("W")], 1.0, TORCHVISION_NAMES);
    let mut rcnn = MaskRcnn::open(&rcnn_path, 1, &m).unwrap();
    let ms = time_ms(10, || {
        rcnn.instances(&frame).unwrap();
    });
    println!("Mask R-CNN decode + 6 masks of 640x480: {ms:.1} ms");

    let flow_path = dir.path().join("flow.onnx");
    flow_model(&flow_path, [Fixed(440), Fixed(1024)], 0.01, 0.01);
    let mut flow = OnnxFlow::open(&flow_path, 1, OnnxFlowOptions::RAFT).unwrap();
    let grey = image::imageops::grayscale(&frame);
    let ms = time_ms(10, || {
        flow.estimate(&grey, &grey).unwrap();
    });
    println!("flow, 640x480 frames resized to a 1024x440 export: {ms:.1} ms");

    let depth_path = dir.path().join("depth.onnx");
    depth_model(&depth_path, [Fixed(192), Fixed(640)], 1.0, true);
    let mut depth = open_depth(
        &depth_path,
        DepthKind::Metric { scale: 1.0 },
        PixelNorm::UNIT,
    );
    let ms = time_ms(10, || {
        depth.depth(&frame).unwrap();
    });
    println!("depth, 640x480 frame resized to a 640x192 export: {ms:.1} ms");
}

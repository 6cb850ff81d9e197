//! TUM-family synthetic sequences: layout and readers, geometric consistency of images,
//! depth and poses, moving masks, determinism.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nalgebra::{Point3, Vector3};
use sfgslam::synth::{
    render_tum, ObjectInfo, SynthError, TumFrame, TumPreset, TumScene, TUM_DEPTH_FACTOR,
    TUM_INTRINSICS,
};
use sfgslam::trajectory::{Pose, Trajectory};

const W: usize = 640;
const H: usize = 480;

fn grey(rgb: &[u8]) -> Vec<f32> {
    rgb.chunks(3)
        .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
        .collect()
}

fn bilinear(img: &[f32], u: f64, v: f64) -> Option<f32> {
    if u < 0.0 || v < 0.0 || u >= (W - 1) as f64 || v >= (H - 1) as f64 {
        return None;
    }
    let (x, y) = (u.floor() as usize, v.floor() as usize);
    let (fx, fy) = ((u - x as f64) as f32, (v - y as f64) as f32);
    let at = |x: usize, y: usize| img[y * W + x];
    Some(
        at(x, y) * (1.0 - fx) * (1.0 - fy)
            + at(x + 1, y) * fx * (1.0 - fy)
            + at(x, y + 1) * (1.0 - fx) * fy
            + at(x + 1, y + 1) * fx * fy,
    )
}

fn median(mut v: Vec<f32>) -> f32 {
    assert!(!v.is_empty());
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

/// Pixel (u, v) of frame `a` carried into frame `b` through `a`'s depth and the
/// ground-truth relative pose `b_from_a`: `b`'s grey value there (bilinear), the pixel index it lands on,
/// and its depth in `b`'s camera. `None` without depth or when it leaves the image.
fn reproject(
    a: &TumFrame,
    b_from_a: &Pose,
    gb: &[f32],
    u: usize,
    v: usize,
) -> Option<(f32, usize, f64)> {
    let k = TUM_INTRINSICS;
    let i = v * W + u;
    if a.depth[i] == 0 {
        return None;
    }
    let z = a.depth[i] as f64 / TUM_DEPTH_FACTOR;
    let p = Point3::new(
        (u as f64 - k.cx) / k.fx * z,
        (v as f64 - k.cy) / k.fy * z,
        z,
    );
    let q = b_from_a * p;
    let (ub, vb) = (k.cx + k.fx * q.x / q.z, k.cy + k.fy * q.y / q.z);
    let value = bilinear(gb, ub, vb)?;
    Some((value, vb.round() as usize * W + ub.round() as usize, q.z))
}

/// Photometric errors of pixels of `a` reprojected into `b` with `a`'s depth and the
/// ground-truth poses, split by whether the source pixel is on a moving object. Pixels
/// that land on a surface at another depth (occlusion) are skipped.
fn reprojection_errors(a: &TumFrame, b: &TumFrame) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let (ga, gb) = (grey(&a.rgb), grey(&b.rgb));
    let b_from_a = b.pose.inverse() * a.pose;
    let (mut fixed, mut static_objects, mut moving) = (Vec::new(), Vec::new(), Vec::new());
    for v in (8..H - 8).step_by(3) {
        for u in (8..W - 8).step_by(3) {
            let i = v * W + u;
            let Some((value, j, qz)) = reproject(a, &b_from_a, &gb, u, v) else {
                continue;
            };
            let zb = b.depth[j] as f64 / TUM_DEPTH_FACTOR;
            let on_moving = a.dynamic[i] != 0;
            if !on_moving && (zb == 0.0 || (zb - qz).abs() > 0.03 * qz) {
                continue;
            }
            let error = (ga[i] - value).abs();
            if on_moving {
                moving.push(error);
            } else if a.instances[i] != 0 {
                static_objects.push(error);
            } else {
                fixed.push(error);
            }
        }
    }
    (fixed, static_objects, moving)
}

#[test]
fn static_pixels_reproject_onto_the_same_colour_and_moving_ones_do_not() {
    let scene = TumScene::new(TumPreset::WalkingXyz, 60, 11).unwrap();
    for index in [5, 40] {
        let a = scene.render(index).unwrap();
        let b = scene.render(index + 3).unwrap();
        let (fixed, static_objects, moving) = reprojection_errors(&a, &b);
        assert!(fixed.len() > 5000 && static_objects.len() > 100 && moving.len() > 500);
        let (f, s, m) = (median(fixed), median(static_objects), median(moving));
        assert!(f < 3.0, "frame {index}: static background error {f}");
        assert!(
            s < 3.0,
            "frame {index}: static movable-class objects error {s}"
        );
        assert!(
            m > 6.0 && m > 4.0 * f,
            "frame {index}: moving {m} vs static {f}"
        );
    }
}

#[test]
fn every_preset_reprojects_consistently() {
    // The camera moves differently in each preset; the geometry must hold for all.
    for preset in TumPreset::ALL {
        let scene = TumScene::new(preset, 30, 2).unwrap();
        let (fixed, _, _) =
            reprojection_errors(&scene.render(10).unwrap(), &scene.render(12).unwrap());
        let f = median(fixed);
        assert!(f < 3.0, "{preset}: static error {f}");
    }
}

fn read_png(path: &Path) -> image::DynamicImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn read_objects(path: &Path) -> Vec<ObjectInfo> {
    #[derive(serde::Deserialize)]
    struct Objects {
        objects: Vec<ObjectInfo>,
    }
    let text = std::fs::read_to_string(path).unwrap();
    serde_json::from_str::<Objects>(&text).unwrap().objects
}

/// `key: value` pairs of an OpenCV YAML file.
fn read_yaml(path: &Path) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.starts_with("%YAML:1.0\n"));
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('%'))
        .filter_map(|l| l.split_once(": "))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn files_follow_the_tum_layout_and_load_with_the_readers() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let frames = 6;
    let summary = render_tum(TumPreset::WalkingXyz, frames, 4, out).unwrap();
    assert_eq!(summary.frames, frames);
    assert_eq!(summary.stems.len(), frames);

    // Ground truth: the project's reader gives back the summary's poses.
    let gt = Trajectory::read_tum(&out.join("groundtruth.txt")).unwrap();
    assert_eq!(gt.len(), frames);
    for (a, b) in gt.poses.iter().zip(&summary.groundtruth.poses) {
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-8);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-8);
    }
    // 30 Hz stamps, named like the files.
    for (i, stem) in summary.stems.iter().enumerate() {
        assert!((gt.stamps[i] - stem.parse::<f64>().unwrap()).abs() < 1e-6);
        if i > 0 {
            assert!((gt.stamps[i] - gt.stamps[i - 1] - 1.0 / 30.0).abs() < 2e-6);
        }
    }

    // rgb.txt / depth.txt / associations.txt.
    let lines = |name: &str| -> Vec<String> {
        std::fs::read_to_string(out.join(name))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_string)
            .collect()
    };
    let rgb = lines("rgb.txt");
    let assoc = lines("associations.txt");
    assert_eq!(rgb.len(), frames);
    assert_eq!(lines("depth.txt").len(), frames);
    for (i, line) in assoc.iter().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(f.len(), 4);
        assert_eq!(f[0], summary.stems[i]);
        assert_eq!(rgb[i], format!("{} {}", f[0], f[1]));
        let rgb_img = read_png(&out.join(f[1]));
        let depth_img = read_png(&out.join(f[3]));
        assert!(matches!(rgb_img, image::DynamicImage::ImageRgb8(_)));
        assert!(matches!(depth_img, image::DynamicImage::ImageLuma16(_)));
        assert_eq!((rgb_img.width(), rgb_img.height()), (W as u32, H as u32));
        // Depth in 1/5000 m: the room is 0.4-8 m deep, a few pixels have no depth.
        let depth = depth_img.to_luma16();
        let valid: Vec<u16> = depth.pixels().map(|p| p[0]).filter(|&d| d > 0).collect();
        assert!(valid.len() > W * H * 9 / 10, "{} valid", valid.len());
        assert!(valid.iter().all(|&d| (2000..=40000).contains(&d)));
    }

    // Settings as ORB-SLAM2 reads them.
    let s = read_yaml(&summary.settings);
    for (key, value) in [
        ("Camera.fx", "525.0"),
        ("Camera.cy", "239.5"),
        ("Camera.bf", "40.0"),
        ("Camera.fps", "30.0"),
        ("ThDepth", "40.0"),
        ("DepthMapFactor", "5000.0"),
        ("ORBextractor.nFeatures", "1000"),
        ("ORBextractor.nLevels", "8"),
        ("Viewer.ViewpointF", "500.0"),
    ] {
        assert_eq!(s.get(key).map(String::as_str), Some(value), "{key}");
    }

    // Ground truth per frame: the dynamic mask is the union of the moving instances, and
    // each frame's JSON names exactly the instances in its image.
    let objects = read_objects(&out.join("gt/objects.json"));
    assert_eq!(objects, summary.objects);
    let classes: BTreeMap<u16, &ObjectInfo> = objects.iter().map(|o| (o.id, o)).collect();
    assert!(objects.iter().any(|o| o.class == "person" && o.moving));
    assert!(objects.iter().any(|o| o.class == "person" && !o.moving));
    assert!(objects.iter().any(|o| o.class == "chair" && !o.moving));
    let mut any_moving = false;
    for stem in &summary.stems {
        let ids = read_png(&out.join(format!("gt/instances/{stem}.png"))).to_luma16();
        let dynamic = read_png(&out.join(format!("gt/dynamic/{stem}.png"))).to_luma8();
        let mut present = BTreeSet::new();
        for (id, d) in ids.pixels().zip(dynamic.pixels()) {
            let id = id[0];
            let moving = id != 0 && classes[&id].moving;
            assert_eq!(d[0], if moving { 255 } else { 0 });
            any_moving |= moving;
            if id != 0 {
                present.insert(id.to_string());
            }
        }
        let json: BTreeMap<String, String> = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("gt/instances/{stem}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(json.keys().cloned().collect::<BTreeSet<_>>(), present);
        for (id, class) in &json {
            assert_eq!(class, &classes[&id.parse::<u16>().unwrap()].class);
        }
    }
    assert!(any_moving);
}

fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let name = path.strip_prefix(root).unwrap().display().to_string();
                out.insert(name, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

#[test]
fn same_seed_same_bytes_other_seed_other_scene() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    render_tum(TumPreset::WalkingRpy, 3, 9, &a).unwrap();
    render_tum(TumPreset::WalkingRpy, 3, 9, &b).unwrap();
    render_tum(TumPreset::WalkingRpy, 3, 10, &c).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert_eq!(fa.len(), 3 * 5 + 6);
    assert!(fa == fb, "outputs differ for the same seed");
    let rgb = |f: &BTreeMap<String, Vec<u8>>| {
        f.iter()
            .find(|(k, _)| k.starts_with("rgb/"))
            .map(|(_, v)| v.clone())
    };
    assert_ne!(rgb(&fa), rgb(&fc));
}

#[test]
fn frames_do_not_depend_on_the_thread_count() {
    let scene = TumScene::new(TumPreset::WalkingHalfsphere, 20, 6).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let single = pool.install(|| scene.render(7).unwrap());
    let parallel = scene.render(7).unwrap();
    assert!(single.rgb == parallel.rgb && single.depth == parallel.depth);
    assert!(single.instances == parallel.instances && single.dynamic == parallel.dynamic);
}

#[test]
fn static_preset_has_no_moving_pixels_and_loop_closes() {
    let scene = TumScene::new(TumPreset::Static, 30, 1).unwrap();
    assert!(scene.objects().iter().all(|o| !o.moving));
    let f = scene.render(29).unwrap();
    assert!(f.dynamic.iter().all(|&d| d == 0));
    assert!(
        f.instances.iter().any(|&i| i != 0),
        "static persons and chairs are in view"
    );

    let scene = TumScene::new(TumPreset::Loop, 90, 1).unwrap();
    let (first, last) = (scene.pose(0), scene.pose(89));
    assert!((first.translation.vector - last.translation.vector).norm() < 1e-9);
    assert!(first.rotation.angle_to(&last.rotation) < 1e-9);
    let a = scene.render(0).unwrap();
    let b = scene.render(89).unwrap();
    let same = a.instances == b.instances;
    assert!(same, "the loop ends where it started");
    // The camera's y axis (down) points down in the world: z up, gravity -z.
    let down = first.rotation * Vector3::y();
    assert!(down.z < -0.9);
}

#[test]
fn bad_requests_are_clear_errors() {
    assert!(matches!(
        TumScene::new(TumPreset::Static, 0, 1),
        Err(SynthError::Frames { .. })
    ));
    let scene = TumScene::new(TumPreset::Static, 2, 1).unwrap();
    assert!(matches!(
        scene.render(2),
        Err(SynthError::FrameIndex { .. })
    ));
    let err = "walking".parse::<TumPreset>().unwrap_err().to_string();
    assert!(err.contains("walking_xyz"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let err = render_tum(TumPreset::Static, 1, 1, &blocker)
        .unwrap_err()
        .to_string();
    assert!(err.contains("file"), "{err}");
}

// ---- walking_varied: seed-drawn motion, measured from the rendered frames ----

/// What one frame shows of one object.
#[derive(Debug, Clone, Default)]
struct Seen {
    pixels: usize,
    /// Pixels on the image's left or right border (the object runs out of view).
    on_border: usize,
    /// Median depth of its pixels (m).
    depth: f64,
    /// Mean world position of its surface points (from depth and pose).
    centre: Vector3<f64>,
    /// Its pixels next to a pixel of something else at least `STEP_IN_FRONT` nearer: where
    /// something in front hides part of it.
    hidden_edge: usize,
}

/// Depth step (m) that counts as something in front (well above the depth noise).
const STEP_IN_FRONT: f64 = 0.3;

fn seen(f: &TumFrame, id: u16) -> Seen {
    let k = TUM_INTRINSICS;
    let mut s = Seen::default();
    let mut depths = Vec::new();
    let mut sum = Vector3::zeros();
    let z_at = |i: usize| f.depth[i] as f64 / TUM_DEPTH_FACTOR;
    for v in 0..H {
        for u in 0..W {
            let i = v * W + u;
            if f.instances[i] != id {
                continue;
            }
            s.pixels += 1;
            s.on_border += usize::from(u == 0 || u == W - 1);
            if f.depth[i] == 0 {
                continue;
            }
            let z = z_at(i);
            depths.push(z as f32);
            let p = Point3::new(
                (u as f64 - k.cx) / k.fx * z,
                (v as f64 - k.cy) / k.fy * z,
                z,
            );
            sum += (f.pose * p).coords;
            let neighbours = [(u > 0, i.wrapping_sub(1)), (u + 1 < W, i + 1)]
                .into_iter()
                .chain([(v > 0, i.wrapping_sub(W)), (v + 1 < H, i + W)]);
            if neighbours.into_iter().any(|(inside, j)| {
                inside && f.instances[j] != id && f.depth[j] != 0 && z_at(j) < z - STEP_IN_FRONT
            }) {
                s.hidden_edge += 1;
            }
        }
    }
    if !depths.is_empty() {
        s.centre = sum / depths.len() as f64;
        s.depth = median(depths) as f64;
    }
    s
}

/// Median photometric error of object `id`'s pixels of frame `a` seen again in frame `b`
/// through `a`'s depth and the two poses, over the pixels that land on the same object at
/// the depth they should (a still object: sensor noise; a moving one: its texture has
/// moved). `None` when too few land on it to tell.
fn still_error(a: &TumFrame, b: &TumFrame, id: u16) -> Option<f32> {
    let (ga, gb) = (grey(&a.rgb), grey(&b.rgb));
    let b_from_a = b.pose.inverse() * a.pose;
    let mut errors = Vec::new();
    for v in (4..H - 4).step_by(2) {
        for u in (4..W - 4).step_by(2) {
            let i = v * W + u;
            if a.instances[i] != id {
                continue;
            }
            let Some((value, j, qz)) = reproject(a, &b_from_a, &gb, u, v) else {
                continue;
            };
            let zb = b.depth[j] as f64 / TUM_DEPTH_FACTOR;
            if b.instances[j] == id && (zb - qz).abs() < 0.03 * qz {
                errors.push((ga[i] - value).abs());
            }
        }
    }
    (errors.len() >= 40).then(|| median(errors))
}

/// Below this median error an object is still between two frames, above `MOVED` it moved
/// (sensor noise gives ~1-2 grey levels, see the reprojection tests above).
const STILL: f32 = 4.0;
/// The window over which the synth's ground truth measures a start from rest (a
/// centimetre within one flow baseline).
const ONSET_WINDOW_S: f64 = 0.1;
const MOVED: f32 = 8.0;
/// Sampling of the scan: every 6th frame (0.2 s), over a 300-frame (10 s) sequence.
const SCAN_STEP: usize = 6;
const SCAN_FRAMES: usize = 300;
/// The seed the motion test scans (its walkers pause in view, pass each other, ...: the
/// preset checks this for every seed's draw, the test measures it on one).
const VARIED_SEED: u64 = 0;

struct Scan {
    objects: Vec<ObjectInfo>,
    times: Vec<f64>,
    /// Per sample, per object (by position in `objects`).
    seen: Vec<Vec<Seen>>,
    /// Per pair of consecutive samples, per object.
    still: Vec<Vec<Option<f32>>>,
    /// Per sample, per object: pixels marked in `gt/dynamic`.
    dynamic: Vec<Vec<usize>>,
}

fn scan(seed: u64) -> Scan {
    let scene = TumScene::new(TumPreset::WalkingVaried, SCAN_FRAMES, seed).unwrap();
    let objects = scene.objects().to_vec();
    let (mut times, mut seen_all, mut still, mut dynamic) = (vec![], vec![], vec![], vec![]);
    let mut last: Option<TumFrame> = None;
    for index in (0..SCAN_FRAMES).step_by(SCAN_STEP) {
        let f = scene.render(index).unwrap();
        times.push(index as f64 / 30.0);
        seen_all.push(objects.iter().map(|o| seen(&f, o.id)).collect());
        dynamic.push(
            objects
                .iter()
                .map(|o| {
                    f.instances
                        .iter()
                        .zip(&f.dynamic)
                        .filter(|(&i, &d)| i == o.id && d != 0)
                        .count()
                })
                .collect(),
        );
        if let Some(prev) = &last {
            still.push(
                objects
                    .iter()
                    .map(|o| still_error(prev, &f, o.id))
                    .collect(),
            );
        }
        last = Some(f);
    }
    Scan {
        objects,
        times,
        seen: seen_all,
        still,
        dynamic,
    }
}

fn is_still(e: Option<f32>) -> bool {
    e.is_some_and(|e| e < STILL)
}

fn moved(e: Option<f32>) -> bool {
    e.is_some_and(|e| e > MOVED)
}

/// The person who stands up: the moving person marked moving from the latest time (it
/// stands up 2.5-6 s in; a walker whose sequence opens in a pause is marked from its
/// first step, within the 1.5 s a pause lasts).
fn riser_of(objects: &[ObjectInfo]) -> Option<u16> {
    objects
        .iter()
        .filter(|o| o.class == "person" && o.moving)
        .filter_map(|o| o.moving_from.map(|t| (t, o.id)))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, id)| id)
}

#[test]
fn walking_varied_is_deterministic_and_its_seed_draws_the_motion() {
    let a = TumScene::new(TumPreset::WalkingVaried, 300, 1).unwrap();
    let again = TumScene::new(TumPreset::WalkingVaried, 300, 1).unwrap();
    let b = TumScene::new(TumPreset::WalkingVaried, 300, 2).unwrap();
    assert_eq!(a.objects(), again.objects());
    let fa = a.render(100).unwrap();
    let fa2 = again.render(100).unwrap();
    assert!(
        fa.rgb == fa2.rgb && fa.depth == fa2.depth,
        "same seed, other frame"
    );
    assert!(fa.instances == fa2.instances && fa.dynamic == fa2.dynamic);

    // Another seed: the walkers (and the box) are elsewhere, not only differently textured.
    let riser = riser_of(a.objects());
    let walkers: Vec<u16> = a
        .objects()
        .iter()
        .filter(|o| o.class == "person" && o.moving && Some(o.id) != riser)
        .map(|o| o.id)
        .collect();
    assert!(walkers.len() >= 2, "{:?}", a.objects());
    let box_id = |s: &TumScene| s.objects().iter().find(|o| o.class == "box").unwrap().id;
    let (mut walkers_apart, mut box_apart) = (0.0f64, 0.0f64);
    for index in [40, 150, 260] {
        let (fa, fb) = (a.render(index).unwrap(), b.render(index).unwrap());
        let apart = |ia: u16, ib: u16| -> f64 {
            let (sa, sb) = (seen(&fa, ia), seen(&fb, ib));
            match (sa.pixels > 500, sb.pixels > 500) {
                (true, true) => (sa.centre - sb.centre).norm(),
                (false, false) => 0.0,
                _ => f64::INFINITY, // in view with one seed only
            }
        };
        for &id in &walkers {
            walkers_apart = walkers_apart.max(apart(id, id));
        }
        box_apart = box_apart.max(apart(box_id(&a), box_id(&b)));
    }
    assert!(walkers_apart > 0.3, "walkers within {walkers_apart:.2} m");
    assert!(box_apart > 0.05, "box within {box_apart:.2} m");
}

#[test]
fn walking_varied_shows_every_kind_of_motion() {
    let s = scan(VARIED_SEED);
    let classes: Vec<(usize, &ObjectInfo)> = s.objects.iter().enumerate().collect();
    let of = |f: &dyn Fn(&ObjectInfo) -> bool| -> Vec<usize> {
        classes
            .iter()
            .filter(|(_, o)| f(o))
            .map(|(i, _)| *i)
            .collect()
    };
    let riser = riser_of(&s.objects);
    let walkers = of(&|o| o.class == "person" && o.moving && Some(o.id) != riser);
    let risers = of(&|o| Some(o.id) == riser);
    let boxes = of(&|o| o.class == "box");
    let fixed = of(&|o| !o.moving);
    assert!((2..=3).contains(&walkers.len()), "{:?}", s.objects);
    assert_eq!((risers.len(), boxes.len()), (1, 1));
    assert!(fixed.iter().any(|&i| s.objects[i].class == "person"));
    assert!(
        fixed
            .iter()
            .filter(|&&i| s.objects[i].class == "chair")
            .count()
            >= 2
    );
    let n = s.times.len();
    let visible = |k: usize, i: usize| s.seen[k][i].pixels > 1500;

    // A pause: a walker in view stands still for 0.4 s or more (three samples), and moves
    // again later.
    let paused = walkers.iter().any(|&w| {
        (0..n - 2).any(|k| {
            (k..k + 3).all(|j| visible(j, w))
                && is_still(s.still[k][w])
                && is_still(s.still[k + 1][w])
                && (k + 2..n - 1).any(|j| moved(s.still[j][w]))
        })
    });
    assert!(paused, "no walker pauses in view for 0.4 s");

    // Towards or away from the camera: a walker's distance changes by half within 5 s and
    // its image area by twice or more (the near one is cut by the image edges).
    let window = (5.0 / (SCAN_STEP as f64 / 30.0)) as usize;
    let radial = walkers.iter().any(|&w| {
        (0..n).any(|a| {
            (a + 1..n.min(a + window)).any(|b| {
                let (sa, sb) = (&s.seen[a][w], &s.seen[b][w]);
                let (near, far) = if sa.depth < sb.depth {
                    (sa, sb)
                } else {
                    (sb, sa)
                };
                visible(a, w)
                    && visible(b, w)
                    && far.depth >= 1.5 * near.depth
                    && near.pixels >= 2 * far.pixels
            })
        })
    });
    assert!(
        radial,
        "no walker comes towards or goes away from the camera"
    );

    // The box: still, pushed, still again; `gt/dynamic` marks it only while it slides.
    let b = boxes[0];
    let first = (0..n - 1).find(|&k| moved(s.still[k][b]));
    let last = (0..n - 1).rev().find(|&k| moved(s.still[k][b]));
    let (Some(first), Some(last)) = (first, last) else {
        panic!(
            "the box never moves: {:?}",
            s.still.iter().map(|e| e[b]).collect::<Vec<_>>()
        );
    };
    assert!(
        (0..first).any(|k| is_still(s.still[k][b])),
        "box not still before"
    );
    assert!(
        (last + 1..n - 1).any(|k| is_still(s.still[k][b])),
        "box not still after"
    );
    let slid = (s.seen[last + 1][b].centre - s.seen[first][b].centre).norm();
    assert!(slid > 0.3, "box slid {slid:.2} m");
    let info = &s.objects[b];
    let (from, until) = (info.moving_from.unwrap(), info.moving_until.unwrap());
    for k in 0..n {
        let t = s.times[k];
        let marked = s.dynamic[k][b] > 0;
        assert_eq!(
            marked,
            s.seen[k][b].pixels > 0 && t >= from && t <= until,
            "box at {t:.1} s"
        );
        // Measured motion agrees with the interval (a pair that moved overlaps it; the
        // interval opens once the box has moved a centimetre within one flow baseline,
        // 0.1 s, so a pair may end up to that much before).
        if k + 1 < n && moved(s.still[k][b]) {
            assert!(
                s.times[k + 1] + ONSET_WINDOW_S >= from && t <= until,
                "box moves at {t:.1} s"
            );
        }
    }

    // The person who stands up: still, then moving; marked only from standing up on.
    let r = risers[0];
    let from = s.objects[r].moving_from.unwrap();
    assert!(s.objects[r].moving_until.is_none());
    let mut still_before = 0;
    for k in 0..n - 1 {
        if s.times[k + 1] < from {
            // (Measured where enough of it is in view: a walker may pass in front.)
            let e = s.still[k][r];
            assert!(
                e.is_none_or(|e| e < STILL),
                "riser moves at {:.1} s",
                s.times[k]
            );
            still_before += usize::from(e.is_some());
        }
    }
    assert!(still_before >= 2, "riser seen still {still_before} times");
    assert!(
        (0..n - 1).any(|k| s.times[k] >= from && moved(s.still[k][r])),
        "riser never moves"
    );
    for k in 0..n {
        let visible_r = s.seen[k][r].pixels > 0;
        assert_eq!(s.dynamic[k][r] > 0, visible_r && s.times[k] >= from);
    }

    // The seated person and the chairs never move, and are never marked.
    for &i in &fixed {
        for k in 0..n - 1 {
            if let Some(e) = s.still[k][i] {
                assert!(
                    e < STILL,
                    "{} {} moves at {:.1} s",
                    s.objects[i].class,
                    s.objects[i].id,
                    s.times[k]
                );
            }
        }
        assert!(s.dynamic.iter().all(|d| d[i] == 0));
    }

    // A walker partly hidden: something at least `STEP_IN_FRONT` nearer borders part of
    // it, and its visible area is 80% or less of what it shows within 0.4 s, while it stays
    // in view (off the image's sides).
    let hidden = walkers.iter().any(|&w| {
        (2..n - 2).any(|k| {
            let c = &s.seen[k][w];
            let around = (k - 2..=k + 2)
                .map(|j| s.seen[j][w].pixels)
                .max()
                .unwrap_or(0);
            c.pixels > 500 && c.on_border == 0 && c.hidden_edge >= 30 && 5 * c.pixels <= 4 * around
        })
    });
    assert!(hidden, "no walker is partly hidden");
}

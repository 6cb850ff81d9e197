//! TUM-family synthetic sequences: layout and readers, geometric consistency of images,
//! depth and poses, moving masks, determinism.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nalgebra::{Point3, Vector3};
use sfgslam::synth::{
    render_tum, ObjectInfo, SynthError, TumFrame, TumPreset, TumScene, TUM_DEPTH_FACTOR,
    TUM_INTRINSICS,
};
use sfgslam::trajectory::Trajectory;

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

/// Photometric errors of pixels of `a` reprojected into `b` with `a`'s depth and the
/// ground-truth poses, split by whether the source pixel is on a moving object. Pixels
/// that land on a surface at another depth (occlusion) are skipped.
fn reprojection_errors(a: &TumFrame, b: &TumFrame) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let k = TUM_INTRINSICS;
    let (ga, gb) = (grey(&a.rgb), grey(&b.rgb));
    let b_from_a = b.pose.inverse() * a.pose;
    let (mut fixed, mut static_objects, mut moving) = (Vec::new(), Vec::new(), Vec::new());
    for v in (8..H - 8).step_by(3) {
        for u in (8..W - 8).step_by(3) {
            let i = v * W + u;
            if a.depth[i] == 0 {
                continue;
            }
            let z = a.depth[i] as f64 / TUM_DEPTH_FACTOR;
            let p = Point3::new(
                (u as f64 - k.cx) / k.fx * z,
                (v as f64 - k.cy) / k.fy * z,
                z,
            );
            let q = b_from_a * p;
            let (ub, vb) = (k.cx + k.fx * q.x / q.z, k.cy + k.fy * q.y / q.z);
            let Some(value) = bilinear(&gb, ub, vb) else {
                continue;
            };
            let j = vb.round() as usize * W + ub.round() as usize;
            let zb = b.depth[j] as f64 / TUM_DEPTH_FACTOR;
            let on_moving = a.dynamic[i] != 0;
            if !on_moving && (zb == 0.0 || (zb - q.z).abs() > 0.03 * q.z) {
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

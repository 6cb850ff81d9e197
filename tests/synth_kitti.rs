//! KITTI-family synthetic sequences: layout and readers, stereo and temporal geometric
//! consistency, moving masks, determinism.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::Point3;
use sfgslam::synth::{
    render_kitti, KittiFrame, KittiPreset, KittiScene, KITTI_BASELINE, KITTI_BF, KITTI_INTRINSICS,
};
use sfgslam::trajectory::Trajectory;

const W: usize = 1241;
const H: usize = 376;

fn bilinear(img: &[u8], u: f64, v: f64) -> Option<f32> {
    if u < 0.0 || v < 0.0 || u >= (W - 1) as f64 || v >= (H - 1) as f64 {
        return None;
    }
    let (x, y) = (u.floor() as usize, v.floor() as usize);
    let (fx, fy) = ((u - x as f64) as f32, (v - y as f64) as f32);
    let at = |x: usize, y: usize| img[y * W + x] as f32;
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

/// Errors of left pixels of `a` reprojected into the left image of `b` (static, moving).
fn temporal_errors(a: &KittiFrame, b: &KittiFrame) -> (Vec<f32>, Vec<f32>) {
    let k = KITTI_INTRINSICS;
    let b_from_a = b.pose.inverse() * a.pose;
    let (mut fixed, mut moving) = (Vec::new(), Vec::new());
    for v in (4..H - 4).step_by(2) {
        for u in (4..W - 4).step_by(2) {
            let i = v * W + u;
            let z = a.depth[i] as f64;
            // Near pixels only: far ones barely move and prove little.
            if z == 0.0 || z > 40.0 {
                continue;
            }
            let p = Point3::new(
                (u as f64 - k.cx) / k.fx * z,
                (v as f64 - k.cy) / k.fy * z,
                z,
            );
            let q = b_from_a * p;
            if q.z < 1.0 {
                continue;
            }
            let (ub, vb) = (k.cx + k.fx * q.x / q.z, k.cy + k.fy * q.y / q.z);
            let Some(value) = bilinear(&b.left, ub, vb) else {
                continue;
            };
            let j = vb.round() as usize * W + ub.round() as usize;
            let on_moving = a.dynamic[i] != 0;
            if !on_moving && (b.depth[j] as f64 - q.z).abs() > 0.02 * q.z {
                continue;
            }
            let error = (a.left[i] as f32 - value).abs();
            if on_moving {
                moving.push(error)
            } else {
                fixed.push(error)
            }
        }
    }
    (fixed, moving)
}

#[test]
fn stereo_pair_is_rectified_with_the_kitti_baseline() {
    let scene = KittiScene::new(KittiPreset::Street, 3, 5).unwrap();
    let f = scene.render(1).unwrap();
    let mut errors = Vec::new();
    for v in (4..H - 4).step_by(2) {
        for u in (4..W - 4).step_by(2) {
            let z = f.depth[v * W + u] as f64;
            if z == 0.0 {
                continue;
            }
            // Same row, shifted by the disparity bf / z.
            if let Some(value) = bilinear(&f.right, u as f64 - KITTI_BF / z, v as f64) {
                errors.push((f.left[v * W + u] as f32 - value).abs());
            }
        }
    }
    assert!(errors.len() > 50_000);
    let m = median(errors);
    assert!(m < 3.0, "stereo photometric error {m}");
    let baseline = (scene.right_pose(1).translation.vector - f.pose.translation.vector).norm();
    assert!((baseline - KITTI_BASELINE).abs() < 1e-12 && (baseline - 0.54).abs() < 0.01);
}

#[test]
fn static_pixels_reproject_over_time_and_moving_cars_do_not() {
    let scene = KittiScene::new(KittiPreset::Highway, 12, 2).unwrap();
    let a = scene.render(8).unwrap();
    let b = scene.render(9).unwrap();
    let (fixed, moving) = temporal_errors(&a, &b);
    assert!(
        fixed.len() > 20_000 && moving.len() > 500,
        "{} {}",
        fixed.len(),
        moving.len()
    );
    let (f, m) = (median(fixed), median(moving));
    assert!(f < 4.0, "static error {f}");
    assert!(m > 3.0 * f, "moving {m} vs static {f}");
    // Moving mask = pixels of moving instances.
    let moving_ids: Vec<u16> = scene
        .objects()
        .iter()
        .filter(|o| o.moving)
        .map(|o| o.id)
        .collect();
    for (id, d) in a.instances.iter().zip(&a.dynamic) {
        assert_eq!(*d != 0, moving_ids.contains(id));
    }
}

#[test]
fn files_follow_the_kitti_layout_and_load_with_the_readers() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let frames = 3;
    let summary = render_kitti(KittiPreset::Street, frames, 8, out).unwrap();
    let seq = out.join("sequences/00");
    assert_eq!(summary.sequence_dir, seq);

    let poses = Trajectory::read_kitti(&out.join("poses/00.txt")).unwrap();
    assert_eq!(poses.len(), frames);
    assert!(
        poses.poses[0].translation.vector.norm() < 1e-9 && poses.poses[0].rotation.angle() < 1e-9
    );
    for (a, b) in poses.poses.iter().zip(&summary.groundtruth.poses) {
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-8);
    }
    // ~8 m/s at 10 Hz, forward along z.
    let step = poses.poses[1].translation.vector - poses.poses[0].translation.vector;
    assert!((step.norm() - 0.8).abs() < 0.05 && step.z > 0.75);

    let times: Vec<f64> = std::fs::read_to_string(seq.join("times.txt"))
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    assert_eq!(times, vec![0.0, 0.1, 0.2]);

    let calib = std::fs::read_to_string(seq.join("calib.txt")).unwrap();
    let p: BTreeMap<&str, Vec<f64>> = calib
        .lines()
        .map(|l| {
            let (name, values) = l.split_once(": ").unwrap();
            (
                name,
                values.split(' ').map(|v| v.parse().unwrap()).collect(),
            )
        })
        .collect();
    assert_eq!(
        p.keys().copied().collect::<Vec<_>>(),
        ["P0", "P1", "P2", "P3"]
    );
    assert_eq!(p["P0"][0], 718.856);
    assert_eq!(p["P0"][2], 607.1928);
    assert_eq!(p["P0"][6], 185.2157);
    assert_eq!(p["P1"][3], -386.1448);

    for stem in &summary.stems {
        for camera in ["image_0", "image_1"] {
            let img = image::open(seq.join(camera).join(format!("{stem}.png"))).unwrap();
            assert!(matches!(img, image::DynamicImage::ImageLuma8(_)));
            assert_eq!((img.width(), img.height()), (W as u32, H as u32));
        }
        let ids = image::open(out.join(format!("gt/instances/{stem}.png"))).unwrap();
        assert!(matches!(ids, image::DynamicImage::ImageLuma16(_)));
        let json = std::fs::read_to_string(out.join(format!("gt/instances/{stem}.json"))).unwrap();
        let map: BTreeMap<String, String> = serde_json::from_str(&json).unwrap();
        assert!(map.values().all(|c| c == "car") && !map.is_empty());
        assert!(out.join(format!("gt/dynamic/{stem}.png")).exists());
    }

    let settings = std::fs::read_to_string(&summary.settings).unwrap();
    for line in [
        "Camera.fx: 718.856",
        "Camera.bf: 386.1448",
        "Camera.fps: 10.0",
        "ThDepth: 35.0",
        "ORBextractor.nFeatures: 2000",
        "Camera.width: 1241",
    ] {
        assert!(settings.lines().any(|l| l == line), "{line}");
    }
    assert!(!settings.contains("DepthMapFactor"));
    let objects = std::fs::read_to_string(out.join("gt/objects.json")).unwrap();
    assert!(objects.contains("\"moving\": true") && objects.contains("\"moving\": false"));
}

fn read_all(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push((
                    path.strip_prefix(root).unwrap().display().to_string(),
                    std::fs::read(&path).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    render_kitti(KittiPreset::Highway, 2, 3, &a).unwrap();
    render_kitti(KittiPreset::Highway, 2, 3, &b).unwrap();
    let (fa, fb) = (read_all(&a), read_all(&b));
    assert_eq!(fa.len(), 2 * 5 + 5);
    assert!(fa == fb, "outputs differ for the same seed");
}

#[test]
fn static_street_has_only_parked_cars() {
    let scene = KittiScene::new(KittiPreset::Static, 5, 1).unwrap();
    assert!(scene
        .objects()
        .iter()
        .all(|o| o.class == "car" && !o.moving));
    let f = scene.render(4).unwrap();
    assert!(f.dynamic.iter().all(|&d| d == 0));
    assert!(
        f.instances.iter().filter(|&&i| i != 0).count() > 5000,
        "parked cars in view"
    );
}

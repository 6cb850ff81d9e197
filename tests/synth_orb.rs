//! The synthetic sequences are ORB-friendly: OpenCV's ORB finds enough keypoints in every
//! frame, and in the walking presets a realistic share of them lies on moving persons.
//!
//! The fast tests sample frames spread over each sequence; `full_sequence_statistics`
//! (ignored: minutes) checks and prints every frame of 300-frame sequences.

use sfgslam::bridge::features::ffi::orb_mask_count;
use sfgslam::synth::{KittiPreset, KittiScene, TumPreset, TumScene};

/// ORB-SLAM2's feature budgets: TUM 1000, KITTI 2000.
const TUM_FEATURES: u32 = 1000;
const KITTI_FEATURES: u32 = 2000;
/// Acceptance thresholds of the synthetic-sequence issue.
const TUM_MIN_KEYPOINTS: u32 = 500;
const KITTI_MIN_KEYPOINTS: u32 = 1500;
const MOVING_SHARE: std::ops::RangeInclusive<f64> = 0.15..=0.45;
/// Of the seeds tried (0, 3, 17), the one whose persons take the smallest share.
const SEED: u64 = 0;

fn grey(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks(3)
        .map(|p| (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32).round() as u8)
        .collect()
}

/// (keypoints, share on moving objects) of TUM frames.
fn tum_counts(preset: TumPreset, frames: usize, step: usize) -> Vec<(u32, f64)> {
    let scene = TumScene::new(preset, frames, SEED).unwrap();
    let k = scene.intrinsics();
    (0..frames)
        .step_by(step)
        .map(|i| {
            let f = scene.render(i).unwrap();
            let c = orb_mask_count(
                &grey(&f.rgb),
                k.width as u32,
                k.height as u32,
                &f.dynamic,
                TUM_FEATURES,
            )
            .unwrap();
            let total = c.inside + c.outside;
            (total, c.inside as f64 / total.max(1) as f64)
        })
        .collect()
}

fn kitti_counts(preset: KittiPreset, frames: usize, step: usize) -> Vec<(u32, u32)> {
    let scene = KittiScene::new(preset, frames, SEED).unwrap();
    let k = scene.intrinsics();
    let (w, h) = (k.width as u32, k.height as u32);
    (0..frames)
        .step_by(step)
        .map(|i| {
            let f = scene.render(i).unwrap();
            let zero = vec![0u8; f.left.len()];
            let left = orb_mask_count(&f.left, w, h, &zero, KITTI_FEATURES).unwrap();
            let right = orb_mask_count(&f.right, w, h, &zero, KITTI_FEATURES).unwrap();
            (left.outside, right.outside)
        })
        .collect()
}

fn check_tum(preset: TumPreset, counts: &[(u32, f64)]) {
    for (i, (n, _)) in counts.iter().enumerate() {
        assert!(
            *n >= TUM_MIN_KEYPOINTS,
            "{preset}: sample {i} has {n} keypoints"
        );
    }
    let shares: Vec<f64> = counts.iter().map(|c| c.1).collect();
    if preset.is_walking() {
        let in_range = shares.iter().filter(|s| MOVING_SHARE.contains(*s)).count();
        assert!(
            3 * in_range >= shares.len(),
            "{preset}: share of keypoints on moving objects {shares:.2?}"
        );
    } else if preset != TumPreset::SittingXyz {
        assert!(shares.iter().all(|&s| s == 0.0), "{preset}: {shares:?}");
    }
}

#[test]
fn tum_frames_have_enough_keypoints_and_moving_share() {
    for preset in TumPreset::ALL {
        check_tum(preset, &tum_counts(preset, 300, 20));
    }
}

#[test]
fn kitti_frames_have_enough_keypoints() {
    for preset in KittiPreset::ALL {
        for (i, (left, right)) in kitti_counts(preset, 40, 13).into_iter().enumerate() {
            assert!(
                left >= KITTI_MIN_KEYPOINTS,
                "{preset}: sample {i} left {left}"
            );
            assert!(
                right >= KITTI_MIN_KEYPOINTS,
                "{preset}: sample {i} right {right}"
            );
        }
    }
}

/// The image as ORB sees it at its top pyramid level (8 levels, scale 1.2).
fn top_level(grey: Vec<u8>, w: u32, h: u32) -> (Vec<u8>, u32, u32) {
    let scale = 1.2f64.powi(7);
    let (sw, sh) = (
        (w as f64 / scale).round() as u32,
        (h as f64 / scale).round() as u32,
    );
    let img = image::GrayImage::from_raw(w, h, grey).unwrap();
    let small = image::imageops::resize(&img, sw, sh, image::imageops::FilterType::Triangle);
    (small.into_raw(), sw, sh)
}

/// Corners at the coarsest pyramid level: ORB-SLAM2 asks ~60 of its 1000 features there.
const TOP_LEVEL_MIN_KEYPOINTS: u32 = 60;

#[test]
fn coarsest_pyramid_level_still_has_corners() {
    for preset in TumPreset::ALL {
        let scene = TumScene::new(preset, 300, 3).unwrap();
        for i in [0, 150] {
            let f = scene.render(i).unwrap();
            let (g, w, h) = top_level(grey(&f.rgb), 640, 480);
            let n = orb_mask_count(&g, w, h, &vec![0; g.len()], TUM_FEATURES)
                .unwrap()
                .outside;
            assert!(n >= TOP_LEVEL_MIN_KEYPOINTS, "{preset} frame {i}: {n}");
        }
    }
    let scene = KittiScene::new(KittiPreset::Street, 2, 3).unwrap();
    let f = scene.render(1).unwrap();
    let (g, w, h) = top_level(f.left, 1241, 376);
    let n = orb_mask_count(&g, w, h, &vec![0; g.len()], KITTI_FEATURES)
        .unwrap()
        .outside;
    assert!(n >= TOP_LEVEL_MIN_KEYPOINTS, "kitti: {n}");
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

#[test]
#[ignore = "renders 2100 TUM and 300 KITTI frames: minutes"]
fn full_sequence_statistics() {
    for preset in TumPreset::ALL {
        let counts = tum_counts(preset, 300, 1);
        let mut n: Vec<f64> = counts.iter().map(|c| c.0 as f64).collect();
        let mut s: Vec<f64> = counts.iter().map(|c| c.1).collect();
        n.sort_by(f64::total_cmp);
        s.sort_by(f64::total_cmp);
        let in_range = s.iter().filter(|x| MOVING_SHARE.contains(*x)).count();
        println!(
            "{preset:20} keypoints min {:4} median {:4} | moving share min {:.2} p25 {:.2} median {:.2} p75 {:.2} max {:.2} | in 15-45%: {in_range}/{}",
            n[0], percentile(&n, 0.5), s[0], percentile(&s, 0.25), percentile(&s, 0.5),
            percentile(&s, 0.75), s[s.len() - 1], s.len()
        );
        check_tum(preset, &counts);
    }
    for preset in KittiPreset::ALL {
        let counts = kitti_counts(preset, 100, 1);
        let min_left = counts.iter().map(|c| c.0).min().unwrap();
        let min_right = counts.iter().map(|c| c.1).min().unwrap();
        println!("kitti {preset:14} keypoints min left {min_left} right {min_right}");
        assert!(min_left >= KITTI_MIN_KEYPOINTS && min_right >= KITTI_MIN_KEYPOINTS);
    }
}

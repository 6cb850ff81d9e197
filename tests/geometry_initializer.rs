//! Monocular two-view initialisation (`cpp/Initializer.*` through
//! `sfgslam::bridge::geometry`) on synthetic scenes rendered here: a general 3D scene must
//! select the fundamental matrix and a plane the homography; the recovered motion must
//! match the ground truth; outliers and masked matches must not reach the map; a camera
//! that only rotates must be refused.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::geometry::ffi::{initialize, InitializerResult};

const K: [f64; 4] = [520.0, 520.0, 320.0, 240.0];
const WIDTH: f64 = 640.0;
const HEIGHT: f64 = 480.0;
const MODEL_H: u8 = 1;
const MODEL_F: u8 = 2;
// ORB-SLAM2's defaults: sigma 1 px, 200 RANSAC iterations.
const SIGMA: f64 = 1.0;
const ITERATIONS: i32 = 200;

#[derive(Clone, Copy, PartialEq)]
enum Scene {
    Volume,
    Plane,
    /// A tilted wall about 6 m ahead.
    Wall,
    /// Deeper than Volume: 4-20 m.
    Far,
}

/// A rendered two-view problem: keypoints of both views, matches as index pairs
/// (the current view's keypoints are shuffled so indices differ), and the truth.
struct TwoViews {
    ref_keys: Vec<f32>,
    cur_keys: Vec<f32>,
    matches: Vec<u32>,
    /// Ground-truth reference-frame point per match.
    truth: Vec<Vector3<f64>>,
    r21: Rotation3<f64>,
    t21: Vector3<f64>,
}

fn project(p: &Vector3<f64>) -> Option<(f64, f64)> {
    if p.z <= 0.1 {
        return None;
    }
    let u = K[0] * p.x / p.z + K[2];
    let v = K[1] * p.y / p.z + K[3];
    ((0.0..WIDTH).contains(&u) && (0.0..HEIGHT).contains(&v)).then_some((u, v))
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::EPSILON..1.0);
    let u2: f64 = rng.gen_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn render(
    scene: Scene,
    r21: Rotation3<f64>,
    t21: Vector3<f64>,
    noise_px: f64,
    seed: u64,
) -> TwoViews {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pairs = Vec::new();
    let mut truth = Vec::new();
    while truth.len() < 300 {
        let x = rng.gen_range(-3.0..3.0);
        let p1 = match scene {
            Scene::Volume => Vector3::new(x, rng.gen_range(-2.2..2.2), rng.gen_range(4.0..9.0)),
            Scene::Wall => {
                let y = rng.gen_range(-2.2..2.2);
                Vector3::new(x, y, 6.0 + 0.3 * x - 0.2 * y)
            }
            Scene::Far => {
                let z = rng.gen_range(4.0..20.0);
                Vector3::new(x * z / 6.0, rng.gen_range(-0.4..0.4) * z, z)
            }
            // The floor, 1.2 m below the camera (y points down), slightly sloped.
            Scene::Plane => Vector3::new(x, 1.2 + 0.1 * x, rng.gen_range(2.5..7.0)),
        };
        let p2 = r21 * p1 + t21;
        let (Some(a), Some(b)) = (project(&p1), project(&p2)) else {
            continue;
        };
        let mut jitter = || noise_px * gaussian(&mut rng);
        pairs.push((
            (a.0 + jitter(), a.1 + jitter()),
            (b.0 + jitter(), b.1 + jitter()),
        ));
        truth.push(p1);
    }
    // Current keypoints in a shuffled order, plus unmatched clutter in both views.
    let n = pairs.len();
    let mut order: Vec<usize> = (0..n + 40).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.gen_range(0..=i));
    }
    let mut ref_keys = Vec::new();
    for (a, _) in &pairs {
        ref_keys.extend([a.0 as f32, a.1 as f32]);
    }
    for _ in 0..25 {
        ref_keys.extend([
            rng.gen_range(0.0..WIDTH) as f32,
            rng.gen_range(0.0..HEIGHT) as f32,
        ]);
    }
    let mut cur_keys = vec![0f32; 2 * order.len()];
    let mut matches = Vec::new();
    for (slot, &src) in order.iter().enumerate() {
        let (u, v) = if src < n {
            matches.extend([src as u32, slot as u32]);
            pairs[src].1
        } else {
            (rng.gen_range(0.0..WIDTH), rng.gen_range(0.0..HEIGHT))
        };
        cur_keys[2 * slot] = u as f32;
        cur_keys[2 * slot + 1] = v as f32;
    }
    // Matches listed in the reference order: match m is truth[m].
    let mut by_ref: Vec<(u32, u32)> = matches.chunks(2).map(|c| (c[0], c[1])).collect();
    by_ref.sort();
    let matches = by_ref.iter().flat_map(|&(a, b)| [a, b]).collect();
    TwoViews {
        ref_keys,
        cur_keys,
        matches,
        truth,
        r21,
        t21,
    }
}

/// A sideways move of 0.6 m with a small rotation: ~5 deg of parallax at 7 m.
fn motion() -> (Rotation3<f64>, Vector3<f64>) {
    (
        Rotation3::from_scaled_axis(Vector3::new(0.02, -0.08, 0.03)),
        Vector3::new(-0.6, 0.05, 0.1),
    )
}

/// For the plane, a purely sideways move: a planar scene has a second motion that
/// explains the homography as well (Faugeras' two-fold ambiguity), and only a baseline
/// across the optical axis puts half of the points behind a camera under it.
fn plane_motion() -> (Rotation3<f64>, Vector3<f64>) {
    (
        Rotation3::from_scaled_axis(Vector3::new(0.02, -0.08, 0.03)),
        Vector3::new(-0.6, 0.02, -0.03),
    )
}

fn run(v: &TwoViews, ref_masked: &[u8], cur_masked: &[u8]) -> InitializerResult {
    initialize(
        &v.ref_keys,
        &v.cur_keys,
        ref_masked,
        cur_masked,
        &v.matches,
        K,
        SIGMA,
        ITERATIONS,
        0,
    )
    .unwrap()
}

fn rotation(r: &InitializerResult) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&r.rotation))
}

/// (rotation error in rad, distance between unit translation directions).
fn motion_errors(r: &InitializerResult, v: &TwoViews) -> (f64, f64) {
    // ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2); robust to rounding near the identity.
    let diff = (rotation(r).matrix() - v.r21.matrix()).norm();
    let rot = 2.0 * (diff / (2.0 * std::f64::consts::SQRT_2)).min(1.0).asin();
    let t = Vector3::from_row_slice(&r.translation);
    (rot, (t.normalize() - v.t21.normalize()).norm())
}

/// Relative 3D error of each triangulated point against the truth, after fixing the
/// free monocular scale with the true baseline.
fn point_errors(r: &InitializerResult, v: &TwoViews) -> Vec<f64> {
    let scale = v.t21.norm() / Vector3::from_row_slice(&r.translation).norm();
    (0..v.truth.len())
        .filter(|&m| r.triangulated[m])
        .map(|m| {
            let p = Vector3::from_row_slice(&r.points[3 * m..3 * m + 3]) * scale;
            (p - v.truth[m]).norm() / v.truth[m].norm()
        })
        .collect()
}

fn count(flags: &[bool]) -> usize {
    flags.iter().filter(|&&b| b).count()
}

#[test]
fn a_3d_scene_selects_the_fundamental_matrix_and_recovers_the_motion() {
    let (r21, t21) = motion();
    let v = render(Scene::Volume, r21, t21, 0.0, 1);
    let r = run(&v, &[], &[]);
    assert!(r.initialized, "{}", r.failure);
    assert_eq!(r.model, MODEL_F, "ratio_h {}", r.ratio_h);
    assert!(r.ratio_h < 0.40);
    let (rot, dir) = motion_errors(&r, &v);
    assert!(rot < 1e-3, "rotation error {rot} rad");
    assert!(dir < 1e-2, "translation direction error {dir}");
    assert!(
        count(&r.triangulated) >= 290,
        "{} triangulated",
        count(&r.triangulated)
    );
    let worst = point_errors(&r, &v).into_iter().fold(0.0, f64::max);
    assert!(worst < 1e-3, "worst relative point error {worst}");
    assert!(r.parallax_deg > 1.0);
}

#[test]
fn a_planar_scene_selects_the_homography_and_recovers_the_motion() {
    let (r21, t21) = plane_motion();
    let v = render(Scene::Plane, r21, t21, 0.0, 2);
    let r = run(&v, &[], &[]);
    assert!(r.initialized, "{}", r.failure);
    assert_eq!(r.model, MODEL_H, "ratio_h {}", r.ratio_h);
    let (rot, dir) = motion_errors(&r, &v);
    assert!(rot < 1e-3, "rotation error {rot} rad");
    assert!(dir < 1e-2, "translation direction error {dir}");
    let worst = point_errors(&r, &v).into_iter().fold(0.0, f64::max);
    assert!(worst < 1e-3, "worst relative point error {worst}");
}

/// "Reasonable" for a two-view estimate before any bundle adjustment (ORB-SLAM2 runs
/// a global BA right after): about 1 deg of rotation, 6 deg of translation direction,
/// and a median point error under 10% of its depth.
fn assert_reasonable(r: &InitializerResult, v: &TwoViews) {
    let (rot, dir) = motion_errors(r, v);
    let mut errors = point_errors(r, v);
    errors.sort_by(f64::total_cmp);
    assert!(errors.len() > 200, "{} triangulated", errors.len());
    let median = errors[errors.len() / 2];
    assert!(median < 0.1, "median relative point error {median}");
    assert!(rot < 0.02, "rotation error {rot} rad");
    assert!(dir < 0.1, "translation direction error {dir}");
}

#[test]
fn one_pixel_noise_still_gives_a_reasonable_motion() {
    let (r21, t21) = motion();
    let v = render(Scene::Volume, r21, t21, 1.0, 3);
    let r = run(&v, &[], &[]);
    assert!(r.initialized, "{}", r.failure);
    assert_eq!(r.model, MODEL_F, "ratio_h {}", r.ratio_h);
    assert_reasonable(&r, &v);

    let (r21, t21) = plane_motion();
    let v = render(Scene::Plane, r21, t21, 0.7, 4);
    let r = run(&v, &[], &[]);
    assert!(r.initialized, "{}", r.failure);
    assert_eq!(r.model, MODEL_H, "ratio_h {}", r.ratio_h);
    assert_reasonable(&r, &v);
}

/// With 1 px of noise on both views a plane sits on ORB-SLAM2's 0.40 boundary (the
/// H score loses more to 2-D transfer errors than F to 1-D line distances): some seeds
/// select F, which cannot reconstruct a plane. Either way the answer is never wrong.
#[test]
fn a_noisy_plane_initialises_with_the_homography_or_refuses() {
    let (r21, t21) = plane_motion();
    let mut with_h = 0;
    for seed in 20..30 {
        let v = render(Scene::Plane, r21, t21, 1.0, seed);
        let r = run(&v, &[], &[]);
        assert!((r.ratio_h - 0.40).abs() < 0.05, "ratio_h {}", r.ratio_h);
        if r.initialized {
            assert_eq!(r.model, MODEL_H);
            // Looser than assert_reasonable: the worst of these seeds is 0.010 rad,
            // 0.12 in direction and 12% median depth error before any BA.
            let (rot, dir) = motion_errors(&r, &v);
            let mut errors = point_errors(&r, &v);
            errors.sort_by(f64::total_cmp);
            let median = errors[errors.len() / 2];
            assert!(
                rot < 0.02 && dir < 0.2 && median < 0.2,
                "{rot} {dir} {median}"
            );
            with_h += 1;
        } else {
            assert!(!r.failure.is_empty());
        }
    }
    assert!(with_h > 0, "no seed initialised");
}

/// Replaces the current keypoint of `fraction` of the matches by a random position.
fn corrupt(v: &mut TwoViews, fraction: f64, seed: u64) -> Vec<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = v.truth.len();
    let mut outlier = vec![false; n];
    for (m, o) in outlier.iter_mut().enumerate() {
        if rng.gen_bool(fraction) {
            *o = true;
            let slot = v.matches[2 * m + 1] as usize;
            v.cur_keys[2 * slot] = rng.gen_range(0.0..WIDTH) as f32;
            v.cur_keys[2 * slot + 1] = rng.gen_range(0.0..HEIGHT) as f32;
        }
    }
    outlier
}

#[test]
fn outlier_matches_are_rejected() {
    for (scene, model, fraction, seed) in [
        (Scene::Volume, MODEL_F, 0.3, 5),
        (Scene::Plane, MODEL_H, 0.25, 6),
    ] {
        let (r21, t21) = if scene == Scene::Plane {
            plane_motion()
        } else {
            motion()
        };
        let mut v = render(scene, r21, t21, 0.5, seed);
        let outlier = corrupt(&mut v, fraction, seed + 100);
        let n_out = count(&outlier);
        let r = run(&v, &[], &[]);
        assert!(r.initialized, "{}", r.failure);
        assert_eq!(r.model, model, "ratio_h {}", r.ratio_h);
        let (rot, dir) = motion_errors(&r, &v);
        assert!(rot < 5e-3, "rotation error {rot} rad");
        assert!(dir < 0.05, "translation direction error {dir}");
        let bad = (0..outlier.len())
            .filter(|&m| outlier[m] && r.triangulated[m])
            .count();
        let good = (0..outlier.len())
            .filter(|&m| !outlier[m] && r.triangulated[m])
            .count();
        // A random point lands within 2 px of its epipolar line now and then.
        assert!(bad * 20 <= n_out, "{bad} of {n_out} outliers triangulated");
        assert!(
            good * 10 >= (outlier.len() - n_out) * 9,
            "only {good} inliers triangulated"
        );
    }
}

#[test]
fn masked_matches_take_no_part() {
    let (r21, t21) = motion();
    let mut v = render(Scene::Volume, r21, t21, 0.5, 7);
    let outlier = corrupt(&mut v, 0.3, 107);
    // Mask every outlier, half of them through the reference keypoint and half through
    // the current one: the result must equal a run without those matches at all.
    let mut ref_masked = vec![0u8; v.ref_keys.len() / 2];
    let mut cur_masked = vec![0u8; v.cur_keys.len() / 2];
    let mut clean = Vec::new();
    for (m, &o) in outlier.iter().enumerate() {
        let (a, b) = (v.matches[2 * m], v.matches[2 * m + 1]);
        if !o {
            clean.extend([a, b]);
        } else if m % 2 == 0 {
            ref_masked[a as usize] = 1;
        } else {
            cur_masked[b as usize] = 1;
        }
    }
    let masked = run(&v, &ref_masked, &cur_masked);
    assert!(masked.initialized, "{}", masked.failure);
    assert_eq!(
        masked.usable_matches as usize,
        outlier.len() - count(&outlier)
    );
    assert!((0..outlier.len()).all(|m| !(outlier[m] && masked.triangulated[m])));

    let reference = initialize(
        &v.ref_keys,
        &v.cur_keys,
        &[],
        &[],
        &clean,
        K,
        SIGMA,
        ITERATIONS,
        0,
    )
    .unwrap();
    assert_eq!(masked.rotation, reference.rotation);
    assert_eq!(masked.translation, reference.translation);
    assert_eq!(masked.inliers, reference.inliers);
    // Without the mask the outliers are matches like any other and compete.
    let unmasked = run(&v, &[], &[]);
    assert!(unmasked.usable_matches > masked.usable_matches);

    // Masking all but 7 matches leaves too few for an 8-point set.
    let all = vec![1u8; v.ref_keys.len() / 2];
    let mut few = all.clone();
    for m in 0..7 {
        few[v.matches[2 * m] as usize] = 0;
    }
    let r = run(&v, &few, &[]);
    assert!(!r.initialized);
    assert_eq!(r.usable_matches, 7);
    assert!(r.failure.contains("unmasked"), "{}", r.failure);
}

#[test]
fn a_rotating_camera_gives_no_parallax_and_is_refused() {
    let r21 = Rotation3::from_scaled_axis(Vector3::new(0.01, 0.1, -0.02));
    for (noise, seed) in [(0.0, 8), (1.0, 9)] {
        let v = render(Scene::Volume, r21, Vector3::zeros(), noise, seed);
        let r = run(&v, &[], &[]);
        assert!(
            !r.initialized,
            "initialised without translation (noise {noise})"
        );
        assert!(!r.failure.is_empty());
        // A pure rotation is a homography whatever the scene.
        assert_eq!(r.model, MODEL_H, "ratio_h {} ({})", r.ratio_h, r.failure);
    }
}

#[test]
fn runs_are_repeatable_and_bad_input_is_an_error() {
    let (r21, t21) = motion();
    let v = render(Scene::Volume, r21, t21, 1.0, 10);
    let a = run(&v, &[], &[]);
    let b = run(&v, &[], &[]);
    assert_eq!(a.rotation, b.rotation);
    assert_eq!(a.translation, b.translation);
    assert_eq!(a.points, b.points);

    let mut matches = v.matches.clone();
    matches[1] = 100_000;
    let err = initialize(
        &v.ref_keys,
        &v.cur_keys,
        &[],
        &[],
        &matches,
        K,
        SIGMA,
        ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("out of range"), "{err}");
    let err = initialize(
        &v.ref_keys,
        &v.cur_keys,
        &[0, 1],
        &[],
        &v.matches,
        K,
        SIGMA,
        ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("mask"), "{err}");
    let err = initialize(
        &v.ref_keys,
        &v.cur_keys,
        &[],
        &[],
        &v.matches,
        [0.0, 1.0, 0.0, 0.0],
        SIGMA,
        ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("fx"), "{err}");
}

#[test]
fn a_plane_with_two_plausible_motions_is_refused() {
    // Faugeras' two-fold ambiguity: for this wall and motion a second (R, t) puts most
    // of the points in front of both cameras too; ORB-SLAM2 waits for a clearer pair.
    let (r21, t21) = motion();
    let v = render(Scene::Wall, r21, t21, 0.0, 14);
    let r = run(&v, &[], &[]);
    assert_eq!(r.model, MODEL_H);
    assert!(!r.initialized);
    assert!(r.second_good as f64 >= 0.75 * r.best_good as f64);
    assert!(r.failure.contains("clearly better"), "{}", r.failure);
}

#[test]
fn a_short_baseline_is_refused_for_lack_of_parallax() {
    // 3 cm sideways at 4-9 m: about 0.3 deg of parallax. Every hypothesis of the
    // homography that then fits explains the points equally well.
    let r21 = Rotation3::from_scaled_axis(Vector3::new(0.0, 0.02, 0.0));
    let v = render(Scene::Volume, r21, Vector3::new(-0.03, 0.0, 0.0), 0.0, 11);
    let r = run(&v, &[], &[]);
    assert!(!r.initialized);
    assert!(r.parallax_deg < 1.0, "{}", r.parallax_deg);

    // 10 cm at 4-20 m: depth spreads the disparities over 10 px, enough for the
    // fundamental matrix and an unambiguous motion, but the parallax of the 51st point
    // stays under 1 deg.
    let v = render(Scene::Far, r21, Vector3::new(-0.1, 0.0, 0.0), 0.0, 12);
    let r = run(&v, &[], &[]);
    assert_eq!(r.model, MODEL_F);
    assert!(!r.initialized);
    assert!(r.failure.contains("parallax"), "{}", r.failure);

    // Twice the baseline doubles the parallax and the same scene initialises.
    let v = render(Scene::Far, r21, Vector3::new(-0.2, 0.0, 0.0), 0.0, 12);
    let r = run(&v, &[], &[]);
    assert!(r.initialized, "{}", r.failure);
    assert!(r.parallax_deg > 1.0);
}

/// Not a timing assertion: repeated runs (two threads each) must agree bit for bit; the
/// median time per call is printed for the report.
#[test]
#[ignore]
fn repeated_runs_agree_and_report_their_time() {
    let (r21, t21) = motion();
    let v = render(Scene::Volume, r21, t21, 1.0, 13);
    let first = run(&v, &[], &[]);
    let mut times = Vec::new();
    for _ in 0..50 {
        let start = std::time::Instant::now();
        let r = run(&v, &[], &[]);
        times.push(start.elapsed().as_secs_f64() * 1e3);
        assert_eq!(r.rotation, first.rotation);
        assert_eq!(r.points, first.points);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "Initializer, {} matches, {} iterations: median {:.2} ms",
        v.truth.len(),
        ITERATIONS,
        times[times.len() / 2]
    );
}

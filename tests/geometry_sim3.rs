//! Sim3 RANSAC (`cpp/Sim3Solver.*` through `sfgslam::bridge::geometry`) on synthetic
//! 3D-3D correspondences: a random similarity must be recovered despite 30% outliers, and
//! the fixed-scale mode (stereo / RGB-D loop closing) must return s = 1 exactly.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::geometry::ffi::{solve_sim3, Sim3Result};

const K: [f64; 4] = [520.0, 520.0, 320.0, 240.0];
// LoopClosing's RANSAC parameters (ORB-SLAM2): probability 0.99, 20 inliers, 300 iterations.
const PROBABILITY: f64 = 0.99;
const MIN_INLIERS: i32 = 20;
const MAX_ITERATIONS: i32 = 300;
// ORB-SLAM2's pyramid scale factor: level sigma^2 = 1.2^(2 octave).
const SCALE_FACTOR: f64 = 1.2;

struct Matches {
    points1: Vec<f64>,
    points2: Vec<f64>,
    sigma2_1: Vec<f64>,
    sigma2_2: Vec<f64>,
    outlier: Vec<bool>,
}

/// `n` points seen by camera 2 (depth 2-8 m, inside the image) mapped into camera 1 by
/// X1 = s R X2 + t; `outliers` of them get an unrelated X1 (a wrong match).
fn render(
    s: f64,
    r: &Rotation3<f64>,
    t: &Vector3<f64>,
    n: usize,
    outliers: f64,
    seed: u64,
) -> Matches {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut m = Matches {
        points1: Vec::new(),
        points2: Vec::new(),
        sigma2_1: Vec::new(),
        sigma2_2: Vec::new(),
        outlier: Vec::new(),
    };
    let in_view = |p: &Vector3<f64>| {
        let u = K[0] * p.x / p.z + K[2];
        let v = K[1] * p.y / p.z + K[3];
        p.z > 0.5 && (0.0..640.0).contains(&u) && (0.0..480.0).contains(&v)
    };
    while m.outlier.len() < n {
        let z = rng.gen_range(2.0..8.0);
        let x2 = Vector3::new(
            rng.gen_range(-0.5..0.5) * z,
            rng.gen_range(-0.4..0.4) * z,
            z,
        );
        let mut x1 = s * (r * x2) + t;
        if !in_view(&x1) {
            continue;
        }
        let wrong = rng.gen_bool(outliers);
        if wrong {
            let z = rng.gen_range(1.0..10.0) * s;
            x1 = Vector3::new(
                rng.gen_range(-0.5..0.5) * z,
                rng.gen_range(-0.4..0.4) * z,
                z,
            );
        }
        m.points1.extend(x1.iter());
        m.points2.extend(x2.iter());
        m.sigma2_1.push(SCALE_FACTOR.powi(2 * rng.gen_range(0..4)));
        m.sigma2_2.push(SCALE_FACTOR.powi(2 * rng.gen_range(0..4)));
        m.outlier.push(wrong);
    }
    m
}

fn solve(m: &Matches, fix_scale: bool) -> Sim3Result {
    solve_sim3(
        &m.points1,
        &m.points2,
        &m.sigma2_1,
        &m.sigma2_2,
        K,
        K,
        fix_scale,
        PROBABILITY,
        MIN_INLIERS,
        MAX_ITERATIONS,
        0,
    )
    .unwrap()
}

fn random_similarity(rng: &mut ChaCha8Rng) -> (f64, Rotation3<f64>, Vector3<f64>) {
    let axis = Vector3::new(
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    );
    let r = Rotation3::from_scaled_axis(axis.normalize() * rng.gen_range(0.05..0.4));
    let t = Vector3::new(
        rng.gen_range(-0.5..0.5),
        rng.gen_range(-0.3..0.3),
        rng.gen_range(-0.5..0.5),
    );
    (rng.gen_range(0.5..2.0), r, t)
}

fn rotation_error(res: &Sim3Result, truth: &Rotation3<f64>) -> f64 {
    // ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2).
    let diff = (Matrix3::from_row_slice(&res.rotation) - truth.matrix()).norm();
    2.0 * (diff / (2.0 * std::f64::consts::SQRT_2)).min(1.0).asin()
}

#[test]
fn a_random_similarity_is_recovered_despite_30_percent_outliers() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for trial in 0..5 {
        let (s, r, t) = random_similarity(&mut rng);
        let m = render(s, &r, &t, 120, 0.3, 10 + trial);
        let res = solve(&m, false);
        assert!(
            res.found,
            "trial {trial}: no model after {} iterations",
            res.iterations
        );
        assert!(
            (res.scale - s).abs() < 1e-9 * s,
            "scale {} vs {s}",
            res.scale
        );
        assert!(
            rotation_error(&res, &r) < 1e-9,
            "rotation {}",
            rotation_error(&res, &r)
        );
        let te = (Vector3::from_row_slice(&res.translation) - t).norm();
        assert!(te < 1e-9, "translation error {te}");
        // Exact data: the inliers are exactly the correct matches, bar a wrong match that
        // happens to reproject within 3 sigma in both images.
        let missed = (0..m.outlier.len())
            .filter(|&i| !m.outlier[i] && !res.inliers[i])
            .count();
        let accepted = (0..m.outlier.len())
            .filter(|&i| m.outlier[i] && res.inliers[i])
            .count();
        assert_eq!(missed, 0);
        assert!(accepted <= 1, "{accepted} wrong matches accepted");
        assert_eq!(
            res.n_inliers as usize,
            res.inliers.iter().filter(|&&b| b).count()
        );
    }
}

#[test]
fn noisy_points_give_a_close_similarity() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (s, r, t) = random_similarity(&mut rng);
    let mut m = render(s, &r, &t, 150, 0.3, 20);
    // 0.5% relative 3D noise on camera 1's points, as from a triangulated map.
    let mut noise = ChaCha8Rng::seed_from_u64(21);
    for v in m.points1.iter_mut() {
        *v *= 1.0 + noise.gen_range(-0.005..0.005);
    }
    let res = solve(&m, false);
    assert!(res.found);
    assert!(
        (res.scale - s).abs() < 0.02 * s,
        "scale {} vs {s}",
        res.scale
    );
    assert!(
        rotation_error(&res, &r) < 0.01,
        "rotation {}",
        rotation_error(&res, &r)
    );
    let te = (Vector3::from_row_slice(&res.translation) - t).norm();
    assert!(te < 0.05, "translation error {te}");
    let kept = (0..m.outlier.len())
        .filter(|&i| !m.outlier[i] && res.inliers[i])
        .count();
    let correct = m.outlier.iter().filter(|&&o| !o).count();
    assert!(
        kept * 10 >= correct * 8,
        "kept {kept} of {correct} correct matches"
    );
}

#[test]
fn fixed_scale_returns_exactly_one() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (_, r, t) = random_similarity(&mut rng);
    let m = render(1.0, &r, &t, 100, 0.3, 30);
    let res = solve(&m, true);
    assert!(res.found);
    assert_eq!(res.scale, 1.0);
    assert!(rotation_error(&res, &r) < 1e-9);
    assert!((Vector3::from_row_slice(&res.translation) - t).norm() < 1e-9);

    // The free-scale solver estimates the same scale from the data.
    let free = solve(&m, false);
    assert!((free.scale - 1.0).abs() < 1e-9);

    // A scaled map cannot be explained with s = 1: fixed scale finds no model.
    let scaled = render(1.6, &r, &t, 100, 0.3, 31);
    let res = solve(&scaled, true);
    assert!(!res.found, "{} inliers with s = 1", res.n_inliers);
    assert_eq!(res.scale, 1.0);
}

#[test]
fn ransac_budget_follows_the_inlier_ratio_and_too_few_matches_give_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (s, r, t) = random_similarity(&mut rng);
    // 100 matches: epsilon = 0.2 needs 574 iterations for 0.99, capped at 300.
    let res = solve(&render(s, &r, &t, 100, 0.0, 40), false);
    assert_eq!(res.max_iterations, 300);
    // 30 matches: epsilon = 2/3 needs ceil(ln 0.01 / ln(1 - 8/27)) = 14.
    let res = solve(&render(s, &r, &t, 30, 0.0, 41), false);
    assert_eq!(res.max_iterations, 14);
    assert!(res.found);
    // Fewer matches than the minimum inliers: no iteration at all.
    let res = solve(&render(s, &r, &t, 19, 0.0, 42), false);
    assert!(!res.found);
    assert_eq!(res.iterations, 0);
    // All wrong: the budget is spent and nothing is returned.
    let res = solve(&render(s, &r, &t, 60, 1.0, 43), false);
    assert!(!res.found);
    assert_eq!(res.iterations, res.max_iterations);
}

#[test]
fn bad_input_is_an_error() {
    let m = render(1.0, &Rotation3::identity(), &Vector3::zeros(), 30, 0.0, 50);
    let err = solve_sim3(
        &m.points1[..89],
        &m.points2,
        &m.sigma2_1,
        &m.sigma2_2,
        K,
        K,
        false,
        PROBABILITY,
        MIN_INLIERS,
        MAX_ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("multiple of 3"), "{err}");
    let err = solve_sim3(
        &m.points1,
        &m.points2,
        &m.sigma2_1[..29],
        &m.sigma2_2,
        K,
        K,
        false,
        PROBABILITY,
        MIN_INLIERS,
        MAX_ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("sigma^2"), "{err}");
    let mut zero = m.sigma2_2.clone();
    zero[3] = 0.0;
    let err = solve_sim3(
        &m.points1,
        &m.points2,
        &m.sigma2_1,
        &zero,
        K,
        K,
        false,
        PROBABILITY,
        MIN_INLIERS,
        MAX_ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("match 3"), "{err}");
    let err = solve_sim3(
        &m.points1,
        &m.points2,
        &m.sigma2_1,
        &m.sigma2_2,
        K,
        K,
        false,
        1.5,
        MIN_INLIERS,
        MAX_ITERATIONS,
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("probability"), "{err}");
}

/// Not a timing assertion: repeated runs with the same seed must agree bit for bit; the
/// median time per call is printed for the report.
#[test]
#[ignore]
fn repeated_runs_agree_and_report_their_time() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (s, r, t) = random_similarity(&mut rng);
    let m = render(s, &r, &t, 200, 0.3, 60);
    let first = solve(&m, false);
    let mut times = Vec::new();
    for _ in 0..50 {
        let start = std::time::Instant::now();
        let res = solve(&m, false);
        times.push(start.elapsed().as_secs_f64() * 1e3);
        assert_eq!(res.rotation, first.rotation);
        assert_eq!(res.inliers, first.inliers);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "Sim3Solver, 200 matches (30% wrong), {} iterations: median {:.3} ms",
        first.iterations,
        times[times.len() / 2]
    );
}

//! Timings of the Ceres layer (run with `cargo test --release --test optimize_bench --
//! --ignored --nocapture`): motion-only BA on 600 observations, local BA on 10 keyframes
//! and 3000 points. Timings are reported, never asserted.

mod optimize_synth;

use optimize_synth::*;
use rand::Rng;
use sfgslam::bridge::optim::ffi::{bundle_adjust, optimize_pose, BaOptions};
use std::time::Instant;

/// Adds uniform +-1 px noise to every coordinate, so that the solvers run their full
/// iteration budget as on real data instead of converging in a couple of steps.
fn add_noise<'a>(seed: u64, coords: impl Iterator<Item = &'a mut f64>) {
    let mut r = rng(seed);
    for c in coords {
        *c += r.gen_range(-1.0..1.0);
    }
}

fn median_ms(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

#[test]
#[ignore]
fn bench_pose_optimisation_600_observations() {
    let truth = random_pose(&mut rng(1), 0.4, 1.5);
    for (label, stereo_every) in [("mono", 0), ("stereo", 1)] {
        let mut obs0 = pose_scene(2, &truth, 600, stereo_every);
        add_noise(6, obs0.iter_mut().flat_map(|o| o.uv.iter_mut()));
        let start = to_row_major(&(random_pose(&mut rng(3), 0.02, 0.05) * truth));
        let samples: Vec<f64> = (0..200)
            .map(|_| {
                let mut obs = obs0.clone();
                let mut tcw = start;
                let t = Instant::now();
                optimize_pose(&CAM, &mut tcw, &mut obs).unwrap();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        println!(
            "pose optimisation, 600 {label} observations: median {:.3} ms",
            median_ms(samples)
        );
    }
}

/// `all_views`: every keyframe that sees a point observes it (~9 per point here);
/// otherwise each point keeps at most 4 consecutive keyframes, closer to the ~3-5
/// observations per point of ORB-SLAM2's local maps.
fn local_ba_ms(stereo: bool, all_views: bool) -> (usize, f64) {
    let mut s = scene(4, 10, 3000, stereo);
    if !all_views {
        s.obs.retain(|o| (o.pose + 10 - o.point % 10) % 10 < 4);
    }
    add_noise(7, s.obs.iter_mut().flat_map(|o| o.uv.iter_mut()));
    let samples: Vec<f64> = (0..10)
        .map(|_| {
            let mut poses = ba_poses(&s.poses, 2);
            let mut points = ba_points(&s.points);
            perturb(5, &mut poses, &mut points);
            let mut obs = s.obs.clone();
            let options = BaOptions {
                first_iterations: 5,
                second_iterations: 10,
                robust: true,
                stop: false,
            };
            let t = Instant::now();
            bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &options).unwrap();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    (s.obs.len(), median_ms(samples))
}

#[test]
#[ignore]
fn bench_local_ba_10_keyframes_3000_points() {
    for stereo in [false, true] {
        for all_views in [false, true] {
            let (n, ms) = local_ba_ms(stereo, all_views);
            let kind = if stereo { "stereo" } else { "mono" };
            println!("local BA, 10 keyframes (2 fixed), 3000 points, {n} {kind} observations: median {ms:.1} ms");
        }
    }
}

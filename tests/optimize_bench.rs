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

/// On-CPU time of the calling thread (ms, first field of /proc/thread-self/schedstat).
/// The solvers run on the calling thread (num_threads = 1), so this is their CPU time;
/// on a shared machine wall time alone says more about the neighbours than the code.
/// The kernel updates it at ticks and switches, so it is read around a whole series.
fn thread_cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap();
    s.split_whitespace().next().unwrap().parse::<f64>().unwrap() / 1e6
}

/// Runs `f` `runs` times: median wall ms of `f`'s timed part (it returns it), and mean
/// CPU ms per run (the set-up around the timed part included; it is small here).
fn series(runs: usize, mut f: impl FnMut() -> f64) -> (f64, f64) {
    let cpu0 = thread_cpu_ms();
    let wall: Vec<f64> = (0..runs).map(|_| f()).collect();
    (median_ms(wall), (thread_cpu_ms() - cpu0) / runs as f64)
}

fn wall_ms(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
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
        let (wall, cpu) = series(200, || {
            let mut obs = obs0.clone();
            let mut tcw = start;
            wall_ms(|| {
                optimize_pose(&CAM, &mut tcw, &mut obs).unwrap();
            })
        });
        println!(
            "pose optimisation, 600 {label} observations: median {wall:.3} ms wall, {cpu:.3} ms CPU"
        );
    }
}

/// `all_views`: every keyframe that sees a point observes it (~9 per point here);
/// otherwise each point keeps at most 4 consecutive keyframes, closer to the ~3-5
/// observations per point of ORB-SLAM2's local maps.
fn local_ba_ms(stereo: bool, all_views: bool) -> (usize, f64, f64) {
    let mut s = scene(4, 10, 3000, stereo);
    if !all_views {
        s.obs.retain(|o| (o.pose + 10 - o.point % 10) % 10 < 4);
    }
    add_noise(7, s.obs.iter_mut().flat_map(|o| o.uv.iter_mut()));
    let (wall, cpu) = series(10, || {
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
        wall_ms(|| {
            bundle_adjust(&CAM, &mut poses, &mut points, &mut obs, &options).unwrap();
        })
    });
    (s.obs.len(), wall, cpu)
}

#[test]
#[ignore]
fn bench_local_ba_10_keyframes_3000_points() {
    for stereo in [false, true] {
        for all_views in [false, true] {
            let (n, wall, cpu) = local_ba_ms(stereo, all_views);
            let kind = if stereo { "stereo" } else { "mono" };
            println!(
                "local BA, 10 keyframes (2 fixed), 3000 points, {n} {kind} observations: \
                 median {wall:.1} ms wall, {cpu:.1} ms CPU"
            );
        }
    }
}

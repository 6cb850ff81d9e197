//! C++ core timings on this machine (not a test: timings never gate).
//!
//! `cargo bench --bench core` prints the median over repeated runs of
//! - ORB extraction (our ORBextractor alone, and as a Frame is built) against OpenCV's
//!   `cv::ORB::detectAndCompute` on the same image: 640x480 / 1000 features (a synthetic
//!   TUM room frame) and 1241x376 / 2000 features (a synthetic KITTI street frame);
//! - tracking ms/frame and local-mapping ms per keyframe on a short synthetic RGB-D and
//!   stereo sequence (threaded local mapping, as ORB-SLAM2 runs).

use std::time::Instant;

use sfgslam::bridge::features::ffi::{
    build_frame_rgbd, extract_orb, opencv_orb_keypoints, CameraConfig, OrbConfig,
};
use sfgslam::cli::motion_args::MotionArgs;
use sfgslam::motion::Variant;
use sfgslam::slam::run::{run_rgbd_tum, run_stereo_kitti, RunOptions};
use sfgslam::synth::{render_kitti, render_tum, KittiPreset, KittiScene, TumPreset, TumScene};

const REPEATS: usize = 30;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn ms(f: &mut dyn FnMut()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
}

/// Medians of the candidates, timed in turn within each repeat: on a shared machine the
/// load then falls on all of them alike, where timing one after the other compared
/// different moments.
fn interleaved<const N: usize>(mut candidates: [&mut dyn FnMut(); N]) -> [f64; N] {
    let mut times = [(); N].map(|()| Vec::with_capacity(REPEATS));
    for _ in 0..REPEATS {
        for (f, t) in candidates.iter_mut().zip(times.iter_mut()) {
            t.push(ms(*f));
        }
    }
    times.map(median)
}

fn extraction(name: &str, gray: &[u8], w: u32, h: u32, n: u32) {
    let camera = CameraConfig {
        fx: 500.0,
        fy: 500.0,
        cx: w as f64 / 2.0,
        cy: h as f64 / 2.0,
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
        width: w,
        height: h,
        bf: 40.0,
        th_depth: 40.0,
        fps: 30.0,
    };
    let orb = OrbConfig {
        n_features: n,
        scale_factor: 1.2,
        n_levels: 8,
        ini_th_fast: 20,
        min_th_fast: 7,
    };
    let depth = vec![0.0f32; (w * h) as usize];
    let [ours, frame, cv] = interleaved([
        &mut || {
            extract_orb(gray, w, h, &orb).unwrap();
        },
        &mut || {
            build_frame_rgbd(&camera, &orb, gray, &depth, &[]).unwrap();
        },
        &mut || {
            opencv_orb_keypoints(gray, w, h, n).unwrap();
        },
    ]);
    println!(
        "extraction {name} {w}x{h} / {n}: ORBextractor {ours:.1} ms (a whole Frame {frame:.1} ms), \
         cv::ORB::detectAndCompute {cv:.1} ms"
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let tum = TumScene::new(TumPreset::Static, 10, 1)?.render(0)?;
    let gray: Vec<u8> = tum
        .rgb
        .chunks(3)
        .map(|p| ((p[0] as u32 * 299 + p[1] as u32 * 587 + p[2] as u32 * 114) / 1000) as u8)
        .collect();
    extraction("TUM", &gray, 640, 480, 1000);
    let kitti = KittiScene::new(KittiPreset::Static, 10, 1)?.render(0)?;
    extraction("KITTI", &kitti.left, 1241, 376, 2000);

    let dir = tempfile::tempdir()?;
    let opts = |out: &str| RunOptions {
        motion: MotionArgs {
            variant: Variant::Off,
            ..MotionArgs::default()
        },
        ..RunOptions::new(dir.path().join(out))
    };
    let t = render_tum(TumPreset::Static, 100, 1, &dir.path().join("tum"))?;
    let s = run_rgbd_tum(
        &t.settings,
        &t.sequence_dir,
        &t.sequence_dir.join("associations.txt"),
        &opts("o1"),
    )?;
    println!(
        "tracking RGB-D 640x480 / 1000: median {:.1} ms, mean {:.1} ms; local mapping median {:.1} ms per keyframe ({} keyframes)",
        s.median_ms, s.mean_ms, s.local_mapping_median_ms, s.local_mapping_keyframes
    );
    let k = render_kitti(KittiPreset::Static, 30, 1, &dir.path().join("kitti"))?;
    let s = run_stereo_kitti(&k.settings, &k.sequence_dir, &opts("o2"))?;
    println!(
        "tracking stereo 1241x376 / 2000: median {:.1} ms, mean {:.1} ms; local mapping median {:.1} ms per keyframe ({} keyframes)",
        s.median_ms, s.mean_ms, s.local_mapping_median_ms, s.local_mapping_keyframes
    );
    Ok(())
}

//! `stereo_euroc`: the ORB-SLAM2 folder layout (left/right folders of `<ns>.png` plus a
//! TIMES file), online rectification, and the errors users meet. Sequences are built at
//! run time from `synth kitti` frames (already rectified), so an identity rectification
//! must reproduce the `stereo_kitti` trajectory.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sfgslam::cli::motion_args::MotionArgs;
use sfgslam::dataset::euroc::open_stereo_folders;
use sfgslam::dataset::DatasetError;
use sfgslam::motion::Variant;
use sfgslam::settings::{Rectification, RectifyCamera, Settings};
use sfgslam::slam::run::{run_stereo_euroc, run_stereo_euroc_asl, run_stereo_kitti, RunOptions};
use sfgslam::synth::{render_kitti, KittiPreset, SynthSummary};
use sfgslam::trajectory::Trajectory;
use sfgslam::vision::Rectifier;

/// First stamp of EuRoC MH_01 (ns), so stamps look like the real ones.
const FIRST_NS: u64 = 1_403_636_579_763_555_584;
/// Synthetic KITTI frames are 0.1 s apart.
const FRAME_NS: u64 = 100_000_000;

fn options(out: &Path) -> RunOptions {
    RunOptions {
        deterministic: true,
        motion: MotionArgs {
            variant: Variant::Off,
            ..MotionArgs::default()
        },
        ..RunOptions::new(out.to_path_buf())
    }
}

/// The identity rectification of the camera in `settings`: K = P, D = 0, R = I.
fn identity(settings: &Settings) -> RectifyCamera {
    let c = &settings.camera;
    RectifyCamera {
        k: [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
        d: [0.0; 5],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        width: c.width,
        height: c.height,
    }
}

struct Euroc {
    left: PathBuf,
    right: PathBuf,
    times: PathBuf,
    settings: PathBuf,
    stamps_ns: Vec<u64>,
}

/// Copies the synthetic KITTI frames into EuRoC's folders with ns stamps and writes a
/// settings file that carries an identity rectification (edited by `edit`).
fn euroc_from_kitti(synth: &SynthSummary, dir: &Path, edit: impl FnOnce(&mut Settings)) -> Euroc {
    let left = dir.join("cam0");
    let right = dir.join("cam1");
    std::fs::create_dir_all(&left).unwrap();
    std::fs::create_dir_all(&right).unwrap();
    let mut times = String::new();
    let mut stamps_ns = Vec::new();
    for (i, stem) in synth.stems.iter().enumerate() {
        let ns = FIRST_NS + i as u64 * FRAME_NS;
        let name = format!("{ns}.png");
        for (from, to) in [("image_0", &left), ("image_1", &right)] {
            let src = synth.sequence_dir.join(from).join(format!("{stem}.png"));
            std::fs::copy(&src, to.join(&name)).unwrap();
        }
        writeln!(times, "{ns}").unwrap();
        stamps_ns.push(ns);
    }
    let times_path = dir.join("times.txt");
    std::fs::write(&times_path, times).unwrap();
    let mut settings = Settings::load(&synth.settings).unwrap();
    let cam = identity(&settings);
    settings.rectification = Some(Rectification {
        left: cam,
        right: cam,
    });
    edit(&mut settings);
    let settings_path = dir.join("EuRoC.yaml");
    std::fs::write(&settings_path, settings.to_yaml_string()).unwrap();
    Euroc {
        left,
        right,
        times: times_path,
        settings: settings_path,
        stamps_ns,
    }
}

#[test]
fn identity_rectification_reproduces_stereo_kitti() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 20;
    let synth = render_kitti(KittiPreset::Static, frames, 5, &dir.path().join("kitti")).unwrap();
    let kitti_out = dir.path().join("out_kitti");
    let kitti =
        run_stereo_kitti(&synth.settings, &synth.sequence_dir, &options(&kitti_out)).unwrap();
    let e = euroc_from_kitti(&synth, dir.path(), |_| {});
    let euroc_out = dir.path().join("out_euroc");
    let euroc = run_stereo_euroc(
        &e.settings,
        &e.left,
        &e.right,
        &e.times,
        &options(&euroc_out),
    )
    .unwrap();
    assert_eq!(euroc.frames, frames);
    assert_eq!(euroc.tracked, kitti.tracked);
    assert_eq!(euroc.tracked, frames);

    let reference = Trajectory::read_kitti(&kitti_out.join("CameraTrajectory.txt")).unwrap();
    // TUM format, stamps in seconds.
    let est = Trajectory::read_tum(&euroc_out.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(est.len(), frames);
    assert!(euroc_out.join("KeyFrameTrajectory.txt").is_file());
    assert!(euroc_out.join("stats.json").is_file());
    let mut worst = 0.0f64;
    for (i, (a, b)) in reference.poses.iter().zip(&est.poses).enumerate() {
        let want_s = e.stamps_ns[i] as f64 / 1e9;
        assert!(
            (est.stamps[i] - want_s).abs() < 1e-5,
            "stamp {i}: {}",
            est.stamps[i]
        );
        worst = worst.max((a.translation.vector - b.translation.vector).norm());
        let angle = (a.rotation.inverse() * b.rotation).angle();
        assert!(angle < 1e-6, "frame {i}: rotation differs by {angle} rad");
    }
    let path: f64 = reference
        .poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum();
    eprintln!("identity rectification: max position difference {worst:e} m over {path:.2} m");
    assert!(path > 5.0);
    assert!(worst < 1e-6, "positions differ by up to {worst} m");
}

#[test]
fn missing_image_mid_sequence_saves_the_partial_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 8;
    let missing = 5;
    let synth = render_kitti(KittiPreset::Static, frames, 2, &dir.path().join("kitti")).unwrap();
    let e = euroc_from_kitti(&synth, dir.path(), |_| {});
    let gone = e.right.join(format!("{}.png", e.stamps_ns[missing]));
    std::fs::remove_file(&gone).unwrap();
    let out = dir.path().join("out");
    let err = run_stereo_euroc(&e.settings, &e.left, &e.right, &e.times, &options(&out))
        .unwrap_err()
        .to_string();
    assert!(err.contains(&gone.display().to_string()), "{err}");
    assert!(err.contains("missing"), "{err}");
    let partial = Trajectory::read_tum(&out.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(partial.len(), missing);
}

/// `sfgslam run stereo --format euroc`: the same frames in EuRoC's own `mav0/` layout
/// give the same trajectory as the ORB-SLAM2 folder layout.
#[test]
fn asl_layout_matches_folder_layout() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 6;
    let synth = render_kitti(KittiPreset::Static, frames, 4, &dir.path().join("kitti")).unwrap();
    let mav0 = dir.path().join("MH_01").join("mav0");
    let e = euroc_from_kitti(&synth, &mav0, |_| {});
    for (cam, images) in [("cam0", &e.left), ("cam1", &e.right)] {
        // mav0/camN/ -> mav0/camN/data/.
        let moved = mav0.join(format!("{cam}_images"));
        std::fs::rename(images, &moved).unwrap();
        std::fs::create_dir_all(mav0.join(cam)).unwrap();
        std::fs::rename(&moved, mav0.join(cam).join("data")).unwrap();
        let mut csv = String::from("#timestamp [ns],filename\n");
        for ns in &e.stamps_ns {
            writeln!(csv, "{ns},{ns}.png").unwrap();
        }
        std::fs::write(mav0.join(cam).join("data.csv"), csv).unwrap();
    }
    let out_asl = dir.path().join("out_asl");
    let asl = run_stereo_euroc_asl(&e.settings, &mav0, &options(&out_asl)).unwrap();
    assert_eq!(asl.frames, frames);
    let (l, r) = (mav0.join("cam0/data"), mav0.join("cam1/data"));
    let out = dir.path().join("out");
    run_stereo_euroc(&e.settings, &l, &r, &e.times, &options(&out)).unwrap();
    let a = std::fs::read_to_string(out_asl.join("CameraTrajectory.txt")).unwrap();
    let b = std::fs::read_to_string(out.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(a.lines().count(), frames);
    assert_eq!(a, b);
}

#[test]
fn bad_times_line_names_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (dir.path().join("l"), dir.path().join("r"));
    std::fs::create_dir_all(&l).unwrap();
    std::fs::create_dir_all(&r).unwrap();
    let times = dir.path().join("MH01.txt");
    std::fs::write(&times, "1403636579763555584\n1403636579.813\n").unwrap();
    let err = open_stereo_folders(&l, &r, &times).unwrap_err();
    assert!(
        matches!(err, DatasetError::Parse { line: 2, .. }),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(text.contains(&format!("{}:2", times.display())), "{text}");

    // A good file pairs `<ns>.png` in both folders.
    std::fs::write(&times, "1403636579763555584\n\n1403636579813555456\n").unwrap();
    let seq = open_stereo_folders(&l, &r, &times).unwrap();
    assert_eq!(seq.len(), 2);
    assert_eq!(seq.frames[1].image, l.join("1403636579813555456.png"));
    assert_eq!(
        seq.frames[1].right.as_deref(),
        Some(r.join("1403636579813555456.png").as_path())
    );
    // Seconds, and the two stamps 50 ms apart.
    assert!((seq.frames[1].stamp - 1.403_636_579_8e9).abs() < 0.1);
    assert!((seq.frames[1].stamp - seq.frames[0].stamp - 0.05).abs() < 1e-6);

    std::fs::write(&times, "\n").unwrap();
    let err = open_stereo_folders(&l, &r, &times).unwrap_err().to_string();
    assert!(err.contains("no time stamps"), "{err}");
    let err = open_stereo_folders(&dir.path().join("nope"), &r, &times)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("nope") && err.contains("left image folder"),
        "{err}"
    );
}

#[test]
fn camera_not_the_rectified_one_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let synth = render_kitti(KittiPreset::Static, 1, 1, &dir.path().join("kitti")).unwrap();
    let e = euroc_from_kitti(&synth, dir.path(), |s| {
        if let Some(r) = &mut s.rectification {
            r.left.p[0] += 1.0;
        }
    });
    let err = run_stereo_euroc(
        &e.settings,
        &e.left,
        &e.right,
        &e.times,
        &options(&dir.path().join("out")),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("EuRoC.yaml") && err.contains("LEFT.P") && err.contains("Camera.fx"),
        "{err}"
    );
}

// ---- the rectifier itself ----

const W: u32 = 320;
const H: u32 = 240;
const FX: f64 = 260.0;
const FY: f64 = 255.0;
const CX: f64 = 161.0;
const CY: f64 = 118.5;
const K1: f64 = -0.25;
const K2: f64 = 0.07;
/// Rotation of the rectified camera about y (rad).
const YAW: f64 = 0.03;

fn camera_k() -> [f64; 9] {
    [FX, 0.0, CX, 0.0, FY, CY, 0.0, 0.0, 1.0]
}

fn rot_y(a: f64) -> [f64; 9] {
    [a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos()]
}

/// Where rectified pixel (u, v) comes from in the raw image: ray P^-1 (u, v, 1), back
/// through R^T into the raw camera, then the radial distortion k1, k2 and K.
fn raw_of_rectified(u: f64, v: f64, r: &[f64; 9], p: &[f64; 12]) -> (f64, f64) {
    let ray = [(u - p[2]) / p[0], (v - p[6]) / p[5], 1.0];
    // R^T * ray (R is row-major).
    let x = r[0] * ray[0] + r[3] * ray[1] + r[6] * ray[2];
    let y = r[1] * ray[0] + r[4] * ray[1] + r[7] * ray[2];
    let z = r[2] * ray[0] + r[5] * ray[1] + r[8] * ray[2];
    let (xn, yn) = (x / z, y / z);
    let r2 = xn * xn + yn * yn;
    let f = 1.0 + K1 * r2 + K2 * r2 * r2;
    (FX * xn * f + CX, FY * yn * f + CY)
}

/// Gaussian blobs (sigma 1.5 px) at sub-pixel centres.
fn gray(data: Vec<u8>) -> image::GrayImage {
    image::GrayImage::from_raw(W, H, data).unwrap()
}

fn blobs(centres: &[(f64, f64)]) -> Vec<u8> {
    const SIGMA: f64 = 1.5;
    let mut img = vec![0u8; (W * H) as usize];
    for y in 0..H {
        for x in 0..W {
            let mut v = 0.0f64;
            for &(cx, cy) in centres {
                let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                v += (-d2 / (2.0 * SIGMA * SIGMA)).exp();
            }
            img[(y * W + x) as usize] = (250.0 * v.min(1.0)).round() as u8;
        }
    }
    img
}

/// Intensity-weighted centroid in a window around (u, v).
fn centroid(img: &[u8], u: f64, v: f64) -> (f64, f64) {
    const RADIUS: i64 = 6;
    let (mut sx, mut sy, mut s) = (0.0, 0.0, 0.0);
    for y in (v.round() as i64 - RADIUS)..=(v.round() as i64 + RADIUS) {
        for x in (u.round() as i64 - RADIUS)..=(u.round() as i64 + RADIUS) {
            let w = f64::from(img[(y * i64::from(W) + x) as usize]);
            sx += w * x as f64;
            sy += w * y as f64;
            s += w;
        }
    }
    assert!(s > 0.0, "no blob near ({u}, {v})");
    (sx / s, sy / s)
}

#[test]
fn rectifier_follows_the_analytic_mapping() {
    // New camera slightly different from K, as stereoRectify makes it.
    let p = [
        240.0, 0.0, 158.0, 0.0, 0.0, 240.0, 121.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    ];
    let r = rot_y(YAW);
    let calib = RectifyCamera {
        k: camera_k(),
        d: [K1, K2, 0.0, 0.0, 0.0],
        r,
        p,
        width: W,
        height: H,
    };
    // Right camera: no distortion, the opposite rotation.
    let calib_right = RectifyCamera {
        d: [0.0; 5],
        r: rot_y(-YAW),
        ..calib
    };
    let rect = Rectifier::new(&calib, &calib_right).unwrap();
    let targets: Vec<(f64, f64)> = (0..5)
        .flat_map(|i| (0..4).map(move |j| (30.0 + 65.0 * i as f64, 30.0 + 60.0 * j as f64)))
        .collect();
    let raw_left: Vec<(f64, f64)> = targets
        .iter()
        .map(|&(u, v)| raw_of_rectified(u, v, &r, &p))
        .collect();
    let r_right = rot_y(-YAW);
    let raw_right: Vec<(f64, f64)> = targets
        .iter()
        .map(|&(u, v)| {
            // Undistorted right camera: the same ray without the distortion factor.
            let ray = [(u - p[2]) / p[0], (v - p[6]) / p[5], 1.0];
            let x = r_right[0] * ray[0] + r_right[3] * ray[1] + r_right[6] * ray[2];
            let y = r_right[1] * ray[0] + r_right[4] * ray[1] + r_right[7] * ray[2];
            let z = r_right[2] * ray[0] + r_right[5] * ray[1] + r_right[8] * ray[2];
            (FX * x / z + CX, FY * y / z + CY)
        })
        .collect();
    // The distortion is strong enough for the test to mean something.
    let moved = targets
        .iter()
        .zip(&raw_left)
        .map(|(a, b)| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt())
        .fold(0.0, f64::max);
    assert!(moved > 10.0, "raw and rectified differ by only {moved} px");

    let (l, rr) = (gray(blobs(&raw_left)), gray(blobs(&raw_right)));
    let (out_l, out_r) = rect.rectify(&l, &rr).unwrap();
    let mut worst = 0.0f64;
    for &(u, v) in &targets {
        for img in [out_l.as_raw(), out_r.as_raw()] {
            let (x, y) = centroid(img, u, v);
            worst = worst.max(((x - u).powi(2) + (y - v).powi(2)).sqrt());
        }
    }
    eprintln!("rectifier: worst blob offset {worst:.3} px (raw moved up to {moved:.1} px)");
    assert!(worst < 0.5, "rectified blobs off by up to {worst} px");

    // The identity rectification copies the pixels exactly.
    let id = RectifyCamera {
        k: camera_k(),
        d: [0.0; 5],
        r: rot_y(0.0),
        p: [FX, 0.0, CX, 0.0, 0.0, FY, CY, 0.0, 0.0, 0.0, 1.0, 0.0],
        width: W,
        height: H,
    };
    let ident = Rectifier::new(&id, &id).unwrap();
    let (out_l, out_r) = ident.rectify(&l, &rr).unwrap();
    assert!(
        out_l == l && out_r == rr,
        "identity rectification changed pixels"
    );
}

#[test]
fn rectifier_rejects_bad_sizes() {
    let calib = RectifyCamera {
        k: camera_k(),
        d: [0.0; 5],
        r: rot_y(0.0),
        p: [FX, 0.0, CX, 0.0, 0.0, FY, CY, 0.0, 0.0, 0.0, 1.0, 0.0],
        width: W,
        height: H,
    };
    let rect = Rectifier::new(&calib, &calib).unwrap();
    let img = image::GrayImage::new(W, H);
    // Image smaller than the camera, on either side.
    let small = image::GrayImage::new(W / 2, H / 2);
    let err = rect.rectify(&small, &small).unwrap_err();
    assert!(err.to_string().contains("expected"), "{err}");
    assert!(rect.rectify(&img, &small).is_err());
    let zero = RectifyCamera { width: 0, ..calib };
    assert!(Rectifier::new(&zero, &calib).is_err());
}

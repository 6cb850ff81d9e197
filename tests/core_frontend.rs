//! Front end of the C++ core on synthetic images with known geometry: keypoint spread
//! against OpenCV's ORB, repeatability under rotation and scale, stereo disparity
//! against the rendered one, RGB-D virtual right coordinate, and masked keypoints; on a
//! real photo, descriptors bit for bit against OpenCV's ORB, and the per-level FAST
//! candidates against `cv::FAST` run cell by cell.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::features::ffi::{
    build_frame_rgbd, build_frame_stereo, fast_cell_corners, match_in_window, opencv_orb_compute,
    opencv_orb_keypoints, CameraConfig, FrontKeyPoint, OrbConfig,
};
use sfgslam::synth::{TumPreset, TumScene};

const W: usize = 640;
const H: usize = 480;

/// A textured canvas: random rectangles at every scale, then a light blur (so that
/// resampling is well defined). `contrast(x, y)` scales the texture locally.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<f32>,
}

impl Canvas {
    fn new(w: usize, h: usize, seed: u64, contrast: impl Fn(usize, usize) -> f32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut px = vec![0.0f32; w * h];
        // Overlapping discs of every size: corners of all shapes and orientations.
        for _ in 0..(w * h / 150) {
            let r: f32 = rng.gen_range(2.0f32..30.0);
            let (x0, y0) = (rng.gen_range(0.0..w as f32), rng.gen_range(0.0..h as f32));
            let v: f32 = rng.gen_range(-60.0..60.0);
            let (xa, xb) = ((x0 - r).max(0.0) as usize, ((x0 + r) as usize).min(w - 1));
            let (ya, yb) = ((y0 - r).max(0.0) as usize, ((y0 + r) as usize).min(h - 1));
            for y in ya..=yb {
                for x in xa..=xb {
                    let (dx, dy) = (x as f32 - x0, y as f32 - y0);
                    if dx * dx + dy * dy <= r * r {
                        px[y * w + x] += v;
                    }
                }
            }
        }
        let mut c = Canvas { w, h, px };
        c.blur();
        c.blur();
        for y in 0..h {
            for x in 0..w {
                let v = &mut c.px[y * w + x];
                *v = (128.0 + *v * contrast(x, y)).clamp(0.0, 255.0);
            }
        }
        c
    }

    fn blur(&mut self) {
        let (w, h) = (self.w, self.h);
        let mut out = self.px.clone();
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let mut s = 0.0;
                for dy in 0..3 {
                    for dx in 0..3 {
                        s += self.px[(y + dy - 1) * w + x + dx - 1];
                    }
                }
                out[y * w + x] = s / 9.0;
            }
        }
        self.px = out;
    }

    fn sample(&self, x: f32, y: f32) -> f32 {
        let x = x.clamp(0.0, (self.w - 2) as f32);
        let y = y.clamp(0.0, (self.h - 2) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let p = |xx: usize, yy: usize| self.px[yy * self.w + xx];
        (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x0 + 1, y0))
            + fy * ((1.0 - fx) * p(x0, y0 + 1) + fx * p(x0 + 1, y0 + 1))
    }

    /// A W x H view: pixel (x, y) shows canvas point `map(x, y)`.
    fn view(&self, map: impl Fn(f32, f32) -> (f32, f32)) -> Vec<u8> {
        let mut img = vec![0u8; W * H];
        for y in 0..H {
            for x in 0..W {
                let (cx, cy) = map(x as f32, y as f32);
                img[y * W + x] = self.sample(cx, cy).round() as u8;
            }
        }
        img
    }
}

fn camera() -> CameraConfig {
    CameraConfig {
        fx: 500.0,
        fy: 500.0,
        cx: 319.5,
        cy: 239.5,
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
        width: W as u32,
        height: H as u32,
        bf: 50.0,
        th_depth: 40.0,
        fps: 30.0,
    }
}

fn orb(n: u32) -> OrbConfig {
    OrbConfig {
        n_features: n,
        scale_factor: 1.2,
        n_levels: 8,
        ini_th_fast: 20,
        min_th_fast: 7,
    }
}

fn no_depth() -> Vec<f32> {
    vec![0.0; W * H]
}

fn ours(img: &[u8], n: u32) -> Vec<FrontKeyPoint> {
    build_frame_rgbd(&camera(), &orb(n), img, &no_depth(), &[])
        .unwrap()
        .keypoints()
}

/// Share of the 64 x 48 grid cells holding at least one keypoint.
fn grid_share(kps: &[FrontKeyPoint]) -> f64 {
    let mut cells = vec![false; 64 * 48];
    for k in kps {
        let cx = ((k.x / W as f32) * 64.0) as usize;
        let cy = ((k.y / H as f32) * 48.0) as usize;
        cells[cy.min(47) * 64 + cx.min(63)] = true;
    }
    cells.iter().filter(|&&c| c).count() as f64 / cells.len() as f64
}

/// Share of the keypoints of `a` (mapped into `b` by `map`, landing inside it) that have
/// a keypoint of `b` within `tol` pixels.
fn repeatability(
    a: &[FrontKeyPoint],
    b: &[FrontKeyPoint],
    map: impl Fn(f32, f32) -> (f32, f32),
    tol: f32,
) -> f64 {
    let margin = 20.0;
    let (mut inside, mut hit) = (0, 0);
    for k in a {
        let (x, y) = map(k.x, k.y);
        if x < margin || y < margin || x > W as f32 - margin || y > H as f32 - margin {
            continue;
        }
        inside += 1;
        if b.iter()
            .any(|q| (q.x - x).powi(2) + (q.y - y).powi(2) < tol * tol)
        {
            hit += 1;
        }
    }
    assert!(inside > 100, "too few keypoints to judge: {inside}");
    hit as f64 / inside as f64
}

#[test]
fn keypoints_spread_better_than_opencv_orb() {
    // Strong texture in the left quarter, faint texture elsewhere: a response-ranked
    // detector piles its budget onto the strong part.
    let canvas = Canvas::new(W, H, 7, |x, _| if x < W / 4 { 1.5 } else { 0.3 });
    let img = canvas.view(|x, y| (x, y));
    let mine = ours(&img, 1000);
    let cv = opencv_orb_keypoints(&img, W as u32, H as u32, 1000).unwrap();
    let (s_mine, s_cv) = (grid_share(&mine), grid_share(&cv));
    eprintln!(
        "grid share: ours {s_mine:.3} ({} kps), OpenCV {s_cv:.3} ({} kps)",
        mine.len(),
        cv.len()
    );
    assert!(mine.len() > 900, "budget not met: {}", mine.len());
    assert!(s_mine > 1.3 * s_cv, "ours {s_mine} vs OpenCV {s_cv}");
    // Every pyramid level contributes.
    for level in 0..8 {
        assert!(
            mine.iter().any(|k| k.octave == level),
            "level {level} empty"
        );
    }
}

#[test]
fn keypoints_repeat_under_rotation_and_scale() {
    let canvas = Canvas::new(1000, 1000, 11, |_, _| 1.0);
    let (ox, oy) = (500.0f32, 500.0f32);
    let base = canvas.view(|x, y| (x - 320.0 + ox, y - 240.0 + oy));
    let kb = ours(&base, 1000);
    for (angle_deg, scale) in [(30.0f32, 1.0f32), (0.0, 1.2), (0.0, 1.44), (20.0, 1.2)] {
        let (s, c) = angle_deg.to_radians().sin_cos();
        // Pixel (x, y) of the new view shows canvas point R^-1 (p - centre) / scale.
        let img = canvas.view(|x, y| {
            let (dx, dy) = ((x - 320.0) / scale, (y - 240.0) / scale);
            (c * dx + s * dy + ox, -s * dx + c * dy + oy)
        });
        let kt = ours(&img, 1000);
        // Base pixel -> new view pixel.
        let fwd = |x: f32, y: f32| {
            let (dx, dy) = (x - 320.0, y - 240.0);
            (
                320.0 + scale * (c * dx - s * dy),
                240.0 + scale * (s * dx + c * dy),
            )
        };
        let rep = repeatability(&kb, &kt, fwd, 2.5 * scale);
        // Descriptor check: nearest neighbours land where the geometry says.
        let (db, dt) = (
            build_frame_rgbd(&camera(), &orb(1000), &base, &no_depth(), &[])
                .unwrap()
                .descriptors(),
            build_frame_rgbd(&camera(), &orb(1000), &img, &no_depth(), &[])
                .unwrap()
                .descriptors(),
        );
        let ham = |a: &[u8], b: &[u8]| -> u32 {
            a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum()
        };
        let (mut good, mut total) = (0, 0);
        for (i, k) in kb.iter().enumerate() {
            let da = &db[32 * i..32 * i + 32];
            let mut dists: Vec<(u32, usize)> = (0..kt.len())
                .map(|j| (ham(da, &dt[32 * j..32 * j + 32]), j))
                .collect();
            dists.sort_unstable();
            let ((bd, best), (bd2, _)) = (dists[0], dists[1]);
            // Nearest neighbour with the usual ratio test.
            if bd > 64 || bd as f64 > 0.8 * bd2 as f64 {
                continue;
            }
            total += 1;
            let (x, y) = fwd(k.x, k.y);
            if (kt[best].x - x).powi(2) + (kt[best].y - y).powi(2) < 25.0 * scale * scale {
                good += 1;
            }
        }
        let precision = good as f64 / total.max(1) as f64;
        eprintln!(
            "rotation {angle_deg} deg, scale {scale}: repeatability {rep:.3}, descriptor precision {precision:.3} over {total}"
        );
        assert!(rep > 0.6, "repeatability {rep}");
        assert!(
            total > 150 && precision > 0.7,
            "precision {precision} over {total}"
        );
    }
}

#[test]
fn stereo_depth_matches_the_rendered_disparity() {
    let canvas = Canvas::new(W + 40, H, 3, |_, _| 1.0);
    // A slanted plane: disparity d(xL) = a + b xL, so xR = xL - d(xL).
    let (a, b) = (10.3f32, 0.02f32);
    let left = canvas.view(|x, y| (x + 20.0, y));
    let right = canvas.view(|xr, y| ((xr + a) / (1.0 - b) + 20.0, y));
    let cam = camera();
    let frame = build_frame_stereo(&cam, &orb(1000), &left, &right, &[]).unwrap();
    let kps = frame.keypoints();
    // (error in level-0 pixels, error in pixels of the keypoint's own pyramid level)
    let mut errors: Vec<(f32, f32)> = kps
        .iter()
        .filter(|k| k.u_right >= 0.0)
        .map(|k| {
            let truth = a + b * k.x;
            // depth and u_right must agree with each other (depth = bf / disparity).
            let disp = k.x - k.u_right;
            assert!((k.depth - cam.bf as f32 / disp).abs() < 1e-3 * k.depth);
            let e = (disp - truth).abs();
            (e, e / 1.2f32.powi(k.octave))
        })
        .collect();
    let matched = errors.len();
    assert!(
        matched > kps.len() / 2,
        "{matched} of {} matched",
        kps.len()
    );
    errors.sort_by(|x, y| x.0.total_cmp(&y.0));
    let median = errors[matched / 2].0;
    // Wrong: more than a pixel off at the keypoint's own scale (the wrong keypoint).
    let wrong = errors.iter().filter(|e| e.1 > 1.0).count() as f64 / matched as f64;
    eprintln!(
        "stereo: {matched}/{} matched, median error {median:.3} px, wrong {:.2}%",
        kps.len(),
        100.0 * wrong
    );
    assert!(median < 0.3, "median disparity error {median}");
    assert!(wrong < 0.01, "wrong matches {wrong}");
}

#[test]
fn rgbd_virtual_right_coordinate_is_u_minus_bf_over_depth() {
    let canvas = Canvas::new(W, H, 5, |_, _| 1.0);
    let img = canvas.view(|x, y| (x, y));
    // Depth grows to the right; the top band has no depth.
    let depth: Vec<f32> = (0..W * H)
        .map(|i| {
            let (x, y) = (i % W, i / W);
            if y < 60 {
                0.0
            } else {
                1.0 + x as f32 / 200.0
            }
        })
        .collect();
    let cam = camera();
    let kps = build_frame_rgbd(&cam, &orb(1000), &img, &depth, &[])
        .unwrap()
        .keypoints();
    let mut with_depth = 0;
    for k in &kps {
        let d = depth[k.y.round() as usize * W + k.x.round() as usize];
        if d > 0.0 {
            with_depth += 1;
            assert_eq!(k.depth, d);
            assert!((k.u_right - (k.x_un - cam.bf as f32 / d)).abs() < 1e-4);
        } else {
            assert!(k.depth < 0.0 && k.u_right < 0.0);
        }
    }
    assert!(with_depth > 500);
}

#[test]
fn masked_keypoints_are_flagged_and_never_matched() {
    let canvas = Canvas::new(W, H, 9, |_, _| 1.0);
    let img = canvas.view(|x, y| (x, y));
    let shifted = canvas.view(|x, y| (x + 2.0, y + 1.0));
    let mut mask = vec![0u8; W * H];
    for y in 100..300 {
        for x in 200..450 {
            mask[y * W + x] = 255;
        }
    }
    let cam = camera();
    let a = build_frame_rgbd(&cam, &orb(1000), &img, &no_depth(), &mask).unwrap();
    let b = build_frame_rgbd(&cam, &orb(1000), &shifted, &no_depth(), &[]).unwrap();
    let bm = build_frame_rgbd(&cam, &orb(1000), &shifted, &no_depth(), &mask).unwrap();
    let (ka, kb) = (a.keypoints(), bm.keypoints());
    for k in &ka {
        let inside = mask[k.y.round() as usize * W + k.x.round() as usize] != 0;
        assert_eq!(k.masked, inside, "{k:?}");
    }
    assert!(ka.iter().filter(|k| k.masked).count() > 50);
    // Masked in the first frame: never a match source.
    let m = match_in_window(&a, &b, 10.0);
    assert!(m.len() > 200, "{} matches", m.len());
    assert!(m.iter().all(|p| !ka[p.a as usize].masked));
    // Masked in the second frame: never a match target.
    let m = match_in_window(&b, &bm, 10.0);
    assert!(m.len() > 200);
    assert!(m.iter().all(|p| !kb[p.b as usize].masked));
    // Without masks, the region is matched.
    let m = match_in_window(&b, &b, 10.0);
    assert!(m.iter().any(|p| kb[p.b as usize].masked));
}

#[test]
fn bad_buffers_are_errors() {
    let err = build_frame_rgbd(&camera(), &orb(500), &[0u8; 10], &no_depth(), &[])
        .err()
        .expect("must fail");
    assert!(err.what().contains("image"), "{}", err.what());
    let img = vec![0u8; W * H];
    let err = build_frame_rgbd(&camera(), &orb(500), &img, &[0.0; 5], &[])
        .err()
        .expect("must fail");
    assert!(err.what().contains("depth"), "{}", err.what());
    let err = build_frame_rgbd(&camera(), &orb(500), &img, &no_depth(), &[1u8; 7])
        .err()
        .expect("must fail");
    assert!(err.what().contains("mask"), "{}", err.what());
}

/// A real photo from Debian's `opencv-doc` (the set-up installs it).
const REAL_PHOTO: &str = "/usr/share/doc/opencv-doc/examples/data/graf1.png";

#[test]
fn descriptors_equal_opencv_orb_compute_on_a_real_photo() {
    let img = image::open(REAL_PHOTO)
        .unwrap_or_else(|e| panic!("{REAL_PHOTO}: {e} (apt install opencv-doc)"))
        .into_luma8();
    let (w, h) = img.dimensions();
    let cam = CameraConfig {
        width: w,
        height: h,
        cx: f64::from(w) / 2.0,
        cy: f64::from(h) / 2.0,
        ..camera()
    };
    let settings = orb(1000);
    let depth = vec![0.0; (w * h) as usize];
    let frame = build_frame_rgbd(&cam, &settings, img.as_raw(), &depth, &[]).unwrap();
    let (kps, ours) = (frame.keypoints(), frame.descriptors());
    let cv = opencv_orb_compute(
        img.as_raw(),
        w,
        h,
        &kps,
        settings.scale_factor,
        settings.n_levels,
    )
    .unwrap();
    let mut equal = vec![0usize; 8];
    let mut total = vec![0usize; 8];
    for (i, &k) in cv.indices.iter().enumerate() {
        let k = k as usize;
        let level = kps[k].octave as usize;
        total[level] += 1;
        equal[level] +=
            usize::from(ours[32 * k..32 * k + 32] == cv.descriptors[32 * i..32 * i + 32]);
    }
    let (n_equal, n_total): (usize, usize) = (equal.iter().sum(), total.iter().sum());
    eprintln!(
        "equal per level {equal:?} of {total:?}; OpenCV kept {n_total} of {}",
        kps.len()
    );
    assert!(kps.len() > 900, "budget not met: {}", kps.len());
    // OpenCV keeps every keypoint (all lie inside its border) and computes the same bits.
    assert_eq!(n_total, kps.len());
    assert!(
        n_equal as f64 >= 0.95 * kps.len() as f64,
        "{n_equal} of {} descriptors equal",
        kps.len()
    );
    assert_eq!(
        equal[0], total[0],
        "level 0 is the image itself: all must be equal"
    );
}

/// The extractor's one-call-per-level FAST (`ORBextractor::CellCorners`) gives exactly
/// ORB-SLAM2's candidates, `cv::FAST` with suppression cell by cell and the low threshold
/// in empty cells: same corners, scores and order, on real photos and on a room frame,
/// at ORB-SLAM2's thresholds and at high ones that leave many cells to the fallback.
#[test]
fn cell_corners_equal_fast_run_cell_by_cell() {
    let mut images: Vec<(String, image::GrayImage)> = ["graf1.png", "baboon.jpg", "box.png"]
        .iter()
        .map(|n| {
            let path = format!("/usr/share/doc/opencv-doc/examples/data/{n}");
            let img = image::open(&path)
                .unwrap_or_else(|e| panic!("{path}: {e} (apt install opencv-doc)"))
                .into_luma8();
            (path, img)
        })
        .collect();
    let room = TumScene::new(TumPreset::Static, 10, 3)
        .unwrap()
        .render(0)
        .unwrap();
    let gray: Vec<u8> = room
        .rgb
        .chunks(3)
        .map(|p| {
            ((u32::from(p[0]) * 299 + u32::from(p[1]) * 587 + u32::from(p[2]) * 114) / 1000) as u8
        })
        .collect();
    images.push((
        "room".into(),
        image::GrayImage::from_raw(640, 480, gray).unwrap(),
    ));
    for (name, img) in &images {
        let (w, h) = img.dimensions();
        for (ini, min) in [(20, 7), (60, 25)] {
            let ours = fast_cell_corners(img.as_raw(), w, h, ini, min, false).unwrap();
            let reference = fast_cell_corners(img.as_raw(), w, h, ini, min, true).unwrap();
            assert!(reference.len() > 100, "{name}: {} corners", reference.len());
            assert_eq!(ours.len(), reference.len(), "{name} at {ini}/{min}");
            for (a, b) in ours.iter().zip(&reference) {
                assert_eq!(
                    (a.x, a.y, a.response),
                    (b.x, b.y, b.response),
                    "{name} at {ini}/{min}"
                );
            }
        }
    }
}

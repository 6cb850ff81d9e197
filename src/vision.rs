//! OpenCV's classical vision for the mask pipeline and the readers, through the `opencv`
//! crate: DIS optical flow, SGBM disparity, PnP / homography / fundamental RANSAC, stereo
//! rectification, video decoding and ORB keypoints for overlays.
//!
//! None of this is SLAM: the core never sees a flow field. It used to be hand-written C++
//! behind a `cxx` bridge; the crate binds the same Debian OpenCV 4.6 the core links, so
//! these calls now take images and slices directly, with no C++ of our own to keep in
//! step. Each function checks its inputs and turns OpenCV's exceptions into
//! [`VisionError`] naming the operation.

use image::{GrayImage, RgbImage};
use opencv::core::{self, Mat, Point2f, Point3f, Scalar, Size, Vector};
use opencv::prelude::*;
use opencv::{calib3d, features2d, imgproc, video, videoio};

use crate::settings::RectifyCamera;

/// Largest DIS downscale factor accepted: beyond 8 a 640x480 frame is 80x60 and the
/// flow of anything but the whole view is gone.
pub const MAX_FLOW_DOWNSCALE: u32 = 8;

/// SGBM's smoothness penalties as OpenCV's `stereo_match` sample sets them: 8 and 32
/// times the block's area, for disparity changes of one and of more than one.
const SGBM_P1_PER_AREA: i32 = 8;
const SGBM_P2_PER_AREA: i32 = 32;
/// The sample's remaining SGBM parameters: left-right check tolerance (px), prefilter
/// cap, uniqueness (%), speckle window (px) and range.
const SGBM_DISP12_MAX_DIFF: i32 = 1;
const SGBM_PRE_FILTER_CAP: i32 = 63;
const SGBM_UNIQUENESS_PERCENT: i32 = 10;
const SGBM_SPECKLE_WINDOW: i32 = 100;
const SGBM_SPECKLE_RANGE: i32 = 32;
/// SGBM returns disparities in 1/16 px (CV_16S).
const SGBM_FIXED_POINT: f64 = 16.0;

/// Minimum correspondences of each model: EPnP, the four-point homography, the
/// eight-point fundamental matrix.
const MIN_PNP_POINTS: usize = 4;
const MIN_HOMOGRAPHY_POINTS: usize = 4;
const MIN_FUNDAMENTAL_POINTS: usize = 8;
/// `cv::findFundamentalMat`'s defaults for RANSAC: confidence and iterations.
const FUNDAMENTAL_CONFIDENCE: f64 = 0.99;
const FUNDAMENTAL_ITERATIONS: i32 = 1000;

#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("{0}: {1}")]
    OpenCv(&'static str, opencv::Error),
    #[error("{0}")]
    Input(String),
}

/// Attaches the operation's name to an OpenCV error.
trait Context<T> {
    fn during(self, what: &'static str) -> Result<T, VisionError>;
}

impl<T> Context<T> for opencv::Result<T> {
    fn during(self, what: &'static str) -> Result<T, VisionError> {
        self.map_err(|e| VisionError::OpenCv(what, e))
    }
}

fn dimension(v: u32, what: &'static str) -> Result<i32, VisionError> {
    i32::try_from(v).map_err(|_| VisionError::Input(format!("{what}: {v} px is too large")))
}

/// A `CV_8UC1` header on the image's own pixels (no copy).
fn gray_view(img: &GrayImage) -> Result<opencv::boxed_ref::BoxedRef<'_, Mat>, VisionError> {
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return Err(VisionError::Input("empty image".into()));
    }
    Mat::new_rows_cols_with_data::<u8>(dimension(h, "height")?, dimension(w, "width")?, img)
        .during("image header")
}

fn same_size(a: &GrayImage, b: &GrayImage, what: &str) -> Result<(), VisionError> {
    if a.dimensions() == b.dimensions() {
        Ok(())
    } else {
        Err(VisionError::Input(format!(
            "{what}: images of {:?} and {:?}",
            a.dimensions(),
            b.dimensions()
        )))
    }
}

fn points2(uv: &[f32], what: &str) -> Result<Vector<Point2f>, VisionError> {
    if !uv.len().is_multiple_of(2) {
        return Err(VisionError::Input(format!(
            "{what}: odd number of coordinates"
        )));
    }
    Ok(uv
        .chunks_exact(2)
        .map(|p| Point2f::new(p[0], p[1]))
        .collect())
}

/// A 3x3 `CV_64F` result as row-major values; `None` when OpenCV found no model (an
/// empty matrix, or several stacked solutions).
fn matrix3(m: &Mat) -> Result<Option<[f64; 9]>, VisionError> {
    if m.rows() != 3 || m.cols() != 3 {
        return Ok(None);
    }
    let mut d = Mat::default();
    m.convert_to(&mut d, core::CV_64F, 1.0, 0.0)
        .during("3x3 model")?;
    let v = d.data_typed::<f64>().during("3x3 model")?;
    let mut out = [0.0; 9];
    out.copy_from_slice(v);
    Ok(Some(out))
}

/// OpenCV's own RANSAC draws from its thread's default generator: a fixed state first
/// makes the fits reproducible from run to run.
fn seed_rng(seed: i32) -> Result<(), VisionError> {
    core::set_rng_seed(seed).during("RNG seed")
}

/// OpenCV's DIS presets (`cv::DISOpticalFlow::PRESET_*`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum DisPreset {
    Ultrafast,
    /// The default: the best accuracy that fits the 25 ms budget at 640x480.
    #[default]
    Fast,
    Medium,
}

/// Dense Inverse Search optical flow (Kroeger et al. 2016), kept alive across frames so
/// OpenCV reuses its buffers.
pub struct DenseFlow {
    dis: core::Ptr<video::DISOpticalFlow>,
    downscale: u32,
    small_from: Mat,
    small_to: Mat,
}

impl DenseFlow {
    /// `downscale` > 1: DIS on images that many times smaller, the flow resized back
    /// (bilinear) with its displacements in full-size pixels. `finer_levels`: DIS stops
    /// that many pyramid levels below the preset's finest, so on an image already shrunk
    /// 2^k times k finer levels see the scene on the preset's grid of the full image.
    pub fn new(preset: DisPreset, downscale: u32, finer_levels: u32) -> Result<Self, VisionError> {
        if !(1..=MAX_FLOW_DOWNSCALE).contains(&downscale) {
            return Err(VisionError::Input(format!(
                "flow downscale {downscale}: must be 1 to {MAX_FLOW_DOWNSCALE}"
            )));
        }
        let id = match preset {
            DisPreset::Ultrafast => video::DISOpticalFlow_PRESET_ULTRAFAST,
            DisPreset::Fast => video::DISOpticalFlow_PRESET_FAST,
            DisPreset::Medium => video::DISOpticalFlow_PRESET_MEDIUM,
        };
        let mut dis = video::DISOpticalFlow::create(id).during("DIS")?;
        let finest = dis.get_finest_scale().during("DIS")?;
        let finer = i32::try_from(finer_levels).unwrap_or(i32::MAX);
        dis.set_finest_scale(finest.saturating_sub(finer).max(0))
            .during("DIS")?;
        Ok(Self {
            dis,
            downscale,
            small_from: Mat::default(),
            small_to: Mat::default(),
        })
    }

    /// Flow at the pixels of `from` into `to`, interleaved (dx, dy) row-major:
    /// from(p) ~ to(p + flow(p)).
    ///
    /// DIS starts from whatever field of the image's size it is handed, so it gets a zero
    /// one: every pair's flow is its own, whatever pair came before. It writes into that
    /// field in place, a view on the returned buffer.
    pub fn compute(&mut self, from: &GrayImage, to: &GrayImage) -> Result<Vec<f32>, VisionError> {
        same_size(from, to, "flow")?;
        let (a, b) = (gray_view(from)?, gray_view(to)?);
        let (rows, cols) = (a.rows(), a.cols());
        let mut out = vec![0f32; 2 * from.as_raw().len()];
        let target = out.as_ptr().cast::<u8>();
        let mut flat = Mat::new_rows_cols_with_data_mut::<f32>(rows, 2 * cols, &mut out)
            .during("flow buffer")?;
        let mut field = flat.reshape_mut(2, rows).during("flow buffer")?;
        let (mut sx, mut sy) = (1.0f32, 1.0f32);
        if self.downscale == 1 {
            self.dis.calc(&a, &b, &mut field).during("DIS")?;
        } else {
            let s = self.downscale as i32;
            let small = Size::new((cols / s).max(1), (rows / s).max(1));
            for (src, dst) in [(&a, &mut self.small_from), (&b, &mut self.small_to)] {
                imgproc::resize(src, dst, small, 0.0, 0.0, imgproc::INTER_AREA)
                    .during("flow downscale")?;
            }
            let mut small_flow =
                Mat::new_size_with_default(small, core::CV_32FC2, Scalar::all(0.0))
                    .during("flow buffer")?;
            self.dis
                .calc(&self.small_from, &self.small_to, &mut small_flow)
                .during("DIS")?;
            imgproc::resize(
                &small_flow,
                &mut field,
                Size::new(cols, rows),
                0.0,
                0.0,
                imgproc::INTER_LINEAR,
            )
            .during("flow upscale")?;
            sx = cols as f32 / small.width as f32;
            sy = rows as f32 / small.height as f32;
        }
        if field.data() != target {
            return Err(VisionError::Input("DIS reallocated the flow buffer".into()));
        }
        drop(field);
        drop(flat);
        if self.downscale != 1 {
            // Displacements in full-size pixels.
            for d in out.chunks_exact_mut(2) {
                d[0] *= sx;
                d[1] *= sy;
            }
        }
        Ok(out)
    }
}

/// Semi-global block matching on a rectified pair: disparity in pixels per left pixel,
/// <= 0 where there is none.
pub fn stereo_disparity(
    left: &GrayImage,
    right: &GrayImage,
    num_disparities: i32,
    block_size: i32,
) -> Result<Vec<f32>, VisionError> {
    same_size(left, right, "stereo pair")?;
    let (l, r) = (gray_view(left)?, gray_view(right)?);
    let area = block_size * block_size;
    let mut sgbm = calib3d::StereoSGBM::create(
        0,
        num_disparities,
        block_size,
        SGBM_P1_PER_AREA * area,
        SGBM_P2_PER_AREA * area,
        SGBM_DISP12_MAX_DIFF,
        SGBM_PRE_FILTER_CAP,
        SGBM_UNIQUENESS_PERCENT,
        SGBM_SPECKLE_WINDOW,
        SGBM_SPECKLE_RANGE,
        calib3d::StereoSGBM_MODE_SGBM,
    )
    .during("SGBM")?;
    let mut fixed = Mat::default();
    sgbm.compute(&l, &r, &mut fixed).during("SGBM")?;
    let mut disparity = Mat::default();
    fixed
        .convert_to(&mut disparity, core::CV_32F, 1.0 / SGBM_FIXED_POINT, 0.0)
        .during("SGBM")?;
    Ok(disparity.data_typed::<f32>().during("SGBM")?.to_vec())
}

/// Camera pose from 3D-2D correspondences.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpSolution {
    /// Row-major; maps the 3D points' frame into the camera frame with `translation`.
    pub rotation: [f64; 9],
    pub translation: [f64; 3],
    pub inliers: usize,
}

/// RANSAC settings of [`solve_pnp_ransac`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpRansac {
    pub iterations: i32,
    /// Inlier tolerance in pixels of the image points.
    pub reprojection_px: f32,
    pub confidence: f64,
    pub seed: i32,
}

/// EPnP inside RANSAC, then an iterative refinement on the inliers (EPnP on a minimal
/// set is noisy). `object`: x, y, z triples; `image`: u, v pairs; `k` = [fx, fy, cx, cy].
/// `None` when RANSAC finds no pose with at least four inliers.
pub fn solve_pnp_ransac(
    object: &[f32],
    image: &[f32],
    k: [f64; 4],
    ransac: &PnpRansac,
) -> Result<Option<PnpSolution>, VisionError> {
    if !object.len().is_multiple_of(3) {
        return Err(VisionError::Input(
            "PnP object points: length not a multiple of 3".into(),
        ));
    }
    let obj: Vector<Point3f> = object
        .chunks_exact(3)
        .map(|p| Point3f::new(p[0], p[1], p[2]))
        .collect();
    let img = points2(image, "PnP image points")?;
    if img.len() != obj.len() {
        return Err(VisionError::Input(format!(
            "PnP: {} object points but {} image points",
            obj.len(),
            img.len()
        )));
    }
    if obj.len() < MIN_PNP_POINTS {
        return Ok(None);
    }
    let camera = Mat::from_slice_2d(&[[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]])
        .during("PnP camera")?;
    seed_rng(ransac.seed)?;
    let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
    let mut inliers = Vector::<i32>::new();
    let ok = calib3d::solve_pnp_ransac(
        &obj,
        &img,
        &camera,
        &core::no_array(),
        &mut rvec,
        &mut tvec,
        false,
        ransac.iterations,
        ransac.reprojection_px,
        ransac.confidence,
        &mut inliers,
        calib3d::SOLVEPNP_EPNP,
    )
    .during("PnP RANSAC")?;
    if !ok || inliers.len() < MIN_PNP_POINTS {
        return Ok(None);
    }
    let mut in_obj = Vector::<Point3f>::with_capacity(inliers.len());
    let mut in_img = Vector::<Point2f>::with_capacity(inliers.len());
    for i in &inliers {
        let i = i as usize;
        in_obj.push(obj.get(i).during("PnP inliers")?);
        in_img.push(img.get(i).during("PnP inliers")?);
    }
    calib3d::solve_pnp(
        &in_obj,
        &in_img,
        &camera,
        &core::no_array(),
        &mut rvec,
        &mut tvec,
        true,
        calib3d::SOLVEPNP_ITERATIVE,
    )
    .during("PnP refinement")?;
    let mut r = Mat::default();
    calib3d::rodrigues(&rvec, &mut r, &mut core::no_array()).during("Rodrigues")?;
    let Some(rotation) = matrix3(&r)? else {
        return Ok(None);
    };
    let mut t = Mat::default();
    tvec.convert_to(&mut t, core::CV_64F, 1.0, 0.0)
        .during("PnP translation")?;
    let t = t.data_typed::<f64>().during("PnP translation")?;
    let [tx, ty, tz] = t else {
        return Ok(None);
    };
    Ok(Some(PnpSolution {
        rotation,
        translation: [*tx, *ty, *tz],
        inliers: inliers.len(),
    }))
}

/// Matched source and target points of a 2D model fit.
type PointPairs = (Vector<Point2f>, Vector<Point2f>);

fn point_pairs(from: &[f32], to: &[f32], min: usize) -> Result<Option<PointPairs>, VisionError> {
    let (a, b) = (
        points2(from, "source points")?,
        points2(to, "target points")?,
    );
    if a.len() != b.len() {
        return Err(VisionError::Input(format!(
            "{} source points but {} target points",
            a.len(),
            b.len()
        )));
    }
    Ok((a.len() >= min).then_some((a, b)))
}

/// Homography from -> to (u, v pairs) by RANSAC, row-major; `None` when none fits.
pub fn fit_homography(
    from: &[f32],
    to: &[f32],
    threshold: f64,
    seed: i32,
) -> Result<Option<[f64; 9]>, VisionError> {
    let Some((a, b)) = point_pairs(from, to, MIN_HOMOGRAPHY_POINTS)? else {
        return Ok(None);
    };
    seed_rng(seed)?;
    let h = calib3d::find_homography(&a, &b, &mut core::no_array(), calib3d::RANSAC, threshold)
        .during("homography")?;
    matrix3(&h)
}

/// Fundamental matrix with x_to^T F x_from = 0 by RANSAC, row-major; `None` when none
/// fits.
pub fn fit_fundamental(
    from: &[f32],
    to: &[f32],
    threshold: f64,
    seed: i32,
) -> Result<Option<[f64; 9]>, VisionError> {
    let Some((a, b)) = point_pairs(from, to, MIN_FUNDAMENTAL_POINTS)? else {
        return Ok(None);
    };
    seed_rng(seed)?;
    let f = calib3d::find_fundamental_mat(
        &a,
        &b,
        calib3d::FM_RANSAC,
        threshold,
        FUNDAMENTAL_CONFIDENCE,
        FUNDAMENTAL_ITERATIONS,
        &mut core::no_array(),
    )
    .during("fundamental matrix")?;
    matrix3(&f)
}

/// OpenCV ORB keypoint positions of a grey image (for overlays: where features are).
pub fn detect_orb(gray: &GrayImage, n_features: u32) -> Result<Vec<(f32, f32)>, VisionError> {
    let image = gray_view(gray)?;
    let mut orb = features2d::ORB::create_def().during("ORB")?;
    orb.set_max_features(dimension(n_features, "ORB features")?)
        .during("ORB")?;
    let mut keypoints = Vector::<core::KeyPoint>::new();
    orb.detect(&image, &mut keypoints, &core::no_array())
        .during("ORB")?;
    Ok(keypoints.iter().map(|kp| (kp.pt().x, kp.pt().y)).collect())
}

struct RectifyMaps {
    x: Mat,
    y: Mat,
    width: u32,
    height: u32,
}

impl RectifyMaps {
    fn new(c: &RectifyCamera, side: &str) -> Result<Self, VisionError> {
        if c.width == 0 || c.height == 0 {
            return Err(VisionError::Input(format!(
                "{side}: rectification size must be positive"
            )));
        }
        let m3 =
            |v: &[f64]| Mat::from_slice_2d(&[&v[0..3], &v[3..6], &v[6..9]]).during("rectification");
        let p = [&c.p[0..3], &c.p[4..7], &c.p[8..11]].concat();
        let d = Mat::from_slice(&c.d).during("rectification")?;
        let size = Size::new(dimension(c.width, "width")?, dimension(c.height, "height")?);
        let (mut x, mut y) = (Mat::default(), Mat::default());
        // CV_32F maps as ORB-SLAM2's stereo_euroc builds them; remap converts them to
        // its fixed-point form per call, which is exact for the identity.
        calib3d::init_undistort_rectify_map(
            &m3(&c.k)?,
            &d,
            &m3(&c.r)?,
            &m3(&p)?,
            size,
            core::CV_32F,
            &mut x,
            &mut y,
        )
        .during("rectification maps")?;
        Ok(Self {
            x,
            y,
            width: c.width,
            height: c.height,
        })
    }

    fn remap(&self, img: &GrayImage, side: &str) -> Result<GrayImage, VisionError> {
        if img.dimensions() != (self.width, self.height) {
            return Err(VisionError::Input(format!(
                "{side} image: expected {}x{}, got {}x{}",
                self.width,
                self.height,
                img.width(),
                img.height()
            )));
        }
        let mut out = GrayImage::new(self.width, self.height);
        let src = gray_view(img)?;
        let mut dst = Mat::new_rows_cols_with_data_mut::<u8>(
            dimension(self.height, "height")?,
            dimension(self.width, "width")?,
            &mut out,
        )
        .during("rectified image")?;
        // remap writes into the view in place: its size and type already match.
        imgproc::remap(
            &src,
            &mut dst,
            &self.x,
            &self.y,
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::default(),
        )
        .during("rectification")?;
        Ok(out)
    }
}

/// ORB-SLAM2's stereo_euroc rectification: maps built once per camera, then a bilinear
/// remap of every raw pair into the rectified cameras the tracker uses.
pub struct Rectifier {
    left: RectifyMaps,
    right: RectifyMaps,
}

impl Rectifier {
    pub fn new(left: &RectifyCamera, right: &RectifyCamera) -> Result<Self, VisionError> {
        Ok(Self {
            left: RectifyMaps::new(left, "LEFT")?,
            right: RectifyMaps::new(right, "RIGHT")?,
        })
    }

    /// Raw grey pair in (each its camera's size), rectified pair out.
    pub fn rectify(
        &self,
        left: &GrayImage,
        right: &GrayImage,
    ) -> Result<(GrayImage, GrayImage), VisionError> {
        Ok((
            self.left.remap(left, "left")?,
            self.right.remap(right, "right")?,
        ))
    }
}

/// Any file OpenCV's videoio reads, frame by frame as RGB.
pub struct VideoReader {
    capture: videoio::VideoCapture,
    bgr: Mat,
    rgb: Mat,
    fps: f64,
}

impl VideoReader {
    pub fn open(path: &str) -> Result<Self, VisionError> {
        let capture =
            videoio::VideoCapture::from_file(path, videoio::CAP_ANY).during("video open")?;
        if !capture.is_opened().during("video open")? {
            return Err(VisionError::Input(
                "OpenCV cannot open this video".to_string(),
            ));
        }
        Ok(Self {
            fps: capture.get(videoio::CAP_PROP_FPS).during("video fps")?,
            capture,
            bgr: Mat::default(),
            rgb: Mat::default(),
        })
    }

    /// Frames per second as the container says (0 when it does not).
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The next frame, `None` at the end.
    pub fn next_frame(&mut self) -> Result<Option<RgbImage>, VisionError> {
        if !self.capture.read(&mut self.bgr).during("video read")? || self.bgr.empty() {
            return Ok(None);
        }
        imgproc::cvt_color(&self.bgr, &mut self.rgb, imgproc::COLOR_BGR2RGB, 0)
            .during("video colour")?;
        let (w, h) = (self.rgb.cols() as u32, self.rgb.rows() as u32);
        // cvtColor allocates its output whole, so it is continuous.
        let data = self.rgb.data_bytes().during("video frame")?.to_vec();
        RgbImage::from_raw(w, h, data)
            .map(Some)
            .ok_or_else(|| VisionError::Input(format!("frame is not {w}x{h} RGB")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(w: u32, h: u32) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            let v = 128.0 + 60.0 * (x as f32 * 0.31).sin() * (y as f32 * 0.23).cos();
            image::Luma([v as u8])
        })
    }

    #[test]
    fn homography_of_a_pure_shift_is_a_translation() {
        let from: Vec<f32> = (0..40)
            .flat_map(|i| [(i % 8) as f32 * 20.0, (i / 8) as f32 * 15.0])
            .collect();
        let to: Vec<f32> = from
            .chunks_exact(2)
            .flat_map(|p| [p[0] + 5.0, p[1] - 2.0])
            .collect();
        let h = fit_homography(&from, &to, 1.0, 1).unwrap().unwrap();
        let n = h[8];
        let expect = [1.0, 0.0, 5.0, 0.0, 1.0, -2.0, 0.0, 0.0, 1.0];
        for (a, b) in h.iter().zip(expect) {
            assert!((a / n - b).abs() < 1e-6, "{h:?}");
        }
        assert_eq!(fit_homography(&from[..6], &to[..6], 1.0, 1).unwrap(), None);
    }

    #[test]
    fn mismatched_inputs_are_errors_not_crashes() {
        let a = textured(32, 24);
        let b = textured(30, 24);
        assert!(DenseFlow::new(DisPreset::Fast, 1, 0)
            .unwrap()
            .compute(&a, &b)
            .is_err());
        assert!(DenseFlow::new(DisPreset::Fast, 0, 0).is_err());
        assert!(stereo_disparity(&a, &b, 16, 5).is_err());
        let k = [300.0, 300.0, 16.0, 12.0];
        let ransac = PnpRansac {
            iterations: 10,
            reprojection_px: 2.0,
            confidence: 0.99,
            seed: 1,
        };
        assert!(solve_pnp_ransac(&[0.0; 7], &[0.0; 4], k, &ransac).is_err());
        assert!(VideoReader::open("/nonexistent/video.avi").is_err());
    }
}

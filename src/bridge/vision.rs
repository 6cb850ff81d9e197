//! Bridge to OpenCV's classical vision (`cpp/vision/`): DIS optical flow, SGBM
//! disparity, PnP / homography / fundamental RANSAC, stereo rectification, video
//! decoding. Plain data across.

#[cxx::bridge(namespace = "sfgslam::bridge::vision")]
pub mod ffi {
    /// Camera motion from 3D-2D correspondences: `rotation` row-major, maps the 3D
    /// points' frame into the camera frame together with `translation`.
    #[derive(Debug, Clone, Default)]
    struct PnpResult {
        ok: bool,
        rotation: [f64; 9],
        translation: [f64; 3],
        inliers: u32,
        inlier_mask: Vec<u8>,
    }

    /// One camera of an online rectification (EuRoC.yaml's `LEFT.*` / `RIGHT.*`),
    /// row-major; only the left 3x3 block of `p` is used.
    #[derive(Debug, Clone, Copy, Default)]
    struct RectifyCalib {
        k: [f64; 9],
        /// k1 k2 p1 p2 k3.
        d: [f64; 5],
        r: [f64; 9],
        p: [f64; 12],
        width: u32,
        height: u32,
    }

    unsafe extern "C++" {
        include!("sfgslam/cpp/bridge/vision.h");

        type DenseFlow;
        type VideoReader;
        type Rectifier;

        /// DIS flow with an OpenCV preset (0 ultrafast, 1 fast, 2 medium), on images
        /// `downscale` times smaller (1 = full size), the flow resized back; DIS stops
        /// `finer_levels` pyramid levels below the preset's finest.
        fn new_dense_flow(
            preset: i32,
            downscale: i32,
            finer_levels: i32,
        ) -> Result<UniquePtr<DenseFlow>>;
        /// Flow at the pixels of `from` into `to`, interleaved (dx, dy), written to `flow`
        /// (2 * width * height values).
        fn compute(
            self: Pin<&mut DenseFlow>,
            from: &[u8],
            to: &[u8],
            width: u32,
            height: u32,
            flow: &mut [f32],
        ) -> Result<()>;

        /// SGBM disparity in pixels (<= 0 invalid), written to `disparity` (width * height).
        fn stereo_disparity(
            left: &[u8],
            right: &[u8],
            width: u32,
            height: u32,
            num_disparities: i32,
            block_size: i32,
            disparity: &mut [f32],
        ) -> Result<()>;

        /// EPnP RANSAC plus an iterative refinement on the inliers. `object` holds
        /// x, y, z triples, `image` u, v pairs, `k` = [fx, fy, cx, cy].
        fn solve_pnp_ransac(
            object: &[f32],
            image: &[f32],
            k: [f64; 4],
            iterations: i32,
            reprojection_error: f32,
            confidence: f64,
            seed: u64,
        ) -> Result<PnpResult>;

        /// Homography from -> to (u, v pairs) by RANSAC; empty when it fails.
        fn fit_homography(from: &[f32], to: &[f32], threshold: f64, seed: u64) -> Result<Vec<f64>>;
        /// Fundamental matrix with x_to^T F x_from = 0 by RANSAC; empty when it fails.
        fn fit_fundamental(from: &[f32], to: &[f32], threshold: f64, seed: u64)
            -> Result<Vec<f64>>;

        /// OpenCV ORB keypoints (x, y pairs) of a grey image, for overlays.
        fn detect_orb(gray: &[u8], width: u32, height: u32, n_features: u32) -> Result<Vec<f32>>;

        /// Undistort/rectify maps of both cameras (`cv::initUndistortRectifyMap`), built once.
        fn new_rectifier(left: &RectifyCalib, right: &RectifyCalib)
            -> Result<UniquePtr<Rectifier>>;
        /// Bilinear remap of a raw grey pair (both `width` x `height`, the cameras' sizes)
        /// into the rectified cameras, written to `out_left` / `out_right` (same size).
        fn rectify(
            self: &Rectifier,
            left: &[u8],
            right: &[u8],
            width: u32,
            height: u32,
            out_left: &mut [u8],
            out_right: &mut [u8],
        ) -> Result<()>;

        fn open_video(path: &str) -> Result<UniquePtr<VideoReader>>;
        /// Next frame as packed RGB into `rgb` (resized to width * height * 3); false at the end.
        fn next_frame(self: Pin<&mut VideoReader>, rgb: &mut Vec<u8>) -> Result<bool>;
        fn width(self: &VideoReader) -> i32;
        fn height(self: &VideoReader) -> i32;
        fn fps(self: &VideoReader) -> f64;
    }
}

// SAFETY: both wrap OpenCV objects with no thread affinity; each is used by one
// thread at a time (the motion pipeline moves them into its worker thread).
unsafe impl Send for ffi::DenseFlow {}
unsafe impl Send for ffi::VideoReader {}
// SAFETY: after construction the rectifier only reads its maps (`cv::remap` into
// caller-owned buffers), so sharing or moving it across threads is sound.
unsafe impl Send for ffi::Rectifier {}
unsafe impl Sync for ffi::Rectifier {}

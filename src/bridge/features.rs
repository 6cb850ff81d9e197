//! Bridge to the C++ front end (ORB features, frames). Plain data across, nothing else.
//!
//! [`ffi::CameraConfig`] and [`ffi::OrbConfig`] are the settings the core needs; the
//! system bridge reuses them. A [`ffi::FrontFrame`] is one C++ `Frame` built from Rust
//! images, so tests can check the front end (keypoints, stereo/RGB-D depth, mask flags,
//! matching) on synthetic images.

#[cxx::bridge(namespace = "sfgslam::bridge")]
pub mod ffi {
    /// How many ORB keypoints fell inside and outside a mask (bridge smoke test).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    struct MaskCount {
        inside: u32,
        outside: u32,
    }

    /// Pinhole camera, distortion and depth set-up (ORB-SLAM2's `Camera.*`, `ThDepth`).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct CameraConfig {
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        k1: f64,
        k2: f64,
        p1: f64,
        p2: f64,
        k3: f64,
        width: u32,
        height: u32,
        /// Baseline times fx (`Camera.bf`).
        bf: f64,
        /// `ThDepth`: close points are nearer than `bf * th_depth / fx` metres.
        th_depth: f64,
        fps: f64,
    }

    /// ORB extractor parameters (`ORBextractor.*`).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct OrbConfig {
        n_features: u32,
        scale_factor: f32,
        n_levels: u32,
        ini_th_fast: u32,
        min_th_fast: u32,
    }

    /// One keypoint of a frame: distorted and undistorted position, pyramid level,
    /// orientation (degrees), depth and right coordinate (-1 when none), mask flag.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct FrontKeyPoint {
        x: f32,
        y: f32,
        x_un: f32,
        y_un: f32,
        octave: i32,
        angle: f32,
        response: f32,
        depth: f32,
        u_right: f32,
        masked: bool,
    }

    /// Descriptors of the keypoints an OpenCV call kept: `indices[i]` is the input index
    /// of rows `32 i .. 32 i + 32`.
    #[derive(Debug, Clone, PartialEq, Eq)]
    struct OrbRows {
        indices: Vec<u32>,
        descriptors: Vec<u8>,
    }

    /// The keypoints of one image as the core's ORBextractor gives them (full-resolution
    /// positions, `x_un == x`, no depth) and their descriptors, 32 bytes each in order.
    #[derive(Debug, Clone, PartialEq)]
    struct OrbFeatures {
        keypoints: Vec<FrontKeyPoint>,
        descriptors: Vec<u8>,
    }

    /// Keypoint `a` of the first frame matched to keypoint `b` of the second.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    struct FrameMatch {
        a: u32,
        b: u32,
    }

    unsafe extern "C++" {
        include!("sfgslam/cpp/bridge/features.h");

        /// Runs OpenCV's ORB on a grey image (row-major, `width * height` bytes) and
        /// counts keypoints whose pixel is non-zero in `mask` (same size).
        fn orb_mask_count(
            gray: &[u8],
            width: u32,
            height: u32,
            mask: &[u8],
            n_features: u32,
        ) -> Result<MaskCount>;

        /// OpenCV's own ORB detector on the same budget (the baseline for spread and
        /// timing comparisons).
        fn opencv_orb_keypoints(
            gray: &[u8],
            width: u32,
            height: u32,
            n_features: u32,
        ) -> Result<Vec<FrontKeyPoint>>;

        /// `cv::ORB::compute` (OpenCV's pyramid at `scale_factor`, `n_levels`) on the
        /// given keypoints' distorted positions, octaves and angles: the reference the
        /// core's descriptors are held to.
        fn opencv_orb_compute(
            gray: &[u8],
            width: u32,
            height: u32,
            keypoints: &[FrontKeyPoint],
            scale_factor: f32,
            n_levels: u32,
        ) -> Result<OrbRows>;

        /// The core's ORBextractor alone on a grey image (no camera, no undistortion).
        fn extract_orb(
            gray: &[u8],
            width: u32,
            height: u32,
            orb: &OrbConfig,
        ) -> Result<OrbFeatures>;

        /// The FAST candidates of one image (as one pyramid level) with the extractor's
        /// cell rule: `ORBextractor::CellCorners` (`reference` false), or ORB-SLAM2's
        /// procedure itself, `cv::FAST` with suppression called cell by cell
        /// (`reference` true), which the first must equal.
        fn fast_cell_corners(
            gray: &[u8],
            width: u32,
            height: u32,
            ini_th_fast: u32,
            min_th_fast: u32,
            reference: bool,
        ) -> Result<Vec<FrontKeyPoint>>;

        /// A C++ `Frame`.
        type FrontFrame;

        /// RGB-D frame: grey image, depth in metres (0 = none), mask (empty = none).
        fn build_frame_rgbd(
            camera: &CameraConfig,
            orb: &OrbConfig,
            gray: &[u8],
            depth: &[f32],
            mask: &[u8],
        ) -> Result<UniquePtr<FrontFrame>>;

        /// Stereo frame from a rectified pair; mask on the left image (empty = none).
        fn build_frame_stereo(
            camera: &CameraConfig,
            orb: &OrbConfig,
            left: &[u8],
            right: &[u8],
            mask: &[u8],
        ) -> Result<UniquePtr<FrontFrame>>;

        fn keypoints(self: &FrontFrame) -> Vec<FrontKeyPoint>;
        /// 32 bytes per keypoint, in keypoint order.
        fn descriptors(self: &FrontFrame) -> Vec<u8>;

        /// ORBmatcher's monocular initialisation search (same octave, ratio 0.9, rotation
        /// check) of the keypoints of `a` around the same positions in `b`.
        fn match_in_window(a: &FrontFrame, b: &FrontFrame, window: f32) -> Vec<FrameMatch>;
    }
}

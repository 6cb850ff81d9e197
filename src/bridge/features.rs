//! Bridge to the C++ front end (ORB features, frames). Plain data across, nothing else.

#[cxx::bridge(namespace = "sfgslam::bridge")]
pub mod ffi {
    /// How many ORB keypoints fell inside and outside a mask (bridge smoke test).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    struct MaskCount {
        inside: u32,
        outside: u32,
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
    }
}

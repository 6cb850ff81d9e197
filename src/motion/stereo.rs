//! Depth for the residual from a stereo pair (SGBM), when the sensor gives no depth
//! image: the stereo runs' metric depth, as the RGB-D runs' depth image is theirs.

use image::GrayImage;

use super::MotionError;
use crate::dataset::DepthImage;
use crate::vision::stereo_disparity;

/// SGBM settings for stereo depth: 128 disparities covers KITTI down to ~3 m.
pub const SGBM_DISPARITIES: i32 = 128;
pub const SGBM_BLOCK: i32 = 5;

/// SGBM's disparity range on an image shrunk `s` times: the same depth range as
/// [`SGBM_DISPARITIES`] at full size (and the same share of the image left without
/// disparity at its left edge), rounded up to SGBM's multiple of 16.
pub fn sgbm_disparities(s: u32) -> i32 {
    let d = SGBM_DISPARITIES.unsigned_abs().div_ceil(s.max(1));
    (d.div_ceil(16) * 16) as i32
}

/// Depth from SGBM disparity over `disparities` levels: z = bf / d.
pub fn stereo_depth(
    left: &GrayImage,
    right: &GrayImage,
    bf: f64,
    disparities: i32,
) -> Result<DepthImage, MotionError> {
    let (w, h) = left.dimensions();
    if right.dimensions() != (w, h) {
        return Err(MotionError::Size(
            "left and right images differ in size".into(),
        ));
    }
    let disp = stereo_disparity(left, right, disparities, SGBM_BLOCK)?;
    let data = disp
        .iter()
        .map(|&d| {
            if d > 0.5 {
                (bf / f64::from(d)) as f32
            } else {
                0.0
            }
        })
        .collect();
    DepthImage::from_raw(w, h, data).ok_or_else(|| MotionError::Size("disparity buffer".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sgbm_keeps_its_depth_range_on_a_shrunk_pair() {
        assert_eq!(sgbm_disparities(1), SGBM_DISPARITIES);
        assert_eq!(sgbm_disparities(2), SGBM_DISPARITIES / 2);
        // 128 / 3 = 42.7: up to SGBM's multiple of 16.
        assert_eq!(sgbm_disparities(3), 48);
        assert_eq!(sgbm_disparities(4), 32);
    }
}

//! The first bridge round trip: Rust hands C++ an image and a mask, C++ runs ORB and
//! counts keypoints inside and outside the mask.

use sfgslam::bridge::features::ffi::orb_mask_count;

const W: u32 = 320;
const H: u32 = 240;

/// Checkerboard of 8-px squares in the left half only; the right half is flat grey,
/// so every corner (and every ORB keypoint) lies on the left.
fn left_textured() -> Vec<u8> {
    let mut img = vec![128u8; (W * H) as usize];
    for y in 0..H {
        for x in 0..W / 2 {
            img[(y * W + x) as usize] = if ((x / 8) + (y / 8)) % 2 == 0 {
                30
            } else {
                220
            };
        }
    }
    img
}

fn half_mask(left: bool) -> Vec<u8> {
    let mut m = vec![0u8; (W * H) as usize];
    for y in 0..H {
        for x in 0..W {
            if (x < W / 2) == left {
                m[(y * W + x) as usize] = 255;
            }
        }
    }
    m
}

#[test]
fn keypoints_are_counted_on_the_right_side_of_the_mask() {
    let img = left_textured();
    let on_texture = orb_mask_count(&img, W, H, &half_mask(true), 500).unwrap();
    let off_texture = orb_mask_count(&img, W, H, &half_mask(false), 500).unwrap();
    assert!(on_texture.inside > 50, "{on_texture:?}");
    // Keypoints on the texture's right border may round onto the flat half.
    assert!(
        on_texture.outside * 20 <= on_texture.inside,
        "{on_texture:?}"
    );
    // Same detections, complementary masks.
    assert_eq!(on_texture.inside, off_texture.outside);
    assert_eq!(on_texture.outside, off_texture.inside);
}

#[test]
fn wrong_buffer_size_is_an_error_not_a_crash() {
    let img = left_textured();
    let err = orb_mask_count(&img[..100], W, H, &half_mask(true), 500).unwrap_err();
    assert!(err.what().contains("image"), "{}", err.what());
    let err = orb_mask_count(&img, W, H, &[0u8; 10], 500).unwrap_err();
    assert!(err.what().contains("mask"), "{}", err.what());
}

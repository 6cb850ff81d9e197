//! Real footage for the person-detector tests and `benches/person_recall.rs`: frames of
//! `vtest.avi` (Debian's `opencv-doc`), and the two ways handheld footage differs from it
//! (a 16:9 frame, a camera-shake blur).

// Each user takes what it needs.
#![allow(dead_code)]

use image::{imageops, Rgb, RgbImage};
use sfgslam::vision::VideoReader;

pub const VTEST: &str = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

/// Frames `range` of a video.
pub fn video_frames(path: &str, range: std::ops::Range<usize>) -> Vec<RgbImage> {
    let mut reader =
        VideoReader::open(path).unwrap_or_else(|e| panic!("{path}: {e} (run `make setup`)"));
    let mut out = Vec::new();
    for i in 0..range.end {
        let frame = reader
            .next_frame()
            .unwrap_or_else(|e| panic!("{path}: {e}"))
            .unwrap_or_else(|| panic!("{path} ended at frame {i}"));
        if i >= range.start {
            out.push(frame);
        }
    }
    out
}

/// Blur length of [`handheld_frames`], in px.
pub const HANDHELD_BLUR_PX: i32 = 9;

/// Frames `range` of a video as handheld footage looks: 16:9 at 960x540 with a
/// camera-shake blur.
pub fn handheld_frames(path: &str, range: std::ops::Range<usize>) -> Vec<RgbImage> {
    video_frames(path, range)
        .iter()
        .enumerate()
        .map(|(i, f)| shake(&widescreen(f), i, HANDHELD_BLUR_PX))
        .collect()
}

/// Crops to 16:9 around the centre and scales to 960x540.
pub fn widescreen(img: &RgbImage) -> RgbImage {
    let (w, h) = img.dimensions();
    let ch = (w * 9 / 16).min(h);
    let crop = imageops::crop_imm(img, 0, (h - ch) / 2, w, ch).to_image();
    imageops::resize(&crop, 960, 540, imageops::FilterType::Triangle)
}

/// A camera-shake blur: a box of `len` px along a direction that turns with frame `i`.
pub fn shake(img: &RgbImage, i: usize, len: i32) -> RgbImage {
    let angle = i as f32 * 0.7;
    let (dx, dy) = (angle.cos(), angle.sin());
    let (w, h) = (img.width() as i32, img.height() as i32);
    RgbImage::from_fn(img.width(), img.height(), |x, y| {
        let mut acc = [0u32; 3];
        for k in 0..len {
            let t = k as f32 - (len - 1) as f32 / 2.0;
            let xx = (x as i32 + (t * dx).round() as i32).clamp(0, w - 1);
            let yy = (y as i32 + (t * dy).round() as i32).clamp(0, h - 1);
            let p = img.get_pixel(xx as u32, yy as u32).0;
            for c in 0..3 {
                acc[c] += p[c] as u32;
            }
        }
        Rgb(acc.map(|v| (v / len as u32) as u8))
    })
}

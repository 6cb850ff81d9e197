//! Shared by the SLAM tests that lose tracking on purpose.

use std::path::Path;

/// Overwrites the colour images of `frames` (indices into `stems`) of the TUM sequence
/// in `seq` with black 640x480 images.
pub fn black_out(seq: &Path, stems: &[String], frames: impl IntoIterator<Item = usize>) {
    fill(seq, stems, frames, 0);
}

/// The same with one grey `value` everywhere: 255 is a saturated (white) frame.
pub fn fill(seq: &Path, stems: &[String], frames: impl IntoIterator<Item = usize>, value: u8) {
    let image = image::RgbImage::from_pixel(640, 480, image::Rgb([value; 3]));
    for i in frames {
        image
            .save(seq.join("rgb").join(format!("{}.png", stems[i])))
            .unwrap();
    }
}

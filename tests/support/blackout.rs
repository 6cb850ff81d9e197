//! Shared by the SLAM tests that lose tracking on purpose.

use std::path::Path;

/// Overwrites the colour images of `frames` (indices into `stems`) of the TUM sequence
/// in `seq` with black 640x480 images.
pub fn black_out(seq: &Path, stems: &[String], frames: impl IntoIterator<Item = usize>) {
    let black = image::RgbImage::new(640, 480);
    for i in frames {
        black
            .save(seq.join("rgb").join(format!("{}.png", stems[i])))
            .unwrap();
    }
}

//! Network inputs: an RGB image resampled straight into `f32` in 0..1.
//!
//! The same triangle (linear) filter as `image::imageops::resize(.., Triangle)`, with
//! the kernel widened by the scale when shrinking so that it averages instead of
//! aliasing, but without the round trip through `u8` and the per-pixel generic
//! conversions: the detector's input took 2-3% of a semantic-flow run's CPU that way.

use image::RgbImage;

/// One output sample of a 1-D resampling: the first source index and its weights.
struct Taps {
    first: usize,
    weights: Vec<f32>,
}

/// The triangle taps of every output index when `src` samples become `dst`.
fn taps(src: usize, dst: usize) -> Vec<Taps> {
    let scale = src as f32 / dst as f32;
    // Shrinking: the kernel spans `scale` source pixels each side; growing: plain linear.
    let support = scale.max(1.0);
    (0..dst)
        .map(|i| {
            let centre = (i as f32 + 0.5) * scale;
            let first = (centre - support).floor().max(0.0) as usize;
            let last = ((centre + support).ceil() as usize).min(src);
            let mut weights: Vec<f32> = (first..last)
                .map(|j| (1.0 - ((j as f32 + 0.5 - centre) / support).abs()).max(0.0))
                .collect();
            // Never zero: the source pixel under the centre is within half a pixel of
            // it, inside the support of at least one.
            let sum: f32 = weights.iter().sum();
            weights.iter_mut().for_each(|w| *w /= sum);
            Taps { first, weights }
        })
        .collect()
}

/// The size a `w x h` image takes inside a `side x side` square with its aspect kept
/// (the long side fills the square; the other rounded up, at least 1).
pub fn fit_in_square(w: u32, h: u32, side: u32) -> (u32, u32) {
    let long = u64::from(w.max(h).max(1));
    let fit = |v: u32| ((u64::from(v) * u64::from(side)).div_ceil(long) as u32).max(1);
    (fit(w), fit(h))
}

/// `image` resampled to `width x height`, interleaved RGB (HWC) in 0..1.
/// An empty image or size gives an empty vector.
pub fn resize_unit_rgb(image: &RgbImage, width: u32, height: u32) -> Vec<f32> {
    let (sw, sh) = (image.width() as usize, image.height() as usize);
    let (dw, dh) = (width as usize, height as usize);
    if sw == 0 || sh == 0 || dw == 0 || dh == 0 {
        return Vec::new();
    }
    let raw = image.as_raw();
    // Rows first (every source row to the output width), then columns.
    let horizontal = taps(sw, dw);
    let mut rows = vec![0f32; sh * dw * 3];
    for (src, dst) in raw.chunks_exact(sw * 3).zip(rows.chunks_exact_mut(dw * 3)) {
        for (tap, out) in horizontal.iter().zip(dst.chunks_exact_mut(3)) {
            let mut acc = [0f32; 3];
            for (k, &wt) in tap.weights.iter().enumerate() {
                let p = &src[(tap.first + k) * 3..(tap.first + k) * 3 + 3];
                for c in 0..3 {
                    acc[c] += wt * f32::from(p[c]);
                }
            }
            out.copy_from_slice(&acc);
        }
    }
    let vertical = taps(sh, dh);
    let row_len = dw * 3;
    let mut out = vec![0f32; dh * row_len];
    for (tap, dst) in vertical.iter().zip(out.chunks_exact_mut(row_len)) {
        for (k, &wt) in tap.weights.iter().enumerate() {
            let src = &rows[(tap.first + k) * row_len..(tap.first + k + 1) * row_len];
            for (d, &s) in dst.iter_mut().zip(src) {
                *d += wt * s;
            }
        }
        dst.iter_mut().for_each(|v| *v /= 255.0);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::imageops::FilterType;

    fn gradient(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([
                (x * 255 / w) as u8,
                (y * 255 / h) as u8,
                ((x * 7 + y * 13) % 256) as u8,
            ])
        })
    }

    #[test]
    fn matches_the_image_crate_triangle_filter_within_a_grey_level() {
        // Shrinking (the detector's 640x480 -> 320x320) and growing (a small crop).
        for (src, dst) in [((640, 480), (320, 320)), ((37, 90), (256, 256))] {
            let img = gradient(src.0, src.1);
            let ours = resize_unit_rgb(&img, dst.0, dst.1);
            let theirs = image::imageops::resize(&img, dst.0, dst.1, FilterType::Triangle);
            assert_eq!(ours.len(), theirs.as_raw().len());
            let worst = ours
                .iter()
                .zip(theirs.as_raw())
                .map(|(&a, &b)| (a * 255.0 - f32::from(b)).abs())
                .fold(0f32, f32::max);
            assert!(
                worst <= 1.0,
                "{src:?} -> {dst:?}: {worst} grey levels apart"
            );
        }
    }

    #[test]
    fn a_flat_image_stays_flat() {
        let img = RgbImage::from_pixel(50, 30, image::Rgb([51, 102, 204]));
        let out = resize_unit_rgb(&img, 17, 64);
        for px in out.chunks_exact(3) {
            for (v, e) in px.iter().zip([0.2f32, 0.4, 0.8]) {
                assert!((v - e).abs() < 1e-5, "{v} for {e}");
            }
        }
        assert!(resize_unit_rgb(&img, 0, 5).is_empty());
    }
}

//! The working resolution of the per-pixel stages: flow, residual, 2-means, fusion,
//! tracks and dilation run on the frame shrunk `s` times, and the mask is scaled back.
//!
//! Why: at 640x480 those stages cost more than the networks on 2 cores (flow 17 ms,
//! residual 14, decision 20 per frame), and none needs the full resolution: the mask
//! only keeps keypoints out, its edge is dilated by a few pixels anyway, and a walker
//! at 320x240 is still thousands of pixels. The networks keep the full image (a far
//! person is small), their instances are shrunk by nearest sampling.
//!
//! Conventions: a working pixel covers the `s x s` block of full-resolution pixels
//! starting at `(s x, s y)` (sizes rounded down, the cut-off border takes the nearest
//! working pixel when scaled back), so its centre is `s x + (s - 1) / 2` and the
//! intrinsics become `f / s`, `(c - (s - 1) / 2) / s`.

use image::GrayImage;

use super::instances::InstanceMap;
use super::Intrinsics;
use crate::dataset::{DepthImage, Frame};

/// Depths of a block are averaged when they agree within this ratio; across a depth
/// edge the nearest is kept, so the foreground's rigid flow is not a mix of two
/// surfaces.
pub const DEPTH_AGREEMENT_RATIO: f32 = 1.1;

/// The working size of a `w x h` image shrunk `s` times (at least 1 x 1).
pub fn working_size(w: u32, h: u32, s: u32) -> (u32, u32) {
    let s = s.max(1);
    ((w / s).max(1), (h / s).max(1))
}

/// Intrinsics of the working image.
pub fn intrinsics(k: &Intrinsics, s: u32) -> Intrinsics {
    let s = f64::from(s.max(1));
    let half = (s - 1.0) / 2.0;
    Intrinsics {
        fx: k.fx / s,
        fy: k.fy / s,
        cx: (k.cx - half) / s,
        cy: (k.cy - half) / s,
    }
}

/// The source rows and columns of every working row and column: block `i` covers
/// `s i .. s i + s`, clamped to the image (an image smaller than one block still gives
/// its one pixel).
fn block_taps(n: u32, s: u32) -> Vec<usize> {
    let (out, last) = (n / s, n.saturating_sub(1));
    (0..out.max(1) * s).map(|i| i.min(last) as usize).collect()
}

/// Box average of every `s x s` block (the area filter: no aliasing into the flow).
pub fn shrink_gray(img: &GrayImage, s: u32) -> GrayImage {
    let (w, h) = working_size(img.width(), img.height(), s);
    let (su, area) = (s as usize, s * s);
    let (cols, rows) = (block_taps(img.width(), s), block_taps(img.height(), s));
    let src = img.as_raw();
    let stride = img.width() as usize;
    let mut sums = vec![0u32; w as usize];
    let mut out = Vec::with_capacity((w * h) as usize);
    for block in rows.chunks_exact(su) {
        sums.fill(0);
        for &y in block {
            let row = &src[y * stride..][..stride];
            for (sum, xs) in sums.iter_mut().zip(cols.chunks_exact(su)) {
                *sum += xs.iter().map(|&x| u32::from(row[x])).sum::<u32>();
            }
        }
        out.extend(sums.iter().map(|&sum| ((sum + area / 2) / area) as u8));
    }
    GrayImage::from_raw(w, h, out).unwrap_or_else(|| GrayImage::new(w, h))
}

/// One depth per block: the mean of its valid depths when they agree (see
/// [`DEPTH_AGREEMENT_RATIO`]), else the nearest; 0 where the block has none.
pub fn shrink_depth(depth: &DepthImage, s: u32) -> DepthImage {
    let (w, h) = working_size(depth.width(), depth.height(), s);
    let su = s as usize;
    let (cols, rows) = (block_taps(depth.width(), s), block_taps(depth.height(), s));
    let src = depth.as_raw();
    let stride = depth.width() as usize;
    let mut out = Vec::with_capacity((w * h) as usize);
    for block in rows.chunks_exact(su) {
        for xs in cols.chunks_exact(su) {
            let (mut sum, mut n, mut lo, mut hi) = (0f32, 0u32, f32::INFINITY, 0f32);
            for &y in block {
                let row = &src[y * stride..][..stride];
                for &x in xs {
                    let z = row[x];
                    if z > 0.0 && z.is_finite() {
                        sum += z;
                        n += 1;
                        lo = lo.min(z);
                        hi = hi.max(z);
                    }
                }
            }
            out.push(match n {
                0 => 0.0,
                _ if hi <= lo * DEPTH_AGREEMENT_RATIO => sum / n as f32,
                _ => lo,
            });
        }
    }
    DepthImage::from_raw(w, h, out).unwrap_or_else(|| DepthImage::new(w, h))
}

/// The frame as the per-pixel stages see it: grey, right and depth shrunk; no colour
/// image (the networks and a depth model take the full frame's).
pub fn shrink_frame(frame: &Frame, s: u32) -> Frame {
    Frame {
        index: frame.index,
        stem: frame.stem.clone(),
        stamp: frame.stamp,
        rgb: image::RgbImage::new(0, 0),
        gray: shrink_gray(&frame.gray, s),
        right: frame.right.as_ref().map(|r| shrink_gray(r, s)),
        depth: frame.depth.as_ref().map(|d| shrink_depth(d, s)),
    }
}

/// Instances sampled at each working pixel's centre; ids no longer present (an
/// instance smaller than a block) are dropped with their class.
pub fn shrink_instances(map: &InstanceMap, s: u32) -> InstanceMap {
    let (w, h) = working_size(map.width, map.height, s);
    let c = (s - 1) / 2;
    let (xm, ym) = (map.width.saturating_sub(1), map.height.saturating_sub(1));
    let mut ids = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        let row = ((y * s + c).min(ym) * map.width) as usize;
        ids.extend((0..w).map(|x| {
            map.ids
                .get(row + (x * s + c).min(xm) as usize)
                .copied()
                .unwrap_or(0)
        }));
    }
    let mut out = InstanceMap {
        width: w,
        height: h,
        ids,
        classes: map.classes.clone(),
        tentative: map.tentative.clone(),
    };
    out.retain_present();
    out
}

/// Nearest-neighbour enlargement of a working-resolution map back to `w x h`.
pub fn enlarge<T: Copy>(data: &[T], ww: u32, wh: u32, w: u32, h: u32, s: u32) -> Vec<T> {
    let columns: Vec<usize> = (0..w).map(|x| (x / s).min(ww - 1) as usize).collect();
    let mut out = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        let row = &data[((y / s).min(wh - 1) * ww) as usize..][..ww as usize];
        out.extend(columns.iter().map(|&x| row[x]));
    }
    out
}

/// [`enlarge`] for an instance map.
pub fn enlarge_instances(map: &InstanceMap, w: u32, h: u32, s: u32) -> InstanceMap {
    InstanceMap {
        width: w,
        height: h,
        ids: enlarge(&map.ids, map.width, map.height, w, h, s),
        classes: map.classes.clone(),
        tentative: map.tentative.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn intrinsics_map_block_centres_onto_the_same_rays() {
        let k = Intrinsics {
            fx: 525.0,
            fy: 520.0,
            cx: 319.5,
            cy: 239.5,
        };
        for s in [2u32, 3] {
            let ks = intrinsics(&k, s);
            // Working pixel (x, y) is centred on full pixel s x + (s - 1) / 2.
            for (x, y) in [(0.0, 0.0), (10.0, 7.0), (100.0, 60.0)] {
                let full = (
                    f64::from(s) * x + f64::from(s - 1) / 2.0,
                    f64::from(s) * y + f64::from(s - 1) / 2.0,
                );
                let ray_full = ((full.0 - k.cx) / k.fx, (full.1 - k.cy) / k.fy);
                let ray_work = ((x - ks.cx) / ks.fx, (y - ks.cy) / ks.fy);
                assert!((ray_full.0 - ray_work.0).abs() < 1e-12);
                assert!((ray_full.1 - ray_work.1).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn grey_is_block_averaged_and_depth_keeps_the_near_side_of_an_edge() {
        let img = GrayImage::from_fn(5, 4, |x, y| Luma([(10 * x + y) as u8]));
        let small = shrink_gray(&img, 2);
        assert_eq!(small.dimensions(), (2, 2));
        // Block (1, 1): pixels (2..4, 2..4) -> 22, 23, 32, 33 -> 27.5, rounded 28.
        assert_eq!(small.get_pixel(1, 1).0[0], 28);

        let mut depth = DepthImage::from_pixel(4, 2, Luma([2.0]));
        depth.put_pixel(0, 0, Luma([2.1])); // agrees with 2.0: averaged
        depth.put_pixel(2, 0, Luma([5.0])); // an edge: the near 2.0 is kept
        depth.put_pixel(3, 1, Luma([0.0])); // a hole: left out
        let d = shrink_depth(&depth, 2);
        assert!((d.get_pixel(0, 0).0[0] - 2.025).abs() < 1e-6);
        assert_eq!(d.get_pixel(1, 0).0[0], 2.0);
        let holes = DepthImage::from_pixel(2, 2, Luma([0.0]));
        assert_eq!(shrink_depth(&holes, 2).get_pixel(0, 0).0[0], 0.0);
    }

    #[test]
    fn an_image_smaller_than_a_block_gives_its_one_pixel() {
        let img = GrayImage::from_pixel(1, 3, Luma([7]));
        let small = shrink_gray(&img, 2);
        assert_eq!(
            (small.dimensions(), small.get_pixel(0, 0).0[0]),
            ((1, 1), 7)
        );
        let depth = shrink_depth(&DepthImage::from_pixel(1, 1, Luma([1.5])), 4);
        assert_eq!(depth.get_pixel(0, 0).0[0], 1.5);
        let mut map = InstanceMap::empty(1, 1);
        map.add("person", |_, _| true, [0, 0, 1, 1]);
        assert_eq!(shrink_instances(&map, 3).ids, [1]);
    }

    #[test]
    fn instances_shrink_and_enlarge_back_onto_their_blocks() {
        let mut map = InstanceMap::empty(9, 6);
        map.add("person", |x, _| x >= 4, [0, 0, 9, 6]);
        map.add("chair", |x, y| x == 1 && y == 1, [0, 0, 9, 6]);
        let small = shrink_instances(&map, 2);
        assert_eq!((small.width, small.height), (4, 3));
        // The one-pixel chair falls between the sampled pixels and is dropped.
        assert_eq!(small.classes.values().collect::<Vec<_>>(), ["person"]);
        assert_eq!(small.ids[..4], [0, 0, 1, 1]);
        let big = enlarge_instances(&small, 9, 6, 2);
        assert_eq!(big.ids.len(), 54);
        // Column 8 (cut off by the rounding) takes the nearest working column.
        for y in 0..6 {
            let row = &big.ids[y * 9..][..9];
            assert_eq!(row, [0, 0, 0, 0, 1, 1, 1, 1, 1]);
        }
    }
}

//! `sfgslam demo`: the main job on an embedded default, needing no user files.
//!
//! Until synthetic sequences exist this is a built-in example: a procedural image goes
//! across the bridge with a mask, the C++ side reports keypoints inside and outside it,
//! and the shipped person-segmentation model runs on the same image.

use clap::Args;
use rand::{Rng, SeedableRng};

use crate::bridge::features::ffi;
use crate::infer::PersonSegmenter;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Seed of the procedural image.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;
const N_FEATURES: u32 = 1000;

/// A blocky multi-scale texture: random rectangles of every size give corners at
/// every scale, which is what ORB needs.
fn procedural_image(seed: u64) -> Vec<u8> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut img = vec![128u8; (WIDTH * HEIGHT) as usize];
    for _ in 0..600 {
        let w = rng.gen_range(4..80);
        let h = rng.gen_range(4..80);
        let x0 = rng.gen_range(0..WIDTH - w);
        let y0 = rng.gen_range(0..HEIGHT - h);
        let v: u8 = rng.gen();
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                img[(y * WIDTH + x) as usize] = v;
            }
        }
    }
    img
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let gray = procedural_image(args.seed);
    // Mask the middle third of the image, as a moving object would be.
    let mut mask = vec![0u8; gray.len()];
    for y in HEIGHT / 3..2 * HEIGHT / 3 {
        for x in WIDTH / 3..2 * WIDTH / 3 {
            mask[(y * WIDTH + x) as usize] = 255;
        }
    }
    let count = ffi::orb_mask_count(&gray, WIDTH, HEIGHT, &mask, N_FEATURES)?;
    let total = count.inside + count.outside;
    println!("bridge round trip: {total} ORB keypoints on a {WIDTH}x{HEIGHT} procedural image");
    println!(
        "  inside the mask (1/9 of the image): {} ({:.1}%), outside: {}",
        count.inside,
        100.0 * f64::from(count.inside) / f64::from(total.max(1)),
        count.outside
    );
    let rgb = image::RgbImage::from_fn(WIDTH, HEIGHT, |x, y| {
        let v = gray[(y * WIDTH + x) as usize];
        image::Rgb([v, v, v])
    });
    let mut seg = PersonSegmenter::shipped(1)?;
    let prob = seg.probability(&rgb)?;
    let person = prob.data.iter().filter(|&&p| p >= 0.5).count();
    println!(
        "person segmentation (ONNX Runtime): {:.1}% of the procedural image is 'person' (expected near 0)",
        100.0 * person as f64 / prob.data.len() as f64
    );
    Ok(())
}

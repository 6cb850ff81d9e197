//! `sfgslam features`: the ORB keypoints of one image as the core extracts them.
//!
//! For users tuning `ORBextractor.nFeatures` and the FAST thresholds on their own
//! images, and for checking the descriptors against other tools: the core's descriptors
//! are `cv::ORB::compute`'s bits for the same keypoint, so a descriptor written here can
//! be compared with OpenCV's, or looked up in a vocabulary trained on `cv::ORB`.

use std::path::PathBuf;

use anyhow::Context;
use image::{Rgb, RgbImage};
use serde::Serialize;

use crate::bridge::features::ffi::{self, OrbConfig};
use crate::settings::{OrbSettings, Settings};

/// Bytes of one ORB descriptor (256 bits).
const DESCRIPTOR_BYTES: usize = 32;
/// Radius of an octave-0 keypoint's circle on the overlay; octave `o` is drawn at
/// `scale_factor^o` times that (the patch each descriptor was computed on, halved).
const OVERLAY_RADIUS: f32 = 3.0;
/// Overlay colours per octave, cycling (distinct on a photo).
const OCTAVE_COLOURS: [[u8; 3]; 8] = [
    [255, 64, 64],
    [255, 160, 0],
    [230, 230, 0],
    [64, 220, 64],
    [0, 200, 220],
    [64, 96, 255],
    [180, 64, 255],
    [255, 64, 200],
];

#[derive(Debug, clap::Args)]
pub struct FeaturesArgs {
    /// The image (PNG or JPEG; colour is converted to grey with Rec. 601 luma, as the
    /// run commands do).
    pub image: PathBuf,
    /// ORB-SLAM2 settings file: its `ORBextractor.*` values are used (without it:
    /// 1000 features, scale 1.2, 8 levels, FAST 20 / 7).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Output JSON: `{"keypoints": [{"x", "y", "octave", "angle", "response", "descriptor"}]}`.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write a picture of the keypoints: a circle per keypoint, its size and colour
    /// by octave, a tick towards its orientation.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
}

/// One keypoint as `cv::KeyPoint` reports it (full-resolution pixels, angle in degrees).
#[derive(Debug, Serialize)]
pub struct KeyPointRecord {
    pub x: f32,
    pub y: f32,
    pub octave: i32,
    pub angle: f32,
    pub response: f32,
    /// 64 hex digits, byte 0 first (cv::Mat row order).
    pub descriptor: String,
}

#[derive(Debug, Serialize)]
struct FeaturesFile<'a> {
    image: String,
    width: u32,
    height: u32,
    n_features: u32,
    scale_factor: f64,
    n_levels: u32,
    ini_th_fast: u32,
    min_th_fast: u32,
    keypoints: &'a [KeyPointRecord],
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The core's keypoints and descriptors of a grey image.
pub fn extract(gray: &image::GrayImage, orb: &OrbSettings) -> anyhow::Result<Vec<KeyPointRecord>> {
    let (w, h) = gray.dimensions();
    let config = OrbConfig {
        n_features: orb.n_features,
        scale_factor: orb.scale_factor as f32,
        n_levels: orb.n_levels,
        ini_th_fast: orb.ini_th_fast,
        min_th_fast: orb.min_th_fast,
    };
    let f = ffi::extract_orb(gray.as_raw(), w, h, &config)?;
    Ok(f.keypoints
        .iter()
        .zip(f.descriptors.chunks_exact(DESCRIPTOR_BYTES))
        .map(|(k, d)| KeyPointRecord {
            x: k.x,
            y: k.y,
            octave: k.octave,
            angle: k.angle,
            response: k.response,
            descriptor: hex(d),
        })
        .collect())
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    let (w, h) = img.dimensions();
    if x >= 0 && y >= 0 && x < i64::from(w) && y < i64::from(h) {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// Circles (one sample per degree-ish step along the rim) and orientation ticks.
fn draw_overlay(gray: &image::GrayImage, keypoints: &[KeyPointRecord], scale: f64) -> RgbImage {
    let mut img = RgbImage::from_fn(gray.width(), gray.height(), |x, y| {
        let v = gray.get_pixel(x, y).0[0];
        Rgb([v, v, v])
    });
    for k in keypoints {
        let c = Rgb(OCTAVE_COLOURS[k.octave.rem_euclid(OCTAVE_COLOURS.len() as i32) as usize]);
        let r = f64::from(OVERLAY_RADIUS) * scale.powi(k.octave);
        let steps = (r * std::f64::consts::TAU).ceil().max(8.0) as usize;
        for s in 0..steps {
            let t = s as f64 / steps as f64 * std::f64::consts::TAU;
            let (x, y) = (f64::from(k.x) + r * t.cos(), f64::from(k.y) + r * t.sin());
            put(&mut img, x.round() as i64, y.round() as i64, c);
        }
        let a = f64::from(k.angle).to_radians();
        for s in 0..=(r.ceil() as i64) {
            let (x, y) = (
                f64::from(k.x) + s as f64 * a.cos(),
                f64::from(k.y) + s as f64 * a.sin(),
            );
            put(&mut img, x.round() as i64, y.round() as i64, c);
        }
    }
    img
}

/// Runs `sfgslam features`.
pub fn run(args: &FeaturesArgs) -> anyhow::Result<()> {
    let orb = match &args.settings {
        Some(s) => Settings::load(s)?.orb,
        None => OrbSettings::default(),
    };
    let gray = crate::dataset::open_image(&args.image)?.into_luma8();
    let keypoints = extract(&gray, &orb)
        .with_context(|| format!("{}: ORB extraction failed", args.image.display()))?;
    let file = FeaturesFile {
        image: args.image.display().to_string(),
        width: gray.width(),
        height: gray.height(),
        n_features: orb.n_features,
        scale_factor: orb.scale_factor,
        n_levels: orb.n_levels,
        ini_th_fast: orb.ini_th_fast,
        min_th_fast: orb.min_th_fast,
        keypoints: &keypoints,
    };
    let json = serde_json::to_string_pretty(&file)?;
    std::fs::write(&args.out, json + "\n")
        .with_context(|| format!("{}: cannot write", args.out.display()))?;
    if let Some(path) = &args.overlay {
        draw_overlay(&gray, &keypoints, orb.scale_factor)
            .save(path)
            .with_context(|| format!("{}: cannot write the overlay", path.display()))?;
    }
    let mut per_octave = vec![0usize; orb.n_levels as usize];
    for k in &keypoints {
        if let Some(n) = per_octave.get_mut(k.octave as usize) {
            *n += 1;
        }
    }
    println!(
        "{} keypoints (per octave {per_octave:?}) -> {}",
        keypoints.len(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptors_are_written_byte_0_first_as_lowercase_hex() {
        let mut d = [0u8; DESCRIPTOR_BYTES];
        d[0] = 0xab;
        d[31] = 0x07;
        let h = hex(&d);
        assert_eq!(h.len(), 64);
        assert!(h.starts_with("ab00"));
        assert!(h.ends_with("0007"));
    }
}

//! Files shared by both families: PNGs, ground-truth JSON, ORB-SLAM2 settings, previews.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, RgbImage};

use super::texture::mix;
use super::{ObjectInfo, SynthError};

pub fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> SynthError + '_ {
    move |source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub fn create_dirs(root: &Path, dirs: &[&str]) -> Result<(), SynthError> {
    for dir in dirs {
        let path = root.join(dir);
        std::fs::create_dir_all(&path).map_err(io_error(&path))?;
    }
    Ok(())
}

pub fn write_text(path: &Path, text: &str) -> Result<(), SynthError> {
    std::fs::write(path, text).map_err(io_error(path))
}

/// A PNG with fixed encoder settings (fast deflate, `Sub` filter): same pixels, same bytes.
fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    bytes: &[u8],
    colour: ExtendedColorType,
) -> Result<(), SynthError> {
    let file = File::create(path).map_err(io_error(path))?;
    let encoder =
        PngEncoder::new_with_quality(BufWriter::new(file), CompressionType::Fast, FilterType::Sub);
    encoder
        .write_image(bytes, width as u32, height as u32, colour)
        .map_err(|source| SynthError::Image {
            path: path.to_path_buf(),
            source,
        })
}

pub fn write_rgb(path: &Path, w: usize, h: usize, rgb: &[u8]) -> Result<(), SynthError> {
    write_png(path, w, h, rgb, ExtendedColorType::Rgb8)
}

pub fn write_grey(path: &Path, w: usize, h: usize, grey: &[u8]) -> Result<(), SynthError> {
    write_png(path, w, h, grey, ExtendedColorType::L8)
}

pub fn write_grey16(path: &Path, w: usize, h: usize, values: &[u16]) -> Result<(), SynthError> {
    // The encoder takes 16-bit samples in native byte order.
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
    write_png(path, w, h, &bytes, ExtendedColorType::L16)
}

/// `{"1": "person", ...}` for the ids present in an instance image.
pub fn frame_instances_json(instances: &[u16], objects: &[ObjectInfo]) -> String {
    let max = objects.iter().map(|o| usize::from(o.id)).max().unwrap_or(0);
    let mut seen = vec![false; max + 1];
    for &id in instances {
        if let Some(s) = seen.get_mut(usize::from(id)) {
            *s = true;
        }
    }
    let map: BTreeMap<String, &str> = objects
        .iter()
        .filter(|o| seen[usize::from(o.id)])
        .map(|o| (o.id.to_string(), o.class.as_str()))
        .collect();
    // Serialising a map of strings cannot fail.
    serde_json::to_string(&map).unwrap_or_default()
}

/// Per-frame ground truth: `gt/instances/<stem>.{png,json}` and `gt/dynamic/<stem>.png`.
pub fn write_frame_gt(
    gt: &Path,
    stem: &str,
    w: usize,
    h: usize,
    instances: &[u16],
    dynamic: &[u8],
    objects: &[ObjectInfo],
) -> Result<(), SynthError> {
    let dir = gt.join("instances");
    write_grey16(&dir.join(format!("{stem}.png")), w, h, instances)?;
    write_text(
        &dir.join(format!("{stem}.json")),
        &frame_instances_json(instances, objects),
    )?;
    write_grey(
        &gt.join("dynamic").join(format!("{stem}.png")),
        w,
        h,
        dynamic,
    )
}

/// `gt/objects.json`.
pub fn write_objects(gt: &Path, objects: &[ObjectInfo]) -> Result<PathBuf, SynthError> {
    #[derive(serde::Serialize)]
    struct Objects<'a> {
        objects: &'a [ObjectInfo],
    }
    let path = gt.join("objects.json");
    let text = serde_json::to_string_pretty(&Objects { objects }).unwrap_or_default();
    write_text(&path, &(text + "\n"))?;
    Ok(path)
}

/// The values of an ORB-SLAM2 settings file that differ between families.
pub struct OrbSettings {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: usize,
    pub height: usize,
    pub fps: f64,
    pub bf: f64,
    pub th_depth: f64,
    pub depth_map_factor: Option<f64>,
    pub n_features: u32,
    /// Viewer.ViewpointY / Z / F: ORB-SLAM2's examples use different viewer set-ups for
    /// indoor and street sequences.
    pub viewpoint: [f64; 3],
}

/// ORB-SLAM2's extractor defaults (scale 1.2, 8 levels, FAST 20 / 7: its TUM and KITTI
/// example files).
const SCALE_FACTOR: f64 = 1.2;
const N_LEVELS: u32 = 8;
const INI_TH_FAST: u32 = 20;
const MIN_TH_FAST: u32 = 7;

/// An OpenCV FileStorage YAML settings file as ORB-SLAM2 reads it.
pub fn settings_yaml(s: &OrbSettings) -> String {
    let mut y = String::from("%YAML:1.0\n\n");
    let _ = writeln!(y, "# Camera parameters (pinhole, no distortion: synthetic)");
    for (key, value) in [("fx", s.fx), ("fy", s.fy), ("cx", s.cx), ("cy", s.cy)] {
        let _ = writeln!(y, "Camera.{key}: {value:?}");
    }
    for key in ["k1", "k2", "p1", "p2", "k3"] {
        let _ = writeln!(y, "Camera.{key}: 0.0");
    }
    let _ = writeln!(y, "Camera.width: {}", s.width);
    let _ = writeln!(y, "Camera.height: {}", s.height);
    let _ = writeln!(y, "Camera.fps: {:?}", s.fps);
    let _ = writeln!(y, "Camera.bf: {:?}", s.bf);
    let _ = writeln!(y, "Camera.RGB: 1\n");
    let _ = writeln!(y, "ThDepth: {:?}", s.th_depth);
    if let Some(f) = s.depth_map_factor {
        let _ = writeln!(y, "DepthMapFactor: {f:?}");
    }
    let _ = writeln!(y, "\nORBextractor.nFeatures: {}", s.n_features);
    let _ = writeln!(y, "ORBextractor.scaleFactor: {SCALE_FACTOR:?}");
    let _ = writeln!(y, "ORBextractor.nLevels: {N_LEVELS}");
    let _ = writeln!(y, "ORBextractor.iniThFAST: {INI_TH_FAST}");
    let _ = writeln!(y, "ORBextractor.minThFAST: {MIN_TH_FAST}\n");
    let [vy, vz, vf] = s.viewpoint;
    for (key, value) in [
        ("KeyFrameSize", 0.05),
        ("KeyFrameLineWidth", 1.0),
        ("GraphLineWidth", 0.9),
        ("PointSize", 2.0),
        ("CameraSize", 0.08),
        ("CameraLineWidth", 3.0),
        ("ViewpointX", 0.0),
        ("ViewpointY", vy),
        ("ViewpointZ", vz),
        ("ViewpointF", vf),
    ] {
        let _ = writeln!(y, "Viewer.{key}: {value:?}");
    }
    y
}

/// Colour of an instance id in previews (0 = background: dark grey).
fn id_colour(id: u16) -> [u8; 3] {
    if id == 0 {
        return [40, 40, 40];
    }
    let h = mix(0x1d, u64::from(id), 0, 0);
    [0, 1, 2].map(|c| 80 + ((h >> (8 * c)) & 0x7f) as u8 + 48)
}

/// A preview picture: the image (RGB, or grey when `channels == 1`) and its colourised
/// instance mask side by side, both halved (2x2 box filter) to keep the file small.
pub fn preview(image: &[u8], channels: usize, instances: &[u16], w: usize, h: usize) -> RgbImage {
    let (hw, hh) = (w / 2, h / 2);
    let mut out = RgbImage::new((2 * hw) as u32, hh as u32);
    for y in 0..hh {
        for x in 0..hw {
            let mut sum = [0u32; 3];
            let mut ids = [0u32; 3];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let i = (2 * y + dy) * w + 2 * x + dx;
                for (c, s) in sum.iter_mut().enumerate() {
                    *s += u32::from(image[i * channels + c.min(channels - 1)]);
                }
                for (c, s) in ids.iter_mut().enumerate() {
                    *s += u32::from(id_colour(instances[i])[c]);
                }
            }
            out.put_pixel(x as u32, y as u32, image::Rgb(sum.map(|s| (s / 4) as u8)));
            out.put_pixel(
                (hw + x) as u32,
                y as u32,
                image::Rgb(ids.map(|s| (s / 4) as u8)),
            );
        }
    }
    out
}

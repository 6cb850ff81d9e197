//! Dataset readers: the on-disk layouts ORB-SLAM2 users have, turned into one frame
//! description that everything downstream (motion pipeline, SLAM runs, benchmarks)
//! consumes without knowing where it came from.
//!
//! - [`tum`]: TUM RGB-D, either an associations file (`t_rgb rgb/F.png t_depth
//!   depth/F.png`, as `rgbd_tum` reads it) or `rgb.txt` + `depth.txt` associated like
//!   TUM's `associate.py`; or `rgb.txt` alone for monocular.
//! - [`kitti`]: KITTI odometry (`times.txt`, `image_0/%06d.png`, `image_1/%06d.png`,
//!   `calib.txt`).
//! - [`euroc`]: EuRoC MAV (`mav0/cam0/data.csv`, `mav0/cam1/data.csv` with nanosecond
//!   stamps, ground truth in `mav0/state_groundtruth_estimate0/data.csv`).
//! - [`images`]: a plain folder of images in file-name order at a given frame rate.
//!
//! [`open`] picks the reader from the index files a folder holds.
//!
//! Opening a sequence reads only the index files and checks that every image exists;
//! pixels are read on demand by [`FrameRecord::load_gray`], [`FrameRecord::load_rgb`],
//! [`FrameRecord::load_right_gray`] and [`FrameRecord::load_depth_m`], so a sequence
//! of thousands of frames costs nothing until it is played.
//!
//! [`FrameRecord::stem`] is the image's file stem: per-frame side data (masks written
//! as `<stem>.png`) is keyed by it.
//!
//! ```no_run
//! # fn main() -> Result<(), sfgslam::dataset::DatasetError> {
//! let seq = sfgslam::dataset::tum::open_rgbd("rgbd_dataset_freiburg3_walking_xyz".as_ref())?;
//! for frame in &seq.frames {
//!     let gray = frame.load_gray()?;
//!     let depth = frame.load_depth_m(5000.0)?; // metres, 0 = no measurement
//!     # let _ = (gray, depth);
//! }
//! # Ok(()) }
//! ```

pub mod euroc;
pub mod frame;
pub mod images;
pub mod kitti;
pub mod tum;
pub mod video;

use std::path::{Path, PathBuf};

use image::{GrayImage, ImageBuffer, Luma, RgbImage};

pub use frame::Frame;

/// Depth in metres per pixel; 0 where the sensor has no measurement.
pub type DepthImage = ImageBuffer<Luma<f32>, Vec<f32>>;

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: missing file{hint}")]
    Missing { path: PathBuf, hint: String },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("unequal left/right counts: {left} has {n_left} images, {right} has {n_right}")]
    UnequalStereo {
        left: PathBuf,
        n_left: usize,
        right: PathBuf,
        n_right: usize,
    },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
}

/// Which images a sequence has per frame, i.e. which ORB-SLAM2 entry point it feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Colour (or gray) image plus registered depth image.
    Rgbd,
    /// Left and right rectified images.
    Stereo,
    /// One image.
    Mono,
}

/// One frame of a sequence: where its images are and when it was taken.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    /// Position in the sequence, from 0.
    pub index: usize,
    /// Time stamp in seconds (the dataset's clock).
    pub stamp: f64,
    /// File stem of `image`: the key of per-frame side files (`<stem>.png` masks).
    pub stem: String,
    /// The (left / colour) image.
    pub image: PathBuf,
    /// The right image of a stereo pair.
    pub right: Option<PathBuf>,
    /// The depth image of an RGB-D frame (16-bit PNG, `DepthMapFactor` units per metre).
    pub depth: Option<PathBuf>,
}

/// A sequence of frames of one kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub kind: SensorKind,
    /// The folder it was opened from.
    pub root: PathBuf,
    pub frames: Vec<FrameRecord>,
}

impl Sequence {
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Time stamps of all frames, in order.
    pub fn stamps(&self) -> Vec<f64> {
        self.frames.iter().map(|f| f.stamp).collect()
    }

    /// What is wrong with the time stamps, for warnings: frames that repeat the previous
    /// frame's stamp, and frames earlier than the one before. Neither stops a run (every
    /// frame is tracked, in input order, as ORB-SLAM2 does), but both reach the
    /// trajectory file, where evaluation tools match poses by stamp. Only the first
    /// `limit` frames count (the frames a `--max-frames` run tracks).
    pub fn stamp_warnings(&self, limit: usize) -> Vec<String> {
        let mut repeated: Vec<&FrameRecord> = Vec::new();
        let mut earlier: Vec<&FrameRecord> = Vec::new();
        let tracked = &self.frames[..limit.min(self.frames.len())];
        for pair in tracked.windows(2) {
            if pair[1].stamp == pair[0].stamp {
                repeated.push(&pair[1]);
            } else if pair[1].stamp < pair[0].stamp {
                earlier.push(&pair[1]);
            }
        }
        let describe = |frames: &[&FrameRecord], what: &str, consequence: &str| {
            frames.first().map(|first| {
                format!(
                    "{what} in {} frame{} (first: {} at {:.6}); {consequence}",
                    frames.len(),
                    if frames.len() == 1 { "" } else { "s" },
                    first.image.display(),
                    first.stamp
                )
            })
        };
        describe(
            &repeated,
            "the previous frame's time stamp repeated",
            "their poses share a stamp in the trajectory",
        )
        .into_iter()
        .chain(describe(
            &earlier,
            "a time stamp earlier than the frame before",
            "the trajectory is in input order, not time order",
        ))
        .collect()
    }
}

/// The on-disk layouts [`open`] recognises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `rgb.txt` (+ `depth.txt`).
    Tum,
    /// `times.txt` + `image_0/`.
    Kitti,
    /// `mav0/cam0/data.csv` (or `cam0/data.csv` inside `mav0`).
    Euroc,
}

/// Which layout `dir` has, by the index files it holds.
pub fn detect_layout(dir: &Path) -> Option<Layout> {
    if euroc::mav0(dir).join("cam0").join("data.csv").is_file() {
        Some(Layout::Euroc)
    } else if dir.join("times.txt").is_file() && dir.join("image_0").is_dir() {
        Some(Layout::Kitti)
    } else if dir.join("rgb.txt").is_file() {
        Some(Layout::Tum)
    } else {
        None
    }
}

/// Opens `dir` as a `sensor` sequence of whatever layout it has (TUM RGB-D: `rgb.txt`
/// and `depth.txt` associated; TUM monocular: `rgb.txt`; KITTI / EuRoC: stereo or
/// left-only). Fails for a combination the layout cannot give (TUM stereo, KITTI or
/// EuRoC RGB-D) and for a folder without index files (plain image folders need a frame
/// rate: [`images::open`]).
pub fn open(dir: &Path, sensor: SensorKind) -> Result<Sequence, DatasetError> {
    let layout = detect_layout(dir).ok_or_else(|| DatasetError::Invalid {
        path: dir.to_path_buf(),
        message: "no TUM (rgb.txt), KITTI (times.txt + image_0/) or EuRoC (mav0/cam0/data.csv) \
                  index found"
            .into(),
    })?;
    match (layout, sensor) {
        (Layout::Tum, SensorKind::Rgbd) => tum::open_rgbd(dir),
        (Layout::Tum, SensorKind::Mono) => tum::open_mono(dir),
        (Layout::Kitti, SensorKind::Stereo) => kitti::open_stereo(dir),
        (Layout::Kitti, SensorKind::Mono) => kitti::open_mono(dir),
        (Layout::Euroc, SensorKind::Stereo) => euroc::open_stereo(dir),
        (Layout::Euroc, SensorKind::Mono) => euroc::open_mono(dir),
        (layout, sensor) => Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: format!("a {layout:?} sequence has no {sensor:?} data"),
        }),
    }
}

/// Reads an image file; a missing or undecodable file is an error naming it.
pub fn open_image(path: &Path) -> Result<image::DynamicImage, DatasetError> {
    if !path.exists() {
        return Err(DatasetError::Missing {
            path: path.to_path_buf(),
            hint: String::new(),
        });
    }
    image::open(path).map_err(|source| DatasetError::Image {
        path: path.to_path_buf(),
        source,
    })
}

impl FrameRecord {
    /// The image as 8-bit gray (colour images are converted with Rec. 601 luma).
    pub fn load_gray(&self) -> Result<GrayImage, DatasetError> {
        Ok(open_image(&self.image)?.into_luma8())
    }

    /// The image as 8-bit RGB.
    pub fn load_rgb(&self) -> Result<RgbImage, DatasetError> {
        Ok(open_image(&self.image)?.into_rgb8())
    }

    /// The right stereo image as 8-bit gray.
    pub fn load_right_gray(&self) -> Result<GrayImage, DatasetError> {
        let path = self.right.as_ref().ok_or_else(|| DatasetError::Invalid {
            path: self.image.clone(),
            message: "frame has no right image (not a stereo sequence)".into(),
        })?;
        Ok(open_image(path)?.into_luma8())
    }

    /// The depth image in metres: raw value / `factor` (TUM: 5000), 0 where the raw
    /// value is 0 (no measurement). Needs a 16-bit (or 8-bit) single-channel image.
    pub fn load_depth_m(&self, factor: f64) -> Result<DepthImage, DatasetError> {
        let path = self.depth.as_ref().ok_or_else(|| DatasetError::Invalid {
            path: self.image.clone(),
            message: "frame has no depth image (not an RGB-D sequence)".into(),
        })?;
        if !(factor.is_finite() && factor > 0.0) {
            return Err(DatasetError::Invalid {
                path: path.clone(),
                message: format!("depth factor must be > 0, got {factor}"),
            });
        }
        let raw = match open_image(path)? {
            image::DynamicImage::ImageLuma16(i) => i,
            image::DynamicImage::ImageLuma8(i) => image::DynamicImage::ImageLuma8(i).into_luma16(),
            other => {
                return Err(DatasetError::Invalid {
                    path: path.clone(),
                    message: format!(
                        "depth must be a single-channel image, found {:?}",
                        other.color()
                    ),
                })
            }
        };
        let scale = (1.0 / factor) as f32;
        Ok(ImageBuffer::from_fn(raw.width(), raw.height(), |x, y| {
            Luma([f32::from(raw.get_pixel(x, y)[0]) * scale])
        }))
    }
}

/// Reads a text index file.
fn read_text(path: &Path, hint: &str) -> Result<String, DatasetError> {
    if !path.exists() {
        return Err(DatasetError::Missing {
            path: path.to_path_buf(),
            hint: hint.to_string(),
        });
    }
    std::fs::read_to_string(path).map_err(|source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Fails with `Missing` unless `path` is an existing file.
fn require_file(path: &Path, hint: &str) -> Result<(), DatasetError> {
    if path.is_file() {
        Ok(())
    } else {
        Err(DatasetError::Missing {
            path: path.to_path_buf(),
            hint: hint.to_string(),
        })
    }
}

fn parse_f64(path: &Path, line: usize, token: &str, what: &str) -> Result<f64, DatasetError> {
    token
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| DatasetError::Parse {
            path: path.to_path_buf(),
            line,
            message: format!("{what} is not a number: {token:?}"),
        })
}

fn stem_of(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

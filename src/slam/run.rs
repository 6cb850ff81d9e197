//! The dataset loop behind `rgbd_tum`, `stereo_kitti` and `sfgslam run`: read the
//! settings and the sequence, compute each frame's motion mask (unless off), track it,
//! and write the trajectory files and `stats.json`, also when a frame fails: the
//! trajectory so far is saved before the error is returned.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::cli::motion_args::MotionArgs;
use crate::dataset::{self, DatasetError, Frame, FrameRecord, SensorKind, Sequence};
use crate::motion::pipeline::{process_stream, DepthSource, MaskOutput, MotionRemoval};
use crate::motion::{Intrinsics, MotionError, Variant};
use crate::settings::{Settings, SettingsError};

use super::{median_mean, Sensor, SlamConfig, SlamError, System, TrackingState};

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Slam(#[from] SlamError),
    #[error("motion removal: {0}")]
    Motion(#[from] MotionError),
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
}

/// How to run a sequence.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Where the trajectory files and `stats.json` go.
    pub out: PathBuf,
    pub deterministic: bool,
    /// Sleep to keep the sequence's frame rate (ORB-SLAM2's default pacing).
    pub realtime: bool,
    pub motion: MotionArgs,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub frames: usize,
    pub tracked: usize,
    pub lost: usize,
    /// Tracking time per frame (ms), median and mean.
    pub median_ms: f64,
    pub mean_ms: f64,
    /// Mean share of keypoints under the mask.
    pub masked_share: f64,
    pub out: PathBuf,
}

impl RunSummary {
    /// The lines ORB-SLAM2's examples print at the end.
    pub fn report(&self) -> String {
        format!(
            "frames: {} (tracked {}, lost {})\nmedian tracking time: {:.2} ms\nmean tracking time: {:.2} ms\nmasked keypoints: {:.1}%\nwritten to {}",
            self.frames,
            self.tracked,
            self.lost,
            self.median_ms,
            self.mean_ms,
            100.0 * self.masked_share,
            self.out.display()
        )
    }
}

fn intrinsics(settings: &Settings) -> Intrinsics {
    Intrinsics {
        fx: settings.camera.fx,
        fy: settings.camera.fy,
        cx: settings.camera.cx,
        cy: settings.camera.cy,
    }
}

fn check_size(
    path: &Path,
    what: &str,
    w: u32,
    h: u32,
    settings: &Settings,
) -> Result<(), RunError> {
    if (w, h) != (settings.camera.width, settings.camera.height) {
        return Err(RunError::Input {
            path: path.to_path_buf(),
            message: format!(
                "{what} is {w}x{h} but the settings say Camera.width x Camera.height = {}x{}",
                settings.camera.width, settings.camera.height
            ),
        });
    }
    Ok(())
}

/// Loads one frame and checks its sizes against the settings.
fn load(frame: &FrameRecord, settings: &Settings) -> Result<Frame, RunError> {
    let f = frame.load(settings.depth_map_factor)?;
    let (w, h) = f.gray.dimensions();
    check_size(&frame.image, "image", w, h, settings)?;
    if let Some(r) = &f.right {
        check_size(&frame.image, "right image", r.width(), r.height(), settings)?;
    }
    if let Some(d) = &f.depth {
        let path = frame.depth.clone().unwrap_or_else(|| frame.image.clone());
        check_size(&path, "depth image", d.width(), d.height(), settings)?;
    }
    Ok(f)
}

struct Runner {
    system: System,
    settings: Settings,
    sensor: Sensor,
    realtime: bool,
    masked_share_sum: f64,
    tracked: usize,
    lost: usize,
}

impl Runner {
    fn track(
        &mut self,
        input: &Frame,
        mask: &[u8],
        next_stamp: Option<f64>,
    ) -> Result<(), RunError> {
        let r = match self.sensor {
            Sensor::Rgbd => {
                let depth = input
                    .depth
                    .as_ref()
                    .map(|d| d.as_raw().as_slice())
                    .unwrap_or(&[]);
                self.system
                    .track_rgbd(input.gray.as_raw(), depth, mask, input.stamp)?
            }
            Sensor::Stereo => {
                let right = input
                    .right
                    .as_ref()
                    .map(|r| r.as_raw().as_slice())
                    .unwrap_or(&[]);
                self.system
                    .track_stereo(input.gray.as_raw(), right, mask, input.stamp)?
            }
        };
        match r.state {
            TrackingState::Ok => self.tracked += 1,
            _ => self.lost += 1,
        }
        if r.keypoints > 0 {
            self.masked_share_sum += f64::from(r.masked) / f64::from(r.keypoints);
        }
        if self.realtime {
            if let Some(next) = next_stamp {
                let wait = (next - input.stamp) - r.ms / 1e3;
                if wait > 0.0 {
                    std::thread::sleep(Duration::from_secs_f64(wait));
                }
            }
        }
        Ok(())
    }
}

fn run_sequence(
    settings_path: &Path,
    seq: Sequence,
    sensor: Sensor,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let settings = Settings::load(settings_path)?;
    let kind = match sensor {
        Sensor::Rgbd => SensorKind::Rgbd,
        Sensor::Stereo => SensorKind::Stereo,
    };
    settings.validate_for(kind, settings_path)?;
    let variant = opts.motion.variant;
    let mut removal: Option<MotionRemoval> = if variant == Variant::Off {
        None
    } else {
        let depth = match sensor {
            Sensor::Rgbd => DepthSource::Given,
            Sensor::Stereo => DepthSource::Stereo {
                bf: settings.camera.bf,
            },
        };
        Some(
            opts.motion
                .build(intrinsics(&settings), depth, settings.camera.fps)?,
        )
    };
    let system = System::new(SlamConfig::from_settings(
        &settings,
        sensor,
        opts.deterministic,
    ))?;
    let mut runner = Runner {
        system,
        settings,
        sensor,
        realtime: opts.realtime,
        masked_share_sum: 0.0,
        tracked: 0,
        lost: 0,
    };
    let frames: Vec<&FrameRecord> = seq
        .frames
        .iter()
        .take(opts.max_frames.unwrap_or(usize::MAX))
        .collect();
    let stamps: Vec<f64> = frames.iter().map(|f| f.stamp).collect();

    let result = (|| -> Result<(), RunError> {
        let mut done = 0usize;
        match removal.take() {
            None => {
                for (i, frame) in frames.iter().enumerate() {
                    let input = load(frame, &runner.settings)?;
                    runner.track(&input, &[], stamps.get(i + 1).copied())?;
                }
                Ok(())
            }
            // Masks are made in their own thread, one frame ahead of tracking.
            Some(r) => {
                let settings = runner.settings.clone();
                let inputs = frames.iter().map(|f| load(f, &settings));
                process_stream(r, inputs, |out: MaskOutput| {
                    done += 1;
                    runner.track(&out.frame, &out.mask, stamps.get(done).copied())
                })
            }
        }
    })();
    // Saved on every path: a failing frame still leaves the trajectory so far.
    let saved = runner.system.save_all(&opts.out);
    result?;
    saved?;

    let ms: Vec<f64> = runner.system.stats().iter().map(|s| s.ms).collect();
    let (median_ms, mean_ms) = median_mean(&ms);
    let n = ms.len();
    Ok(RunSummary {
        frames: n,
        tracked: runner.tracked,
        lost: runner.lost,
        median_ms,
        mean_ms,
        masked_share: if n > 0 {
            runner.masked_share_sum / n as f64
        } else {
            0.0
        },
        out: opts.out.clone(),
    })
}

/// `rgbd_tum SETTINGS SEQUENCE ASSOCIATIONS`.
pub fn run_rgbd_tum(
    settings: &Path,
    sequence: &Path,
    associations: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::tum::open_associations(sequence, associations)?;
    run_sequence(settings, seq, Sensor::Rgbd, opts)
}

/// An RGB-D TUM sequence without an associations file: rgb.txt and depth.txt are
/// associated as TUM's associate.py does.
pub fn run_rgbd_tum_lists(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::tum::open_rgbd(sequence)?;
    run_sequence(settings, seq, Sensor::Rgbd, opts)
}

/// `stereo_kitti SETTINGS SEQUENCE`.
pub fn run_stereo_kitti(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::kitti::open_stereo(sequence)?;
    run_sequence(settings, seq, Sensor::Stereo, opts)
}

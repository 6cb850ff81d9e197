//! The dataset loop behind `rgbd_tum`, `stereo_kitti`, `stereo_euroc`, `mono_tum`,
//! `mono_kitti` and `sfgslam run`:
//! read the settings and the sequence, compute each frame's motion mask (unless off),
//! track it, and write the trajectory files and `stats.json`, also when a frame fails:
//! the trajectory so far is saved before the error is returned.
//!
//! Stereo settings that carry `LEFT.*` / `RIGHT.*` (EuRoC.yaml) get each raw pair
//! rectified online right after loading, as ORB-SLAM2's `stereo_euroc` does, so the
//! motion pipeline and the tracker both see the rectified cameras; `Camera.*` must then
//! be the rectified camera (`LEFT.P`).
//!
//! Monocular runs have no depth for the rigid flow: their masks come from the epipolar
//! residual of the flow against a fundamental matrix fitted to it by RANSAC (unless
//! `--mono-residual` asks for the homography), oriented by positive depth; as for every
//! sensor, the decision is made on instance tracks (`--hold`, `--carry`; see
//! `motion::tracks`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use image::DynamicImage;

use crate::cli::motion_args::MotionArgs;
use crate::dataset::{self, DatasetError, Frame, FrameRecord, SensorKind, Sequence};
use crate::motion::pipeline::{DepthSource, MaskOutput, MonoResidual, MotionRemoval};
use crate::motion::thread::process_stream;
use crate::motion::{Intrinsics, MotionError, Variant};
use crate::settings::{Settings, SettingsError};
use crate::vision::Rectifier;

use super::{
    median_mean, Sensor, SlamConfig, SlamError, System, TrackingState, Vocabulary,
    CAMERA_TRAJECTORY,
};

/// How far `Camera.fx/fy/cx/cy` may be from `LEFT.P`'s (pixels): EuRoC.yaml writes the
/// same decimals in both, so anything larger means `Camera.*` is not the rectified camera.
const RECTIFIED_CAMERA_TOLERANCE_PX: f64 = 1e-3;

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
    /// ORB vocabulary file; `None` (or `-`): the embedded one.
    pub vocabulary: Option<PathBuf>,
    /// Loop closing (ORB-SLAM2 always runs it; off for comparisons).
    pub loop_closing: bool,
}

impl RunOptions {
    /// ORB-SLAM2's defaults into `out`: threaded, unpaced, the paper's motion removal, every
    /// frame, the embedded vocabulary, loop closing on.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            out: out.into(),
            deterministic: false,
            realtime: false,
            motion: MotionArgs::default(),
            max_frames: None,
            vocabulary: None,
            loop_closing: true,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Frames read (tracked, lost, or before the mask settled).
    pub frames: usize,
    pub tracked: usize,
    pub lost: usize,
    /// Tracking time per frame (ms), median and mean.
    pub median_ms: f64,
    pub mean_ms: f64,
    /// Local mapping's time per keyframe (ms, wall clock), median, and how many keyframes
    /// it processed.
    pub local_mapping_median_ms: f64,
    pub local_mapping_keyframes: usize,
    /// Mean share of keypoints under the mask.
    pub masked_share: f64,
    pub out: PathBuf,
    /// Exceptions the core's worker threads caught and survived (also in stats.json).
    pub worker_errors: Vec<String>,
    /// Problems of the input that did not stop the run (time stamps out of order).
    pub input_warnings: Vec<String>,
    /// Times tracking was lost on a young map and the map was reset: the stamp of each.
    pub resets: Vec<f64>,
    /// Frames left untracked at the start while the mask settled (`--settle`).
    pub unsettled: usize,
}

impl RunSummary {
    /// The lines ORB-SLAM2's examples print at the end.
    pub fn report(&self) -> String {
        format!(
            "frames: {} (tracked {}, lost {}, before the mask settled {})\nmedian tracking time: {:.2} ms\nmean tracking time: {:.2} ms\nmedian local mapping time: {:.2} ms per keyframe ({} keyframes)\nmasked keypoints: {:.1}%\nwritten to {}",
            self.frames,
            self.tracked,
            self.lost,
            self.unsettled,
            self.median_ms,
            self.mean_ms,
            self.local_mapping_median_ms,
            self.local_mapping_keyframes,
            100.0 * self.masked_share,
            self.out.display()
        ) + &self
            .input_warnings
            .iter()
            .chain(&self.worker_errors)
            .cloned()
            .chain(self.reset_warning())
            .map(|e| format!("\nwarning: {e}"))
            .collect::<String>()
    }

    fn reset_warning(&self) -> Option<String> {
        let first = self.resets.first()?;
        Some(format!(
            "tracking was lost and the map reset {} time(s), first at stamp {first:.6}; the \
             poses before a reset are kept, and the new map starts at the last tracked pose",
            self.resets.len()
        ))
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

/// The online rectification of a stereo run, built once from the settings.
struct OnlineRectification {
    rectifier: Rectifier,
    /// Raw (and rectified) image size, `LEFT.width` x `LEFT.height`.
    width: u32,
    height: u32,
}

impl OnlineRectification {
    /// `None` unless the settings carry `LEFT.*` / `RIGHT.*`; checks that `Camera.*` is
    /// `LEFT.P` (the tracker's camera is the rectified one) and that both cameras share
    /// one size.
    fn from_settings(settings: &Settings, path: &Path) -> Result<Option<Self>, RunError> {
        let Some(rect) = &settings.rectification else {
            return Ok(None);
        };
        let invalid = |message: String| RunError::Input {
            path: path.to_path_buf(),
            message,
        };
        let c = &settings.camera;
        let p = &rect.left.p;
        // P = [fx 0 cx tx; 0 fy cy ty; 0 0 1 0], row-major.
        for (key, camera, rectified) in [
            ("fx", c.fx, p[0]),
            ("fy", c.fy, p[5]),
            ("cx", c.cx, p[2]),
            ("cy", c.cy, p[6]),
        ] {
            if (camera - rectified).abs() > RECTIFIED_CAMERA_TOLERANCE_PX {
                return Err(invalid(format!(
                    "Camera.{key} = {camera} differs from LEFT.P's {key} = {rectified}: with \
                     online rectification Camera.* must be the rectified camera (LEFT.P)"
                )));
            }
        }
        let (l, r) = (&rect.left, &rect.right);
        if (l.width, l.height) != (r.width, r.height) {
            return Err(invalid(format!(
                "LEFT is {}x{} but RIGHT is {}x{}: both cameras must have one size",
                l.width, l.height, r.width, r.height
            )));
        }
        let rectifier =
            Rectifier::new(l, r).map_err(|e| invalid(format!("rectification maps: {e}")))?;
        Ok(Some(OnlineRectification {
            rectifier,
            width: l.width,
            height: l.height,
        }))
    }

    /// Replaces the raw pair of `f` by the rectified one (the colour image becomes the
    /// rectified grey, replicated: EuRoC's cameras are grey).
    fn apply(&self, f: &mut Frame, record: &FrameRecord) -> Result<(), RunError> {
        let input = |path: &Path, message: String| RunError::Input {
            path: path.to_path_buf(),
            message,
        };
        let right_path = record.right.as_deref().unwrap_or(&record.image);
        let right = f
            .right
            .as_ref()
            .ok_or_else(|| input(&record.image, "stereo frame without a right image".into()))?;
        for (path, image) in [(&*record.image, &f.gray), (right_path, right)] {
            if image.dimensions() != (self.width, self.height) {
                return Err(input(
                    path,
                    format!(
                        "raw image is {}x{} but the settings say LEFT.width x LEFT.height = {}x{}",
                        image.width(),
                        image.height(),
                        self.width,
                        self.height
                    ),
                ));
            }
        }
        let (left, right) = self
            .rectifier
            .rectify(&f.gray, right)
            .map_err(|e| input(&record.image, format!("rectification: {e}")))?;
        f.gray = left;
        f.right = Some(right);
        f.rgb = DynamicImage::ImageLuma8(f.gray.clone()).into_rgb8();
        Ok(())
    }
}

/// Loads one frame, rectifies it when the run does, and checks its sizes against the
/// settings.
fn load(
    frame: &FrameRecord,
    settings: &Settings,
    rectification: Option<&OnlineRectification>,
) -> Result<Frame, RunError> {
    let mut f = frame.load(settings.depth_map_factor)?;
    if let Some(r) = rectification {
        r.apply(&mut f, frame)?;
    }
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
    resets: Vec<f64>,
    was_ok: bool,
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
            Sensor::Monocular => self
                .system
                .track_mono(input.gray.as_raw(), mask, input.stamp)?,
        };
        match r.state {
            TrackingState::Ok => self.tracked += 1,
            _ => self.lost += 1,
        }
        // The core answers a reset's frame with "no images yet".
        if r.state == TrackingState::NoImagesYet && self.was_ok {
            self.resets.push(input.stamp);
        }
        self.was_ok = match r.state {
            TrackingState::Ok => true,
            TrackingState::NoImagesYet | TrackingState::NotInitialized => false,
            _ => self.was_ok,
        };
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

/// The format of `CameraTrajectory.txt`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CameraFormat {
    /// What [`System::save_all`] writes for the sensor (RGB-D TUM, stereo KITTI).
    Sensor,
    /// TUM with stamps in seconds, as ORB-SLAM2's `stereo_euroc` writes.
    Tum,
}

fn run_sequence(
    settings_path: &Path,
    seq: Sequence,
    sensor: Sensor,
    camera_format: CameraFormat,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let settings = Settings::load(settings_path)?;
    let kind = match sensor {
        Sensor::Rgbd => SensorKind::Rgbd,
        Sensor::Stereo => SensorKind::Stereo,
        Sensor::Monocular => SensorKind::Mono,
    };
    settings.validate_for(kind, settings_path)?;
    let rectification = match sensor {
        Sensor::Stereo => OnlineRectification::from_settings(&settings, settings_path)?,
        Sensor::Rgbd | Sensor::Monocular => None,
    };
    let variant = opts.motion.variant;
    let mut removal: Option<MotionRemoval> = if variant == Variant::Off {
        None
    } else {
        let depth = match sensor {
            Sensor::Rgbd => DepthSource::Given,
            Sensor::Stereo => DepthSource::Stereo {
                bf: settings.camera.bf,
            },
            // The monocular default: the epipolar residual (exact for any rigid scene,
            // where the homography holds only for rotation or a plane).
            Sensor::Monocular => DepthSource::Monocular(MonoResidual::Epipolar),
        };
        Some(opts.motion.build(
            Intrinsics::from_settings(&settings),
            depth,
            settings.camera.fps,
        )?)
    };
    let vocabulary = Vocabulary::from_arg(opts.vocabulary.as_deref()).map_err(SlamError::from)?;
    let config = SlamConfig {
        loop_closing: opts.loop_closing,
        ..SlamConfig::from_settings(&settings, sensor, opts.deterministic)
    };
    let system = System::new(config, vocabulary)?;
    let mut runner = Runner {
        system,
        settings,
        sensor,
        realtime: opts.realtime,
        masked_share_sum: 0.0,
        tracked: 0,
        lost: 0,
        resets: Vec::new(),
        was_ok: false,
    };
    let frames: Vec<&FrameRecord> = seq
        .frames
        .iter()
        .take(opts.max_frames.unwrap_or(usize::MAX))
        .collect();
    let stamps: Vec<f64> = frames.iter().map(|f| f.stamp).collect();
    let input_warnings = seq.stamp_warnings(frames.len());

    let mut unsettled = 0usize;
    let result = (|| -> Result<(), RunError> {
        let mut done = 0usize;
        match removal.take() {
            None => {
                for (i, frame) in frames.iter().enumerate() {
                    let input = load(frame, &runner.settings, rectification.as_ref())?;
                    runner.track(&input, &[], stamps.get(i + 1).copied())?;
                }
                Ok(())
            }
            // Masks are made in their own thread, one frame ahead of tracking.
            Some(r) => {
                let settings = runner.settings.clone();
                let inputs = frames
                    .iter()
                    .map(|f| load(f, &settings, rectification.as_ref()));
                let settle = opts.motion.settle;
                process_stream(r, inputs, |out: MaskOutput| {
                    done += 1;
                    if settle && !out.settled {
                        unsettled += 1;
                        return Ok(());
                    }
                    runner.track(&out.frame, &out.mask, stamps.get(done).copied())
                })
            }
        }
    })();
    // Saved on every path: a failing frame still leaves the trajectory so far.
    let saved = runner
        .system
        .save_all(&opts.out)
        .and_then(|()| match camera_format {
            CameraFormat::Sensor => Ok(()),
            // Rewritten in place of the sensor's default format.
            CameraFormat::Tum => runner
                .system
                .save_trajectory_tum(&opts.out.join(CAMERA_TRAJECTORY)),
        });
    result?;
    saved?;

    let ms: Vec<f64> = runner.system.stats().iter().map(|s| s.ms).collect();
    let (median_ms, mean_ms) = median_mean(&ms);
    let n = ms.len();
    let lm = runner.system.local_mapping_ms();
    Ok(RunSummary {
        frames: n + unsettled,
        tracked: runner.tracked,
        lost: runner.lost,
        median_ms,
        mean_ms,
        local_mapping_median_ms: median_mean(&lm).0,
        local_mapping_keyframes: lm.len(),
        masked_share: if n > 0 {
            runner.masked_share_sum / n as f64
        } else {
            0.0
        },
        out: opts.out.clone(),
        worker_errors: runner.system.worker_errors(),
        input_warnings,
        resets: runner.resets,
        unsettled,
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
    run_sequence(settings, seq, Sensor::Rgbd, CameraFormat::Sensor, opts)
}

/// An RGB-D TUM sequence without an associations file: rgb.txt and depth.txt are
/// associated as TUM's associate.py does.
pub fn run_rgbd_tum_lists(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::tum::open_rgbd(sequence)?;
    run_sequence(settings, seq, Sensor::Rgbd, CameraFormat::Sensor, opts)
}

/// `stereo_kitti SETTINGS SEQUENCE`.
pub fn run_stereo_kitti(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::kitti::open_stereo(sequence)?;
    run_sequence(settings, seq, Sensor::Stereo, CameraFormat::Sensor, opts)
}

/// `stereo_euroc SETTINGS LEFT_DIR RIGHT_DIR TIMES`: raw pairs `LEFT_DIR/<ns>.png`,
/// `RIGHT_DIR/<ns>.png` for each nanosecond stamp in `times`, rectified online when the
/// settings carry `LEFT.*` / `RIGHT.*`; `CameraTrajectory.txt` in TUM format (seconds).
pub fn run_stereo_euroc(
    settings: &Path,
    left: &Path,
    right: &Path,
    times: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::euroc::open_stereo_folders(left, right, times)?;
    run_sequence(settings, seq, Sensor::Stereo, CameraFormat::Tum, opts)
}

/// A EuRoC sequence in its own (ASL `mav0/`) layout, otherwise as [`run_stereo_euroc`].
pub fn run_stereo_euroc_asl(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::euroc::open_stereo(sequence)?;
    run_sequence(settings, seq, Sensor::Stereo, CameraFormat::Tum, opts)
}

/// `mono_tum SETTINGS SEQUENCE`: the colour images of `SEQUENCE/rgb.txt`.
pub fn run_mono_tum(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::tum::open_mono(sequence)?;
    run_sequence(settings, seq, Sensor::Monocular, CameraFormat::Sensor, opts)
}

/// `mono_kitti SETTINGS SEQUENCE`: the left images (`image_0/`) and `times.txt`.
pub fn run_mono_kitti(
    settings: &Path,
    sequence: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let seq = dataset::kitti::open_mono(sequence)?;
    run_sequence(settings, seq, Sensor::Monocular, CameraFormat::Sensor, opts)
}

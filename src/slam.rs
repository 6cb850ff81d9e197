//! The safe Rust face of the C++ core: a [`System`] that tracks RGB-D, stereo or
//! monocular frames
//! (with an optional motion mask per frame), keeps per-frame statistics, and writes
//! ORB-SLAM2's trajectory files and `stats.json`.
//!
//! The core itself (tracking, local mapping, bundle adjustment on Ceres) lives in
//! `cpp/`; this module only converts: [`crate::settings::Settings`] into the bridge's
//! plain config, slices in, poses out as [`crate::trajectory::Pose`]. The dataset loop
//! that drives it is [`run`].

pub mod run;
pub mod vocabulary;

pub use vocabulary::{Vocabulary, VocabularyError};

use std::path::{Path, PathBuf};
use std::time::Instant;

use cxx::UniquePtr;
use nalgebra::{Matrix3, Matrix4, Translation3};
use serde::Serialize;

use crate::bridge::features::ffi::{CameraConfig, OrbConfig};
use crate::bridge::system::ffi as sys;
use crate::settings::Settings;
use crate::trajectory::{Pose, Trajectory, TrajectoryError};

#[derive(Debug, thiserror::Error)]
pub enum SlamError {
    #[error("SLAM core: {0}")]
    Core(String),
    #[error("{what}: expected {expected} values for a {width}x{height} frame, got {got}")]
    Size {
        what: &'static str,
        expected: usize,
        got: usize,
        width: u32,
        height: u32,
    },
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error(transparent)]
    Vocabulary(#[from] VocabularyError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl From<cxx::Exception> for SlamError {
    fn from(e: cxx::Exception) -> Self {
        SlamError::Core(e.what().to_string())
    }
}

/// Which input the system tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    Rgbd,
    Stereo,
    /// No depth: the map's scale is the initial map's (median depth 1), so a
    /// trajectory is only comparable after a Sim(3) alignment.
    Monocular,
}

impl Sensor {
    fn to_core(self) -> sys::SystemSensor {
        match self {
            Sensor::Rgbd => sys::SystemSensor::Rgbd,
            Sensor::Stereo => sys::SystemSensor::Stereo,
            Sensor::Monocular => sys::SystemSensor::Monocular,
        }
    }
}

/// ORB-SLAM2's tracking states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingState {
    NotReady,
    NoImagesYet,
    NotInitialized,
    Ok,
    Lost,
}

impl TrackingState {
    fn from_core(state: i32) -> Self {
        // The core's enum: -1 not ready, 0 no images yet, 1 not initialised, 2 OK, 3 lost.
        match state {
            0 => TrackingState::NoImagesYet,
            1 => TrackingState::NotInitialized,
            2 => TrackingState::Ok,
            3 => TrackingState::Lost,
            _ => TrackingState::NotReady,
        }
    }
}

/// Everything the core is built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamConfig {
    pub sensor: Sensor,
    pub camera: CameraConfig,
    pub orb: OrbConfig,
    /// Fixed seeds and local mapping in lockstep: two runs give identical files.
    pub deterministic: bool,
    /// Loop detection and correction (relocalisation works either way).
    pub loop_closing: bool,
}

impl SlamConfig {
    /// The core's config from an ORB-SLAM2 settings file's contents.
    pub fn from_settings(settings: &Settings, sensor: Sensor, deterministic: bool) -> Self {
        let c = &settings.camera;
        let o = &settings.orb;
        SlamConfig {
            sensor,
            camera: CameraConfig {
                fx: c.fx,
                fy: c.fy,
                cx: c.cx,
                cy: c.cy,
                k1: c.k1,
                k2: c.k2,
                p1: c.p1,
                p2: c.p2,
                k3: c.k3,
                width: c.width,
                height: c.height,
                bf: c.bf,
                th_depth: settings.th_depth,
                fps: c.fps,
            },
            orb: OrbConfig {
                n_features: o.n_features,
                scale_factor: o.scale_factor as f32,
                n_levels: o.n_levels,
                ini_th_fast: o.ini_th_fast,
                min_th_fast: o.min_th_fast,
            },
            deterministic,
            loop_closing: true,
        }
    }
}

/// What tracking made of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackResult {
    pub state: TrackingState,
    /// World-to-camera pose (meaningful when `state` is `Ok`).
    pub pose_cw: Pose,
    pub keypoints: u32,
    /// Keypoints under the motion mask (kept out of tracking and mapping).
    pub masked: u32,
    /// Map points tracked in the local map after pose optimisation.
    pub inliers: u32,
    /// The frame became a keyframe.
    pub keyframe: bool,
    /// Map points culled because the mask showed a mover carrying them away.
    pub moving_culled: u32,
    /// Wall time of the call, milliseconds.
    pub ms: f64,
}

impl TrackResult {
    /// Camera-to-world pose when tracked.
    pub fn pose_wc(&self) -> Option<Pose> {
        (self.state == TrackingState::Ok).then(|| self.pose_cw.inverse())
    }
}

/// One line of `stats.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameStats {
    pub stamp: f64,
    pub state: TrackingState,
    pub keypoints: u32,
    pub masked: u32,
    pub inliers: u32,
    pub keyframe: bool,
    pub moving_culled: u32,
    pub ms: f64,
}

/// The ORB-SLAM2 system: tracking here, local mapping in its own thread (or in
/// lockstep when deterministic).
pub struct System {
    inner: UniquePtr<sys::SlamSystem>,
    config: SlamConfig,
    stats: Vec<FrameStats>,
}

fn pose_from_row_major(m: &[f64; 16]) -> Pose {
    let m = Matrix4::from_row_slice(m);
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let q = crate::trajectory::quaternion_from_matrix(&r);
    Pose::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), q)
}

impl System {
    pub fn new(config: SlamConfig, vocabulary: Vocabulary) -> Result<Self, SlamError> {
        let inner = sys::new_system(
            &sys::SystemConfig {
                camera: config.camera,
                orb: config.orb,
                sensor: config.sensor.to_core(),
                deterministic: config.deterministic,
                loop_closing: config.loop_closing,
            },
            vocabulary.into_inner(),
        )?;
        Ok(System {
            inner,
            config,
            stats: Vec::new(),
        })
    }

    pub fn config(&self) -> &SlamConfig {
        &self.config
    }

    fn check(&self, what: &'static str, got: usize, allow_empty: bool) -> Result<(), SlamError> {
        let (width, height) = (self.config.camera.width, self.config.camera.height);
        let expected = width as usize * height as usize;
        if got == expected || (allow_empty && got == 0) {
            Ok(())
        } else {
            Err(SlamError::Size {
                what,
                expected,
                got,
                width,
                height,
            })
        }
    }

    fn record(&mut self, out: sys::TrackOutput, stamp: f64, start: Instant) -> TrackResult {
        let r = TrackResult {
            state: TrackingState::from_core(out.state),
            pose_cw: pose_from_row_major(&out.tcw),
            keypoints: out.keypoints,
            masked: out.masked,
            inliers: out.inliers,
            keyframe: out.keyframe,
            moving_culled: out.moving_culled,
            ms: start.elapsed().as_secs_f64() * 1e3,
        };
        self.stats.push(FrameStats {
            stamp,
            state: r.state,
            keypoints: r.keypoints,
            masked: r.masked,
            inliers: r.inliers,
            keyframe: r.keyframe,
            moving_culled: r.moving_culled,
            ms: r.ms,
        });
        r
    }

    /// Tracks an RGB-D frame: grey image, depth in metres (0 = none) and a mask
    /// (empty slice = none; non-zero = moving), all `width * height`.
    pub fn track_rgbd(
        &mut self,
        gray: &[u8],
        depth_m: &[f32],
        mask: &[u8],
        stamp: f64,
    ) -> Result<TrackResult, SlamError> {
        self.check("image", gray.len(), false)?;
        self.check("depth", depth_m.len(), false)?;
        self.check("mask", mask.len(), true)?;
        let start = Instant::now();
        let out = self
            .inner
            .pin_mut()
            .track_rgbd(gray, depth_m, mask, stamp)?;
        Ok(self.record(out, stamp, start))
    }

    /// Tracks a rectified stereo pair; the mask is on the left image.
    pub fn track_stereo(
        &mut self,
        left: &[u8],
        right: &[u8],
        mask: &[u8],
        stamp: f64,
    ) -> Result<TrackResult, SlamError> {
        self.check("left image", left.len(), false)?;
        self.check("right image", right.len(), false)?;
        self.check("mask", mask.len(), true)?;
        let start = Instant::now();
        let out = self
            .inner
            .pin_mut()
            .track_stereo(left, right, mask, stamp)?;
        Ok(self.record(out, stamp, start))
    }

    /// Tracks a monocular grey image with its mask (empty slice = none).
    pub fn track_mono(
        &mut self,
        gray: &[u8],
        mask: &[u8],
        stamp: f64,
    ) -> Result<TrackResult, SlamError> {
        self.check("image", gray.len(), false)?;
        self.check("mask", mask.len(), true)?;
        let start = Instant::now();
        let out = self.inner.pin_mut().track_mono(gray, mask, stamp)?;
        Ok(self.record(out, stamp, start))
    }

    pub fn stats(&self) -> &[FrameStats] {
        &self.stats
    }

    /// Stops local mapping and loop closing (idempotent). Trajectories read afterwards
    /// are final.
    pub fn shutdown(&mut self) -> Result<(), SlamError> {
        Ok(self.inner.pin_mut().shutdown()?)
    }

    /// Local mapping's wall time per keyframe processed so far (ms), in processing order.
    pub fn local_mapping_ms(&self) -> Vec<f64> {
        self.inner
            .local_mapping_work()
            .into_iter()
            .map(|w| f64::from(w.ms))
            .collect()
    }

    /// Exceptions the core's worker threads caught and survived ("worker: step:
    /// message"); empty on a clean run. `stats.json` holds them too.
    pub fn worker_errors(&mut self) -> Vec<String> {
        self.inner.pin_mut().worker_errors()
    }

    /// Tracked frames only, through their reference keyframes (TUM semantics).
    pub fn camera_trajectory(&mut self) -> Trajectory {
        let mut t = Trajectory::default();
        for p in self.inner.pin_mut().camera_trajectory() {
            if !p.lost {
                t.push(p.stamp, pose_from_row_major(&p.twc));
            }
        }
        t
    }

    /// One pose per input frame; a lost frame repeats the last tracked pose (KITTI).
    pub fn camera_trajectory_all_frames(&mut self) -> Trajectory {
        let mut t = Trajectory::default();
        for p in self.inner.pin_mut().camera_trajectory() {
            t.push(p.stamp, pose_from_row_major(&p.twc));
        }
        t
    }

    pub fn keyframe_trajectory(&mut self) -> Trajectory {
        let mut t = Trajectory::default();
        for p in self.inner.pin_mut().keyframe_trajectory() {
            t.push(p.stamp, pose_from_row_major(&p.twc));
        }
        t
    }

    pub fn save_trajectory_tum(&mut self, path: &Path) -> Result<(), SlamError> {
        Ok(self.camera_trajectory().write_tum(path)?)
    }

    pub fn save_trajectory_kitti(&mut self, path: &Path) -> Result<(), SlamError> {
        Ok(self.camera_trajectory_all_frames().write_kitti(path)?)
    }

    pub fn save_keyframe_trajectory_tum(&mut self, path: &Path) -> Result<(), SlamError> {
        Ok(self.keyframe_trajectory().write_tum(path)?)
    }

    /// The loops the core has closed so far.
    pub fn loop_closures(&mut self) -> Vec<LoopClosure> {
        self.inner
            .pin_mut()
            .loop_closures()
            .into_iter()
            .map(|l| LoopClosure {
                stamp: l.stamp,
                loop_stamp: l.loop_stamp,
                keyframe: l.keyframe,
                loop_keyframe: l.loop_keyframe,
                matches: l.matches,
            })
            .collect()
    }

    /// `stats.json`: `{"frames": [one object per frame], "loops": [one per closed loop],
    /// "worker_error_count": n, "worker_errors": [the first n the worker threads caught],
    /// "moving_map_points_culled": n, "local_mapping_ms": [wall time of each keyframe
    /// local mapping processed], "local_mapping_new_points": [map points each of them
    /// triangulated]}`.
    pub fn save_stats(&mut self, path: &Path) -> Result<(), SlamError> {
        let io = |source| SlamError::Io {
            path: path.to_path_buf(),
            source,
        };
        let loops = self.loop_closures();
        let worker_errors = self.worker_errors();
        let work = self.inner.local_mapping_work();
        let stats = RunStats {
            frames: &self.stats,
            loops,
            worker_error_count: self.inner.worker_error_count(),
            worker_errors,
            moving_map_points_culled: self.stats.iter().map(|f| u64::from(f.moving_culled)).sum(),
            local_mapping_ms: work.iter().map(|w| w.ms).collect(),
            local_mapping_new_points: work.iter().map(|w| w.new_points).collect(),
        };
        let text = serde_json::to_string_pretty(&stats).map_err(|e| io(e.into()))?;
        std::fs::write(path, text + "\n").map_err(io)
    }

    /// Shuts down and writes ORB-SLAM2's files into `dir`: `CameraTrajectory.txt` (TUM
    /// for RGB-D and monocular, KITTI for stereo), `KeyFrameTrajectory.txt` (TUM, what
    /// ORB-SLAM2's monocular examples write) and `stats.json`.
    pub fn save_all(&mut self, dir: &Path) -> Result<(), SlamError> {
        // A failed shutdown still leaves a map to write out; its error comes after.
        let shutdown = self.shutdown();
        std::fs::create_dir_all(dir).map_err(|source| SlamError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let camera = dir.join(CAMERA_TRAJECTORY);
        match self.config.sensor {
            Sensor::Rgbd | Sensor::Monocular => self.save_trajectory_tum(&camera)?,
            Sensor::Stereo => self.save_trajectory_kitti(&camera)?,
        }
        self.save_keyframe_trajectory_tum(&dir.join(KEYFRAME_TRAJECTORY))?;
        self.save_stats(&dir.join(STATS))?;
        shutdown
    }
}

/// A closed loop as `stats.json` lists it: the stamps (and keyframe ids) of the keyframe
/// that closed it and of the one it matched, and the map points matched between them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopClosure {
    pub stamp: f64,
    pub loop_stamp: f64,
    pub keyframe: i64,
    pub loop_keyframe: i64,
    pub matches: u32,
}

#[derive(Serialize)]
struct RunStats<'a> {
    frames: &'a [FrameStats],
    loops: Vec<LoopClosure>,
    worker_error_count: u64,
    worker_errors: Vec<String>,
    moving_map_points_culled: u64,
    local_mapping_ms: Vec<f32>,
    local_mapping_new_points: Vec<u32>,
}

/// ORB-SLAM2's output file names.
pub const CAMERA_TRAJECTORY: &str = "CameraTrajectory.txt";
pub const KEYFRAME_TRAJECTORY: &str = "KeyFrameTrajectory.txt";
pub const STATS: &str = "stats.json";

/// Median and mean of per-frame times (ms); (0, 0) for none.
pub fn median_mean(ms: &[f64]) -> (f64, f64) {
    if ms.is_empty() {
        return (0.0, 0.0);
    }
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v.iter().sum::<f64>() / v.len() as f64)
}

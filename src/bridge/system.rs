//! Bridge to the C++ `System` (tracking + local mapping). Plain data across, nothing
//! else: the safe face is [`crate::slam`].

#[cxx::bridge(namespace = "sfgslam::bridge")]
pub mod ffi {
    /// The input a system tracks (ORB-SLAM2's numbering).
    #[derive(Debug)]
    enum SystemSensor {
        Monocular = 0,
        Stereo = 1,
        Rgbd = 2,
    }

    /// Everything the core needs to start: camera, ORB extractor, sensor, threading.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct SystemConfig {
        camera: CameraConfig,
        orb: OrbConfig,
        sensor: SystemSensor,
        /// Fixed seeds and local mapping in lockstep with tracking.
        deterministic: bool,
        /// Loop detection and correction (relocalisation works either way).
        loop_closing: bool,
    }

    /// What tracking made of one frame. `state` is ORB-SLAM2's (-1 not ready, 0 no
    /// images yet, 1 not initialised, 2 OK, 3 lost); `tcw` the row-major world-to-camera
    /// pose (valid when OK).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct TrackOutput {
        state: i32,
        tcw: [f64; 16],
        keypoints: u32,
        masked: u32,
        inliers: u32,
        keyframe: bool,
        /// Map points culled as carried by a mover in this frame.
        moving_culled: u32,
    }

    /// A closed loop: the stamps and ids of the keyframe that closed it and of the keyframe
    /// it matched, with the number of map points matched between them.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct LoopClosure {
        stamp: f64,
        loop_stamp: f64,
        keyframe: i64,
        loop_keyframe: i64,
        matches: u32,
    }

    /// What local mapping did with one keyframe: its wall time (ms) and the map points it
    /// triangulated.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct LocalMappingWork {
        ms: f32,
        new_points: u32,
    }

    /// A stamped camera-to-world pose (row-major 4x4).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct StampedPose {
        stamp: f64,
        twc: [f64; 16],
        lost: bool,
    }

    unsafe extern "C++" {
        include!("sfgslam/cpp/bridge/system.h");
        include!("sfgslam/src/bridge/features.rs.h");
        include!("sfgslam/cpp/bridge/vocab.h");

        type CameraConfig = crate::bridge::features::ffi::CameraConfig;
        type OrbConfig = crate::bridge::features::ffi::OrbConfig;
        #[namespace = "sfgslam"]
        type ORBVocabulary = crate::bridge::vocab::ffi::ORBVocabulary;

        /// The C++ `System`.
        type SlamSystem;

        fn new_system(
            config: &SystemConfig,
            vocabulary: UniquePtr<ORBVocabulary>,
        ) -> Result<UniquePtr<SlamSystem>>;
        /// Grey image, depth in metres (0 = none), mask (empty = none, non-zero = moving).
        fn track_rgbd(
            self: Pin<&mut SlamSystem>,
            gray: &[u8],
            depth: &[f32],
            mask: &[u8],
            stamp: f64,
        ) -> Result<TrackOutput>;
        /// Rectified pair; mask on the left image (empty = none).
        fn track_stereo(
            self: Pin<&mut SlamSystem>,
            left: &[u8],
            right: &[u8],
            mask: &[u8],
            stamp: f64,
        ) -> Result<TrackOutput>;
        /// Monocular grey image; mask as for the others (empty = none).
        fn track_mono(
            self: Pin<&mut SlamSystem>,
            gray: &[u8],
            mask: &[u8],
            stamp: f64,
        ) -> Result<TrackOutput>;
        /// Stops local mapping and loop closing (lockstep: runs what is queued);
        /// idempotent.
        fn shutdown(self: Pin<&mut SlamSystem>) -> Result<()>;
        /// Exceptions the worker threads caught ("worker: step: message").
        fn worker_errors(self: Pin<&mut SlamSystem>) -> Vec<String>;
        /// How many exceptions the workers caught in all (`worker_errors` keeps the first).
        fn worker_error_count(self: &SlamSystem) -> u64;
        /// Local mapping's work per keyframe processed so far, in processing order.
        fn local_mapping_work(self: &SlamSystem) -> Vec<LocalMappingWork>;
        /// One pose per input frame (lost frames repeat the last pose, flagged).
        fn camera_trajectory(self: Pin<&mut SlamSystem>) -> Vec<StampedPose>;
        /// The keyframes in the map, by id.
        fn keyframe_trajectory(self: Pin<&mut SlamSystem>) -> Vec<StampedPose>;
        /// The loops closed so far.
        fn loop_closures(self: Pin<&mut SlamSystem>) -> Vec<LoopClosure>;
    }
}

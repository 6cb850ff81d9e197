//! Bridge to the Ceres layer (`cpp/optimize/Problems.h`): motion-only BA, bundle
//! adjustment and essential-graph optimisation on plain data, so that the solvers can be
//! tested on synthetic problems without a map. Poses are world-to-camera `Tcw`, 4x4
//! row-major; an observation with `u_r < 0` is monocular.

#[cxx::bridge(namespace = "sfgslam::bridge::optim")]
pub mod ffi {
    /// Pinhole intrinsics and `bf` (stereo baseline times fx).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Camera {
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        bf: f64,
    }

    /// One 2D-3D correspondence of motion-only BA; `outlier` is read and written.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct PoseObservation {
        xw: [f64; 3],
        uv: [f64; 2],
        u_r: f64,
        inv_sigma2: f64,
        outlier: bool,
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct BaPose {
        /// Row-major 4x4 `Tcw`.
        tcw: [f64; 16],
        fixed: bool,
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct BaPoint {
        xw: [f64; 3],
        fixed: bool,
    }

    /// `outlier` is written: chi2 above threshold (or behind the camera) at the end.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct BaObservation {
        pose: usize,
        point: usize,
        uv: [f64; 2],
        u_r: f64,
        inv_sigma2: f64,
        outlier: bool,
    }

    /// `stop`: the abort flag as seen at entry (a set flag returns at once, as ORB-SLAM2).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct BaOptions {
        first_iterations: i32,
        second_iterations: i32,
        robust: bool,
        stop: bool,
    }

    /// Measured `Tij = Ti * Tj^-1` (row-major; its 3x3 block may be `s R` for Sim(3)).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct GraphEdge {
        i: usize,
        j: usize,
        tij: [f64; 16],
        weight: f64,
    }

    /// One match of loop closing's similarity refinement: each keyframe's map point in
    /// its own camera frame and the keypoints observing them; `outlier` is written.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Sim3Match {
        x1: [f64; 3],
        x2: [f64; 3],
        uv1: [f64; 2],
        uv2: [f64; 2],
        inv_sigma2_1: f64,
        inv_sigma2_2: f64,
        outlier: bool,
    }

    /// A similarity `x1 = s R x2 + t`; `r` row-major.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Similarity {
        s: f64,
        r: [f64; 9],
        t: [f64; 3],
    }

    unsafe extern "C++" {
        include!("sfgslam/cpp/bridge/optim.h");

        /// ORB-SLAM2's PoseOptimization; `tcw` (16 values) is updated, returns the inliers.
        fn optimize_pose(cam: &Camera, tcw: &mut [f64], obs: &mut [PoseObservation])
            -> Result<i32>;

        /// Bundle adjustment (local BA: 2 passes); false when stopped.
        fn bundle_adjust(
            cam: &Camera,
            poses: &mut [BaPose],
            points: &mut [BaPoint],
            obs: &mut [BaObservation],
            options: &BaOptions,
        ) -> Result<bool>;

        /// Essential graph over SE(3) (`fix_scale`) or Sim(3). For Sim(3), `scales` on
        /// entry (when it has one entry per pose) gives the initial scales; it is
        /// overwritten with the optimised ones.
        fn optimize_essential_graph(
            poses: &mut [BaPose],
            edges: &[GraphEdge],
            fix_scale: bool,
            scales: &mut Vec<f64>,
            iterations: i32,
        ) -> Result<()>;

        /// ORB-SLAM2's OptimizeSim3 (loop closing): `s12` refined on the reprojection
        /// errors in both images; returns the inliers.
        fn optimize_sim3(
            cam1: &Camera,
            cam2: &Camera,
            s12: &mut Similarity,
            matches: &mut [Sim3Match],
            fix_scale: bool,
            chi2: f64,
        ) -> Result<i32>;

        /// Largest relative error of the analytic reprojection Jacobians against finite
        /// differences over `trials` random configurations.
        fn max_jacobian_error(seed: u32, trials: i32) -> Result<f64>;
    }
}

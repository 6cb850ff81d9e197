//! Bridge to the two-view and similarity solvers (`cpp/Initializer.*`,
//! `cpp/Sim3Solver.*`) on plain slices, so they can be tested from Rust on synthetic
//! scenes before Tracking and LoopClosing use them. Matrices are row-major; `k` is
//! `[fx, fy, cx, cy]`.

// Solver entry points take their parameters one by one, as their C++ constructors do.
#[allow(clippy::too_many_arguments)]
#[cxx::bridge(namespace = "sfgslam::bridge::geometry")]
pub mod ffi {
    /// Outcome of monocular initialisation. `model`: 0 none, 1 homography,
    /// 2 fundamental (the model selected, also when reconstruction refused).
    #[derive(Debug, Clone, Default)]
    struct InitializerResult {
        initialized: bool,
        model: u8,
        /// x_cur = R21 x_ref + t21, |t21| = 1.
        rotation: [f64; 9],
        translation: [f64; 3],
        /// x, y, z per match, reference camera frame (zeros where not triangulated).
        points: Vec<f64>,
        /// One flag per match.
        triangulated: Vec<bool>,
        score_h: f64,
        score_f: f64,
        ratio_h: f64,
        usable_matches: u32,
        inliers: u32,
        best_good: u32,
        second_good: u32,
        parallax_deg: f64,
        /// Why it refused; empty on success.
        failure: String,
    }

    /// Similarity X1 = s R X2 + t between two cameras' points.
    #[derive(Debug, Clone, Default)]
    struct Sim3Result {
        found: bool,
        scale: f64,
        rotation: [f64; 9],
        translation: [f64; 3],
        /// One flag per match.
        inliers: Vec<bool>,
        n_inliers: u32,
        iterations: u32,
        max_iterations: u32,
    }

    unsafe extern "C++" {
        include!("sfgslam/cpp/bridge/geometry.h");

        /// Two-view initialisation. `ref_keys`, `cur_keys`: u, v pairs (undistorted);
        /// `ref_masked` / `cur_masked`: one byte per keypoint (non-zero = masked) or
        /// empty; `matches`: (reference index, current index) pairs.
        fn initialize(
            ref_keys: &[f32],
            cur_keys: &[f32],
            ref_masked: &[u8],
            cur_masked: &[u8],
            matches: &[u32],
            k: [f64; 4],
            sigma: f64,
            iterations: i32,
            seed: u64,
        ) -> Result<InitializerResult>;

        /// Sim3 RANSAC until a model with `min_inliers` is found or the budget is spent.
        /// `points1`, `points2`: x, y, z triples in each camera's frame; `sigma2_1`,
        /// `sigma2_2`: one level sigma^2 per match in each image.
        fn solve_sim3(
            points1: &[f64],
            points2: &[f64],
            sigma2_1: &[f64],
            sigma2_2: &[f64],
            k1: [f64; 4],
            k2: [f64; 4],
            fix_scale: bool,
            probability: f64,
            min_inliers: i32,
            max_iterations: i32,
            seed: u64,
        ) -> Result<Sim3Result>;
    }
}

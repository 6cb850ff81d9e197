//! Essential-graph optimisation (ORB-SLAM2's OptimizeEssentialGraph on Ceres): a ring of
//! poses whose odometry drifted, closed by one loop edge, must spread the loop error
//! along the ring (SE(3)), and undo a scale drift (Sim(3)).

mod optimize_synth;

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use optimize_synth::*;
use sfgslam::bridge::optim::ffi::{optimize_essential_graph, BaPose, GraphEdge};

const RING: usize = 24;
const RADIUS: f64 = 3.0;
const ITERATIONS: i32 = 20; // ORB-SLAM2

/// Ground truth: cameras on a circle, each looking along the tangent.
fn ring() -> Vec<Isometry3<f64>> {
    (0..RING)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / RING as f64;
            let center = Vector3::new(RADIUS * a.cos(), 0.0, RADIUS * a.sin());
            // Camera z along the tangent, y down: a rotation about world y.
            let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -a);
            Isometry3::from_parts(Translation3::from(center), rot).inverse()
        })
        .collect()
}

fn edge(i: usize, j: usize, tij: Matrix4<f64>) -> GraphEdge {
    let mut a = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            a[r * 4 + c] = tij[(r, c)];
        }
    }
    GraphEdge {
        i,
        j,
        tij: a,
        weight: 1.0,
    }
}

/// Odometry edges k -> k+1 measured with a constant bias (and the translation scaled by
/// `scale_drift`^k), the initial poses chained from them, and the loop edge
/// (RING-1, 0) measured from the truth; `loop_scale` is the loop's Sim(3) scale.
fn drifted(truth: &[Isometry3<f64>], scale_drift: f64) -> (Vec<BaPose>, Vec<GraphEdge>, f64) {
    let bias = Isometry3::from_parts(
        Translation3::new(0.005, -0.002, 0.02),
        UnitQuaternion::from_euler_angles(0.002, 0.012, -0.003),
    );
    let mut poses = vec![truth[0]];
    let mut edges = Vec::new();
    let mut sigma = 1.0;
    for k in 0..RING - 1 {
        let mut rel = truth[k] * truth[k + 1].inverse() * bias;
        rel.translation.vector *= sigma;
        let next = rel.inverse() * poses[k];
        poses.push(next);
        edges.push(edge(k, k + 1, rel.to_homogeneous()));
        sigma *= scale_drift;
    }
    // The loop keyframe sees its map at the drifted scale sigma: as a similarity its true
    // pose is (sigma R, sigma t); the loop edge relates it to keyframe 0.
    let last = truth[RING - 1].to_homogeneous();
    let mut s_last = last;
    for r in 0..3 {
        for c in 0..4 {
            s_last[(r, c)] *= sigma;
        }
    }
    let s0_inv = truth[0].inverse().to_homogeneous();
    edges.push(edge(RING - 1, 0, s_last * s0_inv));
    let ba = poses
        .iter()
        .enumerate()
        .map(|(k, p)| BaPose {
            tcw: to_row_major(p),
            fixed: k == 0,
        })
        .collect();
    (ba, edges, sigma)
}

fn errors(poses: &[BaPose], truth: &[Isometry3<f64>]) -> Vec<f64> {
    poses
        .iter()
        .zip(truth)
        .map(|(p, t)| pose_error(t, &from_row_major(&p.tcw)).1)
        .collect()
}

/// Translation (m) of `meas^-1 * Ti * Tj^-1`, how far an edge is from being satisfied.
fn edge_residual(poses: &[BaPose], e: &GraphEdge) -> f64 {
    let ti = from_row_major(&poses[e.i].tcw);
    let tj = from_row_major(&poses[e.j].tcw);
    let m = from_row_major(&e.tij);
    (m.inverse() * ti * tj.inverse()).translation.vector.norm()
}

#[test]
fn se3_graph_spreads_the_loop_error_along_the_ring() {
    let truth = ring();
    let (mut poses, edges, _) = drifted(&truth, 1.0);
    let start = poses.clone();
    let mut scales = Vec::new();
    optimize_essential_graph(&mut poses, &edges, true, &mut scales, ITERATIONS).unwrap();
    let worst = |e: Vec<f64>| e.into_iter().fold(0.0, f64::max);
    let (before, after) = (worst(errors(&start, &truth)), worst(errors(&poses, &truth)));
    let loop_edge = edges.last().unwrap();
    let (loop_before, loop_after) = (
        edge_residual(&start, loop_edge),
        edge_residual(&poses, loop_edge),
    );
    let odometry: Vec<f64> = edges[..RING - 1]
        .iter()
        .map(|e| edge_residual(&poses, e))
        .collect();
    eprintln!("error vs truth {before:.3} -> {after:.3}, loop edge {loop_before:.3} -> {loop_after:.4}, odometry {odometry:.4?}");
    // All the drift sits in the loop edge before; after, every edge carries a share.
    assert!(loop_before > 0.5, "{loop_before}");
    assert!(edges[..RING - 1]
        .iter()
        .all(|e| edge_residual(&start, e) < 1e-9));
    assert!(loop_after < 0.1 * loop_before, "{loop_after}");
    let (lo, hi) = (
        odometry.iter().cloned().fold(f64::MAX, f64::min),
        odometry.iter().cloned().fold(0.0, f64::max),
    );
    assert!(lo > 1e-4 && hi < 5.0 * lo, "{odometry:?}");
    assert!(after < 0.5 * before, "{after} vs {before}");
    // The anchor stays bitwise where it was; SE(3) writes no scales.
    assert_eq!(poses[0], start[0]);
    assert!(scales.is_empty());
}

#[test]
fn sim3_graph_corrects_a_scale_drift() {
    let truth = ring();
    let (start, edges, sigma) = drifted(&truth, 0.98);
    let mut se3 = start.clone();
    optimize_essential_graph(&mut se3, &edges, true, &mut Vec::new(), ITERATIONS).unwrap();
    let mut sim3 = start.clone();
    let mut scales = Vec::new();
    optimize_essential_graph(&mut sim3, &edges, false, &mut scales, ITERATIONS).unwrap();
    let worst = |e: Vec<f64>| e.into_iter().fold(0.0, f64::max);
    let (e0, e_se3, e_sim3) = (
        worst(errors(&start, &truth)),
        worst(errors(&se3, &truth)),
        worst(errors(&sim3, &truth)),
    );
    eprintln!("drifted {e0:.3} se3 {e_se3:.3} sim3 {e_sim3:.3}, scales {scales:.3?}");
    assert!(e_sim3 < 0.5 * e_se3, "{e_sim3} vs {e_se3}");
    assert_eq!(scales.len(), RING);
    assert_eq!(scales[0], 1.0);
    assert!(
        (scales[RING - 1] - sigma).abs() < 0.1 * (1.0 - sigma),
        "{scales:?} {sigma}"
    );
}

#[test]
fn a_bad_edge_is_an_error() {
    let truth = ring();
    let (mut poses, mut edges, _) = drifted(&truth, 1.0);
    edges[3].j = RING;
    let e = optimize_essential_graph(&mut poses, &edges, true, &mut Vec::new(), ITERATIONS)
        .unwrap_err();
    assert!(e.what().contains("edge 3"), "{}", e.what());
}

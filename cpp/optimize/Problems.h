// Ceres problems of the core, on plain data (no Frame / KeyFrame / MapPoint here):
// the domain layer (cpp/Optimizer.*) copies its objects into these structs, calls a
// solver, and writes the results back. Keeping Ceres behind this header means one
// place knows about Ceres, and the solvers can be tested on synthetic data alone.
//
// Conventions: poses are world-to-camera Tcw (4x4, rotation + translation); a stereo
// or RGB-D observation has uR >= 0 (the right / virtual-right u coordinate) and is
// residualised over (u, v, uR); a monocular one has uR < 0 and uses (u, v).
#pragma once

#include <atomic>
#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sfgslam::optimize {

struct Pinhole {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double bf = 0;  // stereo baseline times fx (Camera.bf)
};

// Chi-square thresholds at 95% (ORB-SLAM2): 2 dof for (u, v), 3 dof for (u, v, uR).
constexpr double kChi2Mono = 5.991;
constexpr double kChi2Stereo = 7.815;

// One 2D-3D correspondence of motion-only BA.
struct PoseObservation {
  Eigen::Vector3d Xw;      // map point, world frame (held fixed)
  Eigen::Vector2d uv;      // undistorted keypoint
  double uR = -1;          // right coordinate, < 0 for monocular
  double invSigma2 = 1;    // 1 / sigma^2 of the keypoint's pyramid level
  bool outlier = false;    // in: initial flag; out: final classification
};

// Motion-only BA as ORB-SLAM2's PoseOptimization: 4 rounds of 10 LM iterations,
// Huber loss with delta = sqrt(chi2), observations above chi2 switched off for the
// next round (and back on if they fall under it). Returns the number of inliers;
// Tcw is updated in place. Observations flagged outlier on entry start switched off.
// Throws std::invalid_argument on non-finite input or a non-rotation in Tcw.
int OptimizePose(const Pinhole& cam, Eigen::Matrix4d& Tcw, std::vector<PoseObservation>& obs);

struct BAPose {
  Eigen::Matrix4d Tcw = Eigen::Matrix4d::Identity();
  bool fixed = false;
};
struct BAPoint {
  Eigen::Vector3d Xw = Eigen::Vector3d::Zero();
  bool fixed = false;
};
struct BAObservation {
  std::size_t pose = 0;   // index into poses
  std::size_t point = 0;  // index into points
  Eigen::Vector2d uv;
  double uR = -1;
  double invSigma2 = 1;
  bool outlier = false;   // out: chi2 above threshold after the last pass
                          // (or the point behind the camera); ignored on input
};

struct BAOptions {
  int firstIterations = 5;   // ORB-SLAM2 local BA: 5 iterations,
  int secondIterations = 10; // drop outliers, then 10 more
  bool robust = true;        // Huber on the first pass
  const std::atomic<bool>* stop = nullptr;  // polled between passes (and by a Ceres callback)
};

// Bundle adjustment over poses and points; fixed entries are held constant. Used for
// local BA (ORB-SLAM2's LocalBundleAdjustment: the local keyframes free, the others
// that see the points fixed) and for global BA. Observations whose chi2 exceeds the
// threshold after the first pass are excluded from the second pass and flagged.
// Returns false when stopped early (a flag already set on entry returns at once).
// Throws std::invalid_argument on an index out of range or non-finite input.
bool BundleAdjust(const Pinhole& cam, std::vector<BAPose>& poses, std::vector<BAPoint>& points,
                  std::vector<BAObservation>& obs, const BAOptions& options);

// Pose-graph (essential graph) edge: the measured relative transform Tij = Ti * Tj^-1
// (Tcw convention), weighted by the number of shared observations or 1.
// For Sim(3) the 3x3 block of Tij may be s * R (a loop edge's similarity; s = cbrt(det)).
// ORB-SLAM2 uses unit information for every edge: weight 1 reproduces it.
struct GraphEdge {
  std::size_t i = 0, j = 0;
  Eigen::Matrix4d Tij = Eigen::Matrix4d::Identity();
  double weight = 1;
};

// Essential-graph optimisation over SE(3) (stereo / RGB-D: scale fixed) or Sim(3)
// (monocular: per-pose scale free, scales written to `scales`). Poses with fixed = true
// (the loop keyframe's anchor) are held constant. 20 iterations as ORB-SLAM2.
// Sim(3): when *scales holds one entry per pose on entry, those are the initial scales
// (the loop-corrected keyframes' Sim3 scale s, with Tcw = [R | t/s]); otherwise 1. On
// return Tcw = [R | t/s] and (*scales)[i] = s, as ORB-SLAM2 writes corrected poses back.
// Throws std::invalid_argument on an edge out of range or a non-rigid pose.
void OptimizeEssentialGraph(std::vector<BAPose>& poses, const std::vector<GraphEdge>& edges,
                            bool fixScale, std::vector<double>* scales, int iterations = 20);

// One match of loop closing's similarity refinement: a map point of each keyframe in
// that keyframe's camera frame (held fixed) and the keypoints that observe them.
struct Sim3Match {
  Eigen::Vector3d X1, X2;
  Eigen::Vector2d uv1, uv2;
  double invSigma2_1 = 1, invSigma2_2 = 1;
  bool outlier = false;  // out: above chi2 in either image after the last pass
};

// ORB-SLAM2's OptimizeSim3: the similarity S12 (x1 = s R x2 + t) refined on the
// reprojection errors in both keyframes (S12 X2 in image 1, S12^-1 X1 in image 2), Huber
// with delta = sqrt(chi2); 5 iterations, matches above chi2 in either image dropped, then
// 10 more (5 when none was dropped). s stays as given when fixScale. Returns the number
// of inliers. Throws std::invalid_argument on non-finite input.
int OptimizeSim3(const Pinhole& cam1, const Pinhole& cam2, double& s, Eigen::Matrix3d& R,
                 Eigen::Vector3d& t, std::vector<Sim3Match>& matches, bool fixScale,
                 double chi2);

}  // namespace sfgslam::optimize

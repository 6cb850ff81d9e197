// Similarity between two keyframes from matched map points (ORB-SLAM2's Sim3Solver, used
// by LoopClosing; written here from the published algorithm). Plain data: each match is
// a 3D point in camera 1's frame and one in camera 2's frame, with the sigma^2 of the
// keypoint's pyramid level in each image. The model is T12 = [s R12 | t12]:
// X1 = s R12 X2 + t12.
//
// Minimal sets of 3 matches give T12 in closed form (Horn 1987, unit quaternions); a
// model is scored by reprojecting each point into the other image, which is what a loop
// closure must get right (3D errors grow with depth, pixel errors do not).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>

namespace sfgslam {

class Sim3Solver {
 public:
  // x' = s R x + t. The algebra loop closing and its searches need lives here, once.
  struct Sim3 {
    double s = 1.0;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();

    // A rigid pose (s = 1).
    static Sim3 FromPose(const Eigen::Matrix4d& T) {
      return {1.0, T.block<3, 3>(0, 0), T.block<3, 1>(0, 3)};
    }
    Eigen::Vector3d Map(const Eigen::Vector3d& x) const { return s * (R * x) + t; }
    // (*this) after b: x -> this(b(x)).
    Sim3 operator*(const Sim3& b) const { return {s * b.s, R * b.R, s * (R * b.t) + t}; }
    Sim3 Inverse() const {
      const Eigen::Matrix3d Rt = R.transpose();
      return {1.0 / s, Rt, -(Rt * t) / s};
    }
    // The rigid pose ORB-SLAM2 writes back for a corrected similarity: [R | t / s].
    Eigen::Matrix4d ToPose() const {
      Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
      T.block<3, 3>(0, 0) = R;
      T.block<3, 1>(0, 3) = t / s;
      return T;
    }
    // [s R | t] as a 4x4 matrix (the essential graph's measurements).
    Eigen::Matrix4d ToMatrix() const {
      Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
      T.block<3, 3>(0, 0) = s * R;
      T.block<3, 1>(0, 3) = t;
      return T;
    }
  };

  // `X1[i]`, `X2[i]` are match i's point in camera 1 and camera 2 coordinates;
  // `sigma2First[i]`, `sigma2Second[i]` the level sigma^2 (scaleFactor^(2 octave)) of its
  // keypoint in each image. `fixScale` (stereo, RGB-D) forces s = 1. Throws
  // std::invalid_argument when the lengths differ or K or a sigma^2 is not valid.
  Sim3Solver(std::vector<Eigen::Vector3d> X1, std::vector<Eigen::Vector3d> X2,
             const std::vector<double>& sigma2First, const std::vector<double>& sigma2Second,
             const Eigen::Matrix3d& K1, const Eigen::Matrix3d& K2, bool fixScale,
             uint64_t seed = 0);

  // RANSAC stopping rule: the iteration count for `probability` assuming an inlier ratio
  // of minInliers / N, capped at maxIterations. Defaults are LoopClosing's.
  void SetRansacParameters(double probability = 0.99, int minInliers = 20,
                           int maxIterations = 300);

  // Runs up to `nIterations` more iterations (LoopClosing interleaves candidates, 5 at a
  // time). Returns true as soon as a model reaches minInliers (ORB-SLAM2 asks for strictly
  // more; we read "minimum" literally), with that model refitted to
  // all its inliers in `model`, `inliers` (one flag per match) and `nInliers`. `noMore`
  // becomes true when the budget is spent or there are fewer matches than minInliers.
  bool Iterate(int nIterations, bool& noMore, std::vector<bool>& inliers, int& nInliers,
               Sim3& model);

  // Iterate until a model is found or the budget is spent.
  bool Find(std::vector<bool>& inliers, int& nInliers, Sim3& model);

  int IterationsDone() const { return iterations_; }
  int MaxIterations() const { return maxIterations_; }

  // Closed-form least-squares T12 with X1 ~ s R X2 + t over the given matches (Horn's
  // quaternion method; scale as the 1-D least squares given R). Exposed for refinement.
  static Sim3 ComputeSim3(const std::vector<Eigen::Vector3d>& X1,
                          const std::vector<Eigen::Vector3d>& X2, bool fixScale);

 private:
  int CheckInliers(const Sim3& T12, std::vector<bool>& inliers) const;

  std::vector<Eigen::Vector3d> X1_, X2_;
  std::vector<Eigen::Vector2d> uv1_, uv2_;  // projections of X1 in image 1, X2 in image 2
  std::vector<bool> projectable_;           // both in front of their camera
  std::vector<double> maxError1_, maxError2_;
  Eigen::Matrix3d K1_, K2_;
  bool fixScale_;
  std::mt19937_64 rng_;

  int minInliers_ = 0;
  int maxIterations_ = 0;
  int iterations_ = 0;
  int bestInliers_ = 0;
};

}  // namespace sfgslam

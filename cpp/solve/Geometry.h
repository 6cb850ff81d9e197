// Multiple-view helpers shared by the two-view initialiser, the Sim3 solver and (later)
// LocalMapping's triangulation of new map points. Plain Eigen / OpenCV points only.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

namespace sfgslam::solve {

// Pinhole intrinsics [fx 0 cx; 0 fy cy; 0 0 1]; throws std::invalid_argument when a focal
// length is not finite and positive or a principal point is not finite.
Eigen::Matrix3d CameraMatrix(double fx, double fy, double cx, double cy);

// Checks that K is a pinhole matrix with positive focal lengths (throws otherwise): every
// solver divides by fx and fy.
void CheckCameraMatrix(const Eigen::Matrix3d& K, const char* what);

// Moves the points to zero mean and unit mean absolute deviation per axis (ORB-SLAM2's
// normalisation before the DLT / 8-point solvers; Hartley 1997 shows why the DLT needs
// it). Returns T with normalised = T * [x y 1]^T.
Eigen::Matrix3d Normalize(const std::vector<cv::Point2f>& points,
                          std::vector<Eigen::Vector2d>& normalized);

// Linear (DLT) triangulation of one correspondence from two 3x4 projection matrices.
// Returns false when the solution is at infinity or not finite.
bool Triangulate(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2,
                 const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix<double, 3, 4>& P2,
                 Eigen::Vector3d& X);

// Pinhole projection of a camera-frame point; false when it is not in front of the camera.
bool Project(const Eigen::Matrix3d& K, const Eigen::Vector3d& Xc, Eigen::Vector2d& uv);

}  // namespace sfgslam::solve

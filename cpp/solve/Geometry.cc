#include "solve/Geometry.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/SVD>

namespace sfgslam::solve {

Eigen::Matrix3d CameraMatrix(double fx, double fy, double cx, double cy) {
  Eigen::Matrix3d K;
  K << fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0;
  CheckCameraMatrix(K, "camera");
  return K;
}

void CheckCameraMatrix(const Eigen::Matrix3d& K, const char* what) {
  const bool finite = K.allFinite();
  if (!finite || !(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) {
    throw std::invalid_argument(std::string(what) +
                                ": intrinsics need finite values and fx, fy > 0");
  }
}

Eigen::Matrix3d Normalize(const std::vector<cv::Point2f>& points,
                          std::vector<Eigen::Vector2d>& normalized) {
  const size_t n = points.size();
  normalized.resize(n);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += Eigen::Vector2d(p.x, p.y);
  if (n > 0) mean /= static_cast<double>(n);
  Eigen::Vector2d dev = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < n; ++i) {
    normalized[i] = Eigen::Vector2d(points[i].x, points[i].y) - mean;
    dev += normalized[i].cwiseAbs();
  }
  if (n > 0) dev /= static_cast<double>(n);
  // Coincident points (zero deviation) keep unit scale rather than dividing by zero.
  const double sx = dev.x() > 0.0 ? 1.0 / dev.x() : 1.0;
  const double sy = dev.y() > 0.0 ? 1.0 / dev.y() : 1.0;
  for (auto& p : normalized) p = Eigen::Vector2d(p.x() * sx, p.y() * sy);
  Eigen::Matrix3d T;
  T << sx, 0.0, -mean.x() * sx, 0.0, sy, -mean.y() * sy, 0.0, 0.0, 1.0;
  return T;
}

bool Triangulate(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2,
                 const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix<double, 3, 4>& P2,
                 Eigen::Vector3d& X) {
  // Each view gives two rows of A X = 0 (x cross P X = 0); X is A's null vector.
  Eigen::Matrix4d A;
  A.row(0) = x1.x() * P1.row(2) - P1.row(0);
  A.row(1) = x1.y() * P1.row(2) - P1.row(1);
  A.row(2) = x2.x() * P2.row(2) - P2.row(0);
  A.row(3) = x2.y() * P2.row(2) - P2.row(1);
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (h(3) == 0.0) return false;
  X = h.head<3>() / h(3);
  return X.allFinite();
}

bool Project(const Eigen::Matrix3d& K, const Eigen::Vector3d& Xc, Eigen::Vector2d& uv) {
  if (!(Xc.z() > 0.0)) return false;
  const double inv_z = 1.0 / Xc.z();
  uv = Eigen::Vector2d(K(0, 0) * Xc.x() * inv_z + K(0, 2), K(1, 1) * Xc.y() * inv_z + K(1, 2));
  return true;
}

}  // namespace sfgslam::solve

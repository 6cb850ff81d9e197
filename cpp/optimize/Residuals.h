// Cost functions of the Ceres problems, with analytic Jacobians.
//
// Why analytic: motion-only BA runs on every frame (4 solves over ~600 observations) and
// local BA on every keyframe; automatic differentiation with 10-dimensional jets costs
// several times more per residual than the closed-form derivative of a pinhole
// projection, which is what keeps pose optimisation in the millisecond range.
//
// Pose parameter block (7 doubles): [qx qy qz qw tx ty tz], the unit quaternion of Rcw in
// Eigen's coefficient order followed by tcw, so that Xc = R(q) Xw + t. The Jacobians below
// are with respect to these ambient coordinates; Ceres multiplies them by the manifold's
// PlusJacobian (EigenQuaternionManifold x Euclidean<3>) to get the 6-dof tangent Jacobian.
//
// Information matrix invSigma2 * I (ORB-SLAM2) is applied as a sqrt(invSigma2) scaling of
// the residual, so that the squared norm Ceres sees is the g2o chi2.
#pragma once

#include <cmath>

#include <Eigen/Core>
#include <ceres/sized_cost_function.h>

#include "optimize/Problems.h"

namespace sfgslam::optimize {

constexpr int kPoseSize = 7;  // quaternion (4) + translation (3)

// Xc = R(q) X + t for a unit quaternion q = (v, w), written as
// X + 2w (v x X) + 2 v x (v x X), and its derivative with respect to (v, w) (3x4, columns
// qx qy qz qw). Valid on the unit sphere, which is where Ceres evaluates it; the manifold
// Jacobian projects away the radial direction.
struct RigidTransform {
  Eigen::Vector3d Xc;
  Eigen::Matrix3d R;                      // dXc/dX
  Eigen::Matrix<double, 3, 4> dXc_dq;     // dXc/d(qx, qy, qz, qw); dXc/dt = I

  RigidTransform(const double* pose, const Eigen::Vector3d& X, bool withJacobian) {
    const Eigen::Map<const Eigen::Vector3d> v(pose);
    const double w = pose[3];
    const Eigen::Map<const Eigen::Vector3d> t(pose + 4);
    const Eigen::Vector3d vxX = v.cross(X);
    Xc = X + 2.0 * (w * vxX + v.cross(vxX)) + t;
    if (!withJacobian) return;
    R = Eigen::Quaterniond(w, v.x(), v.y(), v.z()).toRotationMatrix();
    Eigen::Matrix3d Xhat;
    Xhat << 0, -X.z(), X.y(), X.z(), 0, -X.x(), -X.y(), X.x(), 0;
    // d/dv [2w (v x X)] = -2w [X]x ; d/dv [2 (v (v.X) - X (v.v))] = 2 ((v.X) I + v X^T - 2 X v^T)
    dXc_dq.leftCols<3>() = -2.0 * w * Xhat +
                           2.0 * (v.dot(X) * Eigen::Matrix3d::Identity() + v * X.transpose() -
                                  2.0 * X * v.transpose());
    dXc_dq.col(3) = 2.0 * vxX;
  }
};

// Projection (u, v) or (u, v, uR) of a camera-frame point and its 3x3 Jacobian (the first
// two rows for monocular). uR = u - bf / z is the stereo / RGB-D virtual right coordinate.
template <int kRows>
struct Projection {
  Eigen::Matrix<double, kRows, 1> value;
  Eigen::Matrix<double, kRows, 3> dXc;

  Projection(const Pinhole& cam, const Eigen::Vector3d& Xc) {
    const double invz = 1.0 / Xc.z();
    const double invz2 = invz * invz;
    value(0) = cam.fx * Xc.x() * invz + cam.cx;
    value(1) = cam.fy * Xc.y() * invz + cam.cy;
    dXc.row(0) << cam.fx * invz, 0, -cam.fx * Xc.x() * invz2;
    dXc.row(1) << 0, cam.fy * invz, -cam.fy * Xc.y() * invz2;
    if constexpr (kRows == 3) {
      value(2) = value(0) - cam.bf * invz;
      dXc.row(2) = dXc.row(0);
      dXc(2, 2) += cam.bf * invz2;
    }
  }
};

// A reprojection residual that can be switched off between solver passes (ORB-SLAM2's
// edge level 1): a disabled residual is zero with zero Jacobian, so the problem does not
// have to be rebuilt for each round of outlier rejection.
template <int kRows>
struct Measurement {
  Eigen::Matrix<double, kRows, 1> z;  // (u, v) or (u, v, uR)
  double sqrtInfo = 1;
  bool enabled = true;

  Measurement(const Eigen::Vector2d& uv, double uR, double invSigma2)
      : sqrtInfo(std::sqrt(invSigma2)) {
    z.template head<2>() = uv;
    if constexpr (kRows == 3) z(2) = uR;
  }
};

// Motion-only BA: the map point is a constant, the pose is the only parameter block.
template <int kRows>
class PoseOnlyReprojection final : public ceres::SizedCostFunction<kRows, kPoseSize>,
                                   public Measurement<kRows> {
 public:
  PoseOnlyReprojection(const Pinhole& cam, const Eigen::Vector3d& Xw, const Eigen::Vector2d& uv,
                       double uR, double invSigma2)
      : Measurement<kRows>(uv, uR, invSigma2), cam_(cam), Xw_(Xw) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::Map<Eigen::Matrix<double, kRows, 1>> r(residuals);
    const bool wantJ = jacobians != nullptr && jacobians[0] != nullptr;
    if (!this->enabled) {
      r.setZero();
      if (wantJ) Eigen::Map<Eigen::Matrix<double, kRows, kPoseSize>>(jacobians[0]).setZero();
      return true;
    }
    const RigidTransform T(parameters[0], Xw_, wantJ);
    const Projection<kRows> p(cam_, T.Xc);
    r = this->sqrtInfo * (p.value - this->z);
    if (wantJ) {
      Eigen::Map<Eigen::Matrix<double, kRows, kPoseSize, Eigen::RowMajor>> J(jacobians[0]);
      J.template leftCols<4>() = this->sqrtInfo * p.dXc * T.dXc_dq;
      J.template rightCols<3>() = this->sqrtInfo * p.dXc;
    }
    return true;
  }

  // Unrobust chi2 at a pose and whether the point lies in front of the camera.
  double Chi2(const double* pose, bool* depthPositive = nullptr) const {
    const RigidTransform T(pose, Xw_, false);
    if (depthPositive) *depthPositive = T.Xc.z() > 0;
    const Projection<kRows> p(cam_, T.Xc);
    return this->sqrtInfo * this->sqrtInfo * (p.value - this->z).squaredNorm();
  }

 private:
  Pinhole cam_;
  Eigen::Vector3d Xw_;
};

// Full BA: pose (7) and map point (3) are both parameter blocks.
template <int kRows>
class Reprojection final : public ceres::SizedCostFunction<kRows, kPoseSize, 3>,
                           public Measurement<kRows> {
 public:
  Reprojection(const Pinhole& cam, const Eigen::Vector2d& uv, double uR, double invSigma2)
      : Measurement<kRows>(uv, uR, invSigma2), cam_(cam) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::Map<Eigen::Matrix<double, kRows, 1>> r(residuals);
    const bool wantPose = jacobians != nullptr && jacobians[0] != nullptr;
    const bool wantPoint = jacobians != nullptr && jacobians[1] != nullptr;
    if (!this->enabled) {
      r.setZero();
      if (wantPose) Eigen::Map<Eigen::Matrix<double, kRows, kPoseSize>>(jacobians[0]).setZero();
      if (wantPoint) Eigen::Map<Eigen::Matrix<double, kRows, 3>>(jacobians[1]).setZero();
      return true;
    }
    const Eigen::Map<const Eigen::Vector3d> Xw(parameters[1]);
    const RigidTransform T(parameters[0], Xw, wantPose || wantPoint);
    const Projection<kRows> p(cam_, T.Xc);
    r = this->sqrtInfo * (p.value - this->z);
    if (wantPose) {
      Eigen::Map<Eigen::Matrix<double, kRows, kPoseSize, Eigen::RowMajor>> J(jacobians[0]);
      J.template leftCols<4>() = this->sqrtInfo * p.dXc * T.dXc_dq;
      J.template rightCols<3>() = this->sqrtInfo * p.dXc;
    }
    if (wantPoint) {
      Eigen::Map<Eigen::Matrix<double, kRows, 3, Eigen::RowMajor>> J(jacobians[1]);
      J = this->sqrtInfo * p.dXc * T.R;
    }
    return true;
  }

  double Chi2(const double* pose, const double* point, bool* depthPositive) const {
    const RigidTransform T(pose, Eigen::Map<const Eigen::Vector3d>(point), false);
    *depthPositive = T.Xc.z() > 0;
    const Projection<kRows> p(cam_, T.Xc);
    return this->sqrtInfo * this->sqrtInfo * (p.value - this->z).squaredNorm();
  }

 private:
  Pinhole cam_;
};

// Largest relative difference between the analytic Jacobians above (in the tangent space)
// and central finite differences, over random poses, points and observations drawn from
// `seed`: the tests' evidence that the hand-written derivatives are right.
double MaxJacobianRelativeError(unsigned seed, int trials);

}  // namespace sfgslam::optimize

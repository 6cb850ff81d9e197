#include "optimize/CeresCommon.h"

#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>
#include <ceres/product_manifold.h>
#include <glog/logging.h>

namespace sfgslam::optimize {

namespace {
// |R^T R - I| and |det R - 1| above this mean the caller did not pass a rotation; float
// round-off of poses stored as cv::Mat CV_32F stays far below it.
constexpr double kRotationTolerance = 1e-4;
}  // namespace

void SilenceCeresLogging() {
  static std::once_flag once;
  std::call_once(once, [] { FLAGS_minloglevel = google::GLOG_ERROR; });
}

PoseBlock PackPose(const Eigen::Matrix4d& Tcw, const char* what) {
  if (!Tcw.allFinite()) throw std::invalid_argument(std::string(what) + ": pose is not finite");
  const Eigen::Matrix3d R = Tcw.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > kRotationTolerance ||
      std::abs(R.determinant() - 1.0) > kRotationTolerance) {
    throw std::invalid_argument(std::string(what) + ": rotation block is not a rotation");
  }
  const Eigen::Quaterniond q = Eigen::Quaterniond(R).normalized();
  return {q.x(), q.y(), q.z(), q.w(), Tcw(0, 3), Tcw(1, 3), Tcw(2, 3)};
}

Eigen::Matrix4d UnpackPose(const PoseBlock& p) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::Quaterniond(p[3], p[0], p[1], p[2]).normalized().toRotationMatrix();
  T.topRightCorner<3, 1>() << p[4], p[5], p[6];
  return T;
}

std::unique_ptr<ceres::Manifold> MakePoseManifold() {
  return std::make_unique<ceres::ProductManifold<ceres::EigenQuaternionManifold,
                                                 ceres::EuclideanManifold<3>>>();
}

ceres::Solver::Options DeterministicOptions(int maxIterations) {
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  o.max_num_iterations = maxIterations;
  o.num_threads = 1;
  o.minimizer_progress_to_stdout = false;
  o.logging_type = ceres::SILENT;
  return o;
}

ceres::CallbackReturnType StopCallback::operator()(const ceres::IterationSummary&) {
  return Requested() ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
}

}  // namespace sfgslam::optimize

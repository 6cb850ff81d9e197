// What every solver of this layer shares: glog silenced once, the pose manifold, the
// conversions between a 4x4 Tcw and the 7-double pose block, and deterministic options.
#pragma once

#include <array>
#include <atomic>
#include <memory>

#include <Eigen/Core>
#include <ceres/iteration_callback.h>
#include <ceres/manifold.h>
#include <ceres/solver.h>

namespace sfgslam::optimize {

using PoseBlock = std::array<double, 7>;  // [qx qy qz qw tx ty tz], see Residuals.h

// Ceres logs through glog; a library must not print solver chatter on a user's terminal.
// Raises glog's minimum level to ERROR once per process (does not initialise glog, so a
// host that does so itself is unaffected).
void SilenceCeresLogging();

// Throws std::invalid_argument when the rotation block of Tcw is not a rotation (which
// would silently be projected to one) or an entry is not finite.
PoseBlock PackPose(const Eigen::Matrix4d& Tcw, const char* what);
Eigen::Matrix4d UnpackPose(const PoseBlock& pose);

// SO(3) x R^3 on the 7-double block: Ceres' EigenQuaternionManifold for the rotation.
std::unique_ptr<ceres::Manifold> MakePoseManifold();

// Levenberg-Marquardt, one thread, silent: the same answer on every run.
ceres::Solver::Options DeterministicOptions(int maxIterations);

// Ends a solve (keeping the current estimate, as g2o's force-stop flag does) when the
// polled flag becomes true. The flag is written by another thread (ORB-SLAM2's
// "abort BA" request, a plain bool there: a data race ThreadSanitizer reports), hence
// an atomic.
class StopCallback final : public ceres::IterationCallback {
 public:
  explicit StopCallback(const std::atomic<bool>* stop) : stop_(stop) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override;
  bool Requested() const { return stop_ != nullptr && stop_->load(std::memory_order_relaxed); }

 private:
  const std::atomic<bool>* stop_;
};

}  // namespace sfgslam::optimize

// Bundle adjustment over keyframe poses and map points: ORB-SLAM2's
// LocalBundleAdjustment (and, with one pass, GlobalBundleAdjustemnt) on Ceres.
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <ceres/loss_function.h>
#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include "optimize/CeresCommon.h"
#include "optimize/Problems.h"
#include "optimize/Residuals.h"

namespace sfgslam::optimize {

namespace {

// Up to this many free poses the Schur complement (6 x poses square) is small enough that
// a dense Cholesky beats the sparse one (local BA has ~10-20 keyframes); global BA over a
// whole map goes sparse.
constexpr int kMaxPosesForDenseSchur = 50;

// One residual block of the problem, mono (u, v) or stereo (u, v, uR).
struct Edge {
  Reprojection<2>* mono = nullptr;
  Reprojection<3>* stereo = nullptr;

  void Enable(bool on) {
    if (mono) mono->enabled = on;
    if (stereo) stereo->enabled = on;
  }
  bool Enabled() const { return mono ? mono->enabled : stereo->enabled; }
  // ORB-SLAM2's outlier test: chi2 above the 95% threshold or the point behind the camera.
  bool IsOutlier(const double* pose, const double* point) const {
    bool depthPositive = false;
    const double chi2 = mono ? mono->Chi2(pose, point, &depthPositive)
                             : stereo->Chi2(pose, point, &depthPositive);
    // Written so that a NaN chi2 (a point on the camera centre) counts as an outlier.
    return !(chi2 <= (mono ? kChi2Mono : kChi2Stereo)) || !depthPositive;
  }
};

void Validate(const std::vector<BAPose>& poses, const std::vector<BAPoint>& points,
              const std::vector<BAObservation>& obs) {
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].Xw.allFinite()) {
      throw std::invalid_argument("BundleAdjust: point " + std::to_string(i) + " is not finite");
    }
  }
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const BAObservation& o = obs[i];
    if (o.pose >= poses.size() || o.point >= points.size()) {
      throw std::invalid_argument("BundleAdjust: observation " + std::to_string(i) +
                                  " refers to pose " + std::to_string(o.pose) + " / point " +
                                  std::to_string(o.point) + " out of range (" +
                                  std::to_string(poses.size()) + " poses, " +
                                  std::to_string(points.size()) + " points)");
    }
    if (!o.uv.allFinite() || !(o.invSigma2 > 0)) {
      throw std::invalid_argument("BundleAdjust: observation " + std::to_string(i) +
                                  " is not finite or has invSigma2 <= 0");
    }
  }
}

// Schur elimination of the points when both kinds of blocks are free; a plain sparse
// Cholesky when one kind is all constant (the elimination would have nothing on one side).
void ChooseLinearSolver(ceres::Solver::Options& options, int freePoses, int freePoints,
                        const std::shared_ptr<ceres::ParameterBlockOrdering>& ordering) {
  if (freePoses == 0 || freePoints == 0) {
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    options.linear_solver_ordering = nullptr;
  } else {
    options.linear_solver_type =
        freePoses <= kMaxPosesForDenseSchur ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
    options.linear_solver_ordering = ordering;
  }
}

}  // namespace

bool BundleAdjust(const Pinhole& cam, std::vector<BAPose>& poses, std::vector<BAPoint>& points,
                  std::vector<BAObservation>& obs, const BAOptions& opt) {
  SilenceCeresLogging();
  Validate(poses, points, obs);
  StopCallback stop(opt.stop);
  if (stop.Requested()) return false;  // ORB-SLAM2 returns before building anything

  std::vector<PoseBlock> poseBlocks(poses.size());
  std::vector<std::array<double, 3>> pointBlocks(points.size());
  std::vector<char> poseUsed(poses.size(), 0), pointUsed(points.size(), 0);
  for (const BAObservation& o : obs) {
    if (!poseUsed[o.pose]) {
      poseBlocks[o.pose] = PackPose(poses[o.pose].Tcw, "BundleAdjust");
      poseUsed[o.pose] = 1;
    }
    if (!pointUsed[o.point]) {
      const Eigen::Vector3d& X = points[o.point].Xw;
      pointBlocks[o.point] = {X.x(), X.y(), X.z()};
      pointUsed[o.point] = 1;
    }
  }

  const auto manifold = MakePoseManifold();
  ceres::LossFunctionWrapper lossMono(
      opt.robust ? new ceres::HuberLoss(std::sqrt(kChi2Mono)) : nullptr, ceres::TAKE_OWNERSHIP);
  ceres::LossFunctionWrapper lossStereo(
      opt.robust ? new ceres::HuberLoss(std::sqrt(kChi2Stereo)) : nullptr, ceres::TAKE_OWNERSHIP);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  // The blocks are built here from validated indices; Ceres' per-block checks would
  // cost ~1 us for each of tens of thousands of residuals.
  po.disable_all_safety_checks = true;
  ceres::Problem problem(po);

  std::vector<Edge> edges(obs.size());
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const BAObservation& o = obs[i];
    double* pose = poseBlocks[o.pose].data();
    double* point = pointBlocks[o.point].data();
    if (o.uR < 0) {
      edges[i].mono = new Reprojection<2>(cam, o.uv, o.uR, o.invSigma2);
      problem.AddResidualBlock(edges[i].mono, &lossMono, pose, point);
    } else {
      edges[i].stereo = new Reprojection<3>(cam, o.uv, o.uR, o.invSigma2);
      problem.AddResidualBlock(edges[i].stereo, &lossStereo, pose, point);
    }
  }

  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  int freePoses = 0, freePoints = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!poseUsed[i]) continue;
    problem.SetManifold(poseBlocks[i].data(), manifold.get());
    ordering->AddElementToGroup(poseBlocks[i].data(), 1);
    if (poses[i].fixed) {
      problem.SetParameterBlockConstant(poseBlocks[i].data());
    } else {
      ++freePoses;
    }
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!pointUsed[i]) continue;
    ordering->AddElementToGroup(pointBlocks[i].data(), 0);
    if (points[i].fixed) {
      problem.SetParameterBlockConstant(pointBlocks[i].data());
    } else {
      ++freePoints;
    }
  }

  ceres::Solver::Options options = DeterministicOptions(opt.firstIterations);
  options.callbacks.push_back(&stop);
  ChooseLinearSolver(options, freePoses, freePoints, ordering);
  ceres::Solver::Summary summary;
  if (opt.firstIterations > 0 && (freePoses > 0 || freePoints > 0)) {
    ceres::Solve(options, &problem, &summary);
  }

  const bool stopped = stop.Requested();
  if (!stopped && opt.secondIterations > 0) {
    // Second pass: outliers of the first one switched off, no robust kernel.
    std::vector<char> poseActive(poses.size(), 0), pointActive(points.size(), 0);
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const bool out = edges[i].IsOutlier(poseBlocks[obs[i].pose].data(),
                                          pointBlocks[obs[i].point].data());
      edges[i].Enable(!out);
      if (!out) poseActive[obs[i].pose] = pointActive[obs[i].point] = 1;
    }
    lossMono.Reset(nullptr, ceres::TAKE_OWNERSHIP);
    lossStereo.Reset(nullptr, ceres::TAKE_OWNERSHIP);
    // A block left without any inlier has no information: hold it where it is.
    freePoses = freePoints = 0;
    for (std::size_t i = 0; i < poses.size(); ++i) {
      if (!poseUsed[i] || poses[i].fixed) continue;
      if (poseActive[i]) {
        ++freePoses;
      } else {
        problem.SetParameterBlockConstant(poseBlocks[i].data());
      }
    }
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (!pointUsed[i] || points[i].fixed) continue;
      if (pointActive[i]) {
        ++freePoints;
      } else {
        problem.SetParameterBlockConstant(pointBlocks[i].data());
      }
    }
    options.max_num_iterations = opt.secondIterations;
    ChooseLinearSolver(options, freePoses, freePoints, ordering);
    if (freePoses > 0 || freePoints > 0) ceres::Solve(options, &problem, &summary);
  }

  // Final classification over every observation at the final estimate (the caller erases
  // the flagged ones from the map, as ORB-SLAM2 does).
  for (std::size_t i = 0; i < obs.size(); ++i) {
    obs[i].outlier =
        edges[i].IsOutlier(poseBlocks[obs[i].pose].data(), pointBlocks[obs[i].point].data());
  }
  // Fixed and unobserved entries are not written: they stay bitwise as they came.
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (poseUsed[i] && !poses[i].fixed) poses[i].Tcw = UnpackPose(poseBlocks[i]);
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (pointUsed[i] && !points[i].fixed) {
      points[i].Xw = Eigen::Vector3d(pointBlocks[i][0], pointBlocks[i][1], pointBlocks[i][2]);
    }
  }
  return !stopped;
}

}  // namespace sfgslam::optimize

// Motion-only bundle adjustment, ORB-SLAM2's Optimizer::PoseOptimization on Ceres.
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include "optimize/CeresCommon.h"
#include "optimize/Problems.h"
#include "optimize/Residuals.h"

namespace sfgslam::optimize {

namespace {

// ORB-SLAM2: 4 optimisations of 10 iterations each, classifying outliers after each one.
constexpr int kRounds = 4;
constexpr int kIterationsPerRound = 10;
// ORB-SLAM2 drops the robust kernel after classifying the third round, so the last
// round is a plain least-squares fit on the inliers.
constexpr int kLastRobustRound = 2;
// ORB-SLAM2 returns 0 without optimising below 3 correspondences, and skips the later
// rounds when the optimiser holds fewer than 10 edges (it counts all edges, inliers or
// not, so in practice the test is on the number of correspondences).
constexpr std::size_t kMinCorrespondences = 3;
constexpr std::size_t kMinEdgesForMoreRounds = 10;

}  // namespace

int OptimizePose(const Pinhole& cam, Eigen::Matrix4d& Tcw, std::vector<PoseObservation>& obs) {
  SilenceCeresLogging();
  if (obs.size() < kMinCorrespondences) return 0;
  const PoseBlock initial = PackPose(Tcw, "OptimizePose");
  PoseBlock pose = initial;

  // Declared before the problem, which refers to them without owning them.
  const auto manifold = MakePoseManifold();
  // One wrapper per observation type, so the kernel can be removed for all at once.
  ceres::LossFunctionWrapper huberMono(new ceres::HuberLoss(std::sqrt(kChi2Mono)),
                                       ceres::TAKE_OWNERSHIP);
  ceres::LossFunctionWrapper huberStereo(new ceres::HuberLoss(std::sqrt(kChi2Stereo)),
                                         ceres::TAKE_OWNERSHIP);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.disable_all_safety_checks = true;  // one parameter block, ours: nothing to check
  ceres::Problem problem(po);

  std::vector<PoseOnlyReprojection<2>*> mono(obs.size(), nullptr);
  std::vector<PoseOnlyReprojection<3>*> stereo(obs.size(), nullptr);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const PoseObservation& o = obs[i];
    if (!o.Xw.allFinite() || !o.uv.allFinite() || !(o.invSigma2 > 0)) {
      throw std::invalid_argument("OptimizePose: observation " + std::to_string(i) +
                                  " is not finite or has invSigma2 <= 0");
    }
    if (o.uR < 0) {
      mono[i] = new PoseOnlyReprojection<2>(cam, o.Xw, o.uv, o.uR, o.invSigma2);
      mono[i]->enabled = !o.outlier;
      problem.AddResidualBlock(mono[i], &huberMono, pose.data());
    } else {
      stereo[i] = new PoseOnlyReprojection<3>(cam, o.Xw, o.uv, o.uR, o.invSigma2);
      stereo[i]->enabled = !o.outlier;
      problem.AddResidualBlock(stereo[i], &huberStereo, pose.data());
    }
  }
  problem.SetManifold(pose.data(), manifold.get());

  // One 6-dof block: the normal equations are 6x6, nothing to eliminate.
  ceres::Solver::Options options = DeterministicOptions(kIterationsPerRound);
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;

  int nBad = 0;
  for (int round = 0; round < kRounds; ++round) {
    // Every round restarts from the input pose (as ORB-SLAM2): only the inlier set
    // carries over from one round to the next.
    pose = initial;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);

    nBad = 0;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const bool isMono = mono[i] != nullptr;
      const double chi2 = isMono ? mono[i]->Chi2(pose.data()) : stereo[i]->Chi2(pose.data());
      // NaN (a point on the camera centre) counts as an outlier.
      const bool bad = !(chi2 <= (isMono ? kChi2Mono : kChi2Stereo));
      obs[i].outlier = bad;
      if (isMono) {
        mono[i]->enabled = !bad;
      } else {
        stereo[i]->enabled = !bad;
      }
      nBad += bad ? 1 : 0;
    }
    if (round == kLastRobustRound) {
      huberMono.Reset(nullptr, ceres::TAKE_OWNERSHIP);
      huberStereo.Reset(nullptr, ceres::TAKE_OWNERSHIP);
    }
    if (obs.size() < kMinEdgesForMoreRounds) break;
  }

  Tcw = UnpackPose(pose);
  return static_cast<int>(obs.size()) - nBad;
}

}  // namespace sfgslam::optimize

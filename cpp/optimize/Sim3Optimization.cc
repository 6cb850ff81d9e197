// Loop closing's similarity refinement, ORB-SLAM2's Optimizer::OptimizeSim3 on Ceres.
//
// Why on reprojection errors rather than a closed-form refit in 3D: the camera-frame
// points of RGB-D and stereo keyframes carry depth noise that grows with the square of
// the depth, and a 3D fit weighs a far point's depth error like a near one's. Measured on
// the `loop` preset (600 frames), the 3D refit put the corrected keyframe 5-46 cm from its
// true pose (drift before the loop: about 2 cm), which global BA then had to undo.
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <ceres/autodiff_cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include "optimize/CeresCommon.h"
#include "optimize/Problems.h"

namespace sfgslam::optimize {

namespace {

// ORB-SLAM2's OptimizeSim3: 5 iterations, outliers out, then 10 more (5 when none).
constexpr int kFirstIterations = 5;
constexpr int kMoreIterationsAfterOutliers = 10;
constexpr int kMoreIterationsClean = 5;

// One image's reprojection of the other keyframe's point under the similarity.
// forward: s R X + t into image 1; backward: (1/s) R^T (X - t) into image 2.
template <bool kForward>
struct SimilarityReprojection {
  Eigen::Vector3d X;
  Eigen::Vector2d uv;
  Pinhole cam;
  double sqrtInfo = 1;

  template <typename T>
  bool operator()(const T* q, const T* t, const T* logS, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> Q(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> tv(t);
    const T s = ceres::exp(logS[0]);
    const Eigen::Matrix<T, 3, 1> Xt = X.cast<T>();
    Eigen::Matrix<T, 3, 1> P;
    if constexpr (kForward) {
      P = s * (Q * Xt) + tv;
    } else {
      P = (Q.conjugate() * (Xt - tv)) / s;
    }
    const T invZ = T(1.0) / P.z();
    r[0] = T(sqrtInfo) * (T(cam.fx) * P.x() * invZ + T(cam.cx) - T(uv.x()));
    r[1] = T(sqrtInfo) * (T(cam.fy) * P.y() * invZ + T(cam.cy) - T(uv.y()));
    return true;
  }
};

template <bool kForward>
double Chi2(const Pinhole& cam, const Eigen::Vector3d& X, const Eigen::Vector2d& uv,
            double invSigma2, double s, const Eigen::Quaterniond& q, const Eigen::Vector3d& t) {
  const Eigen::Vector3d P = kForward ? Eigen::Vector3d(s * (q * X) + t)
                                     : Eigen::Vector3d((q.conjugate() * (X - t)) / s);
  if (!(P.z() > 0)) return std::numeric_limits<double>::infinity();
  const double du = cam.fx * P.x() / P.z() + cam.cx - uv.x();
  const double dv = cam.fy * P.y() / P.z() + cam.cy - uv.y();
  return (du * du + dv * dv) * invSigma2;
}

// Solves over the matches not flagged outlier; returns nothing, updates q, t, logS.
void Solve(const Pinhole& cam1, const Pinhole& cam2, Eigen::Quaterniond& q, Eigen::Vector3d& t,
           double& logS, const std::vector<Sim3Match>& matches, bool fixScale, double chi2,
           int iterations) {
  ceres::EigenQuaternionManifold quaternion;
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  double* qd = q.coeffs().data();
  int blocks = 0;
  for (const Sim3Match& m : matches) {
    if (m.outlier) continue;
    using Fwd = SimilarityReprojection<true>;
    using Bwd = SimilarityReprojection<false>;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Fwd, 2, 4, 3, 1>(
                                 new Fwd{m.X2, m.uv1, cam1, std::sqrt(m.invSigma2_1)}),
                             new ceres::HuberLoss(std::sqrt(chi2)), qd, t.data(), &logS);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Bwd, 2, 4, 3, 1>(
                                 new Bwd{m.X1, m.uv2, cam2, std::sqrt(m.invSigma2_2)}),
                             new ceres::HuberLoss(std::sqrt(chi2)), qd, t.data(), &logS);
    blocks++;
  }
  if (blocks == 0) return;
  problem.SetManifold(qd, &quaternion);
  if (fixScale) problem.SetParameterBlockConstant(&logS);
  ceres::Solver::Options options = DeterministicOptions(iterations);
  options.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
}

}  // namespace

int OptimizeSim3(const Pinhole& cam1, const Pinhole& cam2, double& s, Eigen::Matrix3d& R,
                 Eigen::Vector3d& t, std::vector<Sim3Match>& matches, bool fixScale,
                 double chi2) {
  SilenceCeresLogging();
  if (!(s > 0) || !std::isfinite(s) || !R.allFinite() || !t.allFinite()) {
    throw std::invalid_argument("OptimizeSim3: the initial similarity is not finite");
  }
  for (std::size_t i = 0; i < matches.size(); ++i) {
    const Sim3Match& m = matches[i];
    if (!m.X1.allFinite() || !m.X2.allFinite() || !m.uv1.allFinite() || !m.uv2.allFinite() ||
        !(m.invSigma2_1 > 0) || !(m.invSigma2_2 > 0)) {
      throw std::invalid_argument("OptimizeSim3: match " + std::to_string(i) +
                                  " is not finite or has invSigma2 <= 0");
    }
  }
  Eigen::Quaterniond q(R);
  q.normalize();
  double logS = std::log(s);
  for (Sim3Match& m : matches) m.outlier = false;

  auto classify = [&]() {
    int bad = 0;
    const double sc = std::exp(logS);
    for (Sim3Match& m : matches) {
      if (m.outlier) continue;
      const double e1 = Chi2<true>(cam1, m.X2, m.uv1, m.invSigma2_1, sc, q, t);
      const double e2 = Chi2<false>(cam2, m.X1, m.uv2, m.invSigma2_2, sc, q, t);
      if (e1 > chi2 || e2 > chi2) {
        m.outlier = true;
        bad++;
      }
    }
    return bad;
  };

  Solve(cam1, cam2, q, t, logS, matches, fixScale, chi2, kFirstIterations);
  const int bad = classify();
  Solve(cam1, cam2, q, t, logS, matches, fixScale, chi2,
        bad > 0 ? kMoreIterationsAfterOutliers : kMoreIterationsClean);
  classify();

  s = std::exp(logS);
  R = q.normalized().toRotationMatrix();
  int inliers = 0;
  for (const Sim3Match& m : matches) inliers += !m.outlier;
  return inliers;
}

}  // namespace sfgslam::optimize

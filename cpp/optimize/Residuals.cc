#include "optimize/Residuals.h"

#include <algorithm>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "optimize/CeresCommon.h"

namespace sfgslam::optimize {

namespace {

// A typical camera (TUM fr1: fx ~ 517, bf 40).
constexpr Pinhole kTestCamera{517.3, 516.5, 318.6, 255.3, 40.0};
// Central differences with this tangent step are accurate to ~1e-9 relative here.
constexpr double kStep = 1e-6;

using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Tangent-space Jacobian of block `b` by central differences through the block's Plus
// (Euclidean when `manifold` is null), against the analytic one (ambient Jacobian times
// PlusJacobian); returns the largest entry difference relative to the largest entry.
double BlockError(const ceres::CostFunction& f, std::vector<std::vector<double>> params, int b,
                  const ceres::Manifold* manifold) {
  const int rows = f.num_residuals();
  const int ambient = f.parameter_block_sizes()[b];
  const int tangent = manifold ? manifold->TangentSize() : ambient;
  auto evaluate = [&](const std::vector<std::vector<double>>& p, double* r, double* J) {
    std::vector<const double*> ptrs;
    for (const auto& block : p) ptrs.push_back(block.data());
    std::vector<double*> jacobians(p.size(), nullptr);
    jacobians[b] = J;
    f.Evaluate(ptrs.data(), r, J ? jacobians.data() : nullptr);
  };
  Matrix Jambient(rows, ambient);
  std::vector<double> r(rows), rp(rows), rm(rows);
  evaluate(params, r.data(), Jambient.data());
  Matrix analytic = Jambient;
  if (manifold) {
    Matrix plusJ(ambient, tangent);
    manifold->PlusJacobian(params[b].data(), plusJ.data());
    analytic = Jambient * plusJ;
  }
  Matrix numeric(rows, tangent);
  const std::vector<double> x = params[b];
  for (int k = 0; k < tangent; ++k) {
    std::vector<double> delta(tangent, 0.0);
    for (const double sign : {1.0, -1.0}) {
      delta[k] = sign * kStep;
      if (manifold) {
        manifold->Plus(x.data(), delta.data(), params[b].data());
      } else {
        for (int i = 0; i < ambient; ++i) params[b][i] = x[i] + delta[i];
      }
      evaluate(params, sign > 0 ? rp.data() : rm.data(), nullptr);
    }
    for (int i = 0; i < rows; ++i) numeric(i, k) = (rp[i] - rm[i]) / (2 * kStep);
  }
  return (analytic - numeric).cwiseAbs().maxCoeff() / std::max(1.0, analytic.cwiseAbs().maxCoeff());
}

}  // namespace

double MaxJacobianRelativeError(unsigned seed, int trials) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const auto manifold = MakePoseManifold();
  double worst = 0;
  for (int k = 0; k < trials; ++k) {
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
    const Eigen::Vector3d t(unit(rng), unit(rng), unit(rng));
    // A point 1-5 m in front of the camera, expressed in the world frame.
    const Eigen::Vector3d Xc(unit(rng), unit(rng), 3.0 + 2.0 * unit(rng));
    const Eigen::Vector3d Xw = q.conjugate() * (Xc - t);
    const std::vector<double> pose{q.x(), q.y(), q.z(), q.w(), t.x(), t.y(), t.z()};
    const std::vector<double> point{Xw.x(), Xw.y(), Xw.z()};
    const Eigen::Vector2d uv(300 + 10 * unit(rng), 250 + 10 * unit(rng));
    const double uR = uv.x() - 15.0;
    const double invSigma2 = 1.0 / 1.44;  // pyramid level 1 at scale factor 1.2

    const PoseOnlyReprojection<2> pm(kTestCamera, Xw, uv, -1, invSigma2);
    const PoseOnlyReprojection<3> ps(kTestCamera, Xw, uv, uR, invSigma2);
    const Reprojection<2> bm(kTestCamera, uv, -1, invSigma2);
    const Reprojection<3> bs(kTestCamera, uv, uR, invSigma2);
    worst = std::max({worst, BlockError(pm, {pose}, 0, manifold.get()),
                      BlockError(ps, {pose}, 0, manifold.get()),
                      BlockError(bm, {pose, point}, 0, manifold.get()),
                      BlockError(bm, {pose, point}, 1, nullptr),
                      BlockError(bs, {pose, point}, 0, manifold.get()),
                      BlockError(bs, {pose, point}, 1, nullptr)});
  }
  return worst;
}

}  // namespace sfgslam::optimize

#include "Sim3Solver.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <numeric>
#include <string>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "solve/Geometry.h"

namespace sfgslam {

namespace {

// Three non-collinear correspondences fix a similarity.
constexpr int kSampleSize = 3;
// Chi-square 99% quantile at 2 dof: the reprojection test of ORB-SLAM2's Sim3Solver.
constexpr double kChi2Reprojection = 9.210;

}  // namespace

Sim3Solver::Sim3Solver(std::vector<Eigen::Vector3d> X1, std::vector<Eigen::Vector3d> X2,
                       const std::vector<double>& sigma2First,
                       const std::vector<double>& sigma2Second, const Eigen::Matrix3d& K1,
                       const Eigen::Matrix3d& K2, bool fixScale, uint64_t seed)
    : X1_(std::move(X1)), X2_(std::move(X2)), K1_(K1), K2_(K2), fixScale_(fixScale), rng_(seed) {
  solve::CheckCameraMatrix(K1_, "Sim3Solver camera 1");
  solve::CheckCameraMatrix(K2_, "Sim3Solver camera 2");
  const size_t n = X1_.size();
  if (X2_.size() != n || sigma2First.size() != n || sigma2Second.size() != n) {
    throw std::invalid_argument("Sim3Solver: " + std::to_string(n) + " points in camera 1, " +
                                std::to_string(X2_.size()) + " in camera 2, " +
                                std::to_string(sigma2First.size()) + " and " +
                                std::to_string(sigma2Second.size()) +
                                " sigma^2 values: all must match");
  }
  uv1_.resize(n);
  uv2_.resize(n);
  projectable_.resize(n);
  maxError1_.resize(n);
  maxError2_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    if (!(sigma2First[i] > 0.0) || !(sigma2Second[i] > 0.0) || !std::isfinite(sigma2First[i]) ||
        !std::isfinite(sigma2Second[i])) {
      throw std::invalid_argument("Sim3Solver: sigma^2 of match " + std::to_string(i) +
                                  " must be positive and finite");
    }
    maxError1_[i] = kChi2Reprojection * sigma2First[i];
    maxError2_[i] = kChi2Reprojection * sigma2Second[i];
    // A point behind its own camera cannot be checked by reprojection: never an inlier.
    projectable_[i] = X1_[i].allFinite() && X2_[i].allFinite() &&
                      solve::Project(K1_, X1_[i], uv1_[i]) && solve::Project(K2_, X2_[i], uv2_[i]);
  }
  SetRansacParameters();
}

void Sim3Solver::SetRansacParameters(double probability, int minInliers, int maxIterations) {
  if (!(probability > 0.0 && probability < 1.0) || minInliers < kSampleSize ||
      maxIterations < 1) {
    throw std::invalid_argument(
        "Sim3Solver: RANSAC needs 0 < probability < 1, minInliers >= 3 and maxIterations >= 1");
  }
  minInliers_ = minInliers;
  iterations_ = 0;
  bestInliers_ = 0;
  const int n = static_cast<int>(X1_.size());
  // Expected inlier ratio when exactly minInliers of the N matches are right.
  const double epsilon = n > 0 ? static_cast<double>(minInliers) / n : 0.0;
  int needed = maxIterations;
  if (epsilon >= 1.0) {
    needed = 1;
  } else if (epsilon > 0.0) {
    const double its = std::ceil(std::log(1.0 - probability) /
                                 std::log(1.0 - std::pow(epsilon, kSampleSize)));
    if (std::isfinite(its) && its < maxIterations) needed = std::max(1, static_cast<int>(its));
  }
  maxIterations_ = needed;
}

Sim3Solver::Sim3 Sim3Solver::ComputeSim3(const std::vector<Eigen::Vector3d>& X1,
                                         const std::vector<Eigen::Vector3d>& X2, bool fixScale) {
  const size_t n = X1.size();
  Eigen::Vector3d c1 = Eigen::Vector3d::Zero(), c2 = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    c1 += X1[i];
    c2 += X2[i];
  }
  c1 /= static_cast<double>(n);
  c2 /= static_cast<double>(n);
  // M = sum r2 r1^T over the centred points (Horn's S matrix, "left" = camera 2).
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) M += (X2[i] - c2) * (X1[i] - c1).transpose();
  const double Sxx = M(0, 0), Sxy = M(0, 1), Sxz = M(0, 2);
  const double Syx = M(1, 0), Syy = M(1, 1), Syz = M(1, 2);
  const double Szx = M(2, 0), Szy = M(2, 1), Szz = M(2, 2);
  Eigen::Matrix4d N;
  N << Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx,  //
      Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz,   //
      Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy,  //
      Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz;
  // The unit quaternion maximising sum r1 . (R r2) is N's top eigenvector.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(N);
  const Eigen::Vector4d q = eig.eigenvectors().col(3);
  Sim3 T;
  T.R = Eigen::Quaterniond(q(0), q(1), q(2), q(3)).normalized().toRotationMatrix();
  if (!fixScale) {
    double num = 0.0, den = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d r2 = T.R * (X2[i] - c2);
      num += (X1[i] - c1).dot(r2);
      den += r2.squaredNorm();
    }
    T.s = den > 0.0 ? num / den : 1.0;
  }
  T.t = c1 - T.s * T.R * c2;
  return T;
}

int Sim3Solver::CheckInliers(const Sim3& T12, std::vector<bool>& inliers) const {
  // T21 = T12^-1: X2 = (1/s) R^T (X1 - t).
  const Eigen::Matrix3d R21 = T12.R.transpose() / T12.s;
  const Eigen::Vector3d t21 = -R21 * T12.t;
  inliers.assign(X1_.size(), false);
  int count = 0;
  for (size_t i = 0; i < X1_.size(); ++i) {
    if (!projectable_[i]) continue;
    Eigen::Vector2d in1, in2;
    if (!solve::Project(K1_, T12.s * T12.R * X2_[i] + T12.t, in1)) continue;
    if (!solve::Project(K2_, R21 * X1_[i] + t21, in2)) continue;
    if ((in1 - uv1_[i]).squaredNorm() < maxError1_[i] &&
        (in2 - uv2_[i]).squaredNorm() < maxError2_[i]) {
      inliers[i] = true;
      ++count;
    }
  }
  return count;
}

bool Sim3Solver::Iterate(int nIterations, bool& noMore, std::vector<bool>& inliers,
                         int& nInliers, Sim3& model) {
  noMore = false;
  inliers.assign(X1_.size(), false);
  nInliers = 0;
  const int n = static_cast<int>(X1_.size());
  if (n < minInliers_) {
    noMore = true;
    return false;
  }
  std::vector<int> pool(n);
  std::vector<Eigen::Vector3d> s1(kSampleSize), s2(kSampleSize);
  std::vector<bool> candidate;
  for (int done = 0; done < nIterations && iterations_ < maxIterations_; ++done) {
    ++iterations_;
    std::iota(pool.begin(), pool.end(), 0);
    int remaining = n;
    for (int k = 0; k < kSampleSize; ++k) {
      std::uniform_int_distribution<int> pick(0, remaining - 1);
      const int j = pick(rng_);
      s1[k] = X1_[pool[j]];
      s2[k] = X2_[pool[j]];
      pool[j] = pool[--remaining];
    }
    const Sim3 T = ComputeSim3(s1, s2, fixScale_);
    if (!T.R.allFinite() || !T.t.allFinite() || !(T.s > 0.0)) continue;  // degenerate sample
    const int count = CheckInliers(T, candidate);
    if (count <= bestInliers_) continue;
    bestInliers_ = count;
    if (count < minInliers_) continue;
    // Refit on all inliers: the 3-point model carries its sample's noise (ORB-SLAM2
    // refines later with OptimizeSim3; a closed-form refit gives it a better start).
    model = T;
    inliers = candidate;
    nInliers = count;
    std::vector<Eigen::Vector3d> a, b;
    for (int i = 0; i < n; ++i) {
      if (!candidate[i]) continue;
      a.push_back(X1_[i]);
      b.push_back(X2_[i]);
    }
    const Sim3 refined = ComputeSim3(a, b, fixScale_);
    std::vector<bool> refinedInliers;
    if (refined.R.allFinite() && refined.t.allFinite() && refined.s > 0.0) {
      const int refinedCount = CheckInliers(refined, refinedInliers);
      if (refinedCount >= count) {
        model = refined;
        inliers = refinedInliers;
        nInliers = refinedCount;
      }
    }
    return true;
  }
  noMore = iterations_ >= maxIterations_;
  return false;
}

bool Sim3Solver::Find(std::vector<bool>& inliers, int& nInliers, Sim3& model) {
  bool noMore = false;
  while (!noMore) {
    if (Iterate(maxIterations_, noMore, inliers, nInliers, model)) return true;
  }
  return false;
}

}  // namespace sfgslam

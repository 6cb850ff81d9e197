#include "Initializer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <future>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "solve/Geometry.h"

namespace sfgslam {

namespace {

// Every RANSAC set has 8 matches: the minimum of the 8-point algorithm; ORB-SLAM2 fits
// the homography on the same 8 matches (over-determined DLT) so that both models see
// exactly the same data.
constexpr int kSetSize = 8;
// Chi-square 95% quantiles: 2 dof for a point-to-point transfer error, 1 dof for a
// point-to-epipolar-line distance (ORB-SLAM2's CheckHomography / CheckFundamental).
constexpr double kChi2TwoDof = 5.991;
constexpr double kChi2OneDof = 3.841;
// Model selection: homography when SH / (SH + SF) > 0.40 (ORB-SLAM2 paper, Sec. IV).
constexpr double kRatioHomography = 0.40;
// ORB-SLAM2's Initialize passes minParallax = 1.0 deg and minTriangulated = 50.
constexpr double kMinParallaxDeg = 1.0;
constexpr int kMinTriangulated = 50;
// The best hypothesis must triangulate at least 90% of the model's inliers.
constexpr double kMinGoodFraction = 0.9;
// F: ambiguous when another of the 4 hypotheses gets more than 70% of the best count.
constexpr double kSimilarFraction = 0.7;
// H: the runner-up of the 8 hypotheses must get fewer than 75% of the best count.
constexpr double kSecondFraction = 0.75;
// A point counts as triangulated when its rays differ by more than acos(0.99998) ~ 0.36 deg.
constexpr double kMaxCosParallax = 0.99998;
// Squared reprojection error accepted in CheckRT: (2 sigma)^2.
constexpr double kReprojectionSigmas2 = 4.0;
// The parallax reported for a hypothesis is that of its 51st most-parallax point, so a
// few points close to the cameras cannot fake a wide baseline.
constexpr size_t kParallaxRank = 50;
// Faugeras' decomposition needs distinct singular values (ratio test from ORB-SLAM2).
constexpr double kMinSingularRatio = 1.00001;
// Refits of the best RANSAC model on its inliers (our addition, see FindModel).
constexpr int kRefitRounds = 3;
constexpr double kRadToDeg = 57.29577951308232;

using Set = std::array<int, kSetSize>;

struct ModelFit {
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  double score = 0.0;
  std::vector<bool> inliers;
};

struct Hypothesis {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

struct Reconstruction {
  bool ok = false;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> points;
  std::vector<bool> triangulated;
  int bestGood = 0, secondGood = 0;
  double parallaxDeg = 0.0;
  std::string failure;
};

// The same sets feed both models; a fixed seed makes initialisation repeatable.
std::vector<Set> DrawSets(int n, int iterations, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<int> pool(n);
  std::vector<Set> sets(iterations);
  for (auto& set : sets) {
    std::iota(pool.begin(), pool.end(), 0);
    int remaining = n;
    for (int& idx : set) {
      std::uniform_int_distribution<int> pick(0, remaining - 1);
      const int j = pick(rng);
      idx = pool[j];
      pool[j] = pool[--remaining];
    }
  }
  return sets;
}

Eigen::Vector3d Homogeneous(const cv::Point2f& p) { return Eigen::Vector3d(p.x, p.y, 1.0); }

// Direct linear transform on normalised points: x2 ~ H x1, least squares over `idx`.
template <typename Indices>
Eigen::Matrix3d ComputeH21(const std::vector<Eigen::Vector2d>& n1,
                           const std::vector<Eigen::Vector2d>& n2, const Indices& idx) {
  Eigen::Matrix<double, Eigen::Dynamic, 9> A(2 * idx.size(), 9);
  int row = 0;
  for (const int i : idx) {
    const double u1 = n1[i].x(), v1 = n1[i].y(), u2 = n2[i].x(), v2 = n2[i].y();
    A.row(row++) << 0.0, 0.0, 0.0, -u1, -v1, -1.0, v2 * u1, v2 * v1, v2;
    A.row(row++) << u1, v1, 1.0, 0.0, 0.0, 0.0, -u2 * u1, -u2 * v1, -u2;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::VectorXd h = svd.matrixV().col(8);
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(h.data());
}

// Normalised 8-point algorithm with the rank-2 constraint: x2^T F x1 = 0, least squares
// over `idx`.
template <typename Indices>
Eigen::Matrix3d ComputeF21(const std::vector<Eigen::Vector2d>& n1,
                           const std::vector<Eigen::Vector2d>& n2, const Indices& idx) {
  Eigen::Matrix<double, Eigen::Dynamic, 9> A(idx.size(), 9);
  int row = 0;
  for (const int i : idx) {
    const double u1 = n1[i].x(), v1 = n1[i].y(), u2 = n2[i].x(), v2 = n2[i].y();
    A.row(row++) << u2 * u1, u2 * v1, u2, v2 * u1, v2 * v1, v2, u1, v1, 1.0;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::VectorXd f = svd.matrixV().col(8);
  const Eigen::Matrix3d F = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(f.data());
  const Eigen::JacobiSVD<Eigen::Matrix3d> rank(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d s = rank.singularValues();
  s(2) = 0.0;
  return rank.matrixU() * s.asDiagonal() * rank.matrixV().transpose();
}

std::vector<int> Indices(const std::vector<bool>& flags) {
  std::vector<int> idx;
  for (size_t i = 0; i < flags.size(); ++i) {
    if (flags[i]) idx.push_back(static_cast<int>(i));
  }
  return idx;
}

// Squared transfer error of x1 mapped by H onto x2 (infinite when x1 maps to infinity).
double TransferError2(const Eigen::Matrix3d& H, const cv::Point2f& from, const cv::Point2f& to) {
  const Eigen::Vector3d m = H * Homogeneous(from);
  if (m.z() == 0.0) return std::numeric_limits<double>::infinity();
  return (m.head<2>() / m.z() - Eigen::Vector2d(to.x, to.y)).squaredNorm();
}

// Symmetric transfer score: each direction adds (threshold - chi2) when below the
// threshold; a match is an inlier when both directions pass.
double ScoreHomography(const Eigen::Matrix3d& H21, const Eigen::Matrix3d& H12,
                       const std::vector<cv::Point2f>& p1, const std::vector<cv::Point2f>& p2,
                       double invSigma2, std::vector<bool>& inliers) {
  double score = 0.0;
  inliers.assign(p1.size(), false);
  for (size_t i = 0; i < p1.size(); ++i) {
    const double chi1 = TransferError2(H12, p2[i], p1[i]) * invSigma2;
    const double chi2 = TransferError2(H21, p1[i], p2[i]) * invSigma2;
    // Written as x <= th so that NaN (a degenerate H) counts as an outlier.
    const bool in1 = chi1 <= kChi2TwoDof, in2 = chi2 <= kChi2TwoDof;
    if (in1) score += kChi2TwoDof - chi1;
    if (in2) score += kChi2TwoDof - chi2;
    inliers[i] = in1 && in2;
  }
  return score;
}

// Squared distance of `point` to the line l = (a, b, c).
double LineDistance2(const Eigen::Vector3d& l, const cv::Point2f& point) {
  const double norm2 = l.x() * l.x() + l.y() * l.y();
  if (norm2 == 0.0) return std::numeric_limits<double>::infinity();
  const double d = l.x() * point.x + l.y() * point.y + l.z();
  return d * d / norm2;
}

// Point-to-epipolar-line distance tested at 1 dof but scored at 2 dof, so that F and H
// scores are comparable (the ORB-SLAM2 paper, Sec. IV-A).
double ScoreFundamental(const Eigen::Matrix3d& F21, const std::vector<cv::Point2f>& p1,
                        const std::vector<cv::Point2f>& p2, double invSigma2,
                        std::vector<bool>& inliers) {
  double score = 0.0;
  inliers.assign(p1.size(), false);
  for (size_t i = 0; i < p1.size(); ++i) {
    const Eigen::Vector3d l2 = F21 * Homogeneous(p1[i]);
    const Eigen::Vector3d l1 = F21.transpose() * Homogeneous(p2[i]);
    const double chi2 = LineDistance2(l2, p2[i]) * invSigma2;
    const double chi1 = LineDistance2(l1, p1[i]) * invSigma2;
    const bool in1 = chi1 <= kChi2OneDof, in2 = chi2 <= kChi2OneDof;
    if (in1) score += kChi2TwoDof - chi1;
    if (in2) score += kChi2TwoDof - chi2;
    inliers[i] = in1 && in2;
  }
  return score;
}

// RANSAC over the shared sets, then refits on all inliers of the best set while the
// score improves. ORB-SLAM2 keeps the best 8-point model as it is and relies on the
// global BA that follows; an 8-point model fitted to 1-px noise can be several pixels off
// at the image border, which fails CheckRT's 2-sigma test for most points, so we refit.
template <typename Solve, typename Score>
ModelFit FindModel(const std::vector<Set>& sets, Solve solve, Score score) {
  ModelFit best;
  std::vector<bool> inliers;
  for (const Set& set : sets) {
    Eigen::Matrix3d M;
    if (!solve(set, M)) continue;
    const double s = score(M, inliers);
    if (s > best.score) best = {M, s, inliers};
  }
  for (int round = 0; round < kRefitRounds && best.score > 0.0; ++round) {
    const std::vector<int> idx = Indices(best.inliers);
    Eigen::Matrix3d M;
    if (static_cast<int>(idx.size()) < kSetSize || !solve(idx, M)) break;
    const double s = score(M, inliers);
    if (!(s > best.score)) break;
    best = {M, s, inliers};
  }
  return best;
}

ModelFit FindHomography(const std::vector<cv::Point2f>& p1, const std::vector<cv::Point2f>& p2,
                        const std::vector<Set>& sets, double invSigma2) {
  std::vector<Eigen::Vector2d> n1, n2;
  const Eigen::Matrix3d T1 = solve::Normalize(p1, n1);
  const Eigen::Matrix3d T2inv = solve::Normalize(p2, n2).inverse();
  auto solve = [&](const auto& idx, Eigen::Matrix3d& H21) {
    H21 = T2inv * ComputeH21(n1, n2, idx) * T1;
    return H21.inverse().allFinite();
  };
  auto score = [&](const Eigen::Matrix3d& H21, std::vector<bool>& inliers) {
    return ScoreHomography(H21, H21.inverse(), p1, p2, invSigma2, inliers);
  };
  return FindModel(sets, solve, score);
}

ModelFit FindFundamental(const std::vector<cv::Point2f>& p1, const std::vector<cv::Point2f>& p2,
                         const std::vector<Set>& sets, double invSigma2) {
  std::vector<Eigen::Vector2d> n1, n2;
  const Eigen::Matrix3d T1 = solve::Normalize(p1, n1);
  const Eigen::Matrix3d T2 = solve::Normalize(p2, n2);
  auto solve = [&](const auto& idx, Eigen::Matrix3d& F21) {
    F21 = T2.transpose() * ComputeF21(n1, n2, idx) * T1;
    return F21.allFinite();
  };
  auto score = [&](const Eigen::Matrix3d& F21, std::vector<bool>& inliers) {
    return ScoreFundamental(F21, p1, p2, invSigma2, inliers);
  };
  return FindModel(sets, solve, score);
}

// Triangulates every inlier under (R, t) and counts the points that lie in front of
// both cameras and reproject within 2 sigma. Points of almost no parallax pass even
// when "behind" a camera (their depth sign is noise) but are not marked triangulated.
int CheckRT(const Hypothesis& h, const std::vector<cv::Point2f>& p1,
            const std::vector<cv::Point2f>& p2, const std::vector<bool>& inliers,
            const Eigen::Matrix3d& K, double th2, std::vector<Eigen::Vector3d>& points,
            std::vector<bool>& good, double& parallaxDeg) {
  points.assign(p1.size(), Eigen::Vector3d::Zero());
  good.assign(p1.size(), false);
  Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero();
  P1.leftCols<3>() = K;
  Eigen::Matrix<double, 3, 4> Rt;
  Rt << h.R, h.t;
  const Eigen::Matrix<double, 3, 4> P2 = K * Rt;
  const Eigen::Vector3d O2 = -h.R.transpose() * h.t;  // second camera centre

  auto reprojection2 = [&K](const Eigen::Vector3d& Xc, const cv::Point2f& kp) {
    const double inv_z = 1.0 / Xc.z();
    const double u = K(0, 0) * Xc.x() * inv_z + K(0, 2);
    const double v = K(1, 1) * Xc.y() * inv_z + K(1, 2);
    return (u - kp.x) * (u - kp.x) + (v - kp.y) * (v - kp.y);
  };

  std::vector<double> cosParallaxes;
  int nGood = 0;
  for (size_t i = 0; i < p1.size(); ++i) {
    if (!inliers[i]) continue;
    Eigen::Vector3d X1;
    if (!solve::Triangulate(Eigen::Vector2d(p1[i].x, p1[i].y), Eigen::Vector2d(p2[i].x, p2[i].y),
                            P1, P2, X1)) {
      continue;
    }
    const Eigen::Vector3d ray1 = X1, ray2 = X1 - O2;
    const double cosParallax = ray1.dot(ray2) / (ray1.norm() * ray2.norm());
    const Eigen::Vector3d X2 = h.R * X1 + h.t;
    if (!(X1.z() > 0.0) && cosParallax < kMaxCosParallax) continue;
    if (!(X2.z() > 0.0) && cosParallax < kMaxCosParallax) continue;
    if (X1.z() == 0.0 || X2.z() == 0.0) continue;
    if (!(reprojection2(X1, p1[i]) <= th2) || !(reprojection2(X2, p2[i]) <= th2)) continue;
    cosParallaxes.push_back(cosParallax);
    points[i] = X1;
    ++nGood;
    good[i] = cosParallax < kMaxCosParallax;
  }
  parallaxDeg = 0.0;
  if (!cosParallaxes.empty()) {
    std::sort(cosParallaxes.begin(), cosParallaxes.end());
    const size_t rank = std::min(kParallaxRank, cosParallaxes.size() - 1);
    parallaxDeg = std::acos(std::clamp(cosParallaxes[rank], -1.0, 1.0)) * kRadToDeg;
  }
  return nGood;
}

// Runs CheckRT on every hypothesis; fills `out` with the best and returns all counts.
std::vector<int> CheckHypotheses(const std::vector<Hypothesis>& hypotheses,
                                 const std::vector<cv::Point2f>& p1,
                                 const std::vector<cv::Point2f>& p2,
                                 const std::vector<bool>& inliers, const Eigen::Matrix3d& K,
                                 double sigma, Reconstruction& out) {
  const double th2 = kReprojectionSigmas2 * sigma * sigma;
  std::vector<int> counts;
  std::vector<Eigen::Vector3d> points;
  std::vector<bool> good;
  for (const Hypothesis& h : hypotheses) {
    double parallax = 0.0;
    const int n = CheckRT(h, p1, p2, inliers, K, th2, points, good, parallax);
    if (counts.empty() || n > out.bestGood) {
      out.secondGood = counts.empty() ? 0 : out.bestGood;
      out.bestGood = n;
      out.R = h.R;
      out.t = h.t;
      out.points = points;
      out.triangulated = good;
      out.parallaxDeg = parallax;
    } else if (n > out.secondGood) {
      out.secondGood = n;
    }
    counts.push_back(n);
  }
  return counts;
}

int CountInliers(const std::vector<bool>& inliers) {
  return static_cast<int>(std::count(inliers.begin(), inliers.end(), true));
}

// E = K^T F K = U diag(1, 1, 0) V^T gives R = U W V^T or U W^T V^T and t = +-u3
// (Hartley & Zisserman, Result 9.19): four hypotheses.
Reconstruction ReconstructF(const ModelFit& fit, const std::vector<cv::Point2f>& p1,
                            const std::vector<cv::Point2f>& p2, const Eigen::Matrix3d& K,
                            double sigma) {
  Reconstruction out;
  const Eigen::Matrix3d E = K.transpose() * fit.M * K;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Matrix3d W;
  W << 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  Eigen::Matrix3d Ra = U * W * V.transpose(), Rb = U * W.transpose() * V.transpose();
  if (Ra.determinant() < 0) Ra = -Ra;
  if (Rb.determinant() < 0) Rb = -Rb;
  const Eigen::Vector3d t = U.col(2).normalized();
  const std::vector<Hypothesis> hypotheses = {{Ra, t}, {Rb, t}, {Ra, -t}, {Rb, -t}};

  const std::vector<int> counts = CheckHypotheses(hypotheses, p1, p2, fit.inliers, K, sigma, out);
  const int n = CountInliers(fit.inliers);
  const int minGood = std::max(static_cast<int>(kMinGoodFraction * n), kMinTriangulated);
  const int similar = static_cast<int>(std::count_if(counts.begin(), counts.end(), [&](int c) {
    return c > kSimilarFraction * out.bestGood;
  }));
  if (out.bestGood < minGood) {
    out.failure = "fundamental: best motion triangulates " + std::to_string(out.bestGood) +
                  " points, needs " + std::to_string(minGood);
  } else if (similar > 1) {
    out.failure = "fundamental: no motion hypothesis is clearly better than another";
  } else if (!(out.parallaxDeg > kMinParallaxDeg)) {
    out.failure = "fundamental: parallax " + std::to_string(out.parallaxDeg) +
                  " deg is below " + std::to_string(kMinParallaxDeg);
  } else {
    out.ok = true;
  }
  return out;
}

// Faugeras & Lustman (1988): K^-1 H K = d R + t n^T; with its SVD U diag(d1, d2, d3) V^T
// and distinct singular values there are 8 (R, t) solutions (4 for d' = d2, 4 for
// d' = -d2), disambiguated by triangulation.
Reconstruction ReconstructH(const ModelFit& fit, const std::vector<cv::Point2f>& p1,
                            const std::vector<cv::Point2f>& p2, const Eigen::Matrix3d& K,
                            double sigma) {
  Reconstruction out;
  const Eigen::Matrix3d A = K.inverse() * fit.M * K;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  const double s = U.determinant() * V.determinant();
  const double d1 = svd.singularValues()(0), d2 = svd.singularValues()(1),
               d3 = svd.singularValues()(2);
  if (!(d1 / d2 >= kMinSingularRatio) || !(d2 / d3 >= kMinSingularRatio)) {
    out.failure = "homography: singular values too close (no translation to recover)";
    return out;
  }
  const double a1 = d1 * d1, a2 = d2 * d2, a3 = d3 * d3;
  const double x1 = std::sqrt((a1 - a2) / (a1 - a3)), x3 = std::sqrt((a2 - a3) / (a1 - a3));
  const std::array<double, 4> e1 = {1.0, 1.0, -1.0, -1.0}, e3 = {1.0, -1.0, 1.0, -1.0};
  const double root = std::sqrt((a1 - a2) * (a2 - a3));

  std::vector<Hypothesis> hypotheses;
  // d' = +d2: rotation about the y axis by theta.
  const double cosTheta = (a2 + d1 * d3) / ((d1 + d3) * d2);
  const double sinTheta = root / ((d1 + d3) * d2);
  for (int k = 0; k < 4; ++k) {
    const double st = e1[k] * e3[k] * sinTheta;
    Eigen::Matrix3d Rp;
    Rp << cosTheta, 0.0, -st, 0.0, 1.0, 0.0, st, 0.0, cosTheta;
    const Eigen::Vector3d tp(e1[k] * x1 * (d1 - d3), 0.0, -e3[k] * x3 * (d1 - d3));
    hypotheses.push_back({s * U * Rp * V.transpose(), (U * tp).normalized()});
  }
  // d' = -d2: a reflection composed with a rotation by phi.
  const double cosPhi = (d1 * d3 - a2) / ((d1 - d3) * d2);
  const double sinPhi = root / ((d1 - d3) * d2);
  for (int k = 0; k < 4; ++k) {
    const double sp = e1[k] * e3[k] * sinPhi;
    Eigen::Matrix3d Rp;
    Rp << cosPhi, 0.0, sp, 0.0, -1.0, 0.0, sp, 0.0, -cosPhi;
    const Eigen::Vector3d tp(e1[k] * x1 * (d1 + d3), 0.0, e3[k] * x3 * (d1 + d3));
    hypotheses.push_back({s * U * Rp * V.transpose(), (U * tp).normalized()});
  }

  CheckHypotheses(hypotheses, p1, p2, fit.inliers, K, sigma, out);
  const int n = CountInliers(fit.inliers);
  if (!(out.secondGood < kSecondFraction * out.bestGood)) {
    out.failure = "homography: no motion hypothesis is clearly better than another (" +
                  std::to_string(out.bestGood) + " vs " + std::to_string(out.secondGood) + ")";
  } else if (!(out.parallaxDeg >= kMinParallaxDeg)) {
    out.failure = "homography: parallax " + std::to_string(out.parallaxDeg) +
                  " deg is below " + std::to_string(kMinParallaxDeg);
  } else if (out.bestGood <= kMinTriangulated || out.bestGood <= kMinGoodFraction * n) {
    out.failure = "homography: best motion triangulates " + std::to_string(out.bestGood) +
                  " of " + std::to_string(n) + " inliers";
  } else {
    out.ok = true;
  }
  return out;
}

}  // namespace

Initializer::Initializer(const Eigen::Matrix3d& K, std::vector<cv::Point2f> referenceKeys,
                         std::vector<bool> referenceMasked, double sigma, int iterations,
                         uint64_t seed)
    : K_(K),
      keys1_(std::move(referenceKeys)),
      masked1_(std::move(referenceMasked)),
      sigma_(sigma),
      iterations_(iterations),
      seed_(seed) {
  solve::CheckCameraMatrix(K_, "Initializer");
  if (!(sigma_ > 0.0) || !std::isfinite(sigma_)) {
    throw std::invalid_argument("Initializer: sigma must be positive, got " +
                                std::to_string(sigma_));
  }
  if (iterations_ < 1) {
    throw std::invalid_argument("Initializer: iterations must be at least 1, got " +
                                std::to_string(iterations_));
  }
  if (!masked1_.empty() && masked1_.size() != keys1_.size()) {
    throw std::invalid_argument("Initializer: " + std::to_string(masked1_.size()) +
                                " reference mask flags for " + std::to_string(keys1_.size()) +
                                " keypoints");
  }
}

Initializer::Result Initializer::Initialize(const std::vector<cv::Point2f>& currentKeys,
                                            const std::vector<std::pair<int, int>>& matches,
                                            const std::vector<bool>& currentMasked) const {
  if (!currentMasked.empty() && currentMasked.size() != currentKeys.size()) {
    throw std::invalid_argument("Initializer: " + std::to_string(currentMasked.size()) +
                                " current mask flags for " + std::to_string(currentKeys.size()) +
                                " keypoints");
  }
  Result result;
  result.points.assign(matches.size(), Eigen::Vector3d::Zero());
  result.triangulated.assign(matches.size(), false);

  // The usable matches, and where each came from in `matches`.
  std::vector<cv::Point2f> p1, p2;
  std::vector<size_t> origin;
  for (size_t m = 0; m < matches.size(); ++m) {
    const auto [i1, i2] = matches[m];
    if (i1 < 0 || static_cast<size_t>(i1) >= keys1_.size() || i2 < 0 ||
        static_cast<size_t>(i2) >= currentKeys.size()) {
      throw std::invalid_argument("Initializer: match " + std::to_string(m) + " (" +
                                  std::to_string(i1) + ", " + std::to_string(i2) +
                                  ") is out of range for " + std::to_string(keys1_.size()) +
                                  " reference and " + std::to_string(currentKeys.size()) +
                                  " current keypoints");
    }
    if ((!masked1_.empty() && masked1_[i1]) || (!currentMasked.empty() && currentMasked[i2])) {
      continue;
    }
    p1.push_back(keys1_[i1]);
    p2.push_back(currentKeys[i2]);
    origin.push_back(m);
  }
  result.usableMatches = static_cast<int>(p1.size());
  if (result.usableMatches < kSetSize) {
    result.failure = "only " + std::to_string(result.usableMatches) +
                     " unmasked matches, RANSAC needs " + std::to_string(kSetSize);
    return result;
  }

  const std::vector<Set> sets = DrawSets(result.usableMatches, iterations_, seed_);
  const double invSigma2 = 1.0 / (sigma_ * sigma_);
  // Both models at once, as ORB-SLAM2 does; each task reads shared data and owns its result.
  auto homography = std::async(std::launch::async, FindHomography, std::cref(p1), std::cref(p2),
                               std::cref(sets), invSigma2);
  const ModelFit fundamental = FindFundamental(p1, p2, sets, invSigma2);
  const ModelFit homographyFit = homography.get();

  result.scoreH = homographyFit.score;
  result.scoreF = fundamental.score;
  const double total = result.scoreH + result.scoreF;
  if (!(total > 0.0)) {
    result.failure = "neither a homography nor a fundamental matrix explains any match";
    return result;
  }
  result.ratioH = result.scoreH / total;
  const bool useH = result.ratioH > kRatioHomography;
  result.model = useH ? Model::kHomography : Model::kFundamental;
  const ModelFit& chosen = useH ? homographyFit : fundamental;
  result.inliers = CountInliers(chosen.inliers);
  const Reconstruction rec =
      useH ? ReconstructH(chosen, p1, p2, K_, sigma_) : ReconstructF(chosen, p1, p2, K_, sigma_);

  result.bestGood = rec.bestGood;
  result.secondGood = rec.secondGood;
  result.parallaxDeg = rec.parallaxDeg;
  if (!rec.ok) {
    result.failure = rec.failure;
    return result;
  }
  result.initialized = true;
  result.R21 = rec.R;
  result.t21 = rec.t;
  for (size_t k = 0; k < origin.size(); ++k) {
    if (!rec.triangulated[k]) continue;
    result.points[origin[k]] = rec.points[k];
    result.triangulated[origin[k]] = true;
  }
  return result;
}

}  // namespace sfgslam

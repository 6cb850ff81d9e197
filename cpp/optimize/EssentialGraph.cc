// Essential-graph (pose-graph) optimisation: ORB-SLAM2's OptimizeEssentialGraph on Ceres,
// over SE(3) with the scale held (stereo / RGB-D) or Sim(3) (monocular).
//
// A pose i is the similarity x_c = s_i R_i x_w + t_i (s_i = 1 for SE(3)); an edge measures
// S_ij = S_i S_j^-1. The residual is the deviation of E = S_ij_meas^-1 S_i S_j^-1 from the
// identity: (2 vec(q_E), t_E[, log s_E]), scaled by sqrt(weight). With identity weights this
// matches the unit information matrix of ORB-SLAM2's Sim3 edges to first order.
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <ceres/autodiff_cost_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include "optimize/CeresCommon.h"
#include "optimize/Problems.h"

namespace sfgslam::optimize {

namespace {

// Ceres' LM damping is 1 / radius: 1e16 (its maximum) is ORB-SLAM2's lambda of 1e-16.
constexpr double kInitialTrustRegionRadius = 1e16;

// The 3x3 block of a Sim(3) measurement is s R; its determinant s^3 must be positive.
constexpr double kMinMeasurementDet = 1e-12;

struct Similarity {
  Eigen::Quaterniond q;
  Eigen::Vector3d t;
  double s = 1;
};

// Splits a 4x4 [s R | t] into its parts; throws if the block is not a scaled rotation.
Similarity SplitSimilarity(const Eigen::Matrix4d& T, std::size_t edge) {
  const Eigen::Matrix3d A = T.topLeftCorner<3, 3>();
  const double det = A.determinant();
  if (!T.allFinite() || !(det > kMinMeasurementDet)) {
    throw std::invalid_argument("OptimizeEssentialGraph: edge " + std::to_string(edge) +
                                " has a degenerate or non-finite Tij");
  }
  Similarity S;
  S.s = std::cbrt(det);
  const Eigen::Matrix3d R = A / S.s;
  constexpr double kTolerance = 1e-4;  // float round-off of stored poses stays below it
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > kTolerance) {
    throw std::invalid_argument("OptimizeEssentialGraph: edge " + std::to_string(edge) +
                                " Tij is not a (scaled) rigid transform");
  }
  S.q = Eigen::Quaterniond(R).normalized();
  S.t = T.topRightCorner<3, 1>();
  return S;
}

// Residual of one edge; kSim3 adds the log-scale parameters and residual.
template <bool kSim3>
struct EdgeResidual {
  Eigen::Quaterniond qInv;  // measurement's rotation, inverted
  Eigen::Vector3d t;        // measurement's translation
  double invS = 1, logS = 0, sqrtWeight = 1;

  EdgeResidual(const Similarity& m, double weight)
      : qInv(m.q.conjugate()), t(m.t), invS(1.0 / m.s), logS(std::log(m.s)),
        sqrtWeight(std::sqrt(weight)) {}

  // P = S_i S_j^-1: s = s_i / s_j, q = q_i q_j^-1, t = t_i - s (q t_j).
  template <typename T>
  bool Evaluate(const T* qi, const T* ti, const T* li, const T* qj, const T* tj, const T* lj,
                T* r) const {
    using Quat = Eigen::Quaternion<T>;
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Quat> Qi(qi), Qj(qj);
    const Eigen::Map<const Vec3> Ti(ti), Tj(tj);
    T scale(1.0);
    if constexpr (kSim3) scale = ceres::exp(li[0] - lj[0]);
    const Quat q = Qi * Qj.conjugate();
    const Vec3 tP = Ti - scale * (q * Tj);
    // E = M^-1 P: q_E = qm^-1 q, t_E = (1/s_m) qm^-1 (t_P - t_m), log s_E = log s - log s_m.
    const Quat qm(T(qInv.w()), T(qInv.x()), T(qInv.y()), T(qInv.z()));
    Quat qE = qm * q;
    if (qE.w() < T(0)) qE.coeffs() = -qE.coeffs();  // the same rotation, nearest to identity
    const Vec3 tE = T(invS) * (qm * (tP - t.cast<T>()));
    const T w = T(sqrtWeight);
    r[0] = w * T(2.0) * qE.x();
    r[1] = w * T(2.0) * qE.y();
    r[2] = w * T(2.0) * qE.z();
    r[3] = w * tE.x();
    r[4] = w * tE.y();
    r[5] = w * tE.z();
    if constexpr (kSim3) r[6] = w * (li[0] - lj[0] - T(logS));
    return true;
  }
};

struct SE3Edge : EdgeResidual<false> {
  using EdgeResidual::EdgeResidual;
  template <typename T>
  bool operator()(const T* qi, const T* ti, const T* qj, const T* tj, T* r) const {
    return Evaluate<T>(qi, ti, nullptr, qj, tj, nullptr, r);
  }
};

struct Sim3Edge : EdgeResidual<true> {
  using EdgeResidual::EdgeResidual;
  template <typename T>
  bool operator()(const T* qi, const T* ti, const T* li, const T* qj, const T* tj,
                  const T* lj, T* r) const {
    return Evaluate<T>(qi, ti, li, qj, tj, lj, r);
  }
};

struct GraphVertex {
  double q[4];  // Eigen order x y z w
  double t[3];
  double logScale = 0;
};

}  // namespace

void OptimizeEssentialGraph(std::vector<BAPose>& poses, const std::vector<GraphEdge>& edges,
                            bool fixScale, std::vector<double>* scales, int iterations) {
  SilenceCeresLogging();
  const bool initialScales = !fixScale && scales != nullptr && scales->size() == poses.size();
  std::vector<GraphVertex> v(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const PoseBlock p = PackPose(poses[i].Tcw, "OptimizeEssentialGraph");
    const double s = initialScales ? (*scales)[i] : 1.0;
    if (!(s > 0) || !std::isfinite(s)) {
      throw std::invalid_argument("OptimizeEssentialGraph: scale of pose " + std::to_string(i) +
                                  " is not positive");
    }
    // Tcw holds t / s (ORB-SLAM2 writes corrected Sim3 poses back as [R | t/s]).
    v[i] = GraphVertex{{p[0], p[1], p[2], p[3]}, {s * p[4], s * p[5], s * p[6]}, std::log(s)};
  }

  const auto quaternion = std::make_unique<ceres::EigenQuaternionManifold>();
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const GraphEdge& g = edges[e];
    if (g.i >= poses.size() || g.j >= poses.size() || g.i == g.j) {
      throw std::invalid_argument("OptimizeEssentialGraph: edge " + std::to_string(e) +
                                  " joins poses " + std::to_string(g.i) + " and " +
                                  std::to_string(g.j) + " (" + std::to_string(poses.size()) +
                                  " poses)");
    }
    if (!(g.weight > 0) || !std::isfinite(g.weight)) {
      throw std::invalid_argument("OptimizeEssentialGraph: edge " + std::to_string(e) +
                                  " has a weight that is not positive");
    }
    const Similarity m = SplitSimilarity(g.Tij, e);
    GraphVertex& a = v[g.i];
    GraphVertex& b = v[g.j];
    if (fixScale) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<SE3Edge, 6, 4, 3, 4, 3>(new SE3Edge(m, g.weight)),
          nullptr, a.q, a.t, b.q, b.t);
    } else {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<Sim3Edge, 7, 4, 3, 1, 4, 3, 1>(
              new Sim3Edge(m, g.weight)),
          nullptr, a.q, a.t, &a.logScale, b.q, b.t, &b.logScale);
    }
  }
  std::vector<char> inGraph(poses.size(), 0);
  for (const GraphEdge& g : edges) inGraph[g.i] = inGraph[g.j] = 1;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!inGraph[i]) continue;
    problem.SetManifold(v[i].q, quaternion.get());
    if (poses[i].fixed) {
      problem.SetParameterBlockConstant(v[i].q);
      problem.SetParameterBlockConstant(v[i].t);
      if (!fixScale) problem.SetParameterBlockConstant(&v[i].logScale);
    }
  }

  if (!edges.empty() && iterations > 0) {
    ceres::Solver::Options options = DeterministicOptions(iterations);
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    // ORB-SLAM2 starts this LM with lambda 1e-16, i.e. a Gauss-Newton step: the graph
    // comes in already corrected by the propagated loop Sim3, near its optimum.
    options.initial_trust_region_radius = kInitialTrustRegionRadius;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
  }

  if (scales != nullptr && !fixScale) scales->assign(poses.size(), 1.0);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!inGraph[i] || poses[i].fixed) {
      if (scales != nullptr && !fixScale) (*scales)[i] = std::exp(v[i].logScale);
      continue;
    }
    const double s = std::exp(v[i].logScale);
    PoseBlock p{v[i].q[0], v[i].q[1], v[i].q[2], v[i].q[3], v[i].t[0] / s, v[i].t[1] / s,
                v[i].t[2] / s};
    poses[i].Tcw = UnpackPose(p);
    if (scales != nullptr && !fixScale) (*scales)[i] = s;
  }
}

}  // namespace sfgslam::optimize

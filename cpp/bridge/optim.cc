#include "bridge/optim.h"

#include <stdexcept>
#include <string>
#include <vector>

#include "optimize/Problems.h"
#include "optimize/Residuals.h"
#include "sfgslam/src/bridge/optim.rs.h"

namespace sfgslam::bridge::optim {

namespace opt = sfgslam::optimize;

namespace {

opt::Pinhole ToPinhole(const Camera& c) { return opt::Pinhole{c.fx, c.fy, c.cx, c.cy, c.bf}; }

Eigen::Matrix4d ToMatrix(const double* rowMajor) {
  return Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(rowMajor);
}

void FromMatrix(const Eigen::Matrix4d& T, double* rowMajor) {
  Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> out(rowMajor);
  out = T;
}

std::vector<opt::BAPose> ToPoses(rust::Slice<BaPose> poses) {
  std::vector<opt::BAPose> out(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    out[i].Tcw = ToMatrix(poses[i].tcw.data());
    out[i].fixed = poses[i].fixed;
  }
  return out;
}

void FromPoses(const std::vector<opt::BAPose>& in, rust::Slice<BaPose> poses) {
  for (std::size_t i = 0; i < poses.size(); ++i) FromMatrix(in[i].Tcw, poses[i].tcw.data());
}

}  // namespace

int32_t optimize_pose(const Camera& cam, rust::Slice<double> tcw,
                      rust::Slice<PoseObservation> obs) {
  if (tcw.size() != 16) {
    throw std::invalid_argument("optimize_pose: tcw must hold 16 values, got " +
                                std::to_string(tcw.size()));
  }
  std::vector<opt::PoseObservation> o(obs.size());
  for (std::size_t i = 0; i < obs.size(); ++i) {
    o[i].Xw = Eigen::Vector3d(obs[i].xw[0], obs[i].xw[1], obs[i].xw[2]);
    o[i].uv = Eigen::Vector2d(obs[i].uv[0], obs[i].uv[1]);
    o[i].uR = obs[i].u_r;
    o[i].invSigma2 = obs[i].inv_sigma2;
    o[i].outlier = obs[i].outlier;
  }
  Eigen::Matrix4d T = ToMatrix(tcw.data());
  const int inliers = opt::OptimizePose(ToPinhole(cam), T, o);
  FromMatrix(T, tcw.data());
  for (std::size_t i = 0; i < obs.size(); ++i) obs[i].outlier = o[i].outlier;
  return inliers;
}

bool bundle_adjust(const Camera& cam, rust::Slice<BaPose> poses, rust::Slice<BaPoint> points,
                   rust::Slice<BaObservation> obs, const BaOptions& options) {
  std::vector<opt::BAPose> p = ToPoses(poses);
  std::vector<opt::BAPoint> x(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    x[i].Xw = Eigen::Vector3d(points[i].xw[0], points[i].xw[1], points[i].xw[2]);
    x[i].fixed = points[i].fixed;
  }
  std::vector<opt::BAObservation> o(obs.size());
  for (std::size_t i = 0; i < obs.size(); ++i) {
    o[i].pose = obs[i].pose;
    o[i].point = obs[i].point;
    o[i].uv = Eigen::Vector2d(obs[i].uv[0], obs[i].uv[1]);
    o[i].uR = obs[i].u_r;
    o[i].invSigma2 = obs[i].inv_sigma2;
  }
  opt::BAOptions bo;
  bo.firstIterations = options.first_iterations;
  bo.secondIterations = options.second_iterations;
  bo.robust = options.robust;
  const std::atomic<bool> stop{options.stop};
  bo.stop = &stop;
  const bool done = opt::BundleAdjust(ToPinhole(cam), p, x, o, bo);
  FromPoses(p, poses);
  for (std::size_t i = 0; i < points.size(); ++i) {
    for (int k = 0; k < 3; ++k) points[i].xw[k] = x[i].Xw[k];
  }
  for (std::size_t i = 0; i < obs.size(); ++i) obs[i].outlier = o[i].outlier;
  return done;
}

void optimize_essential_graph(rust::Slice<BaPose> poses, rust::Slice<const GraphEdge> edges,
                              bool fix_scale, rust::Vec<double>& scales, int32_t iterations) {
  std::vector<opt::BAPose> p = ToPoses(poses);
  std::vector<opt::GraphEdge> e(edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) {
    e[k].i = edges[k].i;
    e[k].j = edges[k].j;
    e[k].Tij = ToMatrix(edges[k].tij.data());
    e[k].weight = edges[k].weight;
  }
  std::vector<double> s(scales.begin(), scales.end());
  opt::OptimizeEssentialGraph(p, e, fix_scale, &s, iterations);
  FromPoses(p, poses);
  scales.clear();
  for (double v : s) scales.push_back(v);
}

int32_t optimize_sim3(const Camera& cam1, const Camera& cam2, Similarity& s12,
                      rust::Slice<Sim3Match> matches, bool fix_scale, double chi2) {
  std::vector<opt::Sim3Match> m(matches.size());
  for (std::size_t k = 0; k < matches.size(); ++k) {
    const Sim3Match& in = matches[k];
    m[k].X1 = Eigen::Vector3d(in.x1[0], in.x1[1], in.x1[2]);
    m[k].X2 = Eigen::Vector3d(in.x2[0], in.x2[1], in.x2[2]);
    m[k].uv1 = Eigen::Vector2d(in.uv1[0], in.uv1[1]);
    m[k].uv2 = Eigen::Vector2d(in.uv2[0], in.uv2[1]);
    m[k].invSigma2_1 = in.inv_sigma2_1;
    m[k].invSigma2_2 = in.inv_sigma2_2;
  }
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = s12.r[3 * r + c];
  Eigen::Vector3d t(s12.t[0], s12.t[1], s12.t[2]);
  const int inliers =
      opt::OptimizeSim3(ToPinhole(cam1), ToPinhole(cam2), s12.s, R, t, m, fix_scale, chi2);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) s12.r[3 * r + c] = R(r, c);
  for (int r = 0; r < 3; ++r) s12.t[r] = t[r];
  for (std::size_t k = 0; k < matches.size(); ++k) matches[k].outlier = m[k].outlier;
  return inliers;
}

double max_jacobian_error(uint32_t seed, int32_t trials) {
  return opt::MaxJacobianRelativeError(seed, trials);
}

}  // namespace sfgslam::bridge::optim

#include "bridge/geometry.h"

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "Initializer.h"
#include "Sim3Solver.h"
#include "sfgslam/src/bridge/geometry.rs.h"
#include "solve/Geometry.h"

namespace sfgslam::bridge::geometry {

namespace {

void CheckMultiple(size_t size, size_t of, const char* what) {
  if (size % of != 0) {
    throw std::invalid_argument(std::string(what) + ": length " + std::to_string(size) +
                                " is not a multiple of " + std::to_string(of));
  }
}

std::vector<cv::Point2f> Points2(rust::Slice<const float> uv, const char* what) {
  CheckMultiple(uv.size(), 2, what);
  std::vector<cv::Point2f> out(uv.size() / 2);
  for (size_t i = 0; i < out.size(); ++i) out[i] = {uv[2 * i], uv[2 * i + 1]};
  return out;
}

std::vector<Eigen::Vector3d> Points3(rust::Slice<const double> xyz, const char* what) {
  CheckMultiple(xyz.size(), 3, what);
  std::vector<Eigen::Vector3d> out(xyz.size() / 3);
  for (size_t i = 0; i < out.size(); ++i) out[i] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
  return out;
}

std::vector<bool> Flags(rust::Slice<const uint8_t> flags) {
  std::vector<bool> out(flags.size());
  for (size_t i = 0; i < flags.size(); ++i) out[i] = flags[i] != 0;
  return out;
}

Eigen::Matrix3d Intrinsics(const std::array<double, 4>& k) {
  return solve::CameraMatrix(k[0], k[1], k[2], k[3]);
}

void RowMajor(const Eigen::Matrix3d& R, std::array<double, 9>& out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[3 * r + c] = R(r, c);
}

}  // namespace

InitializerResult initialize(rust::Slice<const float> ref_keys, rust::Slice<const float> cur_keys,
                             rust::Slice<const uint8_t> ref_masked,
                             rust::Slice<const uint8_t> cur_masked,
                             rust::Slice<const uint32_t> matches, std::array<double, 4> k,
                             double sigma, int32_t iterations, uint64_t seed) {
  CheckMultiple(matches.size(), 2, "matches");
  std::vector<std::pair<int, int>> pairs(matches.size() / 2);
  for (size_t m = 0; m < pairs.size(); ++m) {
    pairs[m] = {static_cast<int>(matches[2 * m]), static_cast<int>(matches[2 * m + 1])};
  }
  const Initializer initializer(Intrinsics(k), Points2(ref_keys, "reference keypoints"),
                                Flags(ref_masked), sigma, iterations, seed);
  const Initializer::Result r =
      initializer.Initialize(Points2(cur_keys, "current keypoints"), pairs, Flags(cur_masked));

  InitializerResult out;
  out.initialized = r.initialized;
  out.model = static_cast<uint8_t>(r.model);
  RowMajor(r.R21, out.rotation);
  out.translation = {r.t21.x(), r.t21.y(), r.t21.z()};
  out.points.reserve(3 * r.points.size());
  for (const auto& p : r.points) {
    out.points.push_back(p.x());
    out.points.push_back(p.y());
    out.points.push_back(p.z());
  }
  out.triangulated.reserve(r.triangulated.size());
  for (const bool t : r.triangulated) out.triangulated.push_back(t);
  out.score_h = r.scoreH;
  out.score_f = r.scoreF;
  out.ratio_h = r.ratioH;
  out.usable_matches = static_cast<uint32_t>(r.usableMatches);
  out.inliers = static_cast<uint32_t>(r.inliers);
  out.best_good = static_cast<uint32_t>(r.bestGood);
  out.second_good = static_cast<uint32_t>(r.secondGood);
  out.parallax_deg = r.parallaxDeg;
  out.failure = r.failure;
  return out;
}

Sim3Result solve_sim3(rust::Slice<const double> points1, rust::Slice<const double> points2,
                      rust::Slice<const double> sigma2_1, rust::Slice<const double> sigma2_2,
                      std::array<double, 4> k1, std::array<double, 4> k2, bool fix_scale,
                      double probability, int32_t min_inliers, int32_t max_iterations,
                      uint64_t seed) {
  Sim3Solver solver(Points3(points1, "points1"), Points3(points2, "points2"),
                    std::vector<double>(sigma2_1.begin(), sigma2_1.end()),
                    std::vector<double>(sigma2_2.begin(), sigma2_2.end()), Intrinsics(k1),
                    Intrinsics(k2), fix_scale, seed);
  solver.SetRansacParameters(probability, min_inliers, max_iterations);
  std::vector<bool> inliers;
  int n_inliers = 0;
  Sim3Solver::Sim3 T;
  Sim3Result out;
  out.found = solver.Find(inliers, n_inliers, T);
  out.scale = T.s;
  RowMajor(T.R, out.rotation);
  out.translation = {T.t.x(), T.t.y(), T.t.z()};
  for (const bool b : inliers) out.inliers.push_back(b);
  out.n_inliers = static_cast<uint32_t>(n_inliers);
  out.iterations = static_cast<uint32_t>(solver.IterationsDone());
  out.max_iterations = static_cast<uint32_t>(solver.MaxIterations());
  return out;
}

}  // namespace sfgslam::bridge::geometry

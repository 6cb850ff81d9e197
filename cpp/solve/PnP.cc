#include "solve/PnP.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/calib3d.hpp>

namespace sfgslam::solve {

namespace {

// EPnP's minimal set (ORB-SLAM2: 4).
constexpr int kMinimalSet = 4;

}  // namespace

PnPsolver::PnPsolver(std::vector<cv::Point3f> object, std::vector<cv::Point2f> image,
                     std::vector<float> sigma2, const cv::Matx33d& K, const PnPRansacParams& p,
                     uint64_t seed)
    : mObject(std::move(object)), mImage(std::move(image)), mK(K), mRng(seed) {
  const int n = static_cast<int>(mObject.size());
  mMaxError2.resize(sigma2.size());
  for (size_t i = 0; i < sigma2.size(); i++) mMaxError2[i] = static_cast<float>(sigma2[i] * p.chi2);
  mMinInliers = std::max(p.minInliers, static_cast<int>(std::lround(n * p.expectedInlierRatio)));
  // Iterations for `probability` of one clean minimal set at the inlier ratio that the
  // minimum implies (ORB-SLAM2's rule), capped.
  const double ratio = n > 0 ? std::min(1.0, static_cast<double>(mMinInliers) / n) : 1.0;
  int iterations = p.maxIterations;
  if (ratio < 1.0) {
    const double clean = std::pow(ratio, kMinimalSet);
    iterations = static_cast<int>(std::ceil(std::log(1 - p.probability) / std::log(1 - clean)));
  } else {
    iterations = 1;
  }
  mMaxIterations = std::max(1, std::min(iterations, p.maxIterations));
}

bool PnPsolver::Fit(const std::vector<int>& subset, cv::Matx33d& R, cv::Vec3d& t) const {
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  obj.reserve(subset.size());
  img.reserve(subset.size());
  for (int i : subset) {
    obj.push_back(mObject[i]);
    img.push_back(mImage[i]);
  }
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(obj, img, cv::Mat(mK), cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_EPNP))
    return false;
  cv::Mat Rm;
  cv::Rodrigues(rvec, Rm);
  R = cv::Matx33d(Rm);
  t = cv::Vec3d(tvec);
  return cv::checkRange(Rm) && cv::checkRange(tvec);
}

int PnPsolver::CountInliers(const cv::Matx33d& R, const cv::Vec3d& t,
                            std::vector<uint8_t>& mask) const {
  mask.assign(mObject.size(), 0);
  int n = 0;
  for (size_t i = 0; i < mObject.size(); i++) {
    const cv::Vec3d Xc = R * cv::Vec3d(mObject[i].x, mObject[i].y, mObject[i].z) + t;
    if (Xc[2] <= 0) continue;
    const double u = mK(0, 0) * Xc[0] / Xc[2] + mK(0, 2);
    const double v = mK(1, 1) * Xc[1] / Xc[2] + mK(1, 2);
    const double du = u - mImage[i].x, dv = v - mImage[i].y;
    if (du * du + dv * dv < mMaxError2[i]) {
      mask[i] = 1;
      n++;
    }
  }
  return n;
}

bool PnPsolver::Iterate(int iterations, bool& exhausted, cv::Matx33d& R, cv::Vec3d& t,
                        std::vector<uint8_t>& inliers) {
  exhausted = false;
  const int n = static_cast<int>(mObject.size());
  if (n < mMinInliers || n < kMinimalSet) {
    exhausted = true;
    return false;
  }
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  for (int it = 0; it < iterations && mIterations < mMaxIterations; it++) {
    mIterations++;
    // A minimal set without repeats: the first kMinimalSet of a partial shuffle.
    for (int k = 0; k < kMinimalSet; k++) {
      std::uniform_int_distribution<int> pick(k, n - 1);
      std::swap(all[k], all[pick(mRng)]);
    }
    cv::Matx33d Rs;
    cv::Vec3d ts;
    if (!Fit(std::vector<int>(all.begin(), all.begin() + kMinimalSet), Rs, ts)) continue;
    std::vector<uint8_t> mask;
    const int count = CountInliers(Rs, ts, mask);
    if (count < mMinInliers || count <= mBestInliers) continue;
    mBestInliers = count;
    // Refine: EPnP on every inlier, judged again.
    std::vector<int> set;
    for (int i = 0; i < n; i++)
      if (mask[i]) set.push_back(i);
    cv::Matx33d Rr;
    cv::Vec3d tr;
    if (!Fit(set, Rr, tr)) continue;
    std::vector<uint8_t> refined;
    if (CountInliers(Rr, tr, refined) < mMinInliers) continue;
    R = Rr;
    t = tr;
    inliers = std::move(refined);
    return true;
  }
  exhausted = mIterations >= mMaxIterations;
  return false;
}

}  // namespace sfgslam::solve

#include "solve/PnP.h"

#include <opencv2/calib3d.hpp>

namespace sfgslam::solve {

PnPSolution SolvePnPRansac(const std::vector<cv::Point3f>& object,
                           const std::vector<cv::Point2f>& image, const cv::Matx33d& K,
                           int iterations, float reprojectionError, double confidence,
                           uint64_t seed) {
  PnPSolution sol;
  if (object.size() < 4 || object.size() != image.size()) return sol;
  cv::theRNG().state = seed;
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  sol.ok = cv::solvePnPRansac(object, image, cv::Mat(K), cv::noArray(), rvec, tvec, false,
                              iterations, reprojectionError, confidence, inliers,
                              cv::SOLVEPNP_EPNP);
  if (!sol.ok || inliers.size() < 4) {
    sol.ok = false;
    return sol;
  }
  // Refine on the inliers (EPnP alone is noisy on a minimal set).
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  for (int i : inliers) {
    obj.push_back(object[i]);
    img.push_back(image[i]);
  }
  cv::solvePnP(obj, img, cv::Mat(K), cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  sol.R = cv::Matx33d(R);
  sol.t = cv::Vec3d(tvec);
  sol.inliers = static_cast<int>(inliers.size());
  sol.inlierMask.assign(object.size(), 0);
  for (int i : inliers) sol.inlierMask[i] = 1;
  return sol;
}

}  // namespace sfgslam::solve

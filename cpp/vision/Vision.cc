#include "vision/Vision.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace sfgslam::vision {

DenseFlow::DenseFlow(int preset, int downscale, int finerLevels) : downscale_(downscale) {
  if (preset < cv::DISOpticalFlow::PRESET_ULTRAFAST || preset > cv::DISOpticalFlow::PRESET_MEDIUM)
    throw std::invalid_argument("DIS preset must be 0 (ultrafast), 1 (fast) or 2 (medium)");
  if (downscale < 1 || downscale > 8)
    throw std::invalid_argument("flow downscale must be 1 to 8");
  if (finerLevels < 0) throw std::invalid_argument("finer DIS levels must be >= 0");
  dis_ = cv::DISOpticalFlow::create(preset);
  dis_->setFinestScale(std::max(0, dis_->getFinestScale() - finerLevels));
}

void DenseFlow::Compute(const cv::Mat& from, const cv::Mat& to, cv::Mat& flow) {
  if (downscale_ == 1) {
    dis_->calc(from, to, flow);
    return;
  }
  const cv::Size small(std::max(1, from.cols / downscale_), std::max(1, from.rows / downscale_));
  cv::resize(from, smallFrom_, small, 0, 0, cv::INTER_AREA);
  cv::resize(to, smallTo_, small, 0, 0, cv::INTER_AREA);
  dis_->calc(smallFrom_, smallTo_, smallFlow_);
  cv::resize(smallFlow_, upFlow_, from.size(), 0, 0, cv::INTER_LINEAR);
  // Displacements in full-size pixels.
  const double sx = static_cast<double>(from.cols) / small.width;
  const double sy = static_cast<double>(from.rows) / small.height;
  if (flow.size() != from.size() || flow.type() != CV_32FC2) flow.create(from.size(), CV_32FC2);
  cv::multiply(upFlow_, cv::Scalar(sx, sy), flow);
}

cv::Mat StereoDisparity(const cv::Mat& left, const cv::Mat& right, int numDisparities,
                        int blockSize) {
  // P1/P2 as OpenCV's stereo_match sample suggests: 8 and 32 times the window area.
  const int area = blockSize * blockSize;
  auto sgbm = cv::StereoSGBM::create(0, numDisparities, blockSize, 8 * area, 32 * area, 1, 63,
                                     10, 100, 32, cv::StereoSGBM::MODE_SGBM);
  cv::Mat fixedPoint, disparity;
  sgbm->compute(left, right, fixedPoint);
  // SGBM returns disparity * 16 as CV_16S, negative where invalid.
  fixedPoint.convertTo(disparity, CV_32F, 1.0 / 16.0);
  return disparity;
}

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

cv::Mat FitHomography(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to,
                      double threshold, uint64_t seed) {
  if (from.size() < 4 || from.size() != to.size()) return {};
  cv::theRNG().state = seed;
  return cv::findHomography(from, to, cv::RANSAC, threshold);
}

cv::Mat FitFundamental(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to,
                       double threshold, uint64_t seed) {
  if (from.size() < 8 || from.size() != to.size()) return {};
  cv::theRNG().state = seed;
  cv::Mat F = cv::findFundamentalMat(from, to, cv::FM_RANSAC, threshold, 0.99);
  if (F.rows != 3) return {};  // several solutions or none
  return F;
}

VideoReader::VideoReader(const std::string& path) {
  if (!cap_.open(path)) throw std::runtime_error(path + ": OpenCV cannot open this video");
  width_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH));
  height_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT));
  fps_ = cap_.get(cv::CAP_PROP_FPS);
}

bool VideoReader::Next(cv::Mat& rgb) {
  cv::Mat bgr;
  if (!cap_.read(bgr) || bgr.empty()) return false;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return true;
}

namespace {

void BuildMaps(const RectifyCamera& cam, const char* side, cv::Mat& mapX, cv::Mat& mapY) {
  if (cam.size.width <= 0 || cam.size.height <= 0)
    throw std::invalid_argument(std::string(side) + ": rectification size must be positive");
  // CV_32F maps as ORB-SLAM2's stereo_euroc builds them; remap converts them to its
  // fixed-point form per call, which is exact for the identity.
  cv::initUndistortRectifyMap(cv::Mat(cam.K), cv::Mat(cam.D), cv::Mat(cam.R), cv::Mat(cam.P),
                              cam.size, CV_32F, mapX, mapY);
}

void RemapOne(const cv::Mat& in, const cv::Size& size, const cv::Mat& mapX, const cv::Mat& mapY,
              const char* side, cv::Mat& out) {
  if (in.type() != CV_8UC1 || in.size() != size)
    throw std::invalid_argument(std::string(side) + " image: expected 8-bit grey " +
                                std::to_string(size.width) + "x" + std::to_string(size.height) +
                                ", got " + std::to_string(in.cols) + "x" +
                                std::to_string(in.rows));
  cv::remap(in, out, mapX, mapY, cv::INTER_LINEAR);
}

}  // namespace

Rectifier::Rectifier(const RectifyCamera& left, const RectifyCamera& right)
    : leftSize_(left.size), rightSize_(right.size) {
  BuildMaps(left, "LEFT", leftMapX_, leftMapY_);
  BuildMaps(right, "RIGHT", rightMapX_, rightMapY_);
}

void Rectifier::Rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& outLeft,
                        cv::Mat& outRight) const {
  RemapOne(left, leftSize_, leftMapX_, leftMapY_, "left", outLeft);
  RemapOne(right, rightSize_, rightMapX_, rightMapY_, "right", outRight);
}

}  // namespace sfgslam::vision

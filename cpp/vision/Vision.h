// Classical vision primitives the Rust motion-removal pipeline borrows from OpenCV:
// dense optical flow (DIS), stereo disparity (SGBM), PnP and homography RANSAC, and
// video decoding. They are not part of the SLAM core (which never sees a flow field);
// they live here so that the core and the pipeline link one OpenCV.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/video/tracking.hpp>
#include <opencv2/videoio.hpp>

namespace sfgslam::vision {

// Dense Inverse Search optical flow (Kroeger et al. 2016), OpenCV's implementation,
// kept alive across frames so its buffers are reused.
class DenseFlow {
 public:
  // preset: cv::DISOpticalFlow::PRESET_ULTRAFAST (0), PRESET_FAST (1), PRESET_MEDIUM (2).
  // downscale > 1: DIS on images that many times smaller, the flow resized back
  // (bilinear) and its displacements scaled to full-size pixels. finerLevels: DIS stops
  // that many pyramid levels below the preset's finest (on an image shrunk 2^k times, k
  // levels finer estimate the flow at the preset's resolution of the full image).
  DenseFlow(int preset, int downscale, int finerLevels);
  // Flow at the pixels of `from` into `to` (both CV_8UC1, same size): `flow` gets
  // CV_32FC2 with from(p) ~ to(p + flow(p)).
  void Compute(const cv::Mat& from, const cv::Mat& to, cv::Mat& flow);

 private:
  cv::Ptr<cv::DISOpticalFlow> dis_;
  int downscale_;
  cv::Mat smallFrom_, smallTo_, smallFlow_, upFlow_;
};

// Semi-global block matching on a rectified pair; returns disparity in pixels
// (CV_32F, <= 0 where invalid).
cv::Mat StereoDisparity(const cv::Mat& left, const cv::Mat& right, int numDisparities,
                        int blockSize);

struct PnPSolution {
  bool ok = false;
  cv::Matx33d R;  // maps the 3D points' frame into the camera frame
  cv::Vec3d t;
  int inliers = 0;
  std::vector<uint8_t> inlierMask;
};

// EPnP inside RANSAC; `seed` resets OpenCV's RNG first so results are reproducible.
PnPSolution SolvePnPRansac(const std::vector<cv::Point3f>& object,
                           const std::vector<cv::Point2f>& image, const cv::Matx33d& K,
                           int iterations, float reprojectionError, double confidence,
                           uint64_t seed);

// Homography by RANSAC (from -> to); empty when it fails.
cv::Mat FitHomography(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to,
                      double threshold, uint64_t seed);

// Fundamental matrix by RANSAC (from -> to, x_to^T F x_from = 0); empty when it fails.
cv::Mat FitFundamental(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to,
                       double threshold, uint64_t seed);

// One camera of an online stereo rectification: the inputs of cv::initUndistortRectifyMap
// (EuRoC.yaml's LEFT.* / RIGHT.*). P is the 3x3 left block of the 3x4 projection.
struct RectifyCamera {
  cv::Matx33d K;
  cv::Vec<double, 5> D;  // k1 k2 p1 p2 k3
  cv::Matx33d R;
  cv::Matx33d P;
  cv::Size size;
};

// ORB-SLAM2's stereo_euroc rectification: undistort/rectify maps built once per camera,
// then a bilinear cv::remap of every raw pair into the rectified cameras the tracker uses.
class Rectifier {
 public:
  Rectifier(const RectifyCamera& left, const RectifyCamera& right);
  // Raw CV_8UC1 pair in (each the size its camera was built with), rectified pair out.
  void Rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& outLeft,
               cv::Mat& outRight) const;
  cv::Size leftSize() const { return leftSize_; }
  cv::Size rightSize() const { return rightSize_; }

 private:
  cv::Mat leftMapX_, leftMapY_, rightMapX_, rightMapY_;
  cv::Size leftSize_, rightSize_;
};

// Any file OpenCV's videoio reads, frame by frame as RGB.
class VideoReader {
 public:
  explicit VideoReader(const std::string& path);
  bool Next(cv::Mat& rgb);
  int width() const { return width_; }
  int height() const { return height_; }
  double fps() const { return fps_; }

 private:
  cv::VideoCapture cap_;
  int width_ = 0, height_ = 0;
  double fps_ = 0;
};

}  // namespace sfgslam::vision

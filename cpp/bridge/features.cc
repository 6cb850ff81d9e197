#include "bridge/features.h"

#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "sfgslam/src/bridge/features.rs.h"

namespace sfgslam::bridge {

namespace {

// Wraps a Rust byte slice as a single-channel image without copying; throws (which cxx
// turns into a Rust Err) when the slice does not hold width * height bytes.
cv::Mat gray_view(rust::Slice<const uint8_t> data, uint32_t width, uint32_t height,
                  const char* what) {
  const size_t expected = static_cast<size_t>(width) * height;
  if (data.size() != expected || width == 0 || height == 0) {
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(expected) +
                                " bytes for " + std::to_string(width) + "x" +
                                std::to_string(height) + ", got " +
                                std::to_string(data.size()));
  }
  return cv::Mat(static_cast<int>(height), static_cast<int>(width), CV_8UC1,
                 const_cast<uint8_t*>(data.data()));
}

}  // namespace

MaskCount orb_mask_count(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                         rust::Slice<const uint8_t> mask, uint32_t n_features) {
  const cv::Mat image = gray_view(gray, width, height, "image");
  const cv::Mat m = gray_view(mask, width, height, "mask");
  std::vector<cv::KeyPoint> keypoints;
  cv::ORB::create(static_cast<int>(n_features))->detect(image, keypoints);
  MaskCount count{0, 0};
  for (const auto& kp : keypoints) {
    const int x = cvRound(kp.pt.x), y = cvRound(kp.pt.y);
    const bool in = x >= 0 && y >= 0 && x < m.cols && y < m.rows && m.at<uint8_t>(y, x) != 0;
    (in ? count.inside : count.outside)++;
  }
  return count;
}

}  // namespace sfgslam::bridge

#include "bridge/features.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <opencv2/features2d.hpp>

#include "ORBextractor.h"
#include "ORBmatcher.h"
#include "sfgslam/src/bridge/features.rs.h"

namespace sfgslam::bridge {

namespace {

// The window search's ratio (ORB-SLAM2's monocular initialisation: 0.9).
constexpr float kWindowRatio = 0.9f;

void CheckSize(size_t got, uint32_t width, uint32_t height, const char* what) {
  const size_t expected = static_cast<size_t>(width) * height;
  if (got != expected || width == 0 || height == 0) {
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(expected) +
                                " values for " + std::to_string(width) + "x" +
                                std::to_string(height) + ", got " + std::to_string(got));
  }
}

ORBextractor MakeExtractor(const OrbConfig& o) {
  return ORBextractor(static_cast<int>(o.n_features), o.scale_factor, static_cast<int>(o.n_levels),
                      static_cast<int>(o.ini_th_fast), static_cast<int>(o.min_th_fast));
}

}  // namespace

cv::Mat GrayView(rust::Slice<const uint8_t> data, uint32_t width, uint32_t height, const char* what) {
  CheckSize(data.size(), width, height, what);
  return cv::Mat(static_cast<int>(height), static_cast<int>(width), CV_8UC1,
                 const_cast<uint8_t*>(data.data()));
}

cv::Mat DepthView(rust::Slice<const float> data, uint32_t width, uint32_t height) {
  CheckSize(data.size(), width, height, "depth");
  return cv::Mat(static_cast<int>(height), static_cast<int>(width), CV_32F,
                 const_cast<float*>(data.data()));
}

cv::Mat MaskView(rust::Slice<const uint8_t> data, uint32_t width, uint32_t height) {
  if (data.empty()) return cv::Mat();
  return GrayView(data, width, height, "mask");
}

Camera MakeCamera(const CameraConfig& c) {
  if (c.fx <= 0 || c.fy <= 0 || c.width == 0 || c.height == 0)
    throw std::invalid_argument("camera: fx, fy, width and height must be positive");
  Camera cam;
  cam.fx = c.fx;
  cam.fy = c.fy;
  cam.cx = c.cx;
  cam.cy = c.cy;
  cam.width = static_cast<int>(c.width);
  cam.height = static_cast<int>(c.height);
  cam.distCoef = c.k3 != 0.0
                     ? (cv::Mat_<float>(5, 1) << c.k1, c.k2, c.p1, c.p2, c.k3)
                     : (cv::Mat_<float>(4, 1) << c.k1, c.k2, c.p1, c.p2);
  cam.bf = c.bf;
  cam.b = c.bf / c.fx;
  cam.thDepth = c.bf * c.th_depth / c.fx;
  cam.Finalise();
  return cam;
}

MaskCount orb_mask_count(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                         rust::Slice<const uint8_t> mask, uint32_t n_features) {
  const cv::Mat image = GrayView(gray, width, height, "image");
  const cv::Mat m = GrayView(mask, width, height, "mask");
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

rust::Vec<FrontKeyPoint> opencv_orb_keypoints(rust::Slice<const uint8_t> gray, uint32_t width,
                                              uint32_t height, uint32_t n_features) {
  const cv::Mat image = GrayView(gray, width, height, "image");
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat desc;
  cv::ORB::create(static_cast<int>(n_features))->detectAndCompute(image, cv::noArray(), keypoints, desc);
  rust::Vec<FrontKeyPoint> out;
  for (const auto& k : keypoints)
    out.push_back({k.pt.x, k.pt.y, k.pt.x, k.pt.y, k.octave, k.angle, k.response, -1.0f, -1.0f, false});
  return out;
}

namespace {

// ORB-SLAM2's candidate search as published, the oracle for ORBextractor::CellCorners:
// cv::FAST with suppression on each cell's window, again at the low threshold when a
// cell found nothing.
std::vector<cv::KeyPoint> FastCellByCell(const cv::Mat& img, int iniTh, int minTh) {
  constexpr int kBorder = ORBextractor::FAST_BORDER;
  const int minB = ORBextractor::EDGE_THRESHOLD - kBorder;
  const int maxX = img.cols - ORBextractor::EDGE_THRESHOLD + kBorder;
  const int maxY = img.rows - ORBextractor::EDGE_THRESHOLD + kBorder;
  std::vector<cv::KeyPoint> out;
  if (maxX - minB < 2 * kBorder + 1 || maxY - minB < 2 * kBorder + 1) return out;
  const int nCols = std::max(1, (maxX - minB) / ORBextractor::CELL_SIZE);
  const int nRows = std::max(1, (maxY - minB) / ORBextractor::CELL_SIZE);
  const int wCell = (maxX - minB + nCols - 1) / nCols, hCell = (maxY - minB + nRows - 1) / nRows;
  for (int i = 0; i < nRows; i++) {
    const int y0 = minB + i * hCell;
    if (y0 >= maxY - 2 * kBorder) continue;
    for (int j = 0; j < nCols; j++) {
      const int x0 = minB + j * wCell;
      if (x0 >= maxX - 2 * kBorder) continue;
      const cv::Mat roi = img.rowRange(y0, std::min(y0 + hCell + 2 * kBorder, maxY))
                              .colRange(x0, std::min(x0 + wCell + 2 * kBorder, maxX));
      std::vector<cv::KeyPoint> cell;
      cv::FAST(roi, cell, iniTh, true);
      if (cell.empty()) cv::FAST(roi, cell, minTh, true);
      for (auto& k : cell) {
        k.pt += cv::Point2f(static_cast<float>(x0), static_cast<float>(y0));
        out.push_back(k);
      }
    }
  }
  return out;
}

}  // namespace

rust::Vec<FrontKeyPoint> fast_cell_corners(rust::Slice<const uint8_t> gray, uint32_t width,
                                           uint32_t height, uint32_t ini_th_fast,
                                           uint32_t min_th_fast, bool reference) {
  const cv::Mat image = GrayView(gray, width, height, "image");
  const int ini = static_cast<int>(ini_th_fast), min = static_cast<int>(min_th_fast);
  const std::vector<cv::KeyPoint> corners =
      reference ? FastCellByCell(image, ini, min) : ORBextractor::CellCorners(image, ini, min);
  rust::Vec<FrontKeyPoint> out;
  for (const auto& k : corners)
    out.push_back({k.pt.x, k.pt.y, k.pt.x, k.pt.y, k.octave, k.angle, k.response, -1.0f, -1.0f, false});
  return out;
}

OrbFeatures extract_orb(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                        const OrbConfig& orb) {
  const cv::Mat image = GrayView(gray, width, height, "image");
  ORBextractor extractor = MakeExtractor(orb);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat desc;
  extractor(image, keypoints, desc);
  OrbFeatures out;
  for (const auto& k : keypoints)
    out.keypoints.push_back(
        {k.pt.x, k.pt.y, k.pt.x, k.pt.y, k.octave, k.angle, k.response, -1.0f, -1.0f, false});
  const uint8_t* bytes = desc.ptr<uint8_t>();
  out.descriptors.reserve(desc.total());
  for (size_t i = 0; i < desc.total(); ++i) out.descriptors.push_back(bytes[i]);
  return out;
}

OrbRows opencv_orb_compute(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                           rust::Slice<const FrontKeyPoint> keypoints, float scale_factor,
                           uint32_t n_levels) {
  const cv::Mat image = GrayView(gray, width, height, "image");
  std::vector<cv::KeyPoint> kps;
  kps.reserve(keypoints.size());
  for (size_t i = 0; i < keypoints.size(); ++i) {
    const FrontKeyPoint& k = keypoints[i];
    const float size = ORBextractor::PATCH_SIZE * std::pow(scale_factor, static_cast<float>(k.octave));
    kps.emplace_back(k.x, k.y, size, k.angle, k.response, k.octave, static_cast<int>(i));
  }
  cv::Mat desc;
  cv::ORB::create(static_cast<int>(kps.size()), scale_factor, static_cast<int>(n_levels),
                  ORBextractor::EDGE_THRESHOLD, 0, 2, cv::ORB::HARRIS_SCORE,
                  ORBextractor::PATCH_SIZE)
      ->compute(image, kps, desc);
  OrbRows out;
  for (size_t j = 0; j < kps.size(); ++j) {
    out.indices.push_back(static_cast<uint32_t>(kps[j].class_id));
    const uint8_t* row = desc.ptr<uint8_t>(static_cast<int>(j));
    for (int c = 0; c < desc.cols; ++c) out.descriptors.push_back(row[c]);
  }
  return out;
}

std::unique_ptr<FrontFrame> build_frame_rgbd(const CameraConfig& camera, const OrbConfig& orb,
                                             rust::Slice<const uint8_t> gray,
                                             rust::Slice<const float> depth,
                                             rust::Slice<const uint8_t> mask) {
  const Camera cam = MakeCamera(camera);
  ORBextractor extractor = MakeExtractor(orb);
  return std::make_unique<FrontFrame>(Frame(GrayView(gray, camera.width, camera.height, "image"),
                                            DepthView(depth, camera.width, camera.height),
                                            MaskView(mask, camera.width, camera.height), 0.0,
                                            &extractor, cam, 0));
}

std::unique_ptr<FrontFrame> build_frame_stereo(const CameraConfig& camera, const OrbConfig& orb,
                                               rust::Slice<const uint8_t> left,
                                               rust::Slice<const uint8_t> right,
                                               rust::Slice<const uint8_t> mask) {
  const Camera cam = MakeCamera(camera);
  ORBextractor extLeft = MakeExtractor(orb), extRight = MakeExtractor(orb);
  return std::make_unique<FrontFrame>(Frame(GrayView(left, camera.width, camera.height, "left image"),
                                            GrayView(right, camera.width, camera.height, "right image"),
                                            MaskView(mask, camera.width, camera.height), 0.0,
                                            &extLeft, &extRight, cam, 0));
}

rust::Vec<FrontKeyPoint> FrontFrame::keypoints() const {
  rust::Vec<FrontKeyPoint> out;
  out.reserve(frame.N);
  for (int i = 0; i < frame.N; i++) {
    const cv::KeyPoint& k = frame.mvKeys[i];
    const cv::KeyPoint& u = frame.mvKeysUn[i];
    out.push_back({k.pt.x, k.pt.y, u.pt.x, u.pt.y, k.octave, k.angle, k.response, frame.mvDepth[i],
                   frame.mvuRight[i], static_cast<bool>(frame.mvbMasked[i])});
  }
  return out;
}

rust::Vec<uint8_t> FrontFrame::descriptors() const {
  rust::Vec<uint8_t> out;
  const cv::Mat& d = frame.mDescriptors;
  out.reserve(d.total());
  for (int r = 0; r < d.rows; r++)
    for (int c = 0; c < d.cols; c++) out.push_back(d.at<uint8_t>(r, c));
  return out;
}

rust::Vec<FrameMatch> match_in_window(const FrontFrame& a, const FrontFrame& b, float window) {
  ORBmatcher matcher(kWindowRatio, true);
  std::vector<int> m12;
  std::vector<cv::Point2f> around(a.frame.mvKeysUn.size());
  for (size_t i = 0; i < around.size(); i++) around[i] = a.frame.mvKeysUn[i].pt;
  matcher.SearchForInitialization(a.frame, b.frame, window, around, m12);
  rust::Vec<FrameMatch> out;
  for (size_t i = 0; i < m12.size(); i++)
    if (m12[i] >= 0) out.push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(m12[i])});
  return out;
}

}  // namespace sfgslam::bridge

#include "bridge/vision.h"

#include <stdexcept>
#include <string>

#include <opencv2/features2d.hpp>

#include "sfgslam/src/bridge/vision.rs.h"

namespace sfgslam::bridge::vision {

namespace {

cv::Mat gray_view(rust::Slice<const uint8_t> data, uint32_t width, uint32_t height,
                  const char* what) {
  const size_t expected = static_cast<size_t>(width) * height;
  if (width == 0 || height == 0 || data.size() != expected)
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(expected) +
                                " bytes, got " + std::to_string(data.size()));
  return cv::Mat(static_cast<int>(height), static_cast<int>(width), CV_8UC1,
                 const_cast<uint8_t*>(data.data()));
}

std::vector<cv::Point2f> points2(rust::Slice<const float> uv, const char* what) {
  if (uv.size() % 2 != 0) throw std::invalid_argument(std::string(what) + ": odd length");
  std::vector<cv::Point2f> out(uv.size() / 2);
  for (size_t i = 0; i < out.size(); ++i) out[i] = {uv[2 * i], uv[2 * i + 1]};
  return out;
}

rust::Vec<double> to_vec(const cv::Mat& m) {
  rust::Vec<double> out;
  if (m.empty()) return out;
  cv::Mat d;
  m.convertTo(d, CV_64F);
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c) out.push_back(d.at<double>(r, c));
  return out;
}

sfgslam::vision::RectifyCamera rectify_camera(const RectifyCalib& c) {
  sfgslam::vision::RectifyCamera cam;
  for (int i = 0; i < 9; ++i) cam.K.val[i] = c.k[i];
  for (int i = 0; i < 5; ++i) cam.D[i] = c.d[i];
  for (int i = 0; i < 9; ++i) cam.R.val[i] = c.r[i];
  // P is 3x4 row-major; its left 3x3 block is the new camera matrix.
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 3; ++col) cam.P(r, col) = c.p[4 * r + col];
  cam.size = cv::Size(static_cast<int>(c.width), static_cast<int>(c.height));
  return cam;
}

}  // namespace

Rectifier::Rectifier(const RectifyCalib& left, const RectifyCalib& right)
    : impl_(rectify_camera(left), rectify_camera(right)) {}

void Rectifier::rectify(rust::Slice<const uint8_t> left, rust::Slice<const uint8_t> right,
                        uint32_t width, uint32_t height, rust::Slice<uint8_t> out_left,
                        rust::Slice<uint8_t> out_right) const {
  const cv::Mat l = gray_view(left, width, height, "left image");
  const cv::Mat r = gray_view(right, width, height, "right image");
  const size_t n = static_cast<size_t>(width) * height;
  if (out_left.size() != n || out_right.size() != n)
    throw std::invalid_argument("rectified image buffers: expected " + std::to_string(n) +
                                " bytes each");
  // Views on the caller's buffers: remap writes in place when size and type match.
  cv::Mat outL(l.rows, l.cols, CV_8UC1, out_left.data());
  cv::Mat outR(r.rows, r.cols, CV_8UC1, out_right.data());
  impl_.Rectify(l, r, outL, outR);
  if (outL.data != out_left.data() || outR.data != out_right.data())
    throw std::logic_error("remap reallocated a rectified image buffer");
}

std::unique_ptr<Rectifier> new_rectifier(const RectifyCalib& left, const RectifyCalib& right) {
  return std::make_unique<Rectifier>(left, right);
}

void DenseFlow::compute(rust::Slice<const uint8_t> from, rust::Slice<const uint8_t> to,
                        uint32_t width, uint32_t height, rust::Slice<float> flow) {
  const cv::Mat a = gray_view(from, width, height, "flow source image");
  const cv::Mat b = gray_view(to, width, height, "flow target image");
  if (flow.size() != 2 * a.total()) throw std::invalid_argument("flow buffer: wrong size");
  cv::Mat out(a.rows, a.cols, CV_32FC2, flow.data());
  impl_.Compute(a, b, out);
  if (out.data != reinterpret_cast<uchar*>(flow.data())) {
    throw std::logic_error("DIS reallocated the flow buffer");
  }
}

bool VideoReader::next_frame(rust::Vec<uint8_t>& rgb) {
  cv::Mat frame;
  if (!impl_.Next(frame)) return false;
  const size_t n = frame.total() * 3;
  rgb.clear();
  rgb.reserve(n);
  const cv::Mat cont = frame.isContinuous() ? frame : frame.clone();
  for (size_t i = 0; i < n; ++i) rgb.push_back(cont.data[i]);
  return true;
}

std::unique_ptr<DenseFlow> new_dense_flow(int32_t preset, int32_t downscale,
                                          int32_t finer_levels) {
  return std::make_unique<DenseFlow>(preset, downscale, finer_levels);
}

void stereo_disparity(rust::Slice<const uint8_t> left, rust::Slice<const uint8_t> right,
                      uint32_t width, uint32_t height, int32_t num_disparities,
                      int32_t block_size, rust::Slice<float> disparity) {
  const cv::Mat l = gray_view(left, width, height, "left image");
  const cv::Mat r = gray_view(right, width, height, "right image");
  if (disparity.size() != l.total()) throw std::invalid_argument("disparity buffer: wrong size");
  const cv::Mat d = sfgslam::vision::StereoDisparity(l, r, num_disparities, block_size);
  std::copy(d.ptr<float>(), d.ptr<float>() + d.total(), disparity.data());
}

PnpResult solve_pnp_ransac(rust::Slice<const float> object, rust::Slice<const float> image,
                           std::array<double, 4> k, int32_t iterations,
                           float reprojection_error, double confidence, uint64_t seed) {
  if (object.size() % 3 != 0) throw std::invalid_argument("PnP object points: length % 3 != 0");
  std::vector<cv::Point3f> obj(object.size() / 3);
  for (size_t i = 0; i < obj.size(); ++i)
    obj[i] = {object[3 * i], object[3 * i + 1], object[3 * i + 2]};
  const auto img = points2(image, "PnP image points");
  if (img.size() != obj.size()) throw std::invalid_argument("PnP: point counts differ");
  const cv::Matx33d K(k[0], 0, k[2], 0, k[1], k[3], 0, 0, 1);
  const auto sol = sfgslam::vision::SolvePnPRansac(obj, img, K, iterations, reprojection_error,
                                                  confidence, seed);
  PnpResult out;
  out.ok = sol.ok;
  out.inliers = static_cast<uint32_t>(sol.inliers);
  for (int i = 0; i < 9; ++i) out.rotation[i] = sol.R.val[i];
  for (int i = 0; i < 3; ++i) out.translation[i] = sol.t[i];
  for (uint8_t m : sol.inlierMask) out.inlier_mask.push_back(m);
  return out;
}

rust::Vec<double> fit_homography(rust::Slice<const float> from, rust::Slice<const float> to,
                                 double threshold, uint64_t seed) {
  return to_vec(sfgslam::vision::FitHomography(points2(from, "homography source"),
                                               points2(to, "homography target"), threshold,
                                               seed));
}

rust::Vec<double> fit_fundamental(rust::Slice<const float> from, rust::Slice<const float> to,
                                  double threshold, uint64_t seed) {
  return to_vec(sfgslam::vision::FitFundamental(points2(from, "fundamental source"),
                                                points2(to, "fundamental target"), threshold,
                                                seed));
}

rust::Vec<float> detect_orb(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                            uint32_t n_features) {
  const cv::Mat image = gray_view(gray, width, height, "image");
  std::vector<cv::KeyPoint> keypoints;
  cv::ORB::create(static_cast<int>(n_features))->detect(image, keypoints);
  rust::Vec<float> out;
  for (const auto& kp : keypoints) {
    out.push_back(kp.pt.x);
    out.push_back(kp.pt.y);
  }
  return out;
}

std::unique_ptr<VideoReader> open_video(rust::Str path) {
  return std::make_unique<VideoReader>(std::string(path));
}

}  // namespace sfgslam::bridge::vision

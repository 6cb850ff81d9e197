// C++ side of src/bridge/vision.rs: slices in, cv::Mat views, calls into cpp/vision/.
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include "rust/cxx.h"
#include "vision/Vision.h"

namespace sfgslam::bridge::vision {

struct PnpResult;
struct RectifyCalib;

class Rectifier {
 public:
  Rectifier(const RectifyCalib& left, const RectifyCalib& right);
  void rectify(rust::Slice<const uint8_t> left, rust::Slice<const uint8_t> right, uint32_t width,
               uint32_t height, rust::Slice<uint8_t> out_left,
               rust::Slice<uint8_t> out_right) const;

 private:
  sfgslam::vision::Rectifier impl_;
};

class DenseFlow {
 public:
  DenseFlow(int preset, int downscale, int finerLevels) : impl_(preset, downscale, finerLevels) {}
  void compute(rust::Slice<const uint8_t> from, rust::Slice<const uint8_t> to, uint32_t width,
               uint32_t height, rust::Slice<float> flow);

 private:
  sfgslam::vision::DenseFlow impl_;
};

class VideoReader {
 public:
  explicit VideoReader(const std::string& path) : impl_(path) {}
  bool next_frame(rust::Vec<uint8_t>& rgb);
  int32_t width() const { return impl_.width(); }
  int32_t height() const { return impl_.height(); }
  double fps() const { return impl_.fps(); }

 private:
  sfgslam::vision::VideoReader impl_;
};

std::unique_ptr<DenseFlow> new_dense_flow(int32_t preset, int32_t downscale,
                                          int32_t finer_levels);
void stereo_disparity(rust::Slice<const uint8_t> left, rust::Slice<const uint8_t> right,
                      uint32_t width, uint32_t height, int32_t num_disparities,
                      int32_t block_size, rust::Slice<float> disparity);
PnpResult solve_pnp_ransac(rust::Slice<const float> object, rust::Slice<const float> image,
                           std::array<double, 4> k, int32_t iterations,
                           float reprojection_error, double confidence, uint64_t seed);
rust::Vec<double> fit_homography(rust::Slice<const float> from, rust::Slice<const float> to,
                                 double threshold, uint64_t seed);
rust::Vec<double> fit_fundamental(rust::Slice<const float> from, rust::Slice<const float> to,
                                  double threshold, uint64_t seed);
rust::Vec<float> detect_orb(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                            uint32_t n_features);
std::unique_ptr<Rectifier> new_rectifier(const RectifyCalib& left, const RectifyCalib& right);
std::unique_ptr<VideoReader> open_video(rust::Str path);

}  // namespace sfgslam::bridge::vision

// The C++ side of the Rust bridge: thin wrappers that turn plain slices into
// cv::Mat views and call into the core. No algorithm lives here.
#pragma once

#include <cstdint>
#include <memory>

#include <opencv2/core.hpp>

#include "Frame.h"
#include "rust/cxx.h"

namespace sfgslam::bridge {

struct MaskCount;
struct CameraConfig;
struct OrbConfig;
struct FrontKeyPoint;
struct FrameMatch;
struct OrbRows;
struct OrbFeatures;

// A Frame built from Rust images, for front-end tests.
class FrontFrame {
 public:
  explicit FrontFrame(Frame f) : frame(std::move(f)) {}
  rust::Vec<FrontKeyPoint> keypoints() const;
  rust::Vec<uint8_t> descriptors() const;
  Frame frame;
};

MaskCount orb_mask_count(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                         rust::Slice<const uint8_t> mask, uint32_t n_features);
rust::Vec<FrontKeyPoint> opencv_orb_keypoints(rust::Slice<const uint8_t> gray, uint32_t width,
                                              uint32_t height, uint32_t n_features);
OrbRows opencv_orb_compute(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                           rust::Slice<const FrontKeyPoint> keypoints, float scale_factor,
                           uint32_t n_levels);
rust::Vec<FrontKeyPoint> fast_cell_corners(rust::Slice<const uint8_t> gray, uint32_t width,
                                           uint32_t height, uint32_t ini_th_fast,
                                           uint32_t min_th_fast, bool reference);
OrbFeatures extract_orb(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                        const OrbConfig& orb);
std::unique_ptr<FrontFrame> build_frame_rgbd(const CameraConfig& camera, const OrbConfig& orb,
                                             rust::Slice<const uint8_t> gray,
                                             rust::Slice<const float> depth,
                                             rust::Slice<const uint8_t> mask);
std::unique_ptr<FrontFrame> build_frame_stereo(const CameraConfig& camera, const OrbConfig& orb,
                                               rust::Slice<const uint8_t> left,
                                               rust::Slice<const uint8_t> right,
                                               rust::Slice<const uint8_t> mask);
rust::Vec<FrameMatch> match_in_window(const FrontFrame& a, const FrontFrame& b, float window);

// Shared by the bridges: views of Rust slices and the core's settings.
cv::Mat GrayView(rust::Slice<const uint8_t> data, uint32_t width, uint32_t height, const char* what);
cv::Mat DepthView(rust::Slice<const float> data, uint32_t width, uint32_t height);
// Empty slice: no mask.
cv::Mat MaskView(rust::Slice<const uint8_t> data, uint32_t width, uint32_t height);
Camera MakeCamera(const CameraConfig& c);

}  // namespace sfgslam::bridge

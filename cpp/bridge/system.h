// C++ side of the system bridge: a thin owner of sfgslam::System that converts slices
// to cv::Mat views and Eigen poses to arrays. No algorithm lives here.
#pragma once

#include <cstdint>
#include <memory>

#include "System.h"
#include "Vocabulary.h"
#include "rust/cxx.h"

namespace sfgslam::bridge {

struct SystemConfig;
struct TrackOutput;
struct StampedPose;
struct LoopClosure;
struct LocalMappingWork;

class SlamSystem {
 public:
  SlamSystem(const SystemSettings& settings, std::shared_ptr<const ORBVocabulary> vocabulary,
             uint32_t width, uint32_t height)
      : system(settings, std::move(vocabulary)), width(width), height(height) {}
  TrackOutput track_rgbd(rust::Slice<const uint8_t> gray, rust::Slice<const float> depth,
                         rust::Slice<const uint8_t> mask, double stamp);
  TrackOutput track_stereo(rust::Slice<const uint8_t> left, rust::Slice<const uint8_t> right,
                           rust::Slice<const uint8_t> mask, double stamp);
  TrackOutput track_mono(rust::Slice<const uint8_t> gray, rust::Slice<const uint8_t> mask,
                         double stamp);
  void shutdown();
  rust::Vec<rust::String> worker_errors();
  uint64_t worker_error_count() const;
  rust::Vec<LocalMappingWork> local_mapping_work() const;
  rust::Vec<StampedPose> camera_trajectory();
  rust::Vec<StampedPose> keyframe_trajectory();
  rust::Vec<LoopClosure> loop_closures();

 private:
  System system;
  uint32_t width, height;
};

std::unique_ptr<SlamSystem> new_system(const SystemConfig& config,
                                       std::unique_ptr<ORBVocabulary> vocabulary);

}  // namespace sfgslam::bridge

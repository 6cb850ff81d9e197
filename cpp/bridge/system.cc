#include "bridge/system.h"

#include "bridge/features.h"
#include "sfgslam/src/bridge/system.rs.h"

namespace sfgslam::bridge {

namespace {

std::array<double, 16> RowMajor(const Eigen::Matrix4d& T) {
  std::array<double, 16> a{};
  for (int r = 0; r < 4; r++)
    for (int c = 0; c < 4; c++) a[4 * r + c] = T(r, c);
  return a;
}

TrackOutput Convert(const sfgslam::TrackOutput& o) {
  TrackOutput out;
  out.state = o.state;
  out.tcw = RowMajor(o.Tcw);
  out.keypoints = static_cast<uint32_t>(o.keypoints);
  out.masked = static_cast<uint32_t>(o.masked);
  out.inliers = static_cast<uint32_t>(o.inliers);
  out.keyframe = o.keyframe;
  out.moving_culled = static_cast<uint32_t>(o.movingCulled);
  return out;
}

rust::Vec<StampedPose> Convert(const std::vector<sfgslam::StampedPose>& poses) {
  rust::Vec<StampedPose> out;
  out.reserve(poses.size());
  for (const auto& p : poses) out.push_back({p.stamp, RowMajor(p.Twc), p.lost});
  return out;
}

}  // namespace

std::unique_ptr<SlamSystem> new_system(const SystemConfig& config,
                                       std::unique_ptr<ORBVocabulary> vocabulary) {
  if (!vocabulary) throw std::invalid_argument("new_system: no vocabulary");
  SystemSettings s;
  s.cam = MakeCamera(config.camera);
  switch (config.sensor) {
    case SystemSensor::Monocular: s.sensor = Sensor::MONOCULAR; break;
    case SystemSensor::Stereo: s.sensor = Sensor::STEREO; break;
    case SystemSensor::Rgbd: s.sensor = Sensor::RGBD; break;
    default: throw std::invalid_argument("system: unknown sensor");
  }
  if (s.sensor != Sensor::MONOCULAR && config.camera.bf <= 0)
    throw std::invalid_argument("camera: bf must be positive for stereo / RGB-D");
  s.nFeatures = static_cast<int>(config.orb.n_features);
  s.scaleFactor = config.orb.scale_factor;
  s.nLevels = static_cast<int>(config.orb.n_levels);
  s.iniThFAST = static_cast<int>(config.orb.ini_th_fast);
  s.minThFAST = static_cast<int>(config.orb.min_th_fast);
  s.fps = config.camera.fps > 0 ? config.camera.fps : 30.0;
  s.deterministic = config.deterministic;
  s.loopClosing = config.loop_closing;
  return std::make_unique<SlamSystem>(s, std::shared_ptr<const ORBVocabulary>(std::move(vocabulary)),
                                      config.camera.width, config.camera.height);
}

TrackOutput SlamSystem::track_rgbd(rust::Slice<const uint8_t> gray, rust::Slice<const float> depth,
                                   rust::Slice<const uint8_t> mask, double stamp) {
  return Convert(system.TrackRGBD(GrayView(gray, width, height, "image"),
                                  DepthView(depth, width, height), MaskView(mask, width, height),
                                  stamp));
}

TrackOutput SlamSystem::track_stereo(rust::Slice<const uint8_t> left, rust::Slice<const uint8_t> right,
                                     rust::Slice<const uint8_t> mask, double stamp) {
  return Convert(system.TrackStereo(GrayView(left, width, height, "left image"),
                                    GrayView(right, width, height, "right image"),
                                    MaskView(mask, width, height), stamp));
}

TrackOutput SlamSystem::track_mono(rust::Slice<const uint8_t> gray, rust::Slice<const uint8_t> mask,
                                   double stamp) {
  return Convert(system.TrackMonocular(GrayView(gray, width, height, "image"),
                                       MaskView(mask, width, height), stamp));
}

void SlamSystem::shutdown() { system.Shutdown(); }

rust::Vec<rust::String> SlamSystem::worker_errors() {
  rust::Vec<rust::String> out;
  for (const std::string& e : system.GetWorkerErrors()) out.push_back(rust::String::lossy(e));
  return out;
}

uint64_t SlamSystem::worker_error_count() const { return system.GetWorkerErrorCount(); }

rust::Vec<LocalMappingWork> SlamSystem::local_mapping_work() const {
  rust::Vec<LocalMappingWork> out;
  for (const auto& w : system.GetLocalMappingWork())
    out.push_back(LocalMappingWork{w.ms, static_cast<uint32_t>(w.newPoints)});
  return out;
}

rust::Vec<StampedPose> SlamSystem::camera_trajectory() { return Convert(system.GetCameraTrajectory()); }

rust::Vec<LoopClosure> SlamSystem::loop_closures() {
  rust::Vec<LoopClosure> out;
  for (const LoopEvent& e : system.GetLoops())
    out.push_back({e.stamp, e.loopStamp, e.keyFrameId, e.loopKeyFrameId, static_cast<uint32_t>(e.matches)});
  return out;
}

rust::Vec<StampedPose> SlamSystem::keyframe_trajectory() {
  return Convert(system.GetKeyFrameTrajectory());
}

}  // namespace sfgslam::bridge

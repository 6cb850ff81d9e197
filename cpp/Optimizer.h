// The domain side of bundle adjustment: copies frames, keyframes and map points into the
// plain problems of optimize/Problems.h, runs them, and writes the results back. This is
// where the mask rule is enforced for optimisation: a masked keypoint contributes no
// residual, and a map point with no unmasked observation is not optimised.
#pragma once

namespace sfgslam {

class Frame;
class KeyFrame;
class Map;

class Optimizer {
 public:
  // Motion-only BA of the frame's pose over its matched map points; flags outliers in
  // F->mvbOutlier and returns the number of inliers.
  static int PoseOptimization(Frame* F);
  // Local BA around kf: kf and its covisible keyframes and their points are optimised,
  // the other keyframes that see those points are held fixed. Outlier observations
  // are removed from the map afterwards. `stop` is polled (may be null).
  static void LocalBundleAdjustment(KeyFrame* kf, bool* stop, Map* map);
  // Global BA (ORB-SLAM2's GlobalBundleAdjustemnt): every good keyframe and map point of
  // the map, `iterations` Levenberg-Marquardt iterations under the Huber kernel, the
  // first keyframe (lowest id: the map's origin) held fixed. Masked keypoints add no
  // residual; a point seen only through masked keypoints is left out. No outlier is
  // erased (as ORB-SLAM2). Returns true when the result was written back; false, with the
  // map untouched, when `stop` (polled, may be null) was raised or the input was
  // degenerate. With lockMap the write-back holds
  // Map::mMutexMapUpdate (the loop-closing thread); without, the caller holds it.
  static bool GlobalBundleAdjustment(Map* map, int iterations, bool* stop, bool lockMap = false);
};

}  // namespace sfgslam

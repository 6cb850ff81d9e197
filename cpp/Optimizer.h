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
};

}  // namespace sfgslam

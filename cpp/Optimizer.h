// The domain side of bundle adjustment: copies frames, keyframes and map points into the
// plain problems of optimize/Problems.h, runs them, and writes the results back. This is
// where the mask rule is enforced for optimisation: a masked keypoint contributes no
// residual, and a map point with no unmasked observation is not optimised.
#pragma once

#include <atomic>
#include <map>
#include <vector>

#include "Ordering.h"
#include "Sim3Solver.h"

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
  static void LocalBundleAdjustment(KeyFrame* kf, const std::atomic<bool>* stop, Map* map);
  // Global BA (ORB-SLAM2's GlobalBundleAdjustemnt): every good keyframe and map point,
  // `iterations` LM iterations under the Huber kernel, the lowest-id keyframe (the map's
  // origin) held. Masked keypoints add no residual; no outlier is erased. loopKF = 0
  // writes the result into the map; otherwise it goes to mTcwGBA / mPosGBA, tagged
  // mnBAGlobalForKF = loopKF, for loop closing to merge. Returns false, with nothing
  // written, when `stop` (polled, may be null) was raised or the input was degenerate.
  // lockMap: take Map::mMutexMapUpdate (the loop-closing thread); without, the caller
  // holds it (tracking's monocular initialisation).
  static bool GlobalBundleAdjustment(Map* map, int iterations, const std::atomic<bool>* stop, long loopKF = 0,
                                     bool lockMap = true);
  // Loop closing's pose-graph optimisation over the spanning tree, the loop edges (old and
  // new) and the strong covisibility edges, with loopKF held; then every map point moves
  // with the keyframe it was corrected by (or its reference keyframe).
  static void OptimizeEssentialGraph(Map* map, KeyFrame* loopKF, KeyFrame* curKF,
                                     const KeyFrameMap<Sim3Solver::Sim3>& nonCorrected,
                                     const KeyFrameMap<Sim3Solver::Sim3>& corrected,
                                     const std::map<KeyFrame*, KeyFrameSet, ById>& loopConnections,
                                     bool fixScale);
  // ORB-SLAM2's OptimizeSim3: S12 (kf2's camera frame to kf1's) refined on the
  // reprojection errors of the matched map points in both keyframes; matches[i] pairs
  // kf1's keypoint i with kf2's point. Outliers are cleared from `matches`; returns the
  // inlier count (0 when the input is degenerate).
  static int OptimizeSim3(KeyFrame* kf1, KeyFrame* kf2, std::vector<MapPoint*>& matches,
                          Sim3Solver::Sim3& S12, double chi2, bool fixScale);
};

}  // namespace sfgslam

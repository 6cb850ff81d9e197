// Monocular two-view initialisation (ORB-SLAM2's Initializer, Mur-Artal & Tardos 2015/2017,
// written here from the published algorithm). Plain data in and out: undistorted keypoints,
// index pairs and K; the Tracking adapter builds the initial map from the result.
//
// Both a homography (planar or low-parallax scenes) and a fundamental matrix (general 3D
// scenes) are fitted by RANSAC in parallel on the same random 8-point sets; the model
// whose symmetric transfer score dominates is decomposed into motion hypotheses, and the
// one that triangulates clearly more points in front of both cameras wins. When no
// hypothesis wins clearly, or the parallax is too small, it refuses: a bad initial map
// poisons everything after it, and the next frame gets another try.
//
// Tracking's adapter: construct from the reference frame's undistorted keypoints and
// mask flags; call Initialize with the current frame's and the initial-search matches;
// on success build the map from the triangulated matches (reference frame = world).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

namespace sfgslam {

class Initializer {
 public:
  enum class Model { kNone, kHomography, kFundamental };

  struct Result {
    bool initialized = false;
    Model model = Model::kNone;  // the model selected by the score ratio (even on failure)
    // Motion of the current camera w.r.t. the reference: x_cur = R21 * x_ref + t21, with
    // |t21| = 1 (monocular scale is free; the caller rescales by the median depth).
    Eigen::Matrix3d R21 = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t21 = Eigen::Vector3d::Zero();
    // Per match (same order as the input): the point in the reference camera frame, and
    // whether it is a map point candidate (in front of both cameras, reprojects within
    // 2 sigma, parallax above ~0.36 deg). Untriangulated entries hold zeros.
    std::vector<Eigen::Vector3d> points;
    std::vector<bool> triangulated;
    double scoreH = 0.0, scoreF = 0.0, ratioH = 0.0;  // ratioH = SH / (SH + SF)
    int usableMatches = 0;  // matches with neither keypoint masked
    int inliers = 0;        // inliers of the selected model
    int bestGood = 0;       // points passing the checks for the best hypothesis
    int secondGood = 0;     // ... and for the runner-up
    double parallaxDeg = 0.0;
    std::string failure;  // why it refused (empty on success)
  };

  // `referenceKeys` are the reference frame's undistorted keypoints; `referenceMasked`
  // (empty, or one flag per keypoint) marks keypoints under the motion mask. `sigma` is
  // the keypoint noise in pixels at the finest level; `seed` fixes the RANSAC sets.
  // Throws std::invalid_argument on a bad K, sigma or iteration count.
  Initializer(const Eigen::Matrix3d& K, std::vector<cv::Point2f> referenceKeys,
              std::vector<bool> referenceMasked = {}, double sigma = 1.0,
              int iterations = 200, uint64_t seed = 0);

  // `matches` pairs (reference index, current index). A match is used only when neither
  // of its keypoints is masked. Throws std::invalid_argument on an out-of-range index or a
  // mask of the wrong length; a refusal is a Result with initialized = false.
  Result Initialize(const std::vector<cv::Point2f>& currentKeys,
                    const std::vector<std::pair<int, int>>& matches,
                    const std::vector<bool>& currentMasked = {}) const;

 private:
  Eigen::Matrix3d K_;
  std::vector<cv::Point2f> keys1_;
  std::vector<bool> masked1_;
  double sigma_;
  int iterations_;
  uint64_t seed_;
};

}  // namespace sfgslam

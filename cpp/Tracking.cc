#include "Tracking.h"

#include <algorithm>

#include <cmath>
#include <memory>

#include "Initializer.h"
#include "KeyFrame.h"
#include "KeyFrameDatabase.h"
#include "LocalMapping.h"
#include "LoopClosing.h"
#include "Map.h"
#include "MapPoint.h"
#include "ORBextractor.h"
#include "ORBmatcher.h"
#include "Optimizer.h"
#include "solve/PnP.h"

namespace sfgslam {

namespace {
// Initialisation needs more than 500 usable keypoints (ORB-SLAM2).
constexpr int kMinInitKeyPoints = 500;
// Motion model: radius 7 px for stereo, 15 otherwise (RGB-D and monocular), doubled
// under 20 matches.
constexpr float kMotionRadiusStereo = 7.0f;
constexpr float kMotionRadiusRGBD = 15.0f;
// Monocular initialisation (ORB-SLAM2): a reference frame needs more than 100 unmasked
// keypoints; its keypoints are searched in a 100 px window around where they were last
// matched (ORBmatcher::SearchForInitialization, all octaves) with ratio 0.9, and at least
// 100 matches keep it, else the next frame becomes the reference. The initialiser runs
// 200 RANSAC iterations with sigma 1 px; the initial map gets 20 global BA iterations
// and is rejected when the second keyframe tracks fewer than 100 points.
constexpr int kMinMonoInitKeyPoints = 100;
constexpr float kMonoInitWindow = 100.0f;
constexpr float kMonoInitRatio = 0.9f;
constexpr int kMinMonoInitMatches = 100;
constexpr double kMonoInitSigma = 1.0;
constexpr int kMonoInitIterations = 200;
constexpr int kInitialMapBAIterations = 20;
constexpr int kMinInitialMapPoints = 100;
// Median depth of the initial map: the median (quantile 1/2).
constexpr int kMedianQuantile = 2;
// The initialisation extractor takes this many times the features (ORB-SLAM2: 2).
constexpr int kIniFeaturesFactor = 2;
// Masked keypoints never track, so a mask over a share s of the image would leave
// tracking (1 - s) of ORB-SLAM2's nFeatures: the extraction budget is nFeatures / (1 - s)
// instead, spread by the octree over the image as before, so that the static part gets
// about nFeatures (ours, not ORB-SLAM2's, which has no mask). At most this factor: a mask
// over half the image doubles it, the extraction cost with it.
constexpr float kMaxMaskedBudgetScale = 2.0f;
// The initial map waits for 3 degrees of parallax, where ORB-SLAM2's Initializer takes
// 1: over a small baseline the two-view solution trades rotation against depth (the
// bas-relief ambiguity: measured, 0.5 degrees of rotation error against depths 10-28%
// off), the next frames then see their sideways motion as rotation, and the keyframes
// made from them collapse the scale. On the synthetic static room (slow hand-held motion,
// 30 Hz) a map built at 1.75 degrees gave a Sim(3) keyframe ATE of 2.5-5 cm, at 3 degrees
// 0.4-1.5 cm, after 18-20 frames instead of 8.
constexpr double kMinInitParallaxDeg = 3.0;
constexpr int kMinMotionMatches = 20;
constexpr float kMotionRatio = 0.9f;
// Reference keyframe: bag-of-words matching, ratio 0.7, >= 15 matches.
constexpr float kReferenceRatio = 0.7f;
constexpr int kMinReferenceMatches = 15;
// Relocalisation (ORB-SLAM2): BoW ratio 0.75 and >= 15 matches per candidate; EPnP RANSAC
// per candidate (solve/PnP.h), >= 10 inliers after pose optimisation; then projection
// searches at radius 10 (ORB distance 100) and 3 (distance 64) until 50 inliers.
constexpr float kRelocRatio = 0.75f;
constexpr int kMinRelocMatches = 15;
// PnP RANSAC iterations per candidate per round (ORB-SLAM2: 5); the solver's own
// parameters (0.99, at least max(10, half the matches) inliers, 300 iterations, chi2
// 5.991 x the octave's sigma^2) are ORB-SLAM2's, in solve/PnP.h.
constexpr int kPnPIterationsPerRound = 5;
constexpr int kMinPnPInliers = 10;
constexpr float kRelocWideRadius = 10.0f;
constexpr int kRelocWideDistance = 100;
constexpr float kRelocNarrowRadius = 3.0f;
constexpr int kRelocNarrowDistance = 64;
constexpr int kMinRelocInliers = 50;
constexpr int kMinRelocRetryInliers = 30;
// Right after a relocalisation: no motion model for 2 frames, local search radius 5 for
// them, and 50 local-map inliers needed (no new keyframe) for fps frames.
constexpr long kRelocNoMotionFrames = 2;
constexpr float kLocalRadiusAfterReloc = 5.0f;
constexpr int kMinLocalInliersAfterReloc = 50;
// A pose needs at least 10 inlier map points.
constexpr int kMinPoseInliers = 10;
// Local map: ratio 0.8, radius 1 (3 for RGB-D), at most 80 keyframes; lost under 30 inliers.
constexpr float kLocalMapRatio = 0.8f;
constexpr float kLocalRadiusStereo = 1.0f;
constexpr float kLocalRadiusRGBD = 3.0f;
constexpr size_t kMaxLocalKeyFrames = 80;
constexpr int kMinLocalInliers = 30;
constexpr float kViewingCosLimit = 0.5f;
// The moving-mask rule (ours; ORB-SLAM2 has no mask). A map point made before its object
// started moving is seen on the mover when a masked keypoint within
// kMovingSearchRadius (times the octave's scale) of its projection matches its
// descriptor under ORB-SLAM2's strict TH_LOW, better than the local map's ratio to the
// second best, and lies at least kMovedMinPixels (scaled) from the projection: the
// point is no longer where the static map puts it, and it is on a mover. A static point
// merely hidden by a mover fails the descriptor test; a static point under the mask's
// halo fails the displacement test. While seen on the mover it does not count in
// tracking; after kMovingFramesToCull consecutive frames it is culled (out of tracking,
// the map and bundle adjustment), so a point on a person who stands up cannot hold the
// map.
constexpr float kMovingSearchRadius = 20.0f;
constexpr float kMovedMinPixels = 4.0f;
constexpr int kMovingFramesToCull = 2;
// A map with at most this many keyframes is reset when tracking is lost.
constexpr long kResetKeyFrames = 5;
// Keyframe decision constants.
constexpr int kMinTrackedClose = 100;
constexpr int kMinUntrackedClose = 70;
constexpr float kRefRatio = 0.75f;
constexpr float kRefRatioFirst = 0.4f;
constexpr float kRefRatioMono = 0.9f;
constexpr float kWeakTracking = 0.25f;
constexpr int kMinKeyFrameInliers = 15;
constexpr int kMaxQueuedKeyFrames = 3;
// New keyframes create all close points, or at least the 100 nearest.
constexpr int kMinNewPoints = 100;
}  // namespace

Tracking::Tracking(const SystemSettings& settings, const ORBVocabulary* vocabulary,
                   KeyFrameDatabase* keyFrameDB, Map* map, LocalMapping* localMapper,
                   LoopClosing* loopCloser)
    : mSettings(settings),
      mpVocabulary(vocabulary),
      mpKeyFrameDB(keyFrameDB),
      mpMap(map),
      mpLocalMapper(localMapper),
      mpLoopCloser(loopCloser) {
  mpORBextractorLeft = std::make_unique<ORBextractor>(settings.nFeatures, settings.scaleFactor,
                                                      settings.nLevels, settings.iniThFAST,
                                                      settings.minThFAST);
  if (settings.sensor == Sensor::STEREO)
    mpORBextractorRight = std::make_unique<ORBextractor>(settings.nFeatures, settings.scaleFactor,
                                                         settings.nLevels, settings.iniThFAST,
                                                         settings.minThFAST);
  if (settings.sensor == Sensor::MONOCULAR)
    mpIniORBextractor = std::make_unique<ORBextractor>(kIniFeaturesFactor * settings.nFeatures,
                                                       settings.scaleFactor, settings.nLevels,
                                                       settings.iniThFAST, settings.minThFAST);
  mMaxFrames = std::max(1, static_cast<int>(settings.fps));
}

Tracking::~Tracking() = default;

void Tracking::BudgetFeatures(const cv::Mat& mask) {
  float scale = 1.0f;
  // A mask of the wrong type is refused by Frame, with its own message.
  if (!mask.empty() && mask.type() == CV_8UC1) {
    const float share = static_cast<float>(cv::countNonZero(mask)) / mask.total();
    scale = std::min(kMaxMaskedBudgetScale, 1.0f / std::max(1.0f - share, 1e-3f));
  }
  const auto budget = [scale](int base) { return static_cast<int>(std::lround(base * scale)); };
  mpORBextractorLeft->SetBudget(budget(mSettings.nFeatures));
  if (mpORBextractorRight) mpORBextractorRight->SetBudget(budget(mSettings.nFeatures));
  if (mpIniORBextractor) mpIniORBextractor->SetBudget(budget(kIniFeaturesFactor * mSettings.nFeatures));
}

Eigen::Matrix4d Tracking::GrabImageRGBD(const cv::Mat& gray, const cv::Mat& depth,
                                        const cv::Mat& mask, double stamp) {
  BudgetFeatures(mask);
  mCurrentFrame = Frame(gray, depth, mask, stamp, mpORBextractorLeft.get(), mSettings.cam, mnNextFrameId++);
  Track();
  return mCurrentFrame.GetPose();
}

Eigen::Matrix4d Tracking::GrabImageStereo(const cv::Mat& left, const cv::Mat& right,
                                          const cv::Mat& mask, double stamp) {
  BudgetFeatures(mask);
  mCurrentFrame = Frame(left, right, mask, stamp, mpORBextractorLeft.get(),
                        mpORBextractorRight.get(), mSettings.cam, mnNextFrameId++);
  Track();
  return mCurrentFrame.GetPose();
}

Eigen::Matrix4d Tracking::GrabImageMonocular(const cv::Mat& gray, const cv::Mat& mask,
                                             double stamp) {
  BudgetFeatures(mask);
  const bool initialising = mState == NO_IMAGES_YET || mState == NOT_INITIALIZED;
  ORBextractor* extractor = initialising ? mpIniORBextractor.get() : mpORBextractorLeft.get();
  mCurrentFrame = Frame(gray, mask, stamp, extractor, mSettings.cam, mnNextFrameId++);
  Track();
  return mCurrentFrame.GetPose();
}

void Tracking::Track() {
  mbNewKeyFrame = false;
  mnMovingCulled = 0;
  mnMatchesInliers = 0;
  const bool wasOK = mState == OK;
  if (mState == NO_IMAGES_YET) mState = NOT_INITIALIZED;
  std::unique_lock<std::mutex> lock(mpMap->mMutexMapUpdate);
  if (mState == NOT_INITIALIZED) {
    if (mSettings.sensor == Sensor::MONOCULAR) {
      MonocularInitialization();
    } else {
      StereoInitialization();
    }
    if (mState != OK) {
      Record();
      return;
    }
  } else {
    bool ok;
    if (mState == OK) {
      CheckReplacedInLastFrame();
      ok = false;
      const bool justRelocalised =
          mnLastRelocFrameId >= 0 && mCurrentFrame.mnId < mnLastRelocFrameId + kRelocNoMotionFrames;
      if (mbVelocity && !justRelocalised) ok = TrackWithMotionModel();
      if (!ok) ok = TrackReferenceKeyFrame();
    } else {
      ok = Relocalization();
    }
    mCurrentFrame.mpReferenceKF = mpReferenceKF;
    if (ok) ok = TrackLocalMap();
    mState = ok ? OK : LOST;

    if (ok) {
      // A velocity only across consecutive tracked frames.
      if (wasOK && mLastFrame.mbPoseSet) {
        const Eigen::Matrix4d& Tlw = mLastFrame.GetPose();
        Eigen::Matrix4d Twl = Eigen::Matrix4d::Identity();
        Twl.block<3, 3>(0, 0) = Tlw.block<3, 3>(0, 0).transpose();
        Twl.block<3, 1>(0, 3) = -Twl.block<3, 3>(0, 0) * Tlw.block<3, 1>(0, 3);
        mVelocity = mCurrentFrame.GetPose() * Twl;
        mbVelocity = true;
      } else {
        mbVelocity = false;
      }
      for (int i = 0; i < mCurrentFrame.N; i++) {
        MapPoint* mp = mCurrentFrame.mvpMapPoints[i];
        if (mp && mp->Observations() < 1) {
          mCurrentFrame.mvbOutlier[i] = false;
          mCurrentFrame.mvpMapPoints[i] = nullptr;
        }
      }
      if (NeedNewKeyFrame()) CreateNewKeyFrame();
      // Outliers of the pose may still reach the new keyframe: local BA judges them.
      for (int i = 0; i < mCurrentFrame.N; i++)
        if (mCurrentFrame.mvpMapPoints[i] && mCurrentFrame.mvbOutlier[i])
          mCurrentFrame.mvpMapPoints[i] = nullptr;
    } else {
      mbVelocity = false;
    }

    if (mState == LOST && mpMap->KeyFramesInMap() <= kResetKeyFrames) {
      lock.unlock();
      Reset();
      Record();
      return;
    }
    if (!mCurrentFrame.mpReferenceKF) mCurrentFrame.mpReferenceKF = mpReferenceKF;
  }
  if (mState == OK) mLastFrame = mCurrentFrame;
  Record();
}

void Tracking::Record() {
  FrameRecord r;
  r.stamp = mCurrentFrame.mTimeStamp;
  r.lost = mState != OK;
  if (mState == OK && mCurrentFrame.mpReferenceKF) {
    r.ref = mCurrentFrame.mpReferenceKF;
    r.Tcr = mCurrentFrame.GetPose() * r.ref->GetPoseInverse();
  } else if (!mRecords.empty()) {
    // Lost: repeat the last pose (KITTI needs one line per frame).
    r.Tcr = mRecords.back().Tcr;
    r.ref = mRecords.back().ref;
  }
  mRecords.push_back(r);
}

void Tracking::StereoInitialization() {
  if (mCurrentFrame.N - mCurrentFrame.nMasked <= kMinInitKeyPoints) return;
  // Metric depth: the anchored pose needs no rescaling, the points follow the frame's pose.
  mCurrentFrame.SetPose(mbAnchored ? mAnchorTcw : Eigen::Matrix4d::Identity());
  mbAnchored = false;
  mCurrentFrame.ComputeBoW(*mpVocabulary);
  KeyFrame* kf = new KeyFrame(mCurrentFrame, mpMap, mpMap->NextKeyFrameId());
  mpMap->AddKeyFrame(kf);
  for (int i = 0; i < mCurrentFrame.N; i++) {
    if (mCurrentFrame.mvbMasked[i]) continue;  // the mask rule: no point from a masked keypoint
    Eigen::Vector3d x3D;
    if (mCurrentFrame.UnprojectStereo(i, x3D)) MapKeypoint(kf, i, x3D);
  }
  mpLocalMapper->InsertKeyFrame(kf);
  mbNewKeyFrame = true;
  mLastFrame = mCurrentFrame;
  mLastKeyFrameMask = mCurrentFrame.mMask;
  mLastKeyFrameTcw = mCurrentFrame.GetPose();
  mnLastKeyFrameId = mCurrentFrame.mnId;
  mvpLocalKeyFrames = {kf};
  mvpLocalMapPoints = mpMap->GetAllMapPoints();
  mpReferenceKF = kf;
  mCurrentFrame.mpReferenceKF = kf;
  mState = OK;
}

void Tracking::CheckReplacedInLastFrame() {
  for (int i = 0; i < mLastFrame.N; i++) {
    MapPoint* mp = mLastFrame.mvpMapPoints[i];
    if (!mp) continue;
    MapPoint* rep = mp->GetReplaced();
    if (rep) mLastFrame.mvpMapPoints[i] = rep;
  }
}

void Tracking::UpdateLastFrame() {
  // The last frame's pose through its reference keyframe, which local BA may have moved.
  KeyFrame* ref = mLastFrame.mpReferenceKF;
  if (!ref || mRecords.empty() || mRecords.back().ref != ref) return;
  mLastFrame.SetPose(mRecords.back().Tcr * ref->GetPose());
}

int Tracking::DiscardOutliers() {
  int inMap = 0;
  for (int i = 0; i < mCurrentFrame.N; i++) {
    MapPoint* mp = mCurrentFrame.mvpMapPoints[i];
    if (!mp) continue;
    if (mCurrentFrame.mvbOutlier[i]) {
      mCurrentFrame.mvpMapPoints[i] = nullptr;
      mCurrentFrame.mvbOutlier[i] = false;
      mp->mbTrackInView = false;
      mp->mnLastFrameSeen = mCurrentFrame.mnId;
    } else if (mp->Observations() > 0) {
      inMap++;
    }
  }
  return inMap;
}

bool Tracking::TrackReferenceKeyFrame() {
  if (!mpReferenceKF || !mLastFrame.mbPoseSet) return false;
  mCurrentFrame.ComputeBoW(*mpVocabulary);
  ORBmatcher matcher(kReferenceRatio, true);
  std::vector<MapPoint*> matches;
  if (matcher.SearchByBoW(mpReferenceKF, mCurrentFrame, matches) < kMinReferenceMatches) return false;
  mCurrentFrame.mvpMapPoints = matches;
  mCurrentFrame.SetPose(mLastFrame.GetPose());
  Optimizer::PoseOptimization(&mCurrentFrame);
  return DiscardOutliers() >= kMinPoseInliers;
}

bool Tracking::Relocalization() {
  mCurrentFrame.ComputeBoW(*mpVocabulary);
  const std::vector<KeyFrame*> candidates = mpKeyFrameDB->DetectRelocalizationCandidates(&mCurrentFrame);
  ORBmatcher bowMatcher(kRelocRatio, true);
  ORBmatcher projMatcher(0.9f, true);
  const cv::Matx33d K(mSettings.cam.fx, 0, mSettings.cam.cx, 0, mSettings.cam.fy, mSettings.cam.cy, 0, 0, 1);
  // One PnP solver per candidate with enough bag-of-words matches.
  struct Candidate {
    KeyFrame* kf;
    std::vector<MapPoint*> matches;
    std::vector<int> index;  // keypoint of each PnP correspondence
    std::unique_ptr<solve::PnPsolver> solver;
  };
  std::vector<Candidate> live;
  for (KeyFrame* kf : candidates) {
    if (kf->isBad()) continue;
    Candidate c{kf, {}, {}, nullptr};
    if (bowMatcher.SearchByBoW(kf, mCurrentFrame, c.matches) < kMinRelocMatches) continue;
    std::vector<cv::Point3f> object;
    std::vector<cv::Point2f> image;
    std::vector<float> sigma2;
    for (int i = 0; i < mCurrentFrame.N; i++) {
      MapPoint* mp = c.matches[i];
      if (!mp || mp->isBad()) continue;
      const Eigen::Vector3d X = mp->GetWorldPos();
      object.emplace_back(static_cast<float>(X.x()), static_cast<float>(X.y()), static_cast<float>(X.z()));
      image.push_back(mCurrentFrame.mvKeysUn[i].pt);
      sigma2.push_back(mCurrentFrame.mvLevelSigma2[mCurrentFrame.mvKeysUn[i].octave]);
      c.index.push_back(i);
    }
    if (static_cast<int>(object.size()) < kMinRelocMatches) continue;
    c.solver = std::make_unique<solve::PnPsolver>(
        std::move(object), std::move(image), std::move(sigma2), K, solve::PnPRansacParams{},
        static_cast<uint64_t>(mCurrentFrame.mnId) * 1000003u + kf->mnId);
    live.push_back(std::move(c));
  }

  auto dropOutliers = [&] {
    for (int i = 0; i < mCurrentFrame.N; i++)
      if (mCurrentFrame.mvbOutlier[i]) {
        mCurrentFrame.mvpMapPoints[i] = nullptr;
        mCurrentFrame.mvbOutlier[i] = false;
      }
  };
  auto currentPoints = [&] {
    MapPointSet s;
    for (MapPoint* mp : mCurrentFrame.mvpMapPoints)
      if (mp) s.insert(mp);
    return s;
  };
  // ORB-SLAM2's schedule: a few RANSAC iterations per candidate in turn, until one
  // candidate's pose survives optimisation and the projection searches.
  size_t remaining = live.size();
  while (remaining > 0) {
    for (Candidate& c : live) {
      if (!c.solver) continue;
      bool exhausted = false;
      cv::Matx33d R;
      cv::Vec3d t;
      std::vector<uint8_t> inliers;
      const bool found = c.solver->Iterate(kPnPIterationsPerRound, exhausted, R, t, inliers);
      if (exhausted) {
        c.solver.reset();
        remaining--;
      }
      if (!found) continue;
      Eigen::Matrix4d Tcw = Eigen::Matrix4d::Identity();
      for (int r = 0; r < 3; r++) {
        for (int col = 0; col < 3; col++) Tcw(r, col) = R(r, col);
        Tcw(r, 3) = t[r];
      }
      mCurrentFrame.SetPose(Tcw);
      std::fill(mCurrentFrame.mvpMapPoints.begin(), mCurrentFrame.mvpMapPoints.end(), nullptr);
      for (size_t k = 0; k < c.index.size(); k++)
        if (inliers[k]) mCurrentFrame.mvpMapPoints[c.index[k]] = c.matches[c.index[k]];
      int nGood = Optimizer::PoseOptimization(&mCurrentFrame);
      if (nGood < kMinPnPInliers) continue;
      dropOutliers();
      if (nGood < kMinRelocInliers) {
        const int extra = projMatcher.SearchByProjection(mCurrentFrame, c.kf, currentPoints(),
                                                         kRelocWideRadius, kRelocWideDistance);
        if (extra + nGood >= kMinRelocInliers) {
          nGood = Optimizer::PoseOptimization(&mCurrentFrame);
          if (nGood > kMinRelocRetryInliers && nGood < kMinRelocInliers) {
            // Once more from the refined pose, narrower and stricter.
            dropOutliers();
            const int more = projMatcher.SearchByProjection(mCurrentFrame, c.kf, currentPoints(),
                                                            kRelocNarrowRadius, kRelocNarrowDistance);
            if (nGood + more >= kMinRelocInliers) nGood = Optimizer::PoseOptimization(&mCurrentFrame);
          }
          dropOutliers();
        }
      }
      if (nGood >= kMinRelocInliers) {
        mnLastRelocFrameId = mCurrentFrame.mnId;
        mpReferenceKF = c.kf;
        mCurrentFrame.mpReferenceKF = c.kf;
        return true;
      }
    }
  }
  std::fill(mCurrentFrame.mvpMapPoints.begin(), mCurrentFrame.mvpMapPoints.end(), nullptr);
  return false;
}

bool Tracking::TrackWithMotionModel() {
  ORBmatcher matcher(kMotionRatio, true);
  UpdateLastFrame();
  mCurrentFrame.SetPose(mVelocity * mLastFrame.GetPose());
  std::fill(mCurrentFrame.mvpMapPoints.begin(), mCurrentFrame.mvpMapPoints.end(), nullptr);
  const float th = mSettings.sensor == Sensor::STEREO ? kMotionRadiusStereo : kMotionRadiusRGBD;
  const bool mono = mSettings.sensor == Sensor::MONOCULAR;
  int n = matcher.SearchByProjection(mCurrentFrame, mLastFrame, th, mono);
  if (n < kMinMotionMatches) {
    std::fill(mCurrentFrame.mvpMapPoints.begin(), mCurrentFrame.mvpMapPoints.end(), nullptr);
    n = matcher.SearchByProjection(mCurrentFrame, mLastFrame, 2 * th, mono);
  }
  if (n < kMinMotionMatches) return false;
  Optimizer::PoseOptimization(&mCurrentFrame);
  return DiscardOutliers() >= kMinPoseInliers;
}

bool Tracking::TrackLocalMap() {
  UpdateLocalMap();
  SearchLocalPoints();
  Optimizer::PoseOptimization(&mCurrentFrame);
  mnMatchesInliers = 0;
  for (int i = 0; i < mCurrentFrame.N; i++) {
    MapPoint* mp = mCurrentFrame.mvpMapPoints[i];
    if (!mp) continue;
    if (!mCurrentFrame.mvbOutlier[i]) {
      mp->IncreaseFound();
      if (mp->Observations() > 0) mnMatchesInliers++;
    } else if (mSettings.sensor == Sensor::STEREO) {
      mCurrentFrame.mvpMapPoints[i] = nullptr;
    }
  }
  const bool recentReloc =
      mnLastRelocFrameId >= 0 && mCurrentFrame.mnId < mnLastRelocFrameId + mMaxFrames;
  return mnMatchesInliers >= (recentReloc ? kMinLocalInliersAfterReloc : kMinLocalInliers);
}

void Tracking::UpdateLocalMap() {
  UpdateLocalKeyFrames();
  UpdateLocalPoints();
}

void Tracking::UpdateLocalKeyFrames() {
  KeyFrameMap<int> counter;
  for (int i = 0; i < mCurrentFrame.N; i++) {
    MapPoint* mp = mCurrentFrame.mvpMapPoints[i];
    if (!mp) continue;
    if (mp->isBad()) {
      mCurrentFrame.mvpMapPoints[i] = nullptr;
      continue;
    }
    for (auto& [kf, idx] : mp->GetObservations()) counter[kf]++;
  }
  if (counter.empty()) return;
  int maxCount = 0;
  KeyFrame* maxKF = nullptr;
  mvpLocalKeyFrames.clear();
  for (auto& [kf, n] : counter) {
    if (kf->isBad()) continue;
    if (n > maxCount) {
      maxCount = n;
      maxKF = kf;
    }
    mvpLocalKeyFrames.push_back(kf);
    kf->mnTrackReferenceForFrame = mCurrentFrame.mnId;
  }
  // Neighbours of the first ring, as ORB-SLAM2 adds them: per keyframe one best
  // covisible and one child, and the whole expansion stops at the first parent it adds
  // (ORB-SLAM2's `break` leaves the outer loop there), or past kMaxLocalKeyFrames.
  const size_t firstRing = mvpLocalKeyFrames.size();
  for (size_t i = 0; i < firstRing && mvpLocalKeyFrames.size() <= kMaxLocalKeyFrames; i++) {
    KeyFrame* kf = mvpLocalKeyFrames[i];
    auto tryAdd = [&](KeyFrame* k) {
      if (!k || k->isBad() || k->mnTrackReferenceForFrame == mCurrentFrame.mnId) return false;
      mvpLocalKeyFrames.push_back(k);
      k->mnTrackReferenceForFrame = mCurrentFrame.mnId;
      return true;
    };
    for (KeyFrame* n : kf->GetBestCovisibilityKeyFrames(10))
      if (tryAdd(n)) break;
    for (KeyFrame* c : kf->GetChilds())
      if (tryAdd(c)) break;
    if (tryAdd(kf->GetParent())) break;
  }
  if (maxKF) {
    mpReferenceKF = maxKF;
    mCurrentFrame.mpReferenceKF = maxKF;
  }
}

void Tracking::UpdateLocalPoints() {
  mvpLocalMapPoints.clear();
  for (KeyFrame* kf : mvpLocalKeyFrames)
    for (MapPoint* mp : kf->GetMapPointMatches()) {
      if (!mp || mp->mnTrackReferenceForFrame == mCurrentFrame.mnId || mp->isBad()) continue;
      mvpLocalMapPoints.push_back(mp);
      mp->mnTrackReferenceForFrame = mCurrentFrame.mnId;
    }
}

void Tracking::CullMovingMapPoints() {
  if (mCurrentFrame.nMasked == 0) return;
  // Masked keypoints are not in the frame's grid (no search may match them), so they
  // are scanned here.
  std::vector<size_t> masked;
  masked.reserve(static_cast<size_t>(mCurrentFrame.nMasked));
  for (int i = 0; i < mCurrentFrame.N; i++)
    if (mCurrentFrame.mvbMasked[i]) masked.push_back(static_cast<size_t>(i));
  for (MapPoint* mp : mvpLocalMapPoints) {
    if (!mp->mbTrackInView || mp->isBad()) continue;
    const int level = mp->mnTrackScaleLevel;
    const float scale = mCurrentFrame.mvScaleFactors[level];
    const float r = kMovingSearchRadius * scale;
    const cv::Mat desc = mp->GetDescriptor();
    int best = 256, second = 256;
    size_t bestIdx = 0;
    for (size_t i : masked) {
      const cv::KeyPoint& kp = mCurrentFrame.mvKeysUn[i];
      if (kp.octave < level - 1 || kp.octave > level + 1) continue;
      if (std::fabs(kp.pt.x - mp->mTrackProjX) >= r || std::fabs(kp.pt.y - mp->mTrackProjY) >= r)
        continue;
      const int d = ORBmatcher::DescriptorDistance(
          desc.ptr<uint8_t>(), mCurrentFrame.mDescriptors.ptr<uint8_t>(static_cast<int>(i)));
      if (d < best) {
        second = best;
        best = d;
        bestIdx = i;
      } else if (d < second) {
        second = d;
      }
    }
    if (best > ORBmatcher::TH_LOW || best > kLocalMapRatio * second) continue;
    const cv::KeyPoint& kp = mCurrentFrame.mvKeysUn[bestIdx];
    if (std::hypot(kp.pt.x - mp->mTrackProjX, kp.pt.y - mp->mTrackProjY) < kMovedMinPixels * scale)
      continue;
    mp->mnMovingRun = mp->mnLastMovingFrame == mCurrentFrame.mnId - 1 ? mp->mnMovingRun + 1 : 1;
    mp->mnLastMovingFrame = mCurrentFrame.mnId;
    mp->mbTrackInView = false;
    if (mp->mnMovingRun >= kMovingFramesToCull) {
      mp->SetBadFlag();
      mnMovingCulled++;
    }
  }
}

void Tracking::SearchLocalPoints() {
  for (int i = 0; i < mCurrentFrame.N; i++) {
    MapPoint* mp = mCurrentFrame.mvpMapPoints[i];
    if (!mp) continue;
    if (mp->isBad()) {
      mCurrentFrame.mvpMapPoints[i] = nullptr;
    } else {
      mp->IncreaseVisible();
      mp->mnLastFrameSeen = mCurrentFrame.mnId;
      mp->mbTrackInView = false;
    }
  }
  int toMatch = 0;
  const bool mono = mSettings.sensor == Sensor::MONOCULAR;
  for (MapPoint* mp : mvpLocalMapPoints) {
    if (mp->mnLastFrameSeen == mCurrentFrame.mnId || mp->isBad()) continue;
    if (mCurrentFrame.isInFrustum(mp, kViewingCosLimit)) {
      // A point projected into the motion mask is hidden by a mover (or on one, which
      // CullMovingMapPoints judges): not a failure to find it, so not counted as seen.
      // Counted, a background point a walker passes in front of fails the found-ratio
      // probation (LocalMapping::MapPointCulling) and the static map thins out.
      // Measured on RGB-D only: monocular keeps ORB-SLAM2's count.
      if (mono || !mCurrentFrame.IsMaskedAt(mp->mTrackProjX, mp->mTrackProjY))
        mp->IncreaseVisible();
      toMatch++;
    }
  }
  CullMovingMapPoints();
  if (toMatch == 0) return;
  ORBmatcher matcher(kLocalMapRatio);
  float th = mSettings.sensor == Sensor::RGBD ? kLocalRadiusRGBD : kLocalRadiusStereo;
  if (mnLastRelocFrameId >= 0 && mCurrentFrame.mnId < mnLastRelocFrameId + kRelocNoMotionFrames)
    th = kLocalRadiusAfterReloc;
  matcher.SearchByProjection(mCurrentFrame, mvpLocalMapPoints, th);
}

bool Tracking::NeedNewKeyFrame() {
  // Loop closing is about to correct the map (or merge a global BA): no keyframe now.
  if (mpLocalMapper->StopRequested()) return false;
  const long nKFs = mpMap->KeyFramesInMap();
  // Not right after a relocalisation (unless the map is still small).
  if (mnLastRelocFrameId >= 0 && mCurrentFrame.mnId < mnLastRelocFrameId + mMaxFrames && nKFs > mMaxFrames)
    return false;
  const int minObs = nKFs <= 2 ? 2 : 3;
  const int nRefMatches = mpReferenceKF->TrackedMapPoints(minObs);
  // In lockstep, local mapping has always finished: it counts as idle.
  const bool idle = mSettings.deterministic || mpLocalMapper->AcceptKeyFrames();

  int trackedClose = 0, untrackedClose = 0;
  for (int i = 0; i < mCurrentFrame.N; i++) {
    if (mCurrentFrame.mvbMasked[i]) continue;  // moving points must not force keyframes
    const float d = mCurrentFrame.mvDepth[i];
    if (d > 0 && d < mSettings.cam.thDepth) {
      if (mCurrentFrame.mvpMapPoints[i] && !mCurrentFrame.mvbOutlier[i]) trackedClose++;
      else untrackedClose++;
    }
  }
  // Monocular: no close points, and no weak-tracking shortcut (ORB-SLAM2).
  const bool mono = mSettings.sensor == Sensor::MONOCULAR;
  const bool needClose =
      !mono && trackedClose < kMinTrackedClose && untrackedClose > kMinUntrackedClose;
  const float refRatio = mono ? kRefRatioMono : nKFs < 2 ? kRefRatioFirst : kRefRatio;
  const bool c1a = mCurrentFrame.mnId >= mnLastKeyFrameId + mMaxFrames;
  const bool c1b = idle;
  const bool c1c = !mono && (mnMatchesInliers < nRefMatches * kWeakTracking || needClose);
  const bool c2 = (mnMatchesInliers < nRefMatches * refRatio || needClose) &&
                  mnMatchesInliers > kMinKeyFrameInliers;
  if (!((c1a || c1b || c1c) && c2)) return false;
  if (idle) return true;
  mpLocalMapper->InterruptBA();
  // A busy mapper takes no monocular keyframe: it has no depth to stand in meanwhile.
  return !mono && mpLocalMapper->KeyframesInQueue() < kMaxQueuedKeyFrames;
}

void Tracking::MapKeypoint(KeyFrame* kf, int i, const Eigen::Vector3d& x3D) {
  MapPoint* mp = new MapPoint(x3D, kf, mpMap, mpMap->NextMapPointId());
  mpMap->AddMapPoint(mp);
  mp->AddObservation(kf, i);
  kf->AddMapPoint(mp, i);
  mp->ComputeDistinctiveDescriptors();
  mp->UpdateNormalAndDepth();
  mCurrentFrame.mvpMapPoints[i] = mp;
}

void Tracking::CreateNewKeyFrame() {
  mCurrentFrame.ComputeBoW(*mpVocabulary);
  KeyFrame* kf = new KeyFrame(mCurrentFrame, mpMap, mpMap->NextKeyFrameId());
  mpReferenceKF = kf;
  mCurrentFrame.mpReferenceKF = kf;

  std::vector<std::pair<float, int>> byDepth;
  for (int i = 0; i < mCurrentFrame.N; i++)
    if (mCurrentFrame.mvDepth[i] > 0 && !mCurrentFrame.mvbMasked[i])
      byDepth.emplace_back(mCurrentFrame.mvDepth[i], i);
  std::sort(byDepth.begin(), byDepth.end());
  const auto unmapped = [&](int i) {
    MapPoint* mp = mCurrentFrame.mvpMapPoints[i];
    return !mp || mp->Observations() < 1;
  };
  int nPoints = 0;
  size_t next = 0;
  for (; next < byDepth.size(); next++) {
    const auto [d, i] = byDepth[next];
    Eigen::Vector3d x3D;
    if (unmapped(i) && mCurrentFrame.UnprojectStereo(i, x3D)) MapKeypoint(kf, i, x3D);
    nPoints++;
    if (d > mSettings.cam.thDepth && nPoints > kMinNewPoints) break;
  }
  // Background a mover hid from the last keyframe (the keypoint's 3D point projects
  // into that keyframe's motion mask): mapped now whatever its depth, as the first
  // keyframe maps every keypoint with depth. ORB-SLAM2's close-points rule alone never
  // maps far background uncovered after the first keyframe (a still camera gives
  // LocalMapping no baseline to triangulate it), so the map keeps the holes the movers
  // left in it.
  if (!mLastKeyFrameMask.empty()) {
    const Eigen::Matrix3d R = mLastKeyFrameTcw.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = mLastKeyFrameTcw.topRightCorner<3, 1>();
    const Camera& cam = mSettings.cam;
    for (next++; next < byDepth.size(); next++) {
      const int i = byDepth[next].second;
      Eigen::Vector3d x3D;
      if (!unmapped(i) || !mCurrentFrame.UnprojectStereo(i, x3D)) continue;
      const Eigen::Vector3d xc = R * x3D + t;
      if (xc.z() <= 0) continue;
      if (MaskCovers(mLastKeyFrameMask, cam.fx * xc.x() / xc.z() + cam.cx,
                     cam.fy * xc.y() / xc.z() + cam.cy))
        MapKeypoint(kf, i, x3D);
    }
  }
  mLastKeyFrameMask = mCurrentFrame.mMask;
  mLastKeyFrameTcw = mCurrentFrame.GetPose();
  mpLocalMapper->InsertKeyFrame(kf);
  mbNewKeyFrame = true;
  mnLastKeyFrameId = mCurrentFrame.mnId;
}

void Tracking::Reset() {
  mpLocalMapper->RequestReset(!mSettings.deterministic);
  mpLoopCloser->RequestReset();
  std::lock_guard<std::mutex> lock(mpMap->mMutexMapUpdate);
  // Freeze the poses recorded so far: their keyframes are about to go.
  const FrameRecord* lastTracked = nullptr;
  for (FrameRecord& r : mRecords) {
    if (!r.ref) continue;
    KeyFrame* kf = r.ref;
    Eigen::Matrix4d Trw = Eigen::Matrix4d::Identity();
    while (kf->isBad() && kf->GetParent()) {
      Trw = Trw * kf->GetTcp();
      kf = kf->GetParent();
    }
    r.Tcr = r.Tcr * Trw * kf->GetPose();
    r.ref = nullptr;
    if (!r.lost) lastTracked = &r;
  }
  // Unlike ORB-SLAM2, the poses before the reset stay in the trajectory, and the next map
  // is anchored at the last of them (see mbAnchored).
  if (lastTracked) {
    mbAnchored = true;
    mAnchorTcw = lastTracked->Tcr;
    const float depth = mpReferenceKF && !mpReferenceKF->isBad()
                            ? mpReferenceKF->ComputeSceneMedianDepth(kMedianQuantile)
                            : 0;
    mAnchorDepth = depth > 0 ? depth : 1.0;
  }
  for (KeyFrame* kf : mpMap->GetAllKeyFrames()) {
    if (kf->isBad()) continue;
    mFrozenKeyFrames.push_back({kf->mTimeStamp, kf->GetPoseInverse()});
  }
  mpMap->clear();
  mState = NO_IMAGES_YET;
  mLastFrame = Frame();
  mCurrentFrame.mpReferenceKF = nullptr;
  std::fill(mCurrentFrame.mvpMapPoints.begin(), mCurrentFrame.mvpMapPoints.end(), nullptr);
  mpReferenceKF = nullptr;
  mvpLocalKeyFrames.clear();
  mvpLocalMapPoints.clear();
  mbVelocity = false;
  mnLastRelocFrameId = -1;
  ResetMonocularInitializer();
}

void Tracking::AnchorInitialMap(KeyFrame* first, KeyFrame* second) {
  // The new map was built with `first` at the origin: move it to the anchor, Tcw' = Tcw Ta,
  // Xw' = Ta^-1 Xw.
  const Eigen::Matrix3d Rwa = mAnchorTcw.block<3, 3>(0, 0).transpose();
  const Eigen::Vector3d twa = -Rwa * mAnchorTcw.block<3, 1>(0, 3);
  for (KeyFrame* kf : {first, second})
    if (kf) kf->SetPose(kf->GetPose() * mAnchorTcw);
  for (MapPoint* mp : mpMap->GetAllMapPoints()) {
    mp->SetWorldPos(Rwa * mp->GetWorldPos() + twa);
    mp->UpdateNormalAndDepth();
  }
  mbAnchored = false;
}

void Tracking::ResetMonocularInitializer() {
  mpInitializer.reset();
  mvIniMatches.clear();
  mvIniPrevMatched.clear();
}

void Tracking::MonocularInitialization() {
  const int usable = mCurrentFrame.N - mCurrentFrame.nMasked;
  if (!mpInitializer) {
    // This frame becomes the reference when it has enough unmasked keypoints.
    if (usable <= kMinMonoInitKeyPoints) return;
    mInitialFrame = mCurrentFrame;
    mLastFrame = mCurrentFrame;
    std::vector<cv::Point2f> keys(mCurrentFrame.N);
    for (int i = 0; i < mCurrentFrame.N; i++) keys[i] = mCurrentFrame.mvKeysUn[i].pt;
    mvIniPrevMatched = keys;
    const Camera& c = mSettings.cam;
    Eigen::Matrix3d K;
    K << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
    // Seeded by the frame id: reproducible, and a new reference draws new sets.
    mpInitializer = std::make_unique<Initializer>(K, std::move(keys), mCurrentFrame.mvbMasked,
                                                  kMonoInitSigma, kMonoInitIterations,
                                                  static_cast<uint64_t>(mCurrentFrame.mnId));
    mvIniMatches.assign(mCurrentFrame.N, -1);
    return;
  }
  if (usable <= kMinMonoInitKeyPoints) {
    ResetMonocularInitializer();
    return;
  }
  ORBmatcher matcher(kMonoInitRatio, true);
  const int nmatches =
      matcher.SearchForInitialization(mInitialFrame, mCurrentFrame, kMonoInitWindow,
                                      mvIniPrevMatched, mvIniMatches);
  if (nmatches < kMinMonoInitMatches) {
    ResetMonocularInitializer();
    return;
  }
  std::vector<std::pair<int, int>> matches;
  matches.reserve(nmatches);
  for (int i = 0; i < static_cast<int>(mvIniMatches.size()); i++)
    if (mvIniMatches[i] >= 0) matches.emplace_back(i, mvIniMatches[i]);
  std::vector<cv::Point2f> keys(mCurrentFrame.N);
  for (int i = 0; i < mCurrentFrame.N; i++) keys[i] = mCurrentFrame.mvKeysUn[i].pt;
  const Initializer::Result r = mpInitializer->Initialize(keys, matches, mCurrentFrame.mvbMasked);
  if (!r.initialized) return;  // the reference stays; the next frame tries again
  // Too little parallax yet: keep the reference and wait for more.
  if (r.parallaxDeg < kMinInitParallaxDeg) return;
  // Matches that did not triangulate are no map points.
  for (size_t m = 0; m < matches.size(); m++)
    if (!r.triangulated[m]) mvIniMatches[matches[m].first] = -1;
  std::vector<Eigen::Vector3d> points(mInitialFrame.N, Eigen::Vector3d::Zero());
  std::vector<bool> triangulated(mInitialFrame.N, false);
  for (size_t m = 0; m < matches.size(); m++)
    if (r.triangulated[m]) {
      points[matches[m].first] = r.points[m];
      triangulated[matches[m].first] = true;
    }
  CreateInitialMapMonocular(r.R21, r.t21, points, triangulated);
}

void Tracking::CreateInitialMapMonocular(const Eigen::Matrix3d& R21, const Eigen::Vector3d& t21,
                                         const std::vector<Eigen::Vector3d>& points,
                                         const std::vector<bool>& triangulated) {
  // The reference frame is the world origin.
  mInitialFrame.SetPose(Eigen::Matrix4d::Identity());
  Eigen::Matrix4d Tcw = Eigen::Matrix4d::Identity();
  Tcw.block<3, 3>(0, 0) = R21;
  Tcw.block<3, 1>(0, 3) = t21;
  mCurrentFrame.SetPose(Tcw);

  mInitialFrame.ComputeBoW(*mpVocabulary);
  mCurrentFrame.ComputeBoW(*mpVocabulary);
  KeyFrame* kfIni = new KeyFrame(mInitialFrame, mpMap, mpMap->NextKeyFrameId());
  KeyFrame* kfCur = new KeyFrame(mCurrentFrame, mpMap, mpMap->NextKeyFrameId());
  mpMap->AddKeyFrame(kfIni);
  mpMap->AddKeyFrame(kfCur);
  for (int i = 0; i < mInitialFrame.N; i++) {
    const int j = mvIniMatches[i];
    if (j < 0 || !triangulated[i]) continue;
    MapPoint* mp = new MapPoint(points[i], kfCur, mpMap, mpMap->NextMapPointId());
    kfIni->AddMapPoint(mp, i);
    kfCur->AddMapPoint(mp, j);
    mp->AddObservation(kfIni, i);
    mp->AddObservation(kfCur, j);
    mp->ComputeDistinctiveDescriptors();
    mp->UpdateNormalAndDepth();
    mCurrentFrame.mvpMapPoints[j] = mp;
    mCurrentFrame.mvbOutlier[j] = false;
    mpMap->AddMapPoint(mp);
  }
  kfIni->UpdateConnections();
  kfCur->UpdateConnections();

  // Tracking holds the map mutex for the frame: the write-back needs no lock of its own.
  Optimizer::GlobalBundleAdjustment(mpMap, kInitialMapBAIterations, nullptr, 0, false);

  const float medianDepth = kfIni->ComputeSceneMedianDepth(kMedianQuantile);
  if (medianDepth <= 0 || kfCur->TrackedMapPoints(1) < kMinInitialMapPoints) {
    // A wrong initial map is worse than none: start over. Nothing was handed to local
    // mapping and no frame refers to these keyframes, so the map is simply cleared.
    mpMap->clear();
    std::fill(mCurrentFrame.mvpMapPoints.begin(), mCurrentFrame.mvpMapPoints.end(), nullptr);
    ResetMonocularInitializer();
    return;
  }
  // Scale: median scene depth 1 (the monocular map's unit), or after a reset the old map's
  // median depth, so that the unit carries over roughly.
  const double invMedianDepth = (mbAnchored ? mAnchorDepth : 1.0) / medianDepth;
  Eigen::Matrix4d Tc2w = kfCur->GetPose();
  Tc2w.block<3, 1>(0, 3) *= invMedianDepth;
  kfCur->SetPose(Tc2w);
  for (MapPoint* mp : kfIni->GetMapPointMatches()) {
    if (!mp) continue;
    mp->SetWorldPos(mp->GetWorldPos() * invMedianDepth);
    mp->UpdateNormalAndDepth();  // the scale-invariance distances scale with the map
  }
  if (mbAnchored) {
    AnchorInitialMap(kfIni, kfCur);
    Tc2w = kfCur->GetPose();
  }

  mpLocalMapper->InsertKeyFrame(kfIni);
  mpLocalMapper->InsertKeyFrame(kfCur);
  mbNewKeyFrame = true;
  mCurrentFrame.SetPose(Tc2w);
  mnLastKeyFrameId = mCurrentFrame.mnId;
  mvpLocalKeyFrames = {kfCur, kfIni};
  mvpLocalMapPoints = mpMap->GetAllMapPoints();
  mpReferenceKF = kfCur;
  mCurrentFrame.mpReferenceKF = kfCur;
  mLastFrame = mCurrentFrame;
  ResetMonocularInitializer();
  mState = OK;
}

}  // namespace sfgslam

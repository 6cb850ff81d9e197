#include "ORBmatcher.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "Frame.h"
#include "KeyFrame.h"
#include "MapPoint.h"

namespace sfgslam {

namespace {
// Search radius for local map points: tighter when the view is close to the mean
// viewing direction (ORB-SLAM2: 2.5 above cos 0.998, else 4).
constexpr float kFrontalCos = 0.998f;
constexpr float kFrontalRadius = 2.5f;
constexpr float kObliqueRadius = 4.0f;
// A second or third rotation bin counts only above this share of the first.
constexpr float kSecondaryBinShare = 0.1f;
// Chi-square 95% (1 dof: epipolar distance; 2 and 3 dof: reprojection in fusion).
constexpr float kChi2OneDof = 3.84f;
constexpr float kChi2Mono = 5.99f;
constexpr float kChi2Stereo = 7.8f;
// Triangulation between monocular keypoints needs them away from the epipole.
constexpr float kEpipoleDistance2 = 100.0f;

// The two smallest descriptor distances offered, and the index of the smallest: the
// nearest-neighbour ratio test of every BoW and window search.
struct BestTwo {
  int best, second, idx = -1;
  explicit BestTwo(int start = 256) : best(start), second(start) {}
  void Offer(int d, int i) {
    if (d < best) {
      second = best;
      best = d;
      idx = i;
    } else if (d < second) {
      second = d;
    }
  }
};

bool CheckDistEpipolarLine(const cv::KeyPoint& kp1, const cv::KeyPoint& kp2,
                           const Eigen::Matrix3d& F12, const KeyFrame* kf2) {
  const double a = kp1.pt.x * F12(0, 0) + kp1.pt.y * F12(1, 0) + F12(2, 0);
  const double b = kp1.pt.x * F12(0, 1) + kp1.pt.y * F12(1, 1) + F12(2, 1);
  const double c = kp1.pt.x * F12(0, 2) + kp1.pt.y * F12(1, 2) + F12(2, 2);
  const double num = a * kp2.pt.x + b * kp2.pt.y + c;
  const double den = a * a + b * b;
  if (den == 0) return false;
  return num * num / den < kChi2OneDof * kf2->mvLevelSigma2[kp2.octave];
}

// Calls fn(indicesA, indicesB) for every vocabulary node both feature vectors have: BoW
// matching compares descriptors only within a node.
template <class Fn>
void ForEachSharedNode(const FeatureVector& a, const FeatureVector& b, Fn fn) {
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (ia->first < ib->first) {
      ia = a.lower_bound(ib->first);
    } else if (ib->first < ia->first) {
      ib = b.lower_bound(ia->first);
    } else {
      fn(ia->second, ib->second);
      ++ia;
      ++ib;
    }
  }
}
}  // namespace

ORBmatcher::ORBmatcher(float nnratio, bool checkOri) : mfNNratio(nnratio), mbCheckOrientation(checkOri) {}

int ORBmatcher::DescriptorDistance(const uint8_t* a, const uint8_t* b) {
  // Parallel bit count per 64-bit word (the portable build has no popcnt instruction,
  // and the library call behind __builtin_popcountll is several times slower).
  int dist = 0;
  for (int i = 0; i < 4; i++) {
    uint64_t x, y;
    std::memcpy(&x, a + 8 * i, 8);
    std::memcpy(&y, b + 8 * i, 8);
    uint64_t v = x ^ y;
    v = v - ((v >> 1) & 0x5555555555555555ULL);
    v = (v & 0x3333333333333333ULL) + ((v >> 2) & 0x3333333333333333ULL);
    v = (v + (v >> 4)) & 0x0F0F0F0F0F0F0F0FULL;
    dist += static_cast<int>((v * 0x0101010101010101ULL) >> 56);
  }
  return dist;
}

int ORBmatcher::DescriptorDistance(const cv::Mat& a, const cv::Mat& b) {
  return DescriptorDistance(a.ptr<uint8_t>(), b.ptr<uint8_t>());
}

float ORBmatcher::RadiusByViewingCos(float viewCos) {
  return viewCos > kFrontalCos ? kFrontalRadius : kObliqueRadius;
}

int ORBmatcher::RotationBin(float angle1, float angle2) {
  float rot = angle1 - angle2;
  if (rot < 0) rot += 360.0f;
  int bin = static_cast<int>(std::lround(rot * HISTO_LENGTH / 360.0f));
  return bin % HISTO_LENGTH;
}

template <class Drop>
int ORBmatcher::DropRotationOutliers(const std::vector<int>* rotHist, Drop drop) {
  int i1, i2, i3;
  ComputeThreeMaxima(rotHist, i1, i2, i3);
  int dropped = 0;
  for (int b = 0; b < HISTO_LENGTH; b++) {
    if (b == i1 || b == i2 || b == i3) continue;
    for (int idx : rotHist[b]) {
      drop(idx);
      dropped++;
    }
  }
  return dropped;
}

void ORBmatcher::ComputeThreeMaxima(const std::vector<int>* histo, int& ind1, int& ind2, int& ind3) {
  size_t max1 = 0, max2 = 0, max3 = 0;
  ind1 = ind2 = ind3 = -1;
  for (int i = 0; i < HISTO_LENGTH; i++) {
    const size_t s = histo[i].size();
    if (s > max1) {
      max3 = max2; ind3 = ind2;
      max2 = max1; ind2 = ind1;
      max1 = s; ind1 = i;
    } else if (s > max2) {
      max3 = max2; ind3 = ind2;
      max2 = s; ind2 = i;
    } else if (s > max3) {
      max3 = s; ind3 = i;
    }
  }
  if (max2 < kSecondaryBinShare * max1) {
    ind2 = ind3 = -1;
  } else if (max3 < kSecondaryBinShare * max1) {
    ind3 = -1;
  }
}

int ORBmatcher::SearchByProjection(Frame& F, const std::vector<MapPoint*>& mapPoints, float th) {
  int nmatches = 0;
  for (MapPoint* mp : mapPoints) {
    if (!mp->mbTrackInView || mp->isBad()) continue;
    const int level = mp->mnTrackScaleLevel;
    float r = RadiusByViewingCos(mp->mTrackViewCos) * th;
    r *= F.mvScaleFactors[level];
    const auto indices = F.GetFeaturesInArea(mp->mTrackProjX, mp->mTrackProjY, r, level - 1, level);
    if (indices.empty()) continue;
    const cv::Mat desc = mp->GetDescriptor();
    int bestDist = 256, bestLevel = -1, bestDist2 = 256, bestLevel2 = -1;
    int bestIdx = -1;
    for (size_t idx : indices) {
      if (F.mvpMapPoints[idx] && F.mvpMapPoints[idx]->Observations() > 0) continue;
      if (F.mvuRight[idx] > 0 && std::fabs(mp->mTrackProjXR - F.mvuRight[idx]) > r) continue;
      const int d = DescriptorDistance(desc.ptr<uint8_t>(), F.mDescriptors.ptr<uint8_t>(static_cast<int>(idx)));
      if (d < bestDist) {
        bestDist2 = bestDist;
        bestLevel2 = bestLevel;
        bestDist = d;
        bestLevel = F.mvKeysUn[idx].octave;
        bestIdx = static_cast<int>(idx);
      } else if (d < bestDist2) {
        bestLevel2 = F.mvKeysUn[idx].octave;
        bestDist2 = d;
      }
    }
    if (bestDist > TH_HIGH) continue;
    if (bestLevel == bestLevel2 && bestDist > mfNNratio * bestDist2) continue;
    F.mvpMapPoints[bestIdx] = mp;
    nmatches++;
  }
  return nmatches;
}

int ORBmatcher::SearchByProjection(Frame& current, const Frame& last, float th, bool mono) {
  int nmatches = 0;
  std::vector<int> rotHist[HISTO_LENGTH];
  const Eigen::Matrix4d& Tcw = current.GetPose();
  const Eigen::Matrix3d Rcw = Tcw.block<3, 3>(0, 0);
  const Eigen::Vector3d tcw = Tcw.block<3, 1>(0, 3);
  const Eigen::Vector3d twc = -Rcw.transpose() * tcw;
  const Eigen::Matrix4d& Tlw = last.GetPose();
  const Eigen::Vector3d tlc = Tlw.block<3, 3>(0, 0) * twc + Tlw.block<3, 1>(0, 3);
  // Moving forward, points grow in the image and are found at the same or higher pyramid
  // levels; moving backward, at the same or lower ones.
  const bool forward = tlc.z() > current.mCam.b && !mono;
  const bool backward = -tlc.z() > current.mCam.b && !mono;

  for (int i = 0; i < last.N; i++) {
    MapPoint* mp = last.mvpMapPoints[i];
    if (!mp || last.mvbOutlier[i]) continue;
    const Eigen::Vector3d x3Dc = Rcw * mp->GetWorldPos() + tcw;
    if (x3Dc.z() <= 0) continue;
    const double invz = 1.0 / x3Dc.z();
    const float u = static_cast<float>(current.mCam.fx * x3Dc.x() * invz + current.mCam.cx);
    const float v = static_cast<float>(current.mCam.fy * x3Dc.y() * invz + current.mCam.cy);
    if (u < current.mCam.minX || u > current.mCam.maxX || v < current.mCam.minY || v > current.mCam.maxY)
      continue;
    const int lastOctave = last.mvKeys[i].octave;
    const float radius = th * current.mvScaleFactors[lastOctave];
    std::vector<size_t> indices;
    if (forward) indices = current.GetFeaturesInArea(u, v, radius, lastOctave);
    else if (backward) indices = current.GetFeaturesInArea(u, v, radius, 0, lastOctave);
    else indices = current.GetFeaturesInArea(u, v, radius, lastOctave - 1, lastOctave + 1);
    if (indices.empty()) continue;
    const cv::Mat desc = mp->GetDescriptor();
    int bestDist = 256, bestIdx = -1;
    for (size_t idx : indices) {
      if (current.mvpMapPoints[idx] && current.mvpMapPoints[idx]->Observations() > 0) continue;
      if (current.mvuRight[idx] > 0) {
        const float ur = static_cast<float>(u - current.mCam.bf * invz);
        if (std::fabs(ur - current.mvuRight[idx]) > radius) continue;
      }
      const int d = DescriptorDistance(desc.ptr<uint8_t>(), current.mDescriptors.ptr<uint8_t>(static_cast<int>(idx)));
      if (d < bestDist) {
        bestDist = d;
        bestIdx = static_cast<int>(idx);
      }
    }
    if (bestDist > TH_HIGH) continue;
    current.mvpMapPoints[bestIdx] = mp;
    nmatches++;
    if (mbCheckOrientation)
      rotHist[RotationBin(last.mvKeysUn[i].angle, current.mvKeysUn[bestIdx].angle)].push_back(bestIdx);
  }
  if (mbCheckOrientation)
    nmatches -= DropRotationOutliers(rotHist, [&](int idx) { current.mvpMapPoints[idx] = nullptr; });
  return nmatches;
}

int ORBmatcher::SearchByProjection(Frame& F, KeyFrame* kf, const MapPointSet& alreadyFound,
                                   float th, int orbDist) {
  int nmatches = 0;
  std::vector<int> rotHist[HISTO_LENGTH];
  const Eigen::Matrix4d& Tcw = F.GetPose();
  const Eigen::Matrix3d Rcw = Tcw.block<3, 3>(0, 0);
  const Eigen::Vector3d tcw = Tcw.block<3, 1>(0, 3);
  const Eigen::Vector3d Ow = -Rcw.transpose() * tcw;
  const std::vector<MapPoint*> mps = kf->GetMapPointMatches();
  for (size_t i = 0; i < mps.size(); i++) {
    MapPoint* mp = mps[i];
    if (!mp || mp->isBad() || alreadyFound.count(mp)) continue;
    const Eigen::Vector3d x3Dw = mp->GetWorldPos();
    const Eigen::Vector3d x3Dc = Rcw * x3Dw + tcw;
    if (x3Dc.z() <= 0) continue;
    const double invz = 1.0 / x3Dc.z();
    const float u = static_cast<float>(F.mCam.fx * x3Dc.x() * invz + F.mCam.cx);
    const float v = static_cast<float>(F.mCam.fy * x3Dc.y() * invz + F.mCam.cy);
    if (u < F.mCam.minX || u > F.mCam.maxX || v < F.mCam.minY || v > F.mCam.maxY) continue;
    const float dist = static_cast<float>((x3Dw - Ow).norm());
    if (dist < mp->GetMinDistanceInvariance() || dist > mp->GetMaxDistanceInvariance()) continue;
    const int level = mp->PredictScale(dist, F.mfLogScaleFactor, F.mnScaleLevels);
    const float radius = th * F.mvScaleFactors[level];
    const auto indices = F.GetFeaturesInArea(u, v, radius, level - 1, level + 1);
    if (indices.empty()) continue;
    const cv::Mat desc = mp->GetDescriptor();
    int bestDist = 256, bestIdx = -1;
    for (size_t idx : indices) {
      if (F.mvpMapPoints[idx]) continue;
      const int d = DescriptorDistance(desc.ptr<uint8_t>(), F.mDescriptors.ptr<uint8_t>(static_cast<int>(idx)));
      if (d < bestDist) {
        bestDist = d;
        bestIdx = static_cast<int>(idx);
      }
    }
    if (bestDist > orbDist) continue;
    F.mvpMapPoints[bestIdx] = mp;
    nmatches++;
    if (mbCheckOrientation) rotHist[RotationBin(kf->mvKeysUn[i].angle, F.mvKeysUn[bestIdx].angle)].push_back(bestIdx);
  }
  if (mbCheckOrientation) {
    nmatches -= DropRotationOutliers(rotHist, [&](int idx) { F.mvpMapPoints[idx] = nullptr; });
  }
  return nmatches;
}

// A deviation kept on purpose: keypoints of every octave are searched (each within its
// own octave), where ORB-SLAM2 takes octave 0 only. Built and measured (static room,
// lockstep): with octave 0 only the 120-frame room of seed 1 initialised at frame 61
// instead of before frame 30 (only about 430 of the 2000 initialisation keypoints are
// at octave 0), though its keyframe ATE on seeds 401-403 (200 frames) was 0.175 /
// 0.242 / 0.267 cm against 0.175 / 0.301 / 0.268 with every octave: a late start for
// one better seed.
int ORBmatcher::SearchForInitialization(const Frame& F1, const Frame& F2, float windowSize,
                                        std::vector<cv::Point2f>& prevMatched,
                                        std::vector<int>& matches12) {
  matches12.assign(F1.N, -1);
  std::vector<int> rotHist[HISTO_LENGTH];
  std::vector<int> dist21(F2.N, std::numeric_limits<int>::max());
  std::vector<int> matches21(F2.N, -1);
  int nmatches = 0;
  for (int i1 = 0; i1 < F1.N; i1++) {
    if (F1.mvbMasked[i1]) continue;
    const cv::KeyPoint& kp1 = F1.mvKeysUn[i1];
    const cv::Point2f& prev = prevMatched[static_cast<size_t>(i1)];
    const auto indices = F2.GetFeaturesInArea(prev.x, prev.y, windowSize, kp1.octave, kp1.octave);
    if (indices.empty()) continue;
    const uint8_t* d1 = F1.mDescriptors.ptr<uint8_t>(i1);
    BestTwo b(std::numeric_limits<int>::max());
    for (size_t i2 : indices) {
      const int d = DescriptorDistance(d1, F2.mDescriptors.ptr<uint8_t>(static_cast<int>(i2)));
      if (dist21[i2] <= d) continue;
      b.Offer(d, static_cast<int>(i2));
    }
    const int bestDist = b.best, bestIdx2 = b.idx;
    if (bestDist > TH_LOW || static_cast<float>(bestDist) >= mfNNratio * b.second) continue;
    if (matches21[bestIdx2] >= 0) {  // a better match takes the keypoint over
      matches12[matches21[bestIdx2]] = -1;
      nmatches--;
    }
    matches12[i1] = bestIdx2;
    matches21[bestIdx2] = i1;
    dist21[bestIdx2] = bestDist;
    nmatches++;
    if (mbCheckOrientation) rotHist[RotationBin(kp1.angle, F2.mvKeysUn[bestIdx2].angle)].push_back(i1);
  }
  if (mbCheckOrientation) {
    int i1, i2, i3;
    ComputeThreeMaxima(rotHist, i1, i2, i3);
    for (int b = 0; b < HISTO_LENGTH; b++) {
      if (b == i1 || b == i2 || b == i3) continue;
      for (int idx : rotHist[b]) {
        if (matches12[idx] >= 0) {
          matches12[idx] = -1;
          nmatches--;
        }
      }
    }
  }
  // The next frame searches around these matches: the window follows the motion.
  for (int i1 = 0; i1 < F1.N; i1++)
    if (matches12[i1] >= 0) prevMatched[static_cast<size_t>(i1)] = F2.mvKeysUn[matches12[i1]].pt;
  return nmatches;
}

int ORBmatcher::SearchForTriangulation(KeyFrame* kf1, KeyFrame* kf2, const Eigen::Matrix3d& F12,
                                       std::vector<std::pair<size_t, size_t>>& matches,
                                       bool onlyStereo, bool sameNodeOnly) {
  // Epipole: the centre of kf1 seen from kf2.
  const Eigen::Vector3d C1 = kf1->GetCameraCenter();
  const Eigen::Matrix4d T2w = kf2->GetPose();
  const Eigen::Vector3d C2 = T2w.block<3, 3>(0, 0) * C1 + T2w.block<3, 1>(0, 3);
  const double invz = 1.0 / C2.z();
  const double ex = kf2->mCam.fx * C2.x() * invz + kf2->mCam.cx;
  const double ey = kf2->mCam.fy * C2.y() * invz + kf2->mCam.cy;

  // Monocular keyframes compare only descriptors under the same vocabulary node, as
  // ORB-SLAM2; stereo and RGB-D compare every unmatched pair, a deviation kept on purpose.
  // Monocular points have no depth to check a wrong match against, and the synthetic
  // rooms' repeated textures give many: with every pair, lockstep monocular runs on the
  // `loop` preset (seed 1, 600 frames) triangulated ever fewer points while the camera
  // turned (about 200 per keyframe down to 5), the pose lost its translation and tracking
  // was lost at frame 378; with the node search it tracks all 566 frames after
  // initialisation, and walking_xyz's keyframe APE with motion removal off over held-out
  // seeds 300-307 fell from 0.50 to 0.34 cm (median; worst seed 1.28 -> 0.63), the same
  // paths without movers 0.21 -> 0.23, semantic-flow alike (walking_xyz 0.32 -> 0.28,
  // walking_halfsphere 0.33 -> 0.37). For stereo and RGB-D the node search raised the ATE
  // by 4.3% (8 static RGB-D seeds, worse on 6).
  const std::vector<MapPoint*> mps1 = kf1->GetMapPointMatches();
  const std::vector<MapPoint*> mps2 = kf2->GetMapPointMatches();
  std::vector<bool> used2(kf2->N, false);
  std::vector<int> match12(kf1->N, -1);
  std::vector<int> rotHist[HISTO_LENGTH];
  // Matches keypoint i1 of kf1 to the best of the kf2 keypoints `candidates` visits.
  auto matchOne = [&](int i1, auto&& candidates) {
    if (kf1->mvbMasked[i1] || mps1[i1]) return;
    const bool stereo1 = kf1->mvuRight[i1] >= 0;
    if (onlyStereo && !stereo1) return;
    const cv::KeyPoint& kp1 = kf1->mvKeysUn[i1];
    const uint8_t* d1 = kf1->mDescriptors.ptr<uint8_t>(i1);
    int bestDist = TH_LOW, bestIdx2 = -1;
    candidates([&](int i2) {
      if (used2[i2] || kf2->mvbMasked[i2] || mps2[i2]) return;
      const bool stereo2 = kf2->mvuRight[i2] >= 0;
      if (onlyStereo && !stereo2) return;
      const int d = DescriptorDistance(d1, kf2->mDescriptors.ptr<uint8_t>(i2));
      if (d > TH_LOW || d > bestDist) return;
      const cv::KeyPoint& kp2 = kf2->mvKeysUn[i2];
      if (!stereo1 && !stereo2) {
        const double dx = ex - kp2.pt.x, dy = ey - kp2.pt.y;
        if (dx * dx + dy * dy < kEpipoleDistance2 * kf2->mvScaleFactors[kp2.octave]) return;
      }
      if (CheckDistEpipolarLine(kp1, kp2, F12, kf2)) {
        bestIdx2 = i2;
        bestDist = d;
      }
    });
    if (bestIdx2 < 0) return;
    used2[bestIdx2] = true;
    match12[i1] = bestIdx2;
    if (mbCheckOrientation)
      rotHist[RotationBin(kp1.angle, kf2->mvKeysUn[bestIdx2].angle)].push_back(i1);
  };
  if (sameNodeOnly) {
    ForEachSharedNode(kf1->mFeatVec, kf2->mFeatVec, [&](const auto& in1, const auto& in2) {
      for (unsigned i1 : in1)
        matchOne(static_cast<int>(i1), [&](auto&& visit) {
          for (unsigned i2 : in2) visit(static_cast<int>(i2));
        });
    });
  } else {
    for (int i1 = 0; i1 < kf1->N; i1++)
      matchOne(i1, [&](auto&& visit) {
        for (int i2 = 0; i2 < kf2->N; i2++) visit(i2);
      });
  }
  if (mbCheckOrientation) DropRotationOutliers(rotHist, [&](int idx) { match12[idx] = -1; });
  matches.clear();
  for (int i = 0; i < kf1->N; i++)
    if (match12[i] >= 0) matches.emplace_back(i, match12[i]);
  return static_cast<int>(matches.size());
}

int ORBmatcher::Fuse(KeyFrame* kf, const std::vector<MapPoint*>& mapPoints, float th) {
  const Eigen::Matrix4d Tcw = kf->GetPose();
  const Eigen::Matrix3d Rcw = Tcw.block<3, 3>(0, 0);
  const Eigen::Vector3d tcw = Tcw.block<3, 1>(0, 3);
  const Eigen::Vector3d Ow = kf->GetCameraCenter();
  const Camera& cam = kf->mCam;
  int nFused = 0;
  for (MapPoint* mp : mapPoints) {
    if (!mp || mp->isBad() || mp->IsInKeyFrame(kf)) continue;
    const Eigen::Vector3d p3Dw = mp->GetWorldPos();
    const Eigen::Vector3d p3Dc = Rcw * p3Dw + tcw;
    if (p3Dc.z() < 0.0) continue;
    const double invz = 1.0 / p3Dc.z();
    const double u = cam.fx * p3Dc.x() * invz + cam.cx;
    const double v = cam.fy * p3Dc.y() * invz + cam.cy;
    if (!kf->IsInImage(static_cast<float>(u), static_cast<float>(v))) continue;
    const double ur = u - cam.bf * invz;
    const Eigen::Vector3d PO = p3Dw - Ow;
    const double dist3D = PO.norm();
    if (dist3D < mp->GetMinDistanceInvariance() || dist3D > mp->GetMaxDistanceInvariance()) continue;
    // Viewing angle within 60 degrees of the point's mean direction.
    if (PO.dot(mp->GetNormal()) < 0.5 * dist3D) continue;
    const int level = mp->PredictScale(static_cast<float>(dist3D), kf->mfLogScaleFactor, kf->mnScaleLevels);
    const float radius = th * kf->mvScaleFactors[level];
    const auto indices = kf->GetFeaturesInArea(static_cast<float>(u), static_cast<float>(v), radius);
    if (indices.empty()) continue;
    const cv::Mat desc = mp->GetDescriptor();
    int bestDist = 256, bestIdx = -1;
    for (size_t idx : indices) {
      const cv::KeyPoint& kp = kf->mvKeysUn[idx];
      if (kp.octave < level - 1 || kp.octave > level) continue;
      const double ex = u - kp.pt.x, ey = v - kp.pt.y;
      if (kf->mvuRight[idx] >= 0) {
        const double er = ur - kf->mvuRight[idx];
        if ((ex * ex + ey * ey + er * er) * kf->mvInvLevelSigma2[kp.octave] > kChi2Stereo) continue;
      } else if ((ex * ex + ey * ey) * kf->mvInvLevelSigma2[kp.octave] > kChi2Mono) {
        continue;
      }
      const int d = DescriptorDistance(desc.ptr<uint8_t>(), kf->mDescriptors.ptr<uint8_t>(static_cast<int>(idx)));
      if (d < bestDist) {
        bestDist = d;
        bestIdx = static_cast<int>(idx);
      }
    }
    if (bestDist > TH_LOW) continue;
    MapPoint* inKF = kf->GetMapPoint(bestIdx);
    if (inKF) {
      if (!inKF->isBad()) {
        if (inKF->Observations() > mp->Observations()) mp->Replace(inKF);
        else inKF->Replace(mp);
      }
    } else {
      mp->AddObservation(kf, bestIdx);
      kf->AddMapPoint(mp, bestIdx);
    }
    nFused++;
  }
  return nFused;
}

namespace {
// Kept when best < ratio x second best, as in the other ratio tests.
bool PassesRatio(int best, int second, float ratio) {
  return static_cast<float>(best) < ratio * static_cast<float>(second);
}

// The loop searches' common step: project mp, seen at p3Dc in kf's camera frame and at
// distance `dist` from it, into kf; if it lands in the image and within the point's scale
// range, return the keypoint at the predicted level (or one finer) within th x scale
// with the least descriptor distance (in bestDist), skipping where skip(index) says; -1
// when there is none.
template <class Skip>
int BestKeyPointFor(KeyFrame* kf, MapPoint* mp, const Eigen::Vector3d& p3Dc, float dist, float th,
                    Skip skip, int& bestDist) {
  bestDist = 256;
  if (p3Dc.z() <= 0) return -1;
  const double invz = 1.0 / p3Dc.z();
  const float u = static_cast<float>(kf->mCam.fx * p3Dc.x() * invz + kf->mCam.cx);
  const float v = static_cast<float>(kf->mCam.fy * p3Dc.y() * invz + kf->mCam.cy);
  if (!kf->IsInImage(u, v)) return -1;
  if (dist < mp->GetMinDistanceInvariance() || dist > mp->GetMaxDistanceInvariance()) return -1;
  const int level = mp->PredictScale(dist, kf->mfLogScaleFactor, kf->mnScaleLevels);
  const auto indices = kf->GetFeaturesInArea(u, v, th * kf->mvScaleFactors[level]);
  const cv::Mat desc = mp->GetDescriptor();
  int bestIdx = -1;
  for (size_t idx : indices) {
    if (skip(idx)) continue;
    const int octave = kf->mvKeysUn[idx].octave;
    if (octave < level - 1 || octave > level) continue;
    const int d = ORBmatcher::DescriptorDistance(desc.ptr<uint8_t>(),
                                                 kf->mDescriptors.ptr<uint8_t>(static_cast<int>(idx)));
    if (d < bestDist) {
      bestDist = d;
      bestIdx = static_cast<int>(idx);
    }
  }
  return bestIdx;
}

// Seen from Ow, within 60 degrees of the point's mean viewing direction (ORB-SLAM2).
bool ViewedFrontally(MapPoint* mp, const Eigen::Vector3d& PO) {
  return PO.dot(mp->GetNormal()) >= 0.5 * PO.norm();
}
}  // namespace

int ORBmatcher::SearchByBoW(KeyFrame* kf, Frame& F, std::vector<MapPoint*>& matches) {
  const std::vector<MapPoint*> mps = kf->GetMapPointMatches();
  matches.assign(F.N, nullptr);
  std::vector<int> rotHist[HISTO_LENGTH];
  int nmatches = 0;
  ForEachSharedNode(kf->mFeatVec, F.mFeatVec, [&](const auto& inKF, const auto& inF) {
    for (unsigned ik : inKF) {
      MapPoint* mp = mps[ik];
      if (!mp || mp->isBad()) continue;
      const uint8_t* dk = kf->mDescriptors.ptr<uint8_t>(static_cast<int>(ik));
      BestTwo b;
      for (unsigned jf : inF) {
        if (matches[jf]) continue;
        b.Offer(DescriptorDistance(dk, F.mDescriptors.ptr<uint8_t>(static_cast<int>(jf))),
                static_cast<int>(jf));
      }
      if (b.best > TH_LOW || !PassesRatio(b.best, b.second, mfNNratio)) continue;
      const int bestIdx = b.idx;
      matches[bestIdx] = mp;
      nmatches++;
      if (mbCheckOrientation)
        rotHist[RotationBin(kf->mvKeysUn[ik].angle, F.mvKeysUn[bestIdx].angle)].push_back(bestIdx);
    }
  });
  if (mbCheckOrientation)
    nmatches -= DropRotationOutliers(rotHist, [&](int idx) { matches[idx] = nullptr; });
  return nmatches;
}

int ORBmatcher::SearchByBoW(KeyFrame* kf1, KeyFrame* kf2, std::vector<MapPoint*>& matches12) {
  const std::vector<MapPoint*> mps1 = kf1->GetMapPointMatches();
  const std::vector<MapPoint*> mps2 = kf2->GetMapPointMatches();
  matches12.assign(kf1->N, nullptr);
  std::vector<bool> matched2(kf2->N, false);
  std::vector<int> rotHist[HISTO_LENGTH];
  int nmatches = 0;
  ForEachSharedNode(kf1->mFeatVec, kf2->mFeatVec, [&](const auto& in1, const auto& in2) {
    for (unsigned i1 : in1) {
      MapPoint* mp1 = mps1[i1];
      if (!mp1 || mp1->isBad()) continue;
      const uint8_t* d1 = kf1->mDescriptors.ptr<uint8_t>(static_cast<int>(i1));
      BestTwo b;
      for (unsigned i2 : in2) {
        MapPoint* mp2 = mps2[i2];
        if (matched2[i2] || !mp2 || mp2->isBad()) continue;
        b.Offer(DescriptorDistance(d1, kf2->mDescriptors.ptr<uint8_t>(static_cast<int>(i2))),
                static_cast<int>(i2));
      }
      if (b.best > TH_LOW || !PassesRatio(b.best, b.second, mfNNratio)) continue;
      const int bestIdx = b.idx;
      matches12[i1] = mps2[bestIdx];
      matched2[bestIdx] = true;
      nmatches++;
      if (mbCheckOrientation)
        rotHist[RotationBin(kf1->mvKeysUn[i1].angle, kf2->mvKeysUn[bestIdx].angle)].push_back(
            static_cast<int>(i1));
    }
  });
  if (mbCheckOrientation)
    nmatches -= DropRotationOutliers(rotHist, [&](int idx) { matches12[idx] = nullptr; });
  return nmatches;
}

int ORBmatcher::SearchByProjection(KeyFrame* kf, const Sim3Solver::Sim3& Scw,
                                   const std::vector<MapPoint*>& points,
                                   std::vector<MapPoint*>& matched, float th) {
  // The camera centre in world coordinates: Scw maps it to the origin.
  const Eigen::Vector3d Ow = Scw.Inverse().t;  // the camera centre
  MapPointSet already;
  for (MapPoint* mp : matched)
    if (mp) already.insert(mp);
  int nmatches = 0;
  for (MapPoint* mp : points) {
    if (!mp || mp->isBad() || already.count(mp)) continue;
    const Eigen::Vector3d p3Dw = mp->GetWorldPos();
    const Eigen::Vector3d PO = p3Dw - Ow;
    if (!ViewedFrontally(mp, PO)) continue;
    int bestDist;
    // Only the direction matters for the projection: the scale of Scw divides out.
    const int bestIdx = BestKeyPointFor(kf, mp, Scw.Map(p3Dw), static_cast<float>(PO.norm()), th,
                                        [&](size_t idx) { return matched[idx] != nullptr; }, bestDist);
    if (bestIdx < 0 || bestDist > TH_LOW) continue;
    matched[bestIdx] = mp;
    nmatches++;
  }
  return nmatches;
}

int ORBmatcher::SearchBySim3(KeyFrame* kf1, KeyFrame* kf2, std::vector<MapPoint*>& matches12,
                             const Sim3Solver::Sim3& S12, float th) {
  const Eigen::Matrix4d T1w = kf1->GetPose(), T2w = kf2->GetPose();
  const Eigen::Matrix3d R1w = T1w.block<3, 3>(0, 0), R2w = T2w.block<3, 3>(0, 0);
  const Eigen::Vector3d t1w = T1w.block<3, 1>(0, 3), t2w = T2w.block<3, 1>(0, 3);
  const Sim3Solver::Sim3 S21 = S12.Inverse();

  const std::vector<MapPoint*> mps1 = kf1->GetMapPointMatches();
  const std::vector<MapPoint*> mps2 = kf2->GetMapPointMatches();
  std::vector<bool> already1(kf1->N, false), already2(kf2->N, false);
  for (int i = 0; i < kf1->N; i++) {
    MapPoint* mp = matches12[i];
    if (!mp) continue;
    already1[i] = true;
    const int i2 = mp->GetIndexInKeyFrame(kf2);
    if (i2 >= 0 && i2 < kf2->N) already2[i2] = true;
  }

  auto searchIn = [&](KeyFrame* kf, MapPoint* mp, const Eigen::Vector3d& p3Dc) {
    int bestDist;
    const int idx = BestKeyPointFor(kf, mp, p3Dc, static_cast<float>(p3Dc.norm()), th,
                                    [](size_t) { return false; }, bestDist);
    return bestDist <= TH_HIGH ? idx : -1;
  };

  std::vector<int> match1(kf1->N, -1), match2(kf2->N, -1);
  for (int i1 = 0; i1 < kf1->N; i1++) {
    MapPoint* mp = mps1[i1];
    if (!mp || already1[i1] || mp->isBad()) continue;
    const Eigen::Vector3d p1 = R1w * mp->GetWorldPos() + t1w;
    match1[i1] = searchIn(kf2, mp, S21.Map(p1));
  }
  for (int i2 = 0; i2 < kf2->N; i2++) {
    MapPoint* mp = mps2[i2];
    if (!mp || already2[i2] || mp->isBad()) continue;
    const Eigen::Vector3d p2 = R2w * mp->GetWorldPos() + t2w;
    match2[i2] = searchIn(kf1, mp, S12.Map(p2));
  }
  int nFound = 0;
  for (int i1 = 0; i1 < kf1->N; i1++) {
    const int i2 = match1[i1];
    if (i2 < 0 || match2[i2] != i1 || !mps2[i2]) continue;
    matches12[i1] = mps2[i2];
    nFound++;
  }
  return nFound;
}

int ORBmatcher::Fuse(KeyFrame* kf, const Sim3Solver::Sim3& Scw, const std::vector<MapPoint*>& mapPoints,
                     float th, std::vector<MapPoint*>& replacePoint) {
  const Eigen::Vector3d Ow = Scw.Inverse().t;  // the camera centre
  replacePoint.assign(mapPoints.size(), nullptr);
  int nFused = 0;
  for (size_t j = 0; j < mapPoints.size(); j++) {
    MapPoint* mp = mapPoints[j];
    if (!mp || mp->isBad() || mp->IsInKeyFrame(kf)) continue;
    const Eigen::Vector3d p3Dw = mp->GetWorldPos();
    const Eigen::Vector3d PO = p3Dw - Ow;
    if (!ViewedFrontally(mp, PO)) continue;
    int bestDist;
    const int bestIdx = BestKeyPointFor(kf, mp, Scw.Map(p3Dw), static_cast<float>(PO.norm()), th,
                                        [](size_t) { return false; }, bestDist);
    if (bestIdx < 0 || bestDist > TH_LOW) continue;
    MapPoint* inKF = kf->GetMapPoint(bestIdx);
    if (inKF) {
      if (!inKF->isBad()) replacePoint[j] = inKF;
    } else {
      mp->AddObservation(kf, bestIdx);
      kf->AddMapPoint(mp, bestIdx);
    }
    nFused++;
  }
  return nFused;
}

}  // namespace sfgslam

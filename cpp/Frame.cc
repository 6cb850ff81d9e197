#include "Frame.h"

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>

#include <opencv2/calib3d.hpp>

#include "MapPoint.h"
#include "ORBextractor.h"
#include "ORBmatcher.h"

namespace sfgslam {

namespace {

// Stereo search band: +-2 pixels in the right image, scaled by the keypoint's octave.
constexpr float kStereoRowBand = 2.0f;
// SAD refinement: 11x11 window (w = 5) slid over +-5 pixels (L = 5).
constexpr int kSadHalfWindow = 5;
constexpr int kSadSearch = 5;
// Matches whose SAD exceeds 1.5 x 1.4 x median are dropped (1.4: median to sigma).
constexpr float kSadOutlierFactor = 1.5f * 1.4f;
// Disparity given to a match that lands at or behind the left keypoint.
constexpr float kMinDisparity = 0.01f;

void CheckImage(const cv::Mat& m, const char* what) {
  if (m.empty() || m.type() != CV_8UC1)
    throw std::invalid_argument(std::string("Frame: ") + what + " must be a non-empty 8-bit grey image");
}

void CheckMask(const cv::Mat& mask, const cv::Mat& image) {
  if (!mask.empty() && (mask.size() != image.size() || mask.type() != CV_8UC1))
    throw std::invalid_argument("Frame: the mask must be empty or an 8-bit image of the image's size");
}

}  // namespace

void Camera::Finalise() {
  K = (cv::Mat_<float>(3, 3) << fx, 0, cx, 0, fy, cy, 0, 0, 1);
  if (distCoef.empty()) distCoef = cv::Mat::zeros(4, 1, CV_32F);
  if (distCoef.at<float>(0) != 0.0f) {
    cv::Mat corners = (cv::Mat_<float>(4, 2) << 0, 0, width, 0, 0, height, width, height);
    corners = corners.reshape(2);
    cv::undistortPoints(corners, corners, K, distCoef, cv::Mat(), K);
    corners = corners.reshape(1);
    minX = std::min(corners.at<float>(0, 0), corners.at<float>(2, 0));
    maxX = std::max(corners.at<float>(1, 0), corners.at<float>(3, 0));
    minY = std::min(corners.at<float>(0, 1), corners.at<float>(1, 1));
    maxY = std::max(corners.at<float>(2, 1), corners.at<float>(3, 1));
  } else {
    minX = 0;
    maxX = static_cast<float>(width);
    minY = 0;
    maxY = static_cast<float>(height);
  }
  gridWidthInv = FRAME_GRID_COLS / (maxX - minX);
  gridHeightInv = FRAME_GRID_ROWS / (maxY - minY);
}

Frame::Frame(const cv::Mat& left, const cv::Mat& right, const cv::Mat& mask, double timeStamp,
             ORBextractor* extractorLeft, ORBextractor* extractorRight, const Camera& cam,
             long id)
    : mTimeStamp(timeStamp), mnId(id), mCam(cam) {
  CheckImage(left, "left image");
  CheckImage(right, "right image");
  if (left.size() != right.size())
    throw std::invalid_argument("Frame: left and right images differ in size");
  CheckMask(mask, left);
  std::vector<cv::KeyPoint> keysRight;
  cv::Mat descRight;
  // The right image is extracted beside the left one, as ORB-SLAM2 does.
  std::exception_ptr rightError;
  std::thread rightThread([&] {
    try {
      (*extractorRight)(right, keysRight, descRight);
    } catch (...) {
      rightError = std::current_exception();
    }
  });
  try {
    (*extractorLeft)(left, mvKeys, mDescriptors);
  } catch (...) {
    rightThread.join();
    throw;
  }
  rightThread.join();
  if (rightError) std::rethrow_exception(rightError);
  ExtractCommon(mask, extractorLeft);
  ComputeStereoMatches(extractorLeft, extractorRight, keysRight, descRight);
  AssignFeaturesToGrid();
}

Frame::Frame(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask, double timeStamp,
             ORBextractor* extractor, const Camera& cam, long id)
    : mTimeStamp(timeStamp), mnId(id), mCam(cam) {
  CheckImage(gray, "image");
  if (depth.size() != gray.size() || depth.type() != CV_32F)
    throw std::invalid_argument("Frame: depth must be a float image of the image's size");
  CheckMask(mask, gray);
  (*extractor)(gray, mvKeys, mDescriptors);
  ExtractCommon(mask, extractor);
  ComputeStereoFromRGBD(depth);
  AssignFeaturesToGrid();
}

Frame::Frame(const cv::Mat& gray, const cv::Mat& mask, double timeStamp, ORBextractor* extractor,
             const Camera& cam, long id)
    : mTimeStamp(timeStamp), mnId(id), mCam(cam) {
  CheckImage(gray, "image");
  CheckMask(mask, gray);
  (*extractor)(gray, mvKeys, mDescriptors);
  ExtractCommon(mask, extractor);  // leaves mvuRight / mvDepth at -1: monocular
  AssignFeaturesToGrid();
}

void Frame::ExtractCommon(const cv::Mat& mask, ORBextractor* extractor) {
  N = static_cast<int>(mvKeys.size());
  mnScaleLevels = extractor->GetLevels();
  mfScaleFactor = extractor->GetScaleFactor();
  mfLogScaleFactor = std::log(mfScaleFactor);
  mvScaleFactors = extractor->GetScaleFactors();
  mvInvScaleFactors = extractor->GetInverseScaleFactors();
  mvLevelSigma2 = extractor->GetScaleSigmaSquares();
  mvInvLevelSigma2 = extractor->GetInverseScaleSigmaSquares();
  UndistortKeyPoints();
  mvpMapPoints.assign(N, nullptr);
  mvbOutlier.assign(N, false);
  mvbMasked.assign(N, false);
  mvuRight.assign(N, -1.0f);
  mvDepth.assign(N, -1.0f);
  nMasked = 0;
  if (!mask.empty()) {
    // A copy: the caller's buffer (Rust's, across the bridge) lives for this call only.
    mMask = mask.clone();
    // Sampled at the distorted pixel: the mask is registered with the raw image (ORB
    // keypoints lie EDGE_THRESHOLD inside it, so none falls outside).
    for (int i = 0; i < N; i++) {
      if (MaskCovers(mMask, mvKeys[i].pt.x, mvKeys[i].pt.y)) {
        mvbMasked[i] = true;
        nMasked++;
      }
    }
  }
}

void Frame::UndistortKeyPoints() {
  if (mCam.distCoef.empty() || mCam.distCoef.at<float>(0) == 0.0f || N == 0) {
    mvKeysUn = mvKeys;
    return;
  }
  cv::Mat pts(N, 1, CV_32FC2);
  for (int i = 0; i < N; i++) pts.at<cv::Vec2f>(i) = cv::Vec2f(mvKeys[i].pt.x, mvKeys[i].pt.y);
  cv::undistortPoints(pts, pts, mCam.K, mCam.distCoef, cv::Mat(), mCam.K);
  mvKeysUn = mvKeys;
  for (int i = 0; i < N; i++) {
    const cv::Vec2f p = pts.at<cv::Vec2f>(i);
    mvKeysUn[i].pt = cv::Point2f(p[0], p[1]);
  }
}

void Frame::AssignFeaturesToGrid() {
  const size_t perCell = static_cast<size_t>(0.5f * N / (FRAME_GRID_COLS * FRAME_GRID_ROWS)) + 1;
  for (auto& col : mGrid)
    for (auto& cell : col) cell.reserve(perCell);
  for (int i = 0; i < N; i++) {
    if (mvbMasked[i]) continue;  // a masked keypoint is never a match candidate
    int x, y;
    if (PosInGrid(mvKeysUn[i], x, y)) mGrid[x][y].push_back(i);
  }
}

bool Frame::PosInGrid(const cv::KeyPoint& kp, int& posX, int& posY) const {
  posX = static_cast<int>(std::round((kp.pt.x - mCam.minX) * mCam.gridWidthInv));
  posY = static_cast<int>(std::round((kp.pt.y - mCam.minY) * mCam.gridHeightInv));
  return posX >= 0 && posX < FRAME_GRID_COLS && posY >= 0 && posY < FRAME_GRID_ROWS;
}

std::vector<size_t> Frame::GetFeaturesInArea(float x, float y, float r, int minLevel,
                                             int maxLevel) const {
  std::vector<size_t> indices;
  const int minCellX = std::max(0, static_cast<int>(std::floor((x - mCam.minX - r) * mCam.gridWidthInv)));
  if (minCellX >= FRAME_GRID_COLS) return indices;
  const int maxCellX = std::min(FRAME_GRID_COLS - 1,
                                static_cast<int>(std::ceil((x - mCam.minX + r) * mCam.gridWidthInv)));
  if (maxCellX < 0) return indices;
  const int minCellY = std::max(0, static_cast<int>(std::floor((y - mCam.minY - r) * mCam.gridHeightInv)));
  if (minCellY >= FRAME_GRID_ROWS) return indices;
  const int maxCellY = std::min(FRAME_GRID_ROWS - 1,
                                static_cast<int>(std::ceil((y - mCam.minY + r) * mCam.gridHeightInv)));
  if (maxCellY < 0) return indices;
  for (int ix = minCellX; ix <= maxCellX; ix++) {
    for (int iy = minCellY; iy <= maxCellY; iy++) {
      for (size_t j : mGrid[ix][iy]) {
        const cv::KeyPoint& kp = mvKeysUn[j];
        if (minLevel >= 0 && kp.octave < minLevel) continue;
        if (maxLevel >= 0 && kp.octave > maxLevel) continue;
        if (std::fabs(kp.pt.x - x) < r && std::fabs(kp.pt.y - y) < r) indices.push_back(j);
      }
    }
  }
  return indices;
}

void Frame::SetPose(const Eigen::Matrix4d& Tcw) {
  mTcw = Tcw;
  mRcw = Tcw.block<3, 3>(0, 0);
  mtcw = Tcw.block<3, 1>(0, 3);
  mRwc = mRcw.transpose();
  mOw = -mRwc * mtcw;
  mbPoseSet = true;
}

bool Frame::isInFrustum(MapPoint* pMP, float viewingCosLimit) {
  pMP->mbTrackInView = false;
  const Eigen::Vector3d P = pMP->GetWorldPos();
  const Eigen::Vector3d Pc = mRcw * P + mtcw;
  if (Pc.z() < 0.0) return false;
  const double invz = 1.0 / Pc.z();
  const double u = mCam.fx * Pc.x() * invz + mCam.cx;
  const double v = mCam.fy * Pc.y() * invz + mCam.cy;
  if (u < mCam.minX || u > mCam.maxX || v < mCam.minY || v > mCam.maxY) return false;
  const Eigen::Vector3d PO = P - mOw;
  const double dist = PO.norm();
  if (dist < pMP->GetMinDistanceInvariance() || dist > pMP->GetMaxDistanceInvariance()) return false;
  const double viewCos = PO.dot(pMP->GetNormal()) / dist;
  if (viewCos < viewingCosLimit) return false;
  pMP->mbTrackInView = true;
  pMP->mTrackProjX = static_cast<float>(u);
  pMP->mTrackProjXR = static_cast<float>(u - mCam.bf * invz);
  pMP->mTrackProjY = static_cast<float>(v);
  pMP->mnTrackScaleLevel = pMP->PredictScale(static_cast<float>(dist), mfLogScaleFactor, mnScaleLevels);
  pMP->mTrackViewCos = static_cast<float>(viewCos);
  return true;
}

bool MaskCovers(const cv::Mat& mask, double u, double v) {
  if (mask.empty()) return false;
  const int x = cvRound(u), y = cvRound(v);
  if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows) return false;
  return mask.at<uchar>(y, x) != 0;
}

bool Frame::UnprojectStereo(int i, Eigen::Vector3d& x3D) const {
  const float z = mvDepth[i];
  if (z <= 0) return false;
  const double u = mvKeysUn[i].pt.x, v = mvKeysUn[i].pt.y;
  const Eigen::Vector3d xc((u - mCam.cx) * z / mCam.fx, (v - mCam.cy) * z / mCam.fy, z);
  x3D = mRwc * xc + mOw;
  return true;
}

void Frame::ComputeStereoFromRGBD(const cv::Mat& depth) {
  for (int i = 0; i < N; i++) {
    const cv::KeyPoint& kp = mvKeys[i];
    const int u = std::clamp(cvRound(kp.pt.x), 0, depth.cols - 1);
    const int v = std::clamp(cvRound(kp.pt.y), 0, depth.rows - 1);
    const float d = depth.at<float>(v, u);
    if (d > 0 && std::isfinite(d)) {
      mvDepth[i] = d;
      mvuRight[i] = static_cast<float>(mvKeysUn[i].pt.x - mCam.bf / d);
    }
  }
}

void Frame::ComputeStereoMatches(ORBextractor* extLeft, ORBextractor* extRight,
                                 const std::vector<cv::KeyPoint>& keysRight,
                                 const cv::Mat& descRight) {
  const int thOrbDist = (ORBmatcher::TH_HIGH + ORBmatcher::TH_LOW) / 2;
  const int rows = extLeft->mvImagePyramid[0].rows;
  // Right keypoints indexed by every image row their band covers.
  std::vector<std::vector<size_t>> rowIndices(rows);
  for (size_t iR = 0; iR < keysRight.size(); iR++) {
    const cv::KeyPoint& kp = keysRight[iR];
    const float r = kStereoRowBand * mvScaleFactors[kp.octave];
    const int maxr = std::min(rows - 1, static_cast<int>(std::ceil(kp.pt.y + r)));
    const int minr = std::max(0, static_cast<int>(std::floor(kp.pt.y - r)));
    for (int y = minr; y <= maxr; y++) rowIndices[y].push_back(iR);
  }
  const float minZ = static_cast<float>(mCam.b);
  const float minD = 0;
  const float maxD = static_cast<float>(mCam.bf) / minZ;

  std::vector<std::pair<int, int>> distIdx;
  distIdx.reserve(N);
  const int w = kSadHalfWindow, L = kSadSearch;
  std::vector<float> dists(2 * L + 1);
  for (int iL = 0; iL < N; iL++) {
    const cv::KeyPoint& kpL = mvKeys[iL];
    const int levelL = kpL.octave;
    const float vL = kpL.pt.y, uL = kpL.pt.x;
    const int row = cvRound(vL);
    if (row < 0 || row >= rows) continue;
    const float minU = uL - maxD, maxU = uL - minD;
    if (maxU < 0) continue;
    int bestDist = ORBmatcher::TH_HIGH;
    size_t bestIdxR = 0;
    const uchar* dL = mDescriptors.ptr<uchar>(iL);
    for (size_t iR : rowIndices[row]) {
      const cv::KeyPoint& kpR = keysRight[iR];
      if (kpR.octave < levelL - 1 || kpR.octave > levelL + 1) continue;
      if (kpR.pt.x < minU || kpR.pt.x > maxU) continue;
      const int d = ORBmatcher::DescriptorDistance(dL, descRight.ptr<uchar>(static_cast<int>(iR)));
      if (d < bestDist) {
        bestDist = d;
        bestIdxR = iR;
      }
    }
    if (bestDist >= thOrbDist) continue;

    // Sub-pixel refinement on the keypoint's own pyramid level.
    const float uR0 = keysRight[bestIdxR].pt.x;
    const float sf = mvInvScaleFactors[levelL];
    const int suL = cvRound(uL * sf), svL = cvRound(vL * sf), suR0 = cvRound(uR0 * sf);
    const cv::Mat& imL = extLeft->mvImagePyramid[levelL];
    const cv::Mat& imR = extRight->mvImagePyramid[levelL];
    if (svL - w < 0 || svL + w + 1 > imL.rows || suL - w < 0 || suL + w + 1 > imL.cols) continue;
    if (suR0 - L - w < 0 || suR0 + L + w + 1 > imR.cols) continue;
    // SAD of the patches with their centre intensity removed (robust to a gain offset
    // between the cameras), in integers, without temporaries.
    const int centreL = imL.at<uchar>(svL, suL);
    float bestSad = std::numeric_limits<float>::max();
    int bestInc = 0;
    for (int inc = -L; inc <= L; inc++) {
      const int centreR = imR.at<uchar>(svL, suR0 + inc);
      int sad = 0;
      for (int dy = -w; dy <= w; dy++) {
        const uchar* rowL = imL.ptr<uchar>(svL + dy) + suL;
        const uchar* rowR = imR.ptr<uchar>(svL + dy) + suR0 + inc;
        for (int dx = -w; dx <= w; dx++)
          sad += std::abs((rowL[dx] - centreL) - (rowR[dx] - centreR));
      }
      if (sad < bestSad) {
        bestSad = static_cast<float>(sad);
        bestInc = inc;
      }
      dists[L + inc] = static_cast<float>(sad);
    }
    if (bestInc == -L || bestInc == L) continue;  // minimum at the window's end: no parabola
    const float d1 = dists[L + bestInc - 1], d2 = dists[L + bestInc], d3 = dists[L + bestInc + 1];
    const float denom = 2.0f * (d1 + d3 - 2.0f * d2);
    if (denom <= 0) continue;
    const float deltaR = (d1 - d3) / denom;
    if (deltaR < -1 || deltaR > 1) continue;
    float bestuR = mvScaleFactors[levelL] * (static_cast<float>(suR0) + bestInc + deltaR);
    float disparity = uL - bestuR;
    if (disparity >= minD && disparity < maxD) {
      if (disparity <= 0) {
        disparity = kMinDisparity;
        bestuR = uL - kMinDisparity;
      }
      mvDepth[iL] = static_cast<float>(mCam.bf) / disparity;
      mvuRight[iL] = bestuR;
      distIdx.emplace_back(static_cast<int>(bestSad), iL);
    }
  }
  if (distIdx.empty()) return;
  std::sort(distIdx.begin(), distIdx.end());
  const float median = static_cast<float>(distIdx[distIdx.size() / 2].first);
  const float thDist = kSadOutlierFactor * median;
  for (auto it = distIdx.rbegin(); it != distIdx.rend() && it->first > thDist; ++it) {
    mvuRight[it->second] = -1;
    mvDepth[it->second] = -1;
  }
}

void Frame::ComputeBoW(const ORBVocabulary& vocabulary) {
  if (mbBowComputed) return;
  vocabulary.Transform(mDescriptors, mvbMasked, mBowVec, mFeatVec, vocabulary.FeatureLevelsUp());
  mbBowComputed = true;
}

}  // namespace sfgslam

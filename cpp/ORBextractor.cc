#include "ORBextractor.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <exception>
#include <future>
#include <stdexcept>
#include <thread>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace sfgslam {

namespace {

constexpr int kCellSize = ORBextractor::CELL_SIZE;
constexpr int kFastBorder = ORBextractor::FAST_BORDER;
// The descriptor is OpenCV's ORB (rBRIEF with the learned 256-pair pattern of Rublee et
// al., the bit space of ORBvoc.txt and of every vocabulary trained on cv::ORB): computed
// per pyramid level by a one-level cv::ORB on our own keypoints, so its bits equal
// cv::ORB::compute's for the same keypoint on the same level. That ORB blurs the level
// itself (7x7, sigma 2, as ORB-SLAM2). Its border filter: our keypoints lie at least
// this far inside a level (FAST's own border inside the detection window).
constexpr int kDescriptorBorder = ORBextractor::EDGE_THRESHOLD - kFastBorder;
constexpr int kDescriptorBytes = 32;
// Pyramid levels the calling thread extracts; the rest go to a helper thread. Level l
// has 1.2^-2l of the image's pixels, so levels 0-1 (1.69) against 2-7 (1.58) is the
// even split at ORB-SLAM2's scale factor.
constexpr int kLevelsOnCaller = 2;

// cv::FAST's score of a corner: the highest threshold at which kFastArc contiguous
// pixels of the 16-pixel circle are all brighter, or all darker, than the centre.
constexpr int kFastArc = 9;
constexpr int kCircle[16][2] = {{0, -3}, {1, -3}, {2, -2}, {3, -1}, {3, 0},  {3, 1},
                                {2, 2},  {1, 3},  {0, 3},  {-1, 3}, {-2, 2}, {-3, 1},
                                {-3, 0}, {-3, -1}, {-2, -2}, {-1, -3}};
int FastScore(const uchar* p, size_t step) {
  // Differences around the circle, repeated so every arc is a plain window; the arc's
  // minimum (bright) and maximum (dark) by doubling windows 2, 4, 8, then one more.
  int d[25], lo[24], hi[24];
  const std::ptrdiff_t s = static_cast<std::ptrdiff_t>(step);
  for (int k = 0; k < 16; k++) d[k] = p[kCircle[k][0] + kCircle[k][1] * s] - p[0];
  for (int k = 16; k < 25; k++) d[k] = d[k - 16];
  for (int k = 0; k < 24; k++) {
    lo[k] = std::min(d[k], d[k + 1]);
    hi[k] = std::max(d[k], d[k + 1]);
  }
  for (int k = 0; k < 22; k++) {
    lo[k] = std::min(lo[k], lo[k + 2]);
    hi[k] = std::max(hi[k], hi[k + 2]);
  }
  int best = 0;
  for (int k = 0; k < 16; k++) {
    const int l = std::min(std::min(lo[k], lo[k + 4]), d[k + 8]);
    const int h = std::max(std::max(hi[k], hi[k + 4]), d[k + 8]);
    best = std::max(best, std::max(l, -h));
  }
  // A corner at t when every difference on the arc exceeds t.
  return best - 1;
}

struct OctNode {
  int minX, maxX, minY, maxY;
  std::vector<const cv::KeyPoint*> keys;
};

// Splits a node into up to four non-empty children.
void SplitNode(const OctNode& n, std::vector<OctNode>& out) {
  const int midX = n.minX + (n.maxX - n.minX + 1) / 2;
  const int midY = n.minY + (n.maxY - n.minY + 1) / 2;
  OctNode c[4] = {{n.minX, midX, n.minY, midY, {}},
                  {midX, n.maxX, n.minY, midY, {}},
                  {n.minX, midX, midY, n.maxY, {}},
                  {midX, n.maxX, midY, n.maxY, {}}};
  for (const cv::KeyPoint* k : n.keys) {
    const int i = (k->pt.x >= midX ? 1 : 0) + (k->pt.y >= midY ? 2 : 0);
    c[i].keys.push_back(k);
  }
  for (auto& child : c)
    if (!child.keys.empty()) out.push_back(std::move(child));
}

bool Splittable(const OctNode& n) {
  return n.keys.size() > 1 && (n.maxX - n.minX) > 1 && (n.maxY - n.minY) > 1;
}

}  // namespace

ORBextractor::ORBextractor(int nfeatures_, float scaleFactor_, int nlevels_, int iniThFAST_,
                           int minThFAST_)
    : nfeatures(nfeatures_),
      scaleFactor(scaleFactor_),
      nlevels(nlevels_),
      iniThFAST(iniThFAST_),
      minThFAST(minThFAST_) {
  if (nfeatures <= 0 || nlevels <= 0 || scaleFactor <= 1.0f || iniThFAST <= 0 || minThFAST <= 0)
    throw std::invalid_argument(
        "ORBextractor: nFeatures, nLevels, iniThFAST, minThFAST must be > 0 and scaleFactor > 1");
  mvScaleFactor.resize(nlevels);
  mvLevelSigma2.resize(nlevels);
  mvInvScaleFactor.resize(nlevels);
  mvInvLevelSigma2.resize(nlevels);
  mvScaleFactor[0] = 1.0f;
  for (int i = 1; i < nlevels; i++) mvScaleFactor[i] = mvScaleFactor[i - 1] * scaleFactor;
  for (int i = 0; i < nlevels; i++) {
    mvLevelSigma2[i] = mvScaleFactor[i] * mvScaleFactor[i];
    mvInvScaleFactor[i] = 1.0f / mvScaleFactor[i];
    mvInvLevelSigma2[i] = 1.0f / mvLevelSigma2[i];
  }

  AllocateLevels();

  // Half-width of the circular patch per row, symmetric under transposition so the
  // centroid of a rotated patch uses the same pixels.
  umax.assign(HALF_PATCH_SIZE + 1, 0);
  const int vmax = static_cast<int>(std::floor(HALF_PATCH_SIZE * std::sqrt(2.0) / 2 + 1));
  const int vmin = static_cast<int>(std::ceil(HALF_PATCH_SIZE * std::sqrt(2.0) / 2));
  const double hp2 = HALF_PATCH_SIZE * HALF_PATCH_SIZE;
  for (int v = 0; v <= vmax; ++v) umax[v] = static_cast<int>(std::lround(std::sqrt(hp2 - v * v)));
  for (int v = HALF_PATCH_SIZE, v0 = 0; v >= vmin; --v) {
    while (umax[v0] == umax[v0 + 1]) ++v0;
    umax[v] = v0;
    ++v0;
  }

  // Only compute() is called: the detector settings are unused.
  for (int l = 0; l < nlevels; l++)
    descriptorOrbs.push_back(cv::ORB::create(nfeatures, scaleFactor, 1, kDescriptorBorder, 0, 2,
                                             cv::ORB::HARRIS_SCORE, PATCH_SIZE));
}

void ORBextractor::AllocateLevels() {
  // Budget per level: a geometric series over the pyramid's area ratio, the last level
  // taking what rounding left.
  mnFeaturesPerLevel.resize(nlevels);
  const float f = 1.0f / scaleFactor;
  float perScale = nfeatures * (1 - f) / (1 - std::pow(f, static_cast<float>(nlevels)));
  int sum = 0;
  for (int l = 0; l < nlevels - 1; l++) {
    mnFeaturesPerLevel[l] = static_cast<int>(std::lround(perScale));
    sum += mnFeaturesPerLevel[l];
    perScale *= f;
  }
  mnFeaturesPerLevel[nlevels - 1] = std::max(nfeatures - sum, 0);
}

void ORBextractor::SetBudget(int features) {
  if (features <= 0 || features == nfeatures) return;
  nfeatures = features;
  AllocateLevels();
}

void ORBextractor::ComputePyramidLevel(int level) {
  // Each level resized from the one above, bilinear, at cv::ORB's sizes and with its
  // bit-exact interpolation, so a level holds the pixels cv::ORB's own pyramid holds
  // and a keypoint's descriptor equals cv::ORB::compute's on the whole image.
  const cv::Mat& image = mvImagePyramid[0];
  const float scale = static_cast<float>(std::pow(static_cast<double>(scaleFactor), level));
  const cv::Size sz(cvRound(image.cols / scale), cvRound(image.rows / scale));
  cv::resize(mvImagePyramid[level - 1], mvImagePyramid[level], sz, 0, 0, cv::INTER_LINEAR_EXACT);
}

float ORBextractor::ICAngle(const cv::Mat& image, cv::Point2f pt) const {
  const int cx = cvRound(pt.x), cy = cvRound(pt.y);
  const int step = static_cast<int>(image.step1());
  const uchar* center = image.ptr<uchar>(cy) + cx;
  int m01 = 0, m10 = 0;
  for (int u = -HALF_PATCH_SIZE; u <= HALF_PATCH_SIZE; ++u) m10 += u * center[u];
  for (int v = 1; v <= HALF_PATCH_SIZE; ++v) {
    int vsum = 0;
    const int d = umax[v];
    for (int u = -d; u <= d; ++u) {
      const int above = center[u - v * step], below = center[u + v * step];
      vsum += below - above;
      m10 += u * (below + above);
    }
    m01 += v * vsum;
  }
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
}

void ORBextractor::ComputeDescriptors(int level, std::vector<cv::KeyPoint>& keypoints,
                                      cv::Mat& descriptors) const {
  // cv::ORB drops keypoints it finds too near the border and may reorder the rest: the
  // index rides along in class_id.
  std::vector<cv::KeyPoint> atLevel(keypoints);
  for (size_t i = 0; i < atLevel.size(); ++i) {
    atLevel[i].octave = 0;
    atLevel[i].class_id = static_cast<int>(i);
  }
  cv::Mat rows;
  descriptorOrbs[level]->compute(mvImagePyramid[level], atLevel, rows);
  std::vector<cv::KeyPoint> kept;
  kept.reserve(atLevel.size());
  descriptors.create(static_cast<int>(atLevel.size()), kDescriptorBytes, CV_8U);
  for (size_t j = 0; j < atLevel.size(); ++j) {
    cv::KeyPoint k = keypoints[static_cast<size_t>(atLevel[j].class_id)];
    rows.row(static_cast<int>(j)).copyTo(descriptors.row(static_cast<int>(j)));
    kept.push_back(k);
  }
  keypoints.swap(kept);
}

std::vector<cv::KeyPoint> ORBextractor::CellCorners(const cv::Mat& img, int iniThFAST,
                                                   int minThFAST) {
  const int minBorderX = EDGE_THRESHOLD - kFastBorder, minBorderY = minBorderX;
  const int maxBorderX = img.cols - EDGE_THRESHOLD + kFastBorder;
  const int maxBorderY = img.rows - EDGE_THRESHOLD + kFastBorder;
  if (maxBorderX - minBorderX < 2 * kFastBorder + 1 || maxBorderY - minBorderY < 2 * kFastBorder + 1)
    return {};
  const int width = maxBorderX - minBorderX, height = maxBorderY - minBorderY;
  const int nCols = std::max(1, width / kCellSize), nRows = std::max(1, height / kCellSize);
  const int wCell = (width + nCols - 1) / nCols, hCell = (height + nRows - 1) / nRows;

  // ORB-SLAM2 runs FAST with non-maximum suppression on each ~30 px cell (its window
  // overlapping the neighbours' by FAST's border, so every pixel is tested in exactly
  // one cell), and again at the lower threshold on a cell left empty. The same
  // candidates come from cv::FAST without suppression over the whole level (the segment
  // test does not depend on the window), scored and suppressed cell by cell here: one
  // OpenCV call per level instead of one or two per cell, whose overhead made extraction
  // twice as slow as cv::ORB's. (FastScore is cv::FAST's score; a test holds the
  // candidates equal to cv::FAST cell by cell.)
  struct Cell {
    int x0, x1, y0, y1;  // tested pixels (level coordinates, half-open)
    std::vector<cv::KeyPoint> keys;
  };
  std::vector<Cell> cells;
  for (int i = 0; i < nRows; i++) {
    const int iniY = minBorderY + i * hCell;
    if (iniY >= maxBorderY - 2 * kFastBorder) continue;
    const int endY = std::min(iniY + hCell + 2 * kFastBorder, maxBorderY);
    for (int j = 0; j < nCols; j++) {
      const int iniX = minBorderX + j * wCell;
      if (iniX >= maxBorderX - 2 * kFastBorder) continue;
      const int endX = std::min(iniX + wCell + 2 * kFastBorder, maxBorderX);
      cells.push_back({iniX + kFastBorder, endX - kFastBorder, iniY + kFastBorder,
                       endY - kFastBorder, {}});
    }
  }
  if (cells.empty()) return {};
  const int usedCols = [&] {
    int n = 0;
    while (n < nCols && minBorderX + n * wCell < maxBorderX - 2 * kFastBorder) n++;
    return n;
  }();
  // The cell of every tested pixel, by column and by row.
  const int usedRows = static_cast<int>(cells.size()) / usedCols;
  std::vector<int> colCell(img.cols, 0), rowCell(img.rows, 0);
  for (int x = 0; x < img.cols; x++)
    colCell[x] = std::clamp((x - minBorderX - kFastBorder) / wCell, 0, usedCols - 1);
  for (int y = 0; y < img.rows; y++)
    rowCell[y] = std::clamp((y - minBorderY - kFastBorder) / hCell, 0, usedRows - 1) * usedCols;
  // Not Mat::zeros: its lazily made global is not safe across threads.
  cv::Mat scores(img.size(), CV_8U, cv::Scalar(0));
  const size_t step = img.step1();
  // Corners of `region` at `threshold` (no suppression), scored into `scores` and
  // suppressed within their cell; the survivors go to their cell in raster order.
  std::vector<cv::KeyPoint> raw;
  auto detect = [&](const cv::Rect& region, int threshold) {
    raw.clear();
    cv::FAST(img(region), raw, threshold, false);
    for (auto& k : raw) {
      const int x = static_cast<int>(k.pt.x) + region.x, y = static_cast<int>(k.pt.y) + region.y;
      k.pt.x = static_cast<float>(x);
      k.pt.y = static_cast<float>(y);
      const int score = FastScore(img.ptr<uchar>(y) + x, step);
      k.response = static_cast<float>(score);
      scores.ptr<uchar>(y)[x] = static_cast<uchar>(score);
    }
    for (const auto& k : raw) {
      const int x = static_cast<int>(k.pt.x), y = static_cast<int>(k.pt.y);
      Cell& c = cells[static_cast<size_t>(rowCell[y] + colCell[x])];
      const uchar s = scores.ptr<uchar>(y)[x];
      bool peak = true;
      for (int dy = -1; dy <= 1 && peak; dy++) {
        if (y + dy < c.y0 || y + dy >= c.y1) continue;
        const uchar* row = scores.ptr<uchar>(y + dy);
        for (int dx = -1; dx <= 1; dx++) {
          if ((dx == 0 && dy == 0) || x + dx < c.x0 || x + dx >= c.x1) continue;
          if (row[x + dx] >= s) {
            peak = false;
            break;
          }
        }
      }
      if (peak) c.keys.push_back(k);
    }
    for (const auto& k : raw)
      scores.ptr<uchar>(static_cast<int>(k.pt.y))[static_cast<int>(k.pt.x)] = 0;
  };
  detect(cv::Rect(minBorderX, minBorderY, maxBorderX - minBorderX, maxBorderY - minBorderY),
         iniThFAST);
  // Cells left empty: again at the lower threshold, a row's run of them in one call.
  for (size_t r = 0; r < cells.size(); r += usedCols) {
    for (size_t j = r; j < r + usedCols;) {
      if (!cells[j].keys.empty()) {
        j++;
        continue;
      }
      size_t last = j;
      while (last + 1 < r + usedCols && cells[last + 1].keys.empty()) last++;
      const Cell &a = cells[j], &b = cells[last];
      detect(cv::Rect(a.x0 - kFastBorder, a.y0 - kFastBorder, b.x1 - a.x0 + 2 * kFastBorder,
                      a.y1 - a.y0 + 2 * kFastBorder),
             minThFAST);
      j = last + 1;
    }
  }
  std::vector<cv::KeyPoint> candidates;
  for (const Cell& c : cells) candidates.insert(candidates.end(), c.keys.begin(), c.keys.end());
  return candidates;
}

void ORBextractor::DetectLevel(int level, std::vector<cv::KeyPoint>& out) const {
  const cv::Mat& img = mvImagePyramid[level];
  const int minBorderX = EDGE_THRESHOLD - kFastBorder, minBorderY = minBorderX;
  const int maxBorderX = img.cols - EDGE_THRESHOLD + kFastBorder;
  const int maxBorderY = img.rows - EDGE_THRESHOLD + kFastBorder;
  out.clear();
  if (maxBorderX - minBorderX < 2 * kFastBorder + 1 || maxBorderY - minBorderY < 2 * kFastBorder + 1)
    return;
  const std::vector<cv::KeyPoint> candidates = CellCorners(img, iniThFAST, minThFAST);
  out = DistributeOctTree(candidates, minBorderX, maxBorderX, minBorderY, maxBorderY,
                          mnFeaturesPerLevel[level]);
  const float scaledPatch = PATCH_SIZE * mvScaleFactor[level];
  for (auto& k : out) {
    k.octave = level;
    k.size = scaledPatch;
    k.angle = ICAngle(img, k.pt);
  }
}

std::vector<cv::KeyPoint> ORBextractor::DistributeOctTree(
    const std::vector<cv::KeyPoint>& candidates, int minX, int maxX, int minY, int maxY,
    int N) const {
  std::vector<cv::KeyPoint> result;
  if (candidates.empty() || N <= 0) return result;
  // Start from about square root nodes along the longer side (ORB-SLAM2: round(W/H)).
  const int nIni = std::max(1, static_cast<int>(std::lround(static_cast<double>(maxX - minX) /
                                                            (maxY - minY))));
  std::vector<OctNode> nodes;
  const double hX = static_cast<double>(maxX - minX) / nIni;
  for (int i = 0; i < nIni; i++)
    nodes.push_back({minX + static_cast<int>(std::lround(hX * i)),
                     minX + static_cast<int>(std::lround(hX * (i + 1))), minY, maxY, {}});
  for (const auto& k : candidates) {
    const int i = std::min(nIni - 1, static_cast<int>((k.pt.x - minX) / hX));
    nodes[std::max(0, i)].keys.push_back(&k);
  }
  nodes.erase(std::remove_if(nodes.begin(), nodes.end(),
                             [](const OctNode& n) { return n.keys.empty(); }),
              nodes.end());

  // Split every node in rounds while the whole round cannot overshoot N.
  for (;;) {
    size_t splittable = 0;
    for (const auto& n : nodes) splittable += Splittable(n) ? 1 : 0;
    if (splittable == 0 || nodes.size() >= static_cast<size_t>(N)) break;
    if (nodes.size() + 3 * splittable > static_cast<size_t>(N)) break;
    std::vector<OctNode> next;
    next.reserve(nodes.size() + 3 * splittable);
    for (auto& n : nodes) {
      if (Splittable(n)) SplitNode(n, next);
      else next.push_back(std::move(n));
    }
    nodes.swap(next);
  }
  // Then split the most crowded nodes one by one until the budget is met.
  if (nodes.size() < static_cast<size_t>(N)) {
    auto crowded = [&](size_t a, size_t b) { return nodes[a].keys.size() < nodes[b].keys.size(); };
    std::priority_queue<size_t, std::vector<size_t>, decltype(crowded)> heap(crowded);
    std::vector<bool> gone(nodes.size(), false);
    for (size_t i = 0; i < nodes.size(); i++)
      if (Splittable(nodes[i])) heap.push(i);
    size_t alive = nodes.size();
    while (alive < static_cast<size_t>(N) && !heap.empty()) {
      const size_t i = heap.top();
      heap.pop();
      std::vector<OctNode> children;
      SplitNode(nodes[i], children);
      gone[i] = true;
      alive += children.size() - 1;
      for (auto& c : children) {
        nodes.push_back(std::move(c));
        gone.push_back(false);
        if (Splittable(nodes.back())) heap.push(nodes.size() - 1);
      }
    }
    std::vector<OctNode> kept;
    for (size_t i = 0; i < nodes.size(); i++)
      if (!gone[i]) kept.push_back(std::move(nodes[i]));
    nodes.swap(kept);
  }

  result.reserve(nodes.size());
  for (const auto& n : nodes) {
    const cv::KeyPoint* best = n.keys.front();
    for (const cv::KeyPoint* k : n.keys)
      if (k->response > best->response) best = k;
    result.push_back(*best);
  }
  if (result.size() > static_cast<size_t>(N)) {
    std::stable_sort(result.begin(), result.end(),
                     [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    result.resize(N);
  }
  return result;
}

void ORBextractor::operator()(const cv::Mat& image, std::vector<cv::KeyPoint>& keypoints,
                              cv::Mat& descriptors) {
  if (image.empty() || image.type() != CV_8UC1)
    throw std::invalid_argument("ORBextractor: expected a non-empty 8-bit grey image");
  mvImagePyramid.assign(nlevels, cv::Mat());
  mvImagePyramid[0] = image;
  std::vector<std::vector<cv::KeyPoint>> perLevel(nlevels);
  // Levels are independent once made: the finest two (about half the pixels) here, the
  // rest on a helper thread, each level with its own cv::ORB so no object is shared.
  // The helper also builds the pyramid (each level from the one above) while this
  // thread works on level 0, which needs none of it, and hands level 1 over as soon as
  // it exists. A plain std::thread, as ORB-SLAM2 runs the right image of a stereo pair:
  // its start, the promise and the join are what ThreadSanitizer and the C++ memory
  // model see, unlike a pool's hand-over. An exception on the helper is rethrown here.
  std::vector<cv::Mat> levelRows(nlevels);
  auto work = [&](int l) {
    DetectLevel(l, perLevel[l]);
    if (!perLevel[l].empty()) ComputeDescriptors(l, perLevel[l], levelRows[l]);
  };
  const int split = std::min(nlevels, kLevelsOnCaller);
  std::promise<void> handedOver;  // levels 1 .. split-1 exist
  std::future<void> handOver = handedOver.get_future();
  std::exception_ptr helperError;
  std::thread helper([&] {
    bool handed = false;
    try {
      for (int l = 1; l < split; l++) ComputePyramidLevel(l);
      handedOver.set_value();
      handed = true;
      for (int l = split; l < nlevels; l++) ComputePyramidLevel(l);
      for (int l = split; l < nlevels; l++) work(l);
    } catch (...) {
      if (handed) helperError = std::current_exception();
      else handedOver.set_exception(std::current_exception());
    }
  });
  try {
    work(0);
    handOver.get();
    for (int l = 1; l < split; l++) work(l);
  } catch (...) {
    helper.join();
    throw;
  }
  helper.join();
  if (helperError) std::rethrow_exception(helperError);
  size_t total = 0;
  for (const auto& p : perLevel) total += p.size();
  keypoints.clear();
  keypoints.reserve(total);
  for (int l = 0; l < nlevels; l++) {
    const float scale = mvScaleFactor[l];
    for (auto& k : perLevel[l]) {
      if (l != 0) k.pt *= scale;
      keypoints.push_back(k);
    }
  }
  levelRows.erase(std::remove_if(levelRows.begin(), levelRows.end(),
                                 [](const cv::Mat& m) { return m.empty(); }),
                  levelRows.end());
  if (levelRows.empty()) {
    descriptors.create(0, kDescriptorBytes, CV_8U);
  } else {
    cv::vconcat(levelRows, descriptors);
  }
}

}  // namespace sfgslam

// Exceptions caught in the worker threads (local mapping, loop closing, global BA).
//
// A worker must not let an exception leave its thread (std::terminate would take the
// trajectory with it), but ORB-SLAM2-style silence hides a broken map from the user. So
// each worker keeps what it caught: the count and the first messages, which the run
// reports in stats.json and on stderr.
#pragma once

#include <cstddef>
#include <cstdio>
#include <exception>
#include <mutex>
#include <string>
#include <vector>

namespace sfgslam {

class WorkerErrors {
 public:
  // The first messages are kept whole; later ones are counted only (a worker that
  // fails on every keyframe must not grow memory without bound).
  static constexpr std::size_t kMaxKept = 8;

  explicit WorkerErrors(std::string worker) : mWorker(std::move(worker)) {}

  // The first error of a worker is also printed on stderr when it happens (once: the
  // rest would flood a long run; all are counted and the first kept for stats.json).
  void Record(const char* step, const char* what) {
    std::lock_guard<std::mutex> lock(mMutex);
    mCount++;
    const std::string message = mWorker + ": " + step + ": " + what;
    if (mCount == 1)
      std::fprintf(stderr, "sfgslam: %s (further errors are counted in stats.json)\n",
                   message.c_str());
    if (mKept.size() < kMaxKept) mKept.push_back(message);
  }

  std::size_t Count() const {
    std::lock_guard<std::mutex> lock(mMutex);
    return mCount;
  }

  // Runs `step` and records what it throws instead of letting it leave the thread
  // (threaded and lockstep alike).
  template <class F>
  void Guard(const char* name, F&& step) {
    try {
      step();
    } catch (const std::exception& e) {
      Record(name, e.what());
    }
  }

  // The kept messages, then one line for those only counted.
  std::vector<std::string> Messages() const {
    std::lock_guard<std::mutex> lock(mMutex);
    std::vector<std::string> out = mKept;
    if (mCount > mKept.size())
      out.push_back(mWorker + ": " + std::to_string(mCount - mKept.size()) + " more");
    return out;
  }

 private:
  const std::string mWorker;
  mutable std::mutex mMutex;
  std::size_t mCount = 0;
  std::vector<std::string> mKept;
};

}  // namespace sfgslam

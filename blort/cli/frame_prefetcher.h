#pragma once
// Decodes video frames on a background thread while the caller tracks the previous ones.
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <opencv2/videoio.hpp>
#include <thread>

namespace blort::cli {

/// Reads frames from an opened cv::VideoCapture on its own thread into a bounded queue, so
/// that decoding (a PNG is ~5-10 ms at 640x480) overlaps with tracking instead of adding to it.
/// Frames come out in order; the capture belongs to the prefetcher from construction on.
class FramePrefetcher {
 public:
  /// depth: frames decoded ahead at most (memory: depth frames).
  explicit FramePrefetcher(cv::VideoCapture capture, size_t depth = 3);
  ~FramePrefetcher();
  FramePrefetcher(const FramePrefetcher&) = delete;
  FramePrefetcher& operator=(const FramePrefetcher&) = delete;

  /// The next frame; false at the end of the video. Rethrows what the decoder threw.
  bool next(cv::Mat& frame);

 private:
  void run();
  cv::VideoCapture capture_;
  size_t depth_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<cv::Mat> queue_;
  bool finished_ = false;  // decoder reached the end (or failed)
  bool stopping_ = false;  // destructor asked the decoder to stop
  std::exception_ptr error_;
  std::thread thread_;  // last: starts after every other member is ready
};

}  // namespace blort::cli

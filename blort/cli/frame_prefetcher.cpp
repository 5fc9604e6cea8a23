#include "frame_prefetcher.h"

namespace blort::cli {

FramePrefetcher::FramePrefetcher(cv::VideoCapture capture, size_t depth)
    : capture_(std::move(capture)), depth_(depth < 1 ? 1 : depth), thread_([this] { run(); }) {}

FramePrefetcher::~FramePrefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
  thread_.join();
}

void FramePrefetcher::run() {
  try {
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        changed_.wait(lock, [this] { return stopping_ || queue_.size() < depth_; });
        if (stopping_) break;
      }
      cv::Mat frame;
      if (!capture_.read(frame) || frame.empty()) break;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        queue_.push_back(std::move(frame));
      }
      changed_.notify_all();
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex_);
    error_ = std::current_exception();
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    finished_ = true;
  }
  changed_.notify_all();
}

bool FramePrefetcher::next(cv::Mat& frame) {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] { return !queue_.empty() || finished_; });
  if (queue_.empty()) {
    if (error_) std::rethrow_exception(error_);
    return false;
  }
  frame = std::move(queue_.front());
  queue_.pop_front();
  lock.unlock();
  changed_.notify_all();
  return true;
}

}  // namespace blort::cli

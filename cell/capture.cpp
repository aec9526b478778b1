/// \file capture.cpp
/// The camera thread: captures in request order, retry with backoff, notes to the supervisor.

#include "cell/capture.hpp"

#include <algorithm>
#include <exception>
#include <string>
#include <utility>

namespace binpick::cell_detail {

CaptureThread::CaptureThread(Camera& camera, const CameraConfig& config,
                             std::function<void(const CameraNote&)> note)
    : camera_(camera), config_(config), note_(std::move(note)) {}

CaptureThread::~CaptureThread() { stop(); }

void CaptureThread::start() {
  thread_ = std::thread([this] { loop(); });
}

void CaptureThread::enqueue(CaptureRequest request) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!stop_) {
      queue_.push_back(std::move(request));
      cv_.notify_all();
      return;
    }
  }
  request.release();  // stopped: the graph must not wait for a capture that never comes
}

void CaptureThread::stop() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
    cv_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
}

void CaptureThread::loop() {
  int failures = 0;
  for (;;) {
    CaptureRequest request;
    {
      std::unique_lock<std::mutex> lk(mu_);
      cv_.wait(lk, [&] { return stop_ || !queue_.empty(); });
      if (stop_) break;
      request = std::move(queue_.front());
      queue_.pop_front();
    }
    const bool stopped = !captureWithRetry(request, failures);
    request.release();
    if (stopped) break;
  }
  // The graph waits for every capture it handed over: release those never taken.
  std::lock_guard<std::mutex> lk(mu_);
  for (auto& r : queue_) r.release();
  queue_.clear();
}

bool CaptureThread::captureWithRetry(const CaptureRequest& request, int& failures) {
  double backoff = config_.backoff_min_ms;
  for (;;) {
    const auto t = Clock::now();
    std::string error;
    FramePtr frame = captureOnce(t, error);
    if (error.empty()) {
      if (failures > 0) note_(CameraNote{true, "", 0});
      failures = 0;
      deliver(request, std::move(frame), t);
      return true;
    }
    ++failures;
    note_(CameraNote{false, error, failures});
    if (backOff(backoff)) return false;
    backoff = std::min(backoff * 2.0, config_.backoff_max_ms);
  }
}

FramePtr CaptureThread::captureOnce(Clock::time_point start, std::string& error) {
  FramePtr frame;
  try {
    frame = std::make_shared<const Frame>(camera_.capture());
    const double ms = msBetween(start, Clock::now());
    if (ms > config_.timeout_ms)
      error = "capture took " + std::to_string(static_cast<int>(ms)) + " ms (timeout " +
              std::to_string(static_cast<int>(config_.timeout_ms)) + " ms)";
    else if (!frame->cloud)
      error = "capture returned no cloud";
  } catch (const std::exception& e) {
    error = e.what();
  }
  return frame;
}

void CaptureThread::deliver(const CaptureRequest& request, FramePtr frame,
                            Clock::time_point start) {
  auto j = std::make_shared<Job>();
  j->seq = request.seq;
  j->frame = std::move(frame);
  j->t_start = start;
  j->rec.seq = j->seq;
  j->rec.id = j->frame->id;
  j->rec.source = j->frame->source;
  j->rec.capture_ms = msBetween(start, Clock::now());
  request.deliver(std::move(j));
}

bool CaptureThread::backOff(double ms) {
  std::unique_lock<std::mutex> lk(mu_);
  return cv_.wait_for(lk, std::chrono::microseconds(static_cast<long>(ms * 1e3)),
                      [&] { return stop_; });
}

}  // namespace binpick::cell_detail

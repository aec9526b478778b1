#pragma once
/// \file capture.hpp
/// The cell's camera thread: the graph's capture node hands it each capture it admits; the
/// thread captures, retries a failed capture with exponential backoff (camera.backoff_min_ms
/// doubling up to backoff_max_ms) until it succeeds or stop() ends the wait, and tells the
/// supervisor about failures and the recovery. Internal to the cell.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

#include "cell/cell_detail.hpp"

namespace binpick::cell_detail {

/// A capture the graph waits for (its async capture node's gateway): `deliver` puts the frame
/// into the graph; `release` is called exactly once after, with or without a frame.
struct CaptureRequest {
  std::uint64_t seq = 0;  ///< the cell's frame number
  std::function<void(JobPtr)> deliver;
  std::function<void()> release;
};

class CaptureThread {
 public:
  /// `note` gets the failures and the recovery (on the camera thread). The camera must outlive
  /// the thread.
  CaptureThread(Camera& camera, const CameraConfig& config,
                std::function<void(const CameraNote&)> note);
  ~CaptureThread();
  CaptureThread(const CaptureThread&) = delete;
  CaptureThread& operator=(const CaptureThread&) = delete;

  void start();
  /// Queues a capture (from the graph's capture node); captures run one at a time, in order.
  /// After stop(), releases it at once without a frame.
  void enqueue(CaptureRequest request);
  /// Ends a backoff wait, releases the captures still queued without a frame and joins the
  /// thread (a capture in progress finishes first). Idempotent.
  void stop();

 private:
  void loop();
  /// One capture, retried until it succeeds (the frame is delivered) or stop() ends the wait.
  /// `failures` counts consecutive failed captures across requests. False when stopped.
  bool captureWithRetry(const CaptureRequest& request, int& failures);
  /// camera.capture(), timed: the frame, or an error in `error`.
  FramePtr captureOnce(Clock::time_point start, std::string& error);
  void deliver(const CaptureRequest& request, FramePtr frame, Clock::time_point start);
  /// Waits `ms` (never a busy loop); true when stop() ended the wait.
  bool backOff(double ms);

  Camera& camera_;
  const CameraConfig config_;
  std::function<void(const CameraNote&)> note_;
  std::thread thread_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<CaptureRequest> queue_;
  bool stop_ = false;
};

}  // namespace binpick::cell_detail

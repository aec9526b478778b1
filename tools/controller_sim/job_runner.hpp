// job_runner.hpp - plays motoplus/jobs/BINPICK.JBI against the host controller state.
//
// Each step below names the JBI line it stands for. Motion is a timed wait; the vacuum switch
// IN#(1) follows the valve OT#(1) unless the seeded draw says this pick fails. A target outside
// the job's workspace box (D020..D025, checked by BINPICK.JBI before it moves, as a cube
// interference zone would) raises alarm 8013 naming the variable and axis and is reported as
// FAILED workspace then CLEAR, without motion. A target outside the reachability box raises an
// alarm (as a real controller would) and is reported as FAILED unreachable followed by CLEAR,
// a simulator convenience so a demo keeps running.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

namespace binpick::sim {

struct JobTimings {
  int pick_ms = 400;     // MOVJ P507 + MOVL P506 (approach and pick)
  int vacuum_ms = 50;    // valve on -> switch on
  int vacuum_timeout_ms = 1000;  // WAIT IN#(1)=ON T=1.00
  int clear_ms = 300;    // MOVL P507 + MOVJ P505 (retract, out of the camera view)
  int place_ms = 400;    // MOVJ P504 + TIMER T=0.20
  int return_ms = 300;   // back to waiting for the next pose
};

struct Box {
  double min[3] = {0.0, -1000.0, -800.0};  // mm
  double max[3] = {1500.0, 1000.0, 500.0};
  bool contains(const double p[3]) const {
    for (int k = 0; k < 3; ++k)
      if (!(p[k] >= min[k] && p[k] <= max[k])) return false;
    return true;
  }
};

struct JobConfig {
  JobTimings timings;
  Box reach;
  std::uint64_t seed = 1;
  double fail_rate = 0.0;  // probability that the vacuum switch never comes on
  int poll_ms = 2;
};

class JobRunner {
 public:
  explicit JobRunner(const JobConfig& config) : config_(config) {}
  ~JobRunner() { stop(); }
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  void start();
  void stop();  // returns within one poll period plus the current event wait

  std::uint64_t picks_taken() const { return taken_.load(); }
  std::uint64_t picks_placed() const { return placed_.load(); }
  std::uint64_t picks_failed() const { return failed_.load(); }
  /// Targets refused by the job's workspace check (no motion; counted failed too).
  std::uint64_t picks_refused() const { return refused_.load(); }
  bool running() const { return running_.load(); }

 private:
  void run();
  bool sleep_ms(int ms);       // false when stop was requested
  bool post_event(int code);   // SET B011 n + CALL JOB:BP_EVWAIT
  bool stop_requested();

  JobConfig config_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> taken_{0}, placed_{0}, failed_{0}, refused_{0};
};

}  // namespace binpick::sim

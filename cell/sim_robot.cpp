/// \file sim_robot.cpp
/// The simulated robot: one thread that plays the motions of a pick in time.

#include "cell/sim_robot.hpp"

#include <cmath>

namespace binpick {

namespace {
bool inBox(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
}
}  // namespace

SimRobot::SimRobot(const SimRobotConfig& config, GraspHook grasp, const PoseLimits& limits,
                   double approach_mm)
    : RobotLink(limits, approach_mm),
      config_(config),
      grasp_(std::move(grasp)),
      draw_(static_cast<std::uint64_t>(config.seed)) {
  thread_ = std::thread([this] { run(); });
}

SimRobot::~SimRobot() { stop(); }

std::string SimRobot::enqueue(const PickRequest& request, double approach_mm) {
  std::lock_guard<std::mutex> lk(mu_);
  if (queue_.size() >= (moving_ ? 1u : 2u)) {
    ++stats_.rejected;
    return "busy";
  }
  queue_.push_back({request, approach_mm});
  cv_.notify_all();
  return "";
}

bool SimRobot::ready() const {
  std::lock_guard<std::mutex> lk(mu_);
  return !stop_;
}

void SimRobot::halt() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
    cv_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
}

std::string SimRobot::describeState() const {
  std::lock_guard<std::mutex> lk(mu_);
  if (stop_) return "sim robot: stopped";
  return "sim robot: " + phase_ + ", " + std::to_string(queue_.size()) + " queued, " +
         std::to_string(stats_.placed) + " placed, " + std::to_string(stats_.failed) + " failed";
}

SimRobot::Stats SimRobot::stats() const {
  std::lock_guard<std::mutex> lk(mu_);
  return stats_;
}

double SimRobot::cycleMs() const {
  return (config_.pick_ms + config_.clear_ms + config_.place_ms + config_.return_ms) *
         config_.time_scale;
}

void SimRobot::report(RobotEventKind kind, std::uint64_t id, std::string reason) {
  emit({kind, id, std::move(reason)});
}

bool SimRobot::wait(double ms) {
  const auto start = std::chrono::steady_clock::now();
  const auto until =
      start + std::chrono::microseconds(static_cast<long>(ms * config_.time_scale * 1000.0));
  std::unique_lock<std::mutex> lk(mu_);
  const bool stopped = cv_.wait_until(lk, until, [&] { return stop_; });
  stats_.busy_ms +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return !stopped;
}

void SimRobot::run() {
  using K = RobotEventKind;
  for (;;) {
    PickRequest r;
    double approach_mm = 0.0;
    {
      std::unique_lock<std::mutex> lk(mu_);
      cv_.wait(lk, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;  // queued picks never started: nothing moved
      r = queue_.front().request;
      approach_mm = queue_.front().approach_mm;
      queue_.pop_front();
      moving_ = true;
      phase_ = "picking " + std::to_string(r.id);
    }
    const Eigen::Vector3d grasp = r.T_rob_pick.translation();
    const Eigen::Vector3d approach = grasp - approach_mm * r.T_rob_pick.linear().col(2);
    const bool finite = grasp.allFinite() && approach.allFinite();
    if (!finite || !inBox(grasp, config_.reach_min_mm, config_.reach_max_mm) ||
        !inBox(approach, config_.reach_min_mm, config_.reach_max_mm)) {
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.rejected;
        moving_ = false;
        phase_ = "waiting";
      }
      report(K::Rejected, r.id, "unreachable");
      continue;
    }
    {
      std::lock_guard<std::mutex> lk(mu_);
      ++stats_.accepted;
    }
    report(K::Accepted, r.id);
    if (!wait(config_.pick_ms)) {
      report(K::Failed, r.id, "aborted: robot stopped");
      return;
    }
    // The miss is drawn before the grasp touches anything: a missed part stays in the bin.
    const bool miss = static_cast<double>(draw_() >> 11) * 0x1.0p-53 < config_.fail_rate;
    const bool held = !miss && (!grasp_ || grasp_(r));
    if (held) {
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.picked;
        phase_ = "leaving the view with " + std::to_string(r.id);
      }
      report(K::Picked, r.id);
    } else {
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.failed;
      }
      report(K::Failed, r.id, miss ? "vacuum: grasp missed" : "vacuum: nothing to grasp");
    }
    if (!wait(config_.clear_ms)) return;
    report(K::Clear, r.id);
    if (held) {
      {
        std::lock_guard<std::mutex> lk(mu_);
        phase_ = "placing " + std::to_string(r.id);
      }
      if (!wait(config_.place_ms)) {
        report(K::Failed, r.id, "aborted while placing: robot stopped");
        return;
      }
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.placed;
        phase_ = "returning";
      }
      report(K::Placed, r.id);
    }
    if (!wait(config_.return_ms)) return;
    std::lock_guard<std::mutex> lk(mu_);
    moving_ = false;
    phase_ = "waiting";
  }
}

}  // namespace binpick

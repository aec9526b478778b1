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

SimRobot::SimRobot(const SimRobotConfig& config, GraspHook grasp)
    : config_(config), grasp_(std::move(grasp)), draw_(static_cast<std::uint64_t>(config.seed)) {
  thread_ = std::thread([this] { run(); });
}

SimRobot::~SimRobot() { stop(); }

void SimRobot::setListener(Listener listener) {
  std::lock_guard<std::mutex> lk(mu_);
  listener_ = std::move(listener);
}

bool SimRobot::submit(const PickRequest& request) {
  std::unique_lock<std::mutex> lk(mu_);
  if (stop_) return false;
  const bool busy = queue_.size() >= (moving_ ? 1u : 2u);
  if (!busy) {
    queue_.push_back(request);
    cv_.notify_all();
    return true;
  }
  ++stats_.rejected;
  Listener l = listener_;
  lk.unlock();
  if (l) l({RobotEventKind::Rejected, request.id, "busy"});
  return true;
}

bool SimRobot::ready() const {
  std::lock_guard<std::mutex> lk(mu_);
  return !stop_;
}

void SimRobot::stop() {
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

void SimRobot::emit(RobotEventKind kind, std::uint64_t id, std::string reason) {
  Listener l;
  {
    std::lock_guard<std::mutex> lk(mu_);
    l = listener_;
  }
  if (l) l({kind, id, std::move(reason)});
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
    {
      std::unique_lock<std::mutex> lk(mu_);
      cv_.wait(lk, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;  // queued picks never started: nothing moved
      r = queue_.front();
      queue_.pop_front();
      moving_ = true;
      phase_ = "picking " + std::to_string(r.id);
    }
    const Eigen::Vector3d grasp = r.T_rob_pick.translation();
    const Eigen::Vector3d approach = grasp - r.approach_mm * r.T_rob_pick.linear().col(2);
    const bool finite = grasp.allFinite() && approach.allFinite();
    if (!finite || !inBox(grasp, config_.reach_min_mm, config_.reach_max_mm) ||
        !inBox(approach, config_.reach_min_mm, config_.reach_max_mm)) {
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.rejected;
        moving_ = false;
        phase_ = "waiting";
      }
      emit(K::Rejected, r.id, "unreachable");
      continue;
    }
    {
      std::lock_guard<std::mutex> lk(mu_);
      ++stats_.accepted;
    }
    emit(K::Accepted, r.id);
    if (!wait(config_.pick_ms)) {
      emit(K::Failed, r.id, "aborted: robot stopped");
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
      emit(K::Picked, r.id);
    } else {
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.failed;
      }
      emit(K::Failed, r.id, miss ? "vacuum: grasp missed" : "vacuum: nothing to grasp");
    }
    if (!wait(config_.clear_ms)) return;
    emit(K::Clear, r.id);
    if (held) {
      {
        std::lock_guard<std::mutex> lk(mu_);
        phase_ = "placing " + std::to_string(r.id);
      }
      if (!wait(config_.place_ms)) {
        emit(K::Failed, r.id, "aborted while placing: robot stopped");
        return;
      }
      {
        std::lock_guard<std::mutex> lk(mu_);
        ++stats_.placed;
        phase_ = "returning";
      }
      emit(K::Placed, r.id);
    }
    if (!wait(config_.return_ms)) return;
    std::lock_guard<std::mutex> lk(mu_);
    moving_ = false;
    phase_ = "waiting";
  }
}

}  // namespace binpick

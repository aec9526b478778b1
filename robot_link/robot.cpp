#include "robot_link/robot.hpp"

#include <stdexcept>
#include <utility>

#include "robot_link/event_outlet.hpp"
#include "robot_link/hses_link.hpp"
#include "robot_link/motoplus_link.hpp"
#include "robot_link/pose_check.hpp"
#include "robot_link/robot_link.hpp"

namespace binpick {

const char* toString(RobotEventKind kind) {
  switch (kind) {
    case RobotEventKind::Accepted:
      return "accepted";
    case RobotEventKind::Rejected:
      return "rejected";
    case RobotEventKind::Clear:
      return "clear";
    case RobotEventKind::Picked:
      return "picked";
    case RobotEventKind::Placed:
      return "placed";
    case RobotEventKind::Failed:
      return "failed";
    case RobotEventKind::Disconnected:
      return "disconnected";
  }
  return "unknown";
}

RobotLink::RobotLink(const PoseLimits& limits, double approach_mm, std::uint64_t max_id)
    : limits_(limits),
      approach_mm_(approach_mm),
      max_id_(max_id),
      events_(std::make_unique<EventOutlet>()) {}

RobotLink::~RobotLink() = default;

void RobotLink::setListener(Listener listener) { events_->setListener(std::move(listener)); }

double RobotLink::approachFor(const PickRequest& r) const {
  return approach_mm_ >= 0.0 ? approach_mm_ : r.approach_mm;
}

std::string RobotLink::refusal(const PickRequest& r) const {
  return checkPickPose(r.T_rob_pick, approachFor(r), limits_);
}

bool RobotLink::submit(const PickRequest& r) {
  std::string reason;
  {
    std::lock_guard<std::mutex> lk(submit_mu_);
    if (stopped_) return false;
    if (r.id == 0 || r.id > max_id_)
      reason = max_id_ == kNoIdCap
                   ? "bad_id: request id must be > 0 (PC check)"
                   : "bad_id: request id must be 1.." + std::to_string(max_id_) + " (PC check)";
    else if (r.id <= last_id_)
      reason = "bad_id: request ids must increase (PC check)";
    else
      reason = refusal(r);
    if (reason.empty()) {
      reason = enqueue(r, approachFor(r));
      if (reason.empty()) last_id_ = r.id;
    }
  }
  // After the lock: the listener may submit the next candidate from here.
  if (!reason.empty()) emit({RobotEventKind::Rejected, r.id, std::move(reason)});
  return true;
}

void RobotLink::stop() {
  {
    std::lock_guard<std::mutex> lk(submit_mu_);  // waits for a submit inside enqueue
    stopped_ = true;
  }
  halt();
}

void RobotLink::emit(std::vector<RobotEvent>& events) { events_->emit(events); }

void RobotLink::emit(const RobotEvent& event) {
  std::vector<RobotEvent> one{event};
  events_->emit(one);
}

std::unique_ptr<RobotLink> makeRobotLink(const RobotLinkConfig& config) {
  if (config.kind == "motoplus") return std::make_unique<MotoPlusLink>(config);
  if (config.kind == "hses") return std::make_unique<HsesLink>(config);
  throw std::invalid_argument("robot link kind '" + config.kind +
                              "' unknown (expected motoplus or hses)");
}

}  // namespace binpick

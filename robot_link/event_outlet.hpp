#pragma once
/// \file event_outlet.hpp
/// Where a link's worker thread hands its events to the listener (the RobotLink base owns one;
/// implementations reach it through RobotLink::emit). The worker starts in the link's
/// constructor and may report (a refused connection, say) before the owner has called
/// setListener; those events wait here and are delivered by setListener instead of being lost.
/// Delivery runs without any lock held, so a listener may call back into the link.

#include <cstddef>
#include <mutex>
#include <vector>

#include "robot_link/robot.hpp"

namespace binpick {

class EventOutlet {
 public:
  /// Events held before the listener was set: at most this many (the oldest are dropped).
  static constexpr std::size_t kMaxHeld = 256;

  /// Sets the listener and delivers what came before it, oldest first, on this thread.
  void setListener(RobotLink::Listener listener) {
    std::vector<RobotEvent> held;
    RobotLink::Listener l;
    {
      std::lock_guard<std::mutex> lk(mu_);
      listener_ = std::move(listener);
      l = listener_;
      held.swap(held_);
    }
    if (l)
      for (const auto& e : held) l(e);
  }

  /// Delivers `out` (and clears it), or holds it while there is no listener yet.
  void emit(std::vector<RobotEvent>& out) {
    if (out.empty()) return;
    RobotLink::Listener l;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (!listener_) {
        held_.insert(held_.end(), out.begin(), out.end());
        if (held_.size() > kMaxHeld)
          held_.erase(held_.begin(), held_.end() - static_cast<std::ptrdiff_t>(kMaxHeld));
        out.clear();
        return;
      }
      l = listener_;
    }
    for (const auto& e : out) l(e);
    out.clear();
  }

 private:
  std::mutex mu_;
  RobotLink::Listener listener_;
  std::vector<RobotEvent> held_;
};

}  // namespace binpick

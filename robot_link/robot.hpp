#pragma once
/// \file robot.hpp
/// The robot side of the cell as the pipeline sees it: one pick request at a time goes out,
/// events come back asynchronously. Implemented by the in-process simulated robot
/// (cell/sim_robot.cpp), the line-protocol client of the MotoPlus application and the HSES
/// client (robot_link/).

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "robot_link/robot_link_config.hpp"

namespace binpick {

class EventOutlet;

/// A pick pose for the robot, in its base frame (mm, radians inside).
struct PickRequest {
  std::uint64_t id = 0;        ///< unique per run, increasing; sequence number on the wire
  std::uint64_t frame_id = 0;  ///< the camera frame the detection came from
  int detection = 0;           ///< rank of the detection within its frame (0 = best)
  Eigen::Isometry3d T_rob_pick = Eigen::Isometry3d::Identity();  ///< eq. 19: T_rob_new
  double approach_mm = 100.0;  ///< approach distance along the tool axis
  int grasp = -1;              ///< the part grasp it executes (part.grasps); -1: the taught one
};

/// What the robot reports about a pick request. Per request the order is either
/// `Rejected`, or `Accepted`, `Clear`, then `Picked` + `Placed` or `Failed`.
enum class RobotEventKind {
  Accepted,  ///< stored on the controller (ACK), about to move
  Rejected,  ///< refused before moving (NAK: unreachable, outside the workspace, busy...)
  Clear,     ///< the arm has left the camera's view: the next capture may start
  Picked,    ///< the part is held
  Placed,    ///< the part is at the place position; the robot is free for the next pick
  Failed,    ///< the grasp failed (no vacuum) or the motion was aborted
  Disconnected,  ///< the link to the controller was lost; pending requests are in doubt
};
const char* toString(RobotEventKind kind);

struct RobotEvent {
  RobotEventKind kind = RobotEventKind::Accepted;
  std::uint64_t request_id = 0;
  std::string reason;  ///< for Rejected / Failed / Disconnected
};

/// Asynchronous robot link. `submit` never blocks on motion; events are delivered through the
/// listener, which must be cheap and thread-safe (the cell's listener only pushes into a queue):
/// on the link's own thread, except a `Rejected` decided in `submit` (the PC checks, a busy
/// simulator), which it delivers on the caller's thread before returning, with no lock held
/// (the listener may call back into the link).
///
/// The base does what every link does before a request leaves the PC, once: the stopped check,
/// the request id (> 0, increasing, at most the link's cap), the approach distance (the link's
/// override or the request's) and the pose check (pose_check.hpp) with the link's PoseLimits; a
/// request failing them is `Rejected` and never reaches the implementation's `enqueue`. Events
/// reported before `setListener` are held (event_outlet.hpp) and delivered by it.
class RobotLink {
 public:
  using Listener = std::function<void(const RobotEvent&)>;
  /// No cap on request ids (a link without a sequence-number field on the wire).
  static constexpr std::uint64_t kNoIdCap = std::numeric_limits<std::uint64_t>::max();

  virtual ~RobotLink();
  RobotLink(const RobotLink&) = delete;
  RobotLink& operator=(const RobotLink&) = delete;

  /// Sets the event listener and delivers the events held until now, oldest first, on this
  /// thread; call before the first submit.
  void setListener(Listener listener);
  /// Sends one pick request. Returns false (and emits nothing) only when the link is shut
  /// down; every other outcome arrives as events. A request failing the PC checks (id, pose,
  /// see refusal) is `Rejected` with the reason and never sent.
  bool submit(const PickRequest& request);
  /// The pose check `submit` makes, with this link's limits and approach override: "" when the
  /// pose of `request` may be sent, else the reason of the `Rejected` it would get (first word
  /// `nan`, `not_orthonormal`, `approach` or `workspace`). The id is not looked at. Thread-safe
  /// and lock-free: a planner may call it to skip unreachable candidates before submitting.
  std::string refusal(const PickRequest& request) const;
  /// True while the link can accept requests (connected, not stopped).
  virtual bool ready() const = 0;
  /// Stops the link: refuses every later submit (false), then aborts a pick in progress
  /// cleanly and joins its threads (`halt`). Idempotent.
  void stop();
  /// One-line human-readable state for logs and /status.
  virtual std::string describeState() const = 0;

 protected:
  /// limits: the PC's pose check; approach_mm >= 0 replaces every request's approach_mm (< 0
  /// keeps it); max_id: the largest request id the link can carry.
  RobotLink(const PoseLimits& limits, double approach_mm, std::uint64_t max_id = kNoIdCap);

  /// Takes a request that passed the PC checks, with the approach distance to use. Called with
  /// the base's submit lock held: one call at a time, in increasing id order, never once stop()
  /// has begun. Must not deliver events itself (a listener calling back into submit would
  /// deadlock): returns "" when the request is queued, else the reason of the `Rejected` the
  /// base then emits (the link is busy, say).
  virtual std::string enqueue(const PickRequest& request, double approach_mm) = 0;
  /// Aborts a pick in progress cleanly and joins the link's threads; called by stop() once no
  /// submit can reach enqueue any more. Must be idempotent (stop() and destructors call it).
  virtual void halt() = 0;

  /// Hands `events` to the listener in order (or holds them until setListener) and clears
  /// them. Call it without a lock held that the listener, calling back into the link, needs.
  void emit(std::vector<RobotEvent>& events);
  /// One event, as above.
  void emit(const RobotEvent& event);

 private:
  double approachFor(const PickRequest& request) const;

  const PoseLimits limits_;
  const double approach_mm_;
  const std::uint64_t max_id_;
  std::unique_ptr<EventOutlet> events_;
  std::mutex submit_mu_;  ///< guards last_id_ and stopped_; held across enqueue
  std::uint64_t last_id_ = 0;
  bool stopped_ = false;
};

}  // namespace binpick

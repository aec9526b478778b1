#pragma once
/// \file robot.hpp
/// The robot side of the cell as the pipeline sees it: one pick request at a time goes out,
/// events come back asynchronously. Implemented by the in-process simulated robot
/// (src/sim_robot.cpp), the line-protocol client of the MotoPlus application and the HSES
/// client (robot_link/).

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <string>

namespace binpick {

/// A pick pose for the robot, in its base frame (mm, radians inside).
struct PickRequest {
  std::uint64_t id = 0;        ///< unique per run, increasing; sequence number on the wire
  std::uint64_t frame_id = 0;  ///< the camera frame the detection came from
  int detection = 0;           ///< rank of the detection within its frame (0 = best)
  Eigen::Isometry3d T_rob_pick = Eigen::Isometry3d::Identity();  ///< eq. 19: T_rob_new
  double approach_mm = 100.0;  ///< approach distance along the tool axis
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

/// Asynchronous robot link. `submit` never blocks on motion; events are delivered on the
/// link's own thread through the listener, which must be cheap and thread-safe (the cell's
/// listener only pushes into a queue).
class RobotLink {
 public:
  using Listener = std::function<void(const RobotEvent&)>;
  virtual ~RobotLink() = default;
  /// Sets the event listener; call before the first submit.
  virtual void setListener(Listener listener) = 0;
  /// Sends one pick request. Returns false (and emits nothing) only when the link is shut
  /// down; every other outcome arrives as events.
  virtual bool submit(const PickRequest& request) = 0;
  /// True while the link can accept requests (connected, not stopped).
  virtual bool ready() const = 0;
  /// Stops the link: aborts a pick in progress cleanly, joins its threads. Idempotent.
  virtual void stop() = 0;
  /// One-line human-readable state for logs and /status.
  virtual std::string describeState() const = 0;
};

}  // namespace binpick

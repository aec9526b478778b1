#include "robot_link/robot.hpp"

#include <stdexcept>

#include "robot_link/hses_link.hpp"
#include "robot_link/motoplus_link.hpp"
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

std::unique_ptr<RobotLink> makeRobotLink(const RobotLinkConfig& config) {
  if (config.kind == "motoplus") return std::make_unique<MotoPlusLink>(config);
  if (config.kind == "hses") return std::make_unique<HsesLink>(config);
  throw std::invalid_argument("robot link kind '" + config.kind +
                              "' unknown (expected motoplus or hses)");
}

}  // namespace binpick

#pragma once
/// \file robot_link.hpp
/// Factory of the robot links in robot_link/.

#include <memory>

#include "robot_link/robot.hpp"
#include "robot_link/robot_link_config.hpp"

namespace binpick {

/// Builds the link named by config.kind ("motoplus" or "hses"); it starts connecting at once.
/// Throws std::invalid_argument for another kind.
std::unique_ptr<RobotLink> makeRobotLink(const RobotLinkConfig& config);

}  // namespace binpick

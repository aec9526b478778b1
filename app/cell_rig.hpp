#pragma once
/// \file cell_rig.hpp
/// A whole cell built from one config: camera, robot, localizer and the cell wired together
/// (what `binpick run` and `binpick demo` use). The synthetic camera and the simulated robot
/// are connected through callbacks: a grasp takes the part nearest to it out of the bin.

#include "app/app_config.hpp"
#include "cell/camera.hpp"
#include "cell/cell.hpp"
#include "cell/sim_robot.hpp"

#include <memory>
#include <optional>

namespace binpick {

struct CellRig {
  AppConfig config;
  PickFrames frames;
  std::shared_ptr<const Model> model;          ///< null when the localizer was injected
  std::unique_ptr<Camera> camera;
  SyntheticCellCamera* synthetic = nullptr;    ///< the camera, when camera.kind is synthetic
  std::unique_ptr<RobotLink> robot;
  SimRobot* sim = nullptr;                     ///< the robot, when robot.kind is sim
  std::unique_ptr<Cell> cell;                  ///< declared last: destroyed first
};

struct RigOptions {
  std::optional<Localizer> localizer;          ///< default: pclLocalizer of part.model
  std::shared_ptr<spdlog::logger> log;
  CellHooks hooks;                             ///< called after the rig's own hooks
};

/// Builds (does not start) the cell of `config`. Throws ConfigError naming the key for a
/// config that cannot work (a synthetic bin without a mesh part, a zivid camera in a build
/// without the SDK, an unreadable pose file) and std::runtime_error for unreadable files.
std::unique_ptr<CellRig> buildCell(const AppConfig& config, RigOptions options = {});

}  // namespace binpick

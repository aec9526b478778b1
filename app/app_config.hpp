#pragma once
/// \file app_config.hpp
/// The YAML configuration of a cell. One file describes a cell; every key has a default and a
/// comment (see `binpick config --defaults`), and an unknown key is an error that names it.

#include "cell/cell_config.hpp"
#include "core/config_io.hpp"
#include "stages/localize.hpp"

#include <string>

namespace binpick {

/// What is known about the parts: the model file and its unit.
struct PartConfig {
  std::string model;
  std::string units = "mm";
};
template <class V>
void describe(V& v, PartConfig& c) {
  BINPICK_KEY(v, c, model, "", "part model: mesh (STL, PLY with faces) or cloud (PCD, PLY)");
  BINPICK_KEY(v, c, units, "", "unit of the model file: mm or m");
}

/// The scene source's unit (a camera or file replay).
struct SceneConfig {
  std::string units = "mm";
};
template <class V>
void describe(V& v, SceneConfig& c) {
  BINPICK_KEY(v, c, units, "", "unit of scene clouds: mm (Zivid) or m (PCL, ROS)");
}

/// A cell: the part, the scene unit and the localization (every tool), plus the camera, robot,
/// flow graph and service sections that `binpick run` and `binpick demo` use.
struct AppConfig {
  std::string base;
  PartConfig part;
  SceneConfig scene;
  LocalizeConfig localize;
  CameraConfig camera;
  RobotConfig robot;
  CellConfig cell;
  ServiceConfig service;
};
template <class V>
void describe(V& v, AppConfig& c) {
  BINPICK_KEY(v, c, base, "",
              "profile this file extends, relative to it (loaded first; keys given here override)");
  BINPICK_SECTION(v, c, part, "the part to pick");
  BINPICK_SECTION(v, c, scene, "scene clouds");
  BINPICK_SECTION(v, c, localize, "localization pipeline, one section per stage");
  BINPICK_SECTION(v, c, camera, "camera source of `binpick run`");
  BINPICK_SECTION(v, c, robot, "robot backend of `binpick run`: sim | motoplus | hses");
  BINPICK_SECTION(v, c, cell, "flow graph and pick logic of `binpick run`");
  BINPICK_SECTION(v, c, service, "status endpoint, logging and shutdown of `binpick run`");
}

/// Loads and validates a cell config. Paths inside it are resolved relative to its folder;
/// with `base:` the named profile is loaded first and this file's keys override it.
/// Throws ConfigError naming the file and key.
AppConfig loadAppConfig(const std::string& file);

/// Checks values that a type alone cannot (positive radii, known enums, min < max).
/// Throws ConfigError naming the key.
void validate(const AppConfig& config);

/// The config profiles shipped in config/: searched in <prefix>/share/binpick/config when this
/// binary runs from an install (<prefix>/bin), then next to the sources, then /usr/share/binpick.
std::string configPath(const std::string& name);
/// A data file shipped in tests/data (meshes, the PCL clouds, demo scenes); installed to
/// <prefix>/share/binpick/data, searched in the same order as configPath.
std::string dataPath(const std::string& name);

}  // namespace binpick

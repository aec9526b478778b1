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
  std::string model;           ///< mesh (STL/PLY with faces) or cloud (PCD/PLY), relative to the config
  std::string units = "mm";    ///< unit of the model file: mm or m
};
template <class V>
void describe(V& v, PartConfig& c) {
  v("model", c.model, "", "part model: mesh (STL, PLY with faces) or cloud (PCD, PLY)");
  v("units", c.units, "", "unit of the model file: mm or m");
}

/// The scene source's unit (a camera or file replay).
struct SceneConfig {
  std::string units = "mm";
};
template <class V>
void describe(V& v, SceneConfig& c) {
  v("units", c.units, "", "unit of scene clouds: mm (Zivid) or m (PCL, ROS)");
}

/// A cell: the part, the scene unit and the localization (every tool), plus the camera, robot,
/// flow graph and service sections that `binpick run` and `binpick demo` use.
struct AppConfig {
  std::string base;  ///< a profile this file extends: loaded first, keys here override it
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
  v("base", c.base, "",
    "profile this file extends, relative to it (loaded first; keys given here override)");
  v.section("part", c.part, "the part to pick");
  v.section("scene", c.scene, "scene clouds");
  v.section("localize", c.localize, "localization pipeline, one section per stage");
  v.section("camera", c.camera, "camera source of `binpick run`");
  v.section("robot", c.robot, "robot backend of `binpick run`: sim | motoplus | hses");
  v.section("cell", c.cell, "flow graph and pick logic of `binpick run`");
  v.section("service", c.service, "status endpoint, logging and shutdown of `binpick run`");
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

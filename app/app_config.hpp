#pragma once
/// \file app_config.hpp
/// The YAML configuration of a cell. One file describes a cell; every key has a default, a range
/// and a comment (see `binpick config --defaults`, docs/configuration.md), and an unknown key, a
/// key given twice or a value outside its range is an error that names it.

#include "cell/cell_config.hpp"
#include "cloud/regrid.hpp"
#include "core/config_io.hpp"
#include "service/service.hpp"
#include "stages/grasp.hpp"
#include "stages/localize.hpp"

#include <string>

namespace binpick {

/// What is known about the parts: the model file and its unit.
struct PartConfig {
  std::string profile;
  std::string model;
  std::string units = "mm";
  std::string cache;
  bool cache_enabled = true;
  std::vector<GraspConfig> grasps;
};
template <class V>
void describe(V& v, PartConfig& c) {
  // Optional: `binpick locate` and `binpick teach` may give the model on the command line;
  // `binpick run` needs one (checkRunnable).
  BINPICK_KEY(v, c, profile, "", Path{Path::File, Path::Optional},
              "a part profile (written by binpick part from the part's mesh: its model, symmetry "
              "and size-dependent settings), loaded over `base` and under this file");
  BINPICK_KEY(v, c, model, "", Path{Path::File, Path::Optional},
              "part model: mesh (STL, PLY with faces) or cloud (PCD, PLY)");
  BINPICK_KEY(v, c, units, "", OneOf{"mm", "m"}, "unit of the model file: mm or m");
  BINPICK_KEY(v, c, cache, "", Path{Path::Dir, Path::Optional},
              "folder of the model preparation cache, `<mesh stem>.model-cache` (mesh models "
              "with matcher.method ppf; app/model_cache.hpp): a restart or a second locate "
              "reads the prepared model instead of preparing it again; empty: the part "
              "profile's folder, or no cache without a profile");
  BINPICK_KEY(v, c, cache_enabled, "", Any{},
              "false: never read or write the model preparation cache");
  BINPICK_LIST(v, c, grasps,
               "grasps on the part (stages/grasp.hpp), each for a gripper of grasp.grippers; "
               "empty: the pick is the taught reference (eqs. 17-19), with no collision check");
}

/// The scene source's unit (a camera or file replay) and the camera grid of scene files.
struct SceneConfig {
  std::string units = "mm";
  SceneGridConfig grid;
};
template <class V>
void describe(V& v, SceneConfig& c) {
  BINPICK_KEY(v, c, units, "", OneOf{"mm", "m"},
              "unit of scene clouds: mm (Zivid) or m (PCL, ROS)");
  BINPICK_SECTION(v, c, grid,
                  "camera of scene files: intrinsics (unorganized clouds are put onto its "
                  "grid; depth images are back-projected), depth scale");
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
  GraspPlanConfig grasp;
  ServiceConfig service;
};
template <class V>
void describe(V& v, AppConfig& c) {
  BINPICK_KEY(v, c, base, "", Path{Path::File, Path::Optional},
              "profile this file extends, relative to it (loaded first; keys given here override)");
  BINPICK_SECTION(v, c, part, "the part to pick");
  BINPICK_SECTION(v, c, scene, "scene clouds");
  BINPICK_SECTION(v, c, localize, "localization pipeline, one section per stage");
  BINPICK_SECTION(v, c, camera, "camera source of `binpick run`");
  BINPICK_SECTION(v, c, robot, "robot backend of `binpick run`: sim | motoplus | hses");
  BINPICK_SECTION(v, c, cell, "flow graph and pick logic of `binpick run`");
  BINPICK_SECTION(v, c, grasp,
                  "the grippers and how part.grasps are checked: reachability, collisions with "
                  "the bin and the scene, the choice");
  BINPICK_SECTION(v, c, service, "status endpoint, logging and shutdown of `binpick run`");
}
/// Rules between sections: the cell's approach within the robot's longest one (else the PC check
/// refuses every pick).
void check(const AppConfig& config);

/// Loads and checks a cell config: every key against its range and its struct's check() while
/// loading, then every path key against the file system, then the grasps against the grippers
/// and the taught bin (checkGrasps: part.grasps[i].gripper names one of grasp.grippers). Paths inside it are resolved relative
/// to its folder; with `base:` the named profile is loaded (and checked) first and this file's
/// keys override it; with `part.profile:` that profile is loaded after the base and before this
/// file. `part_profile`, when not empty, is loaded last, over everything (binpick locate --part).
/// A `localize.bin.file` is then read (loadBinFile) into the taught bin's keys.
/// Throws ConfigError naming the file, key and line.
AppConfig loadAppConfig(const std::string& file, const std::string& part_profile = "");

/// The taught bin of a file `binpick teach --empty-bin` wrote: its `bin:` section, the keys of
/// BinModel (stages/bin.hpp), checked as a config section. Throws ConfigError naming the file
/// and the key (localize.bin.<key>).
BinModel loadBinFile(const std::string& file);

/// What `binpick run` needs beyond a valid config: a part model, a mesh for the synthetic bin,
/// a build with the Zivid SDK for a Zivid camera, a usable secret file for a motoplus robot
/// (robot_link/secret_file.hpp). Throws ConfigError naming the key.
void checkRunnable(const AppConfig& config);

/// loadAppConfig and checkRunnable: what `binpick run` loads and `binpick config --check` tests,
/// so that a file the check accepts starts. Throws ConfigError naming the file and key.
AppConfig loadCellConfig(const std::string& file);

/// Checks every key's range and every struct's rules (what loadAppConfig checks while loading,
/// but not the paths) on a config built or changed in code. Throws ConfigError naming the key.
void validate(const AppConfig& config);

/// The config profiles shipped in config/: searched in <prefix>/share/binpick/config when this
/// binary runs from an install (<prefix>/bin), then next to the sources, then /usr/share/binpick.
std::string configPath(const std::string& name);
/// A data file shipped in tests/data (meshes, the PCL clouds, demo scenes); installed to
/// <prefix>/share/binpick/data, searched in the same order as configPath.
std::string dataPath(const std::string& name);

}  // namespace binpick

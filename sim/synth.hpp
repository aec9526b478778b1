#pragma once
/// \file synth.hpp
/// Synthetic Eye-to-Hand bin scenes with known truth: a pinhole camera (Zivid One+ Medium-like)
/// looks straight down into a bin with a floor and four walls; identical parts lie in resting
/// poses, stacked without interpenetration; a z-buffer makes occlusion real.

#include "cloud/types.hpp"
#include "sim/sensor_model.hpp"
#include "stages/bin.hpp"

#include <cstdint>
#include <filesystem>

namespace binpick {

/// Bin and camera geometry. World frame: origin at the centre of the bin floor, z up.
struct BinGeometry {
  double inner_length_mm = 560.0;    ///< along world x
  double inner_width_mm = 360.0;     ///< along world y
  double wall_height_mm = 150.0;     ///< above the floor
  double camera_height_mm = 1000.0;  ///< camera centre above the floor, looking straight down
};

struct SynthConfig {
  int count = 5;                 ///< number of parts dropped into the bin
  std::uint64_t seed = 1;        ///< random seed: the scene is a pure function of (mesh, config)
  int downscale = 1;             ///< image is (1920/downscale) x (1200/downscale), focal / downscale
  double noise_mm = 0.15;        ///< Gaussian depth noise (1 sigma) along the viewing ray
  double grazing_start_deg = 70; ///< returns start to drop beyond this incidence angle ...
  double grazing_max_deg = 85;   ///< ... and are all dropped beyond this one
  Intrinsics camera{};           ///< full-resolution intrinsics (scaled by downscale)
  BinGeometry bin{};
  double drop_margin_mm = 10.0;  ///< keep part centres at least this far from the walls
  /// The sensor: `ideal` (noise_mm along the ray and the grazing dropout above) or
  /// `structured_light` (sim/structured_light.hpp: its own noise, the grazing dropout above by
  /// the larger of the camera's and the projector's incidence, and the other effects).
  SensorModel sensor{};
};

/// One part in the bin.
struct SynthInstance {
  Eigen::Isometry3d T_world_obj = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_cam_obj = Eigen::Isometry3d::Identity();
  int visible_pixels = 0;        ///< pixels showing this part in the full scene
  int alone_pixels = 0;          ///< pixels it covers when rendered alone (no bin, no parts)
  double visible_fraction = 0;   ///< visible_pixels / alone_pixels (0 when alone_pixels == 0)
};

struct SynthScene {
  CloudPtr cloud;                ///< organized, mm, camera frame, NaN where no return
  Intrinsics intrinsics;         ///< of this (possibly downscaled) image
  Eigen::Isometry3d T_cam_world = Eigen::Isometry3d::Identity();
  std::vector<SynthInstance> instances;
};

/// Drops `config.count` parts (none for 0, whatever the mesh) one after the other at random
/// positions with random resting orientations; each comes to rest on top of what is already in the
/// bin (height-map contact), so no two parts interpenetrate. Returns T_world_obj per part.
std::vector<Eigen::Isometry3d> dropParts(const Mesh& part, const SynthConfig& config);

/// Renders the bin with the parts at `T_world_obj` (z-buffer, then config.sensor's model).
SynthScene renderScene(const Mesh& part, const std::vector<Eigen::Isometry3d>& T_world_obj,
                       const SynthConfig& config);

/// dropParts + renderScene (no part, and no mesh needed, when config.count is 0).
SynthScene synthesizeScene(const Mesh& part, const SynthConfig& config);

/// The bin with no part in it (floor and walls only, config.count ignored): the capture
/// `binpick teach --empty-bin` teaches the bin from (stages/bin.hpp).
SynthScene renderEmptyBin(const SynthConfig& config);

/// The bin's truth in the camera frame of a scene (T_cam_world): the floor and the four walls'
/// inner faces, normals into the bin, and their height; no crop box. What a tool's collisions
/// are checked against in the synthetic truth (toolCollision, stages/grasp.hpp).
BinModel truthBin(const BinGeometry& bin, const Eigen::Isometry3d& T_cam_world);

/// Writes the truth JSON: intrinsics, T_cam_world, and per instance T_cam_obj (4x4, row-major,
/// mm), visible_fraction, visible_pixels.
void writeTruthJson(const SynthScene& scene, const std::filesystem::path& path);

/// Reads what writeTruthJson wrote (cloud left empty). Throws std::runtime_error on bad input.
SynthScene readTruthJson(const std::filesystem::path& path);

}  // namespace binpick

#include "binpick/app_config.hpp"

#include "binpick/cloud_io.hpp"

#include <filesystem>

namespace binpick {

namespace fs = std::filesystem;

namespace {
void positive(double v, const char* key) {
  if (!(v > 0)) throw ConfigError(std::string("config key '") + key + "' must be > 0");
}
}  // namespace

void validate(const AppConfig& c) {
  const auto& l = c.localize;
  try {
    parseUnits(c.part.units);
  } catch (const std::exception&) {
    throw ConfigError("config key 'part.units': expected mm or m, got '" + c.part.units + "'");
  }
  try {
    parseUnits(c.scene.units);
  } catch (const std::exception&) {
    throw ConfigError("config key 'scene.units': expected mm or m, got '" + c.scene.units + "'");
  }
  try {
    parseSymmetry(l.model.symmetry);
  } catch (const std::exception& e) {
    throw ConfigError(std::string("config key 'localize.") + e.what());
  }
  if (l.matcher.method != "shot_hough" && l.matcher.method != "ppf")
    throw ConfigError("config key 'localize.matcher.method': expected shot_hough or ppf, got '" +
                      l.matcher.method + "'");
  if (l.shot.frames != "shot" && l.shot.frames != "board")
    throw ConfigError("config key 'localize.shot.frames': expected shot or board, got '" +
                      l.shot.frames + "'");
  if ((l.crop_box.min.array() >= l.crop_box.max.array()).any())
    throw ConfigError("config key 'localize.crop_box.min' must be below 'max' on every axis");
  positive(l.plane.distance_mm, "localize.plane.distance_mm");
  positive(l.clusters.tolerance_mm, "localize.clusters.tolerance_mm");
  if (l.normals.k_neighbors <= 0) positive(l.normals.radius_mm, "localize.normals.radius_mm");
  positive(l.model_keypoints.radius_mm, "localize.model_keypoints.radius_mm");
  positive(l.scene_keypoints.radius_mm, "localize.scene_keypoints.radius_mm");
  positive(l.shot.descriptor_radius_mm, "localize.shot.descriptor_radius_mm");
  positive(l.shot.frame_radius_mm, "localize.shot.frame_radius_mm");
  positive(l.hough.bin_size_mm, "localize.hough.bin_size_mm");
  positive(l.icp.fine_distance_mm, "localize.icp.fine_distance_mm");
  positive(l.verify.inlier_mm, "localize.verify.inlier_mm");
  positive(l.model.sample_spacing_mm, "localize.model.sample_spacing_mm");
  positive(l.model.verify_spacing_mm, "localize.model.verify_spacing_mm");
}

AppConfig loadAppConfig(const std::string& file) {
  AppConfig c = loadConfigFile<AppConfig>(file);
  try {
    validate(c);
  } catch (const ConfigError& e) {
    throw ConfigError(file + ": " + e.what());
  }
  if (!c.part.model.empty() && fs::path(c.part.model).is_relative())
    c.part.model = (fs::path(file).parent_path() / c.part.model).lexically_normal().string();
  return c;
}

namespace {
std::string findIn(const std::vector<fs::path>& dirs, const std::string& name) {
  for (const auto& d : dirs)
    if (fs::exists(d / name)) return (d / name).string();
  return (dirs.front() / name).string();
}
}  // namespace

std::string configPath(const std::string& name) {
  return findIn({BINPICK_CONFIG_DIR, "/usr/share/binpick/config"}, name);
}

std::string dataPath(const std::string& name) {
  return findIn({BINPICK_DATA_DIR, "/usr/share/binpick/data"}, name);
}

}  // namespace binpick

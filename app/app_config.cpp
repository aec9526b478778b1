#include "app/app_config.hpp"

#include "cloud/cloud_io.hpp"

#include <filesystem>
#include <initializer_list>
#include <utility>

namespace binpick {

namespace fs = std::filesystem;

namespace {
void positive(double v, const char* key) {
  if (!(v > 0)) throw ConfigError(std::string("config key '") + key + "' must be > 0");
}
void oneOf(const std::string& v, std::initializer_list<const char*> allowed, const char* key) {
  std::string list;
  for (const char* a : allowed) {
    if (v == a) return;
    list += (list.empty() ? "" : " | ") + std::string(a);
  }
  throw ConfigError(std::string("config key '") + key + "': expected " + list + ", got '" + v +
                    "'");
}

void atLeast(double v, double lo, const char* key) {
  if (!(v >= lo))
    throw ConfigError(std::string("config key '") + key + "' must be >= " +
                      std::to_string(static_cast<long long>(lo)));
}

void validateCell(const AppConfig& c) {
  oneOf(c.camera.kind, {"synthetic", "files", "zivid"}, "camera.kind");
  oneOf(c.robot.link.kind, {"sim", "motoplus", "hses"}, "robot.kind");
  positive(c.camera.timeout_ms, "camera.timeout_ms");
  atLeast(c.camera.retries, 0, "camera.retries");
  positive(c.camera.backoff_min_ms, "camera.backoff_min_ms");
  if (c.camera.backoff_max_ms < c.camera.backoff_min_ms)
    throw ConfigError("config key 'camera.backoff_max_ms' must be >= 'backoff_min_ms'");
  const auto& s = c.camera.synthetic;
  atLeast(s.parts, 0, "camera.synthetic.parts");
  atLeast(s.downscale, 1, "camera.synthetic.downscale");
  atLeast(s.noise_mm, 0, "camera.synthetic.noise_mm");
  atLeast(s.capture_ms, 0, "camera.synthetic.capture_ms");
  positive(s.grasp_tolerance_mm, "camera.synthetic.grasp_tolerance_mm");
  if (c.camera.kind == "files" && c.camera.files.path.empty())
    throw ConfigError("config key 'camera.files.path' must name a directory or file (kind: files)");
  if (!c.camera.files.units.empty()) {
    try {
      parseUnits(c.camera.files.units);
    } catch (const std::exception&) {
      throw ConfigError("config key 'camera.files.units': expected mm or m, got '" +
                        c.camera.files.units + "'");
    }
  }
  const auto& r = c.robot.sim;
  for (const auto& [v, key] : {std::pair{r.pick_ms, "robot.sim.pick_ms"},
                               {r.clear_ms, "robot.sim.clear_ms"},
                               {r.place_ms, "robot.sim.place_ms"},
                               {r.return_ms, "robot.sim.return_ms"}})
    atLeast(v, 0, key);
  positive(r.time_scale, "robot.sim.time_scale");
  if (!(r.fail_rate >= 0 && r.fail_rate <= 1))
    throw ConfigError("config key 'robot.sim.fail_rate' must be in 0..1");
  if ((r.reach_min_mm.array() >= r.reach_max_mm.array()).any())
    throw ConfigError("config key 'robot.sim.reach_min_mm' must be below 'reach_max_mm'");
  if (c.robot.link.port < 0 || c.robot.link.port > 65535)
    throw ConfigError("config key 'robot.port' must be in 0..65535");
  const auto& g = c.cell;
  atLeast(g.threads, 1, "cell.threads");
  atLeast(g.frames_in_flight, 1, "cell.frames_in_flight");
  atLeast(g.picks_per_scan, 1, "cell.picks_per_scan");
  atLeast(g.stuck_scans, 1, "cell.stuck_scans");
  atLeast(g.max_shakes, 0, "cell.max_shakes");
  atLeast(g.neighbourhood, 0, "cell.neighbourhood");
  atLeast(g.approach_mm, 0, "cell.approach_mm");
  positive(g.empty_poll_ms, "cell.empty_poll_ms");
  if (c.service.port < -1 || c.service.port > 65535)
    throw ConfigError("config key 'service.port' must be in -1..65535");
  positive(c.service.stop_timeout_ms, "service.stop_timeout_ms");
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
  if (l.ppf.angle_bins < 4 || l.ppf.angle_bins > 360)
    throw ConfigError("config key 'localize.ppf.angle_bins': expected 4 to 360, got " +
                      std::to_string(l.ppf.angle_bins));
  if (!(l.ppf.sampling_fraction >= 0.01 && l.ppf.sampling_fraction <= 0.5))
    throw ConfigError("config key 'localize.ppf.sampling_fraction': expected 0.01 to 0.5, got " +
                      std::to_string(l.ppf.sampling_fraction));
  if (l.ppf.max_cell_pairs < 0)
    throw ConfigError("config key 'localize.ppf.max_cell_pairs': expected 0 (no limit) or more, got " +
                      std::to_string(l.ppf.max_cell_pairs));
  if (!(l.icp.coarse_scene_spacing_mm >= 0 && l.icp.coarse_scene_spacing_mm <= 10))
    throw ConfigError("config key 'localize.icp.coarse_scene_spacing_mm': expected 0 to 10, got " +
                      std::to_string(l.icp.coarse_scene_spacing_mm));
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
  atLeast(l.model.polish_spacing_mm, 0, "localize.model.polish_spacing_mm");
  oneOf(l.ppf.boundary_regions, {"none", "residual", "all"}, "localize.ppf.boundary_regions");
  atLeast(l.ppf.boundary_weight, 0, "localize.ppf.boundary_weight");
  if (!(l.ppf.edge_angle_deg > 0 && l.ppf.edge_angle_deg < 180))
    throw ConfigError(
        "config key 'localize.ppf.edge_angle_deg': expected 0 to 180 (exclusive), got " +
        std::to_string(l.ppf.edge_angle_deg));
  positive(l.ppf.boundary_jump_mm, "localize.ppf.boundary_jump_mm");
  if (!(l.verify.max_edge_continued >= 0 && l.verify.max_edge_continued <= 1))
    throw ConfigError("config key 'localize.verify.max_edge_continued': expected 0 to 1, got " +
                      std::to_string(l.verify.max_edge_continued));
  positive(l.verify.edge_offset_mm, "localize.verify.edge_offset_mm");
  if (!(l.rank.max_interpenetration >= 0 && l.rank.max_interpenetration <= 1))
    throw ConfigError("config key 'localize.rank.max_interpenetration': expected 0 to 1, got " +
                      std::to_string(l.rank.max_interpenetration));
  atLeast(l.rank.interpenetration_mm, 0, "localize.rank.interpenetration_mm");
  if (!(l.icp.rescue_inlier_fraction >= 0 && l.icp.rescue_inlier_fraction <= 1))
    throw ConfigError("config key 'localize.icp.rescue_inlier_fraction': expected 0 to 1, got " +
                      std::to_string(l.icp.rescue_inlier_fraction));
  atLeast(l.icp.rival_coverage_ratio, 0, "localize.icp.rival_coverage_ratio");
  atLeast(l.icp.coarse_fit_hidden_mm, 0, "localize.icp.coarse_fit_hidden_mm");
  if (!(l.icp.rival_inlier_fraction >= 0 && l.icp.rival_inlier_fraction <= 1))
    throw ConfigError("config key 'localize.icp.rival_inlier_fraction': expected 0 to 1, got " +
                      std::to_string(l.icp.rival_inlier_fraction));
  validateCell(c);
}

namespace {
/// The path keys of a config, resolved relative to the file that sets them.
std::vector<std::string*> pathKeys(AppConfig& c) {
  return {&c.part.model, &c.camera.files.path, &c.camera.zivid.settings_file,
          &c.cell.hand_eye.file, &c.cell.reference.file};
}

void loadLayer(const std::string& file, AppConfig& c, int depth) {
  if (depth > 8) throw ConfigError(file + ": config key 'base': profiles nest too deep (a cycle?)");
  const YAML::Node root = loadYamlFile(file);
  if (root.IsMap() && root["base"] && root["base"].IsScalar()) {
    fs::path base = root["base"].as<std::string>();
    if (base.is_relative()) base = fs::path(file).parent_path() / base;
    loadLayer(base.lexically_normal().string(), c, depth + 1);
  }
  AppConfig before = c;
  applyConfig(root, c, file);
  const auto was = pathKeys(before);
  const auto now = pathKeys(c);
  for (std::size_t i = 0; i < now.size(); ++i) {
    std::string& p = *now[i];
    if (p != *was[i] && !p.empty() && fs::path(p).is_relative())
      p = (fs::path(file).parent_path() / p).lexically_normal().string();
  }
}
}  // namespace

AppConfig loadAppConfig(const std::string& file) {
  AppConfig c;
  loadLayer(file, c, 0);
  try {
    validate(c);
  } catch (const ConfigError& e) {
    throw ConfigError(file + ": " + e.what());
  }
  return c;
}

namespace {
std::string findIn(const std::vector<fs::path>& dirs, const std::string& name) {
  for (const auto& d : dirs)
    if (fs::exists(d / name)) return (d / name).string();
  return (dirs.front() / name).string();
}

/// <prefix>/share/binpick when this executable runs from <prefix>/bin of an install (the .deb:
/// /usr/bin/binpick -> /usr/share/binpick), else empty. Computed from /proc/self/exe, so an
/// installed tree can be moved (cmake --install --prefix, DESTDIR) and still finds its data,
/// while a binary in the build tree keeps using the source tree.
fs::path installedShareDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec || exe.parent_path().filename() != "bin") return {};
  const fs::path share = exe.parent_path().parent_path() / "share" / "binpick";
  return fs::is_directory(share, ec) ? share : fs::path();
}

std::vector<fs::path> searchDirs(const char* source_dir, const char* sub) {
  std::vector<fs::path> dirs;
  if (const fs::path share = installedShareDir(); !share.empty()) dirs.push_back(share / sub);
  dirs.emplace_back(source_dir);
  dirs.push_back(fs::path("/usr/share/binpick") / sub);
  return dirs;
}
}  // namespace

std::string configPath(const std::string& name) {
  return findIn(searchDirs(BINPICK_CONFIG_DIR, "config"), name);
}

std::string dataPath(const std::string& name) {
  return findIn(searchDirs(BINPICK_DATA_DIR, "data"), name);
}

}  // namespace binpick

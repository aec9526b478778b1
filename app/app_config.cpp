#include "app/app_config.hpp"

#include <filesystem>

#include "app/model_io.hpp"
#include "cloud/mesh.hpp"
#include "robot_link/secret_file.hpp"

namespace binpick {

namespace fs = std::filesystem;

void check(const AppConfig& c) {
  if (c.cell.approach_mm > c.robot.link.limits.max_approach_mm)
    throw KeyError("cell.approach_mm", "must not exceed robot.max_approach_mm (" +
                                           configNumber(c.robot.link.limits.max_approach_mm) +
                                           "): the PC check would refuse every pick, got " +
                                           configNumber(c.cell.approach_mm));
}

void validate(const AppConfig& c) { checkConfig(c); }

void checkRunnable(const AppConfig& c) {
  if (c.part.model.empty())
    throw ConfigError("config key 'part.model' is empty: binpick run needs the part's model");
  if (c.camera.kind == "synthetic" && !isMeshFile(c.part.model))
    throw ConfigError(
        "config key 'part.model': binpick run renders the part for a synthetic bin "
        "(camera.kind: synthetic), so it needs a mesh (STL, PLY with faces), got '" +
        c.part.model + "'");
  // the secret is read when the link starts; a file that would be refused then is refused here
  if (c.robot.link.kind == "motoplus")
    (void)readSecretFile(c.robot.link.motoplus.secret_file, "robot.motoplus.secret_file");
#if !BINPICK_HAVE_ZIVID
  if (c.camera.kind == "zivid")
    throw ConfigError(
        "config key 'camera.kind': zivid, but this build has no Zivid SDK "
        "(configure with the SDK installed; see README)");
#endif
}

namespace {
void loadLayer(const std::string& file, AppConfig& c, int depth, PathOrigins& origins) {
  if (depth > 8) throw ConfigError(file + ": config key 'base': profiles nest too deep (a cycle?)");
  const YAML::Node root = loadYamlFile(file);
  if (root.IsMap() && root["base"] && root["base"].IsScalar()) {
    fs::path base = root["base"].as<std::string>();
    if (base.is_relative()) base = fs::path(file).parent_path() / base;
    loadLayer(base.lexically_normal().string(), c, depth + 1, origins);
  }
  if (root.IsMap() && root["part"] && root["part"].IsMap() && root["part"]["profile"] &&
      root["part"]["profile"].IsScalar()) {
    fs::path profile = root["part"]["profile"].as<std::string>();
    if (profile.is_relative()) profile = fs::path(file).parent_path() / profile;
    loadLayer(profile.lexically_normal().string(), c, depth + 1, origins);
  }
  // Checks this layer's values and, on the merged config, every struct's rules; resolves the
  // path keys it gives relative to `file`.
  applyConfig(root, c, file, &origins);
}
}  // namespace

BinModel loadBinFile(const std::string& file) {
  const YAML::Node root = loadYamlFile(file);
  if (!root.IsMap() || !root["bin"])
    throw ConfigError(file + ": no 'bin:' section (a file of binpick teach --empty-bin)");
  for (const auto& kv : root)
    if (kv.first.as<std::string>() != "bin")
      throw ConfigError(file + ": unknown key '" + kv.first.as<std::string>() +
                        "' (a bin file holds only the 'bin:' section)");
  BinModel bin;
  const LoadContext context{file, nullptr};
  try {
    YamlLoader loader(root["bin"], "localize.bin", &context);
    loader.load(bin);
  } catch (const ConfigError& e) {
    throw ConfigError(file + ": " + e.what());
  }
  if (!bin.taught())
    throw ConfigError(file +
                      ": config key 'localize.bin.floor.normal': the bin file gives no floor");
  return bin;
}

AppConfig loadAppConfig(const std::string& file, const std::string& part_profile) {
  AppConfig c;
  PathOrigins origins;
  loadLayer(file, c, 0, origins);
  if (!part_profile.empty()) loadLayer(part_profile, c, 0, origins);
  checkPaths(c, origins, file);
  // A gripper's body mesh joins its body as boxes (stages/grasp.hpp, boxesFromMesh), in the TCP
  // frame: the mesh is in the flange's.
  for (std::size_t i = 0; i < c.grasp.grippers.size(); ++i) {
    GripperConfig& g = c.grasp.grippers[i];
    if (g.body_mesh.empty()) continue;
    const std::string key = "grasp.grippers[" + std::to_string(i) + "].body_mesh";
    const auto it = origins.find(key);
    const std::string where = it != origins.end() ? it->second.file : file;
    try {
      Mesh mesh = loadMesh(g.body_mesh);
      const Eigen::Isometry3d T_tcp_flange = flangeToTcp(g).inverse();
      for (auto& v : mesh.vertices) v = (T_tcp_flange * v.cast<double>()).cast<float>();
      const std::vector<ToolSolid> boxes = boxesFromMesh(mesh, g.body_mesh_cell_mm);
      // the cup or the fingers are the gripper's own keys: a body in their room would be taken
      // for a collision with the part on every grasp
      const double room = g.kind == "vacuum" ? g.cup_height_mm : g.finger_length_mm;
      for (const ToolSolid& b : boxes)
        if (b.z_max_mm > -room + 1e-3)
          throw std::invalid_argument(
              "it reaches " + configNumber(-b.z_max_mm) + " mm from the TCP, into the " +
              (g.kind == "vacuum" ? "cup's " + configNumber(room) + " mm (cup_height_mm)"
                                  : "fingers' " + configNumber(room) + " mm (finger_length_mm)") +
              ": give the body without the cups or fingers");
      g.body.insert(g.body.end(), boxes.begin(), boxes.end());
    } catch (const std::exception& e) {
      throw ConfigError(where + ": config key '" + key + "': " + g.body_mesh + ": " + e.what());
    }
  }
  // The taught bin's file replaces its inline keys.
  if (const std::string& bin = c.localize.bin.file; !bin.empty()) {
    const auto it = origins.find("localize.bin.file");
    const std::string where = it != origins.end() ? it->second.file : file;
    try {
      c.localize.bin.model = loadBinFile(bin);
    } catch (const ConfigError& e) {
      throw ConfigError(where + ": config key 'localize.bin.file': " + e.what());
    }
  }
  // Grasps and grippers may come from different layers (the part profile, the cell): checked
  // on the whole.
  try {
    checkGrasps(c.part.grasps, c.grasp, c.localize.bin.model);
  } catch (const KeyError& e) {
    const std::string key = e.key().rfind("grasps", 0) == 0 ? "part." + e.key() : "grasp." + e.key();
    throw ConfigError(file + ": config key '" + key + "': " + e.what());
  }
  return c;
}

AppConfig loadCellConfig(const std::string& file) {
  AppConfig c = loadAppConfig(file);
  try {
    checkRunnable(c);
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

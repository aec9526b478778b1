// The YAML configuration: defaults, unknown keys, keys given twice, wrong types, ranges and
// rules, paths, addresses, shipped profiles.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <sstream>
#include <string>

#include "app/app_config.hpp"

using namespace binpick;
namespace fs = std::filesystem;

TEST(Config, EmptyDocumentGivesDefaults) {
  const auto c = loadConfigString<AppConfig>("{}");
  EXPECT_EQ(c.localize.outliers.mean_k, 15);
  EXPECT_DOUBLE_EQ(c.localize.plane.distance_mm, 2.0);
  EXPECT_DOUBLE_EQ(c.localize.match.max_squared_distance, 0.25);
}

TEST(Config, ReadsNestedValues) {
  const auto c = loadConfigString<AppConfig>(
      "localize:\n  outliers: {mean_k: 30}\n  crop_box: {min: [-1, -2, -3], max: [1, 2, 3]}\n");
  EXPECT_EQ(c.localize.outliers.mean_k, 30);
  EXPECT_TRUE(c.localize.crop_box.min.isApprox(Eigen::Vector3d(-1, -2, -3)));
}

TEST(Config, UnknownKeyIsNamed) {
  try {
    loadConfigString<AppConfig>("localize:\n  outliers:\n    meanK: 15\n");
    FAIL() << "unknown key accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("localize.outliers.meanK"), std::string::npos) << e.what();
  }
  EXPECT_THROW(loadConfigString<AppConfig>("locallize: {}\n"), ConfigError);
}

TEST(Config, WrongTypeIsNamed) {
  try {
    loadConfigString<AppConfig>("localize:\n  plane:\n    distance_mm: two\n");
    FAIL() << "wrong type accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("localize.plane.distance_mm"), std::string::npos) << e.what();
  }
}

namespace {
/// The message of the ConfigError that `f` throws ("" when it throws none).
template <class F>
std::string configErrorOf(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

/// Each of `bad` is refused while loading, with `key` in the message.
void refusedNaming(std::initializer_list<const char*> bad, const std::string& key) {
  for (const char* yaml : bad) {
    const std::string msg = configErrorOf([&] { loadConfigString<AppConfig>(yaml); });
    EXPECT_NE(msg.find(key), std::string::npos) << yaml << " -> '" << msg << "'";
  }
}

fs::path tempDir() {
  const auto d = fs::temp_directory_path() / ("binpick_config_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

fs::path writeFile(const std::string& name, const std::string& text) {
  const fs::path p = tempDir() / name;
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(Config, ValuesOutsideTheirRangeAreRefusedWhileLoading) {
  refusedNaming({"localize: {shot: {descriptor_radius_mm: -1}}"},
                "localize.shot.descriptor_radius_mm");
  refusedNaming({"scene: {units: cm}"}, "scene.units");
  // a PPF table with no angle steps, or one too fine to build, is refused before it is built
  refusedNaming({"localize: {ppf: {angle_bins: 0}}", "localize: {ppf: {sampling_fraction: 0}}",
                 "localize: {ppf: {max_cell_pairs: -1}}"},
                "localize.ppf.");
  // a fraction outside [0, 1] is refused, named
  refusedNaming({"localize: {icp: {rescue_inlier_fraction: 1.5}}",
                 "localize: {icp: {rescue_inlier_fraction: -0.1}}"},
                "localize.icp.rescue_inlier_fraction");
  refusedNaming({"localize: {icp: {rival_coverage_ratio: -0.5}}",
                 "localize: {icp: {rival_coverage_ratio: .nan}}"},
                "localize.icp.rival_coverage_ratio");
  refusedNaming({"localize: {icp: {rival_inlier_fraction: 1.5}}"},
                "localize.icp.rival_inlier_fraction");
  refusedNaming({"localize: {icp: {coarse_fit_hidden_mm: -1}}"},
                "localize.icp.coarse_fit_hidden_mm");
  // a negative spacing for the coarse pass's grid, or one wider than the part's features
  refusedNaming({"localize: {icp: {coarse_scene_spacing_mm: -1}}",
                 "localize: {icp: {coarse_scene_spacing_mm: 50}}"},
                "localize.icp.coarse_scene_spacing_mm");
  // the message gives the value, the range and the line
  const std::string msg =
      configErrorOf([] { loadConfigString<AppConfig>("cell:\n  threads: 100000\n"); });
  EXPECT_NE(msg.find("config key 'cell.threads' (line 2): expected 1 to 256, got 100000"),
            std::string::npos)
      << msg;
}

// Each value that once passed `config --check` and started the cell is refused by loadAppConfig,
// naming the key, on top of the shipped simulated cell.
TEST(Config, LyingValuesAreRefusedNamingTheKey) {
  struct Lie {
    const char* yaml;
    const char* key;
  };
  const Lie lies[] = {
      {"cell:\n  hand_eye:\n    rxyz_deg: [.nan, 0, 0]\n", "'cell.hand_eye.rxyz_deg' (line 4)"},
      {"cell:\n  reference:\n    xyz_mm: [0, .inf, 0]\n", "'cell.reference.xyz_mm'"},
      {"robot:\n  workspace_min_mm: [0, -1000, 600]\n  workspace_max_mm: [1500, 1000, 500]\n",
       "'robot.workspace_min_mm'"},
      {"robot:\n  sim:\n    reach_min_mm: [1400, 0, 0]\n", "'robot.sim.reach_min_mm'"},
      {"localize:\n  crop_box: {min: [0, 0, 1000], max: [1, 1, 600]}\n", "'localize.crop_box.min'"},
      {"cell:\n  approach_mm: .inf\n",
       "'cell.approach_mm' (line 3): expected 0 to 1000 mm, got inf"},
      {"cell:\n  approach_mm: 600\n", "'cell.approach_mm'"},  // above robot.max_approach_mm
      {"robot:\n  max_approach_mm: -10\n", "'robot.max_approach_mm'"},
      {"robot:\n  ortho_tol: -1\n", "'robot.ortho_tol'"},
      {"robot:\n  approach_mm: 700\n  max_approach_mm: 500\n", "'robot.approach_mm'"},
      {"localize:\n  verify:\n    min_inlier_fraction: 5\n",
       "'localize.verify.min_inlier_fraction'"},
      {"localize:\n  voxel:\n    leaf_mm: -1\n", "'localize.voxel.leaf_mm'"},
      {"robot:\n  motoplus:\n    heartbeat_ms: 0\n", "'robot.motoplus.heartbeat_ms'"},
      {"robot:\n  motoplus:\n    reconnect_min_ms: 9000\n", "'robot.motoplus.reconnect_min_ms'"},
      {"robot:\n  hses:\n    p_approach: 501\n", "'robot.hses.p_approach'"},
      {"cell:\n  threads: 100000\n", "'cell.threads'"},
      {"camera:\n  synthetic:\n    downscale: 100000\n", "'camera.synthetic.downscale'"},
      {"camera:\n  synthetic:\n    parts: 1000000\n", "'camera.synthetic.parts'"},
      {"camera:\n  backoff_min_ms: 9000\n  backoff_max_ms: 100\n", "'camera.backoff_min_ms'"},
      {"camera:\n  kind: files\n", "'camera.files.path'"},
      {"camera:\n  kind: webcam\n", "'camera.kind'"},
      {"robot:\n  kind: simulated\n", "'robot.kind'"},
      {"robot:\n  host: 300.0.0.1\n", "'robot.host'"},
      {"service:\n  bind: 999.1.1.1\n", "'service.bind'"},
      {"service:\n  port: 70000\n", "'service.port'"},
      {"service:\n  bind: 0.0.0.0\n", "'service.bind'"},  // beyond loopback without expose
      {"service:\n  bind: \"\"\n", "'service.bind'"},
      {"cell:\n  threads: 2\ncell:\n  threads: 3\n", "'cell' (line 4): given twice"},
      {"part:\n  model: no_such_model.stl\n", "'part.model' (line 3)"},
      {"part:\n  model: .\n", "'part.model'"},  // a directory
      {"cell:\n  hand_eye:\n    file: no_such_hand_eye.yaml\n", "'cell.hand_eye.file' (line 4)"},
  };
  const std::string base = "base: " + configPath("cell_sim.yaml") + "\n";
  int i = 0;
  for (const Lie& lie : lies) {
    const fs::path f = writeFile("lie" + std::to_string(i++) + ".yaml", base + lie.yaml);
    const std::string msg = configErrorOf([&] { loadAppConfig(f.string()); });
    EXPECT_NE(msg.find(std::string("config key ") + lie.key), std::string::npos)
        << lie.yaml << " -> '" << msg << "'";
    EXPECT_NE(msg.find(f.string()), std::string::npos) << msg;  // and the file
  }
}

TEST(Config, KeyGivenTwiceIsRefusedNamingIt) {
  const std::string top = configErrorOf([] { loadConfigString<AppConfig>("base: a\nbase: b\n"); });
  EXPECT_NE(top.find("config key 'base' (line 2): given twice in one map (first at line 1)"),
            std::string::npos)
      << top;
  const std::string nested = configErrorOf([] {
    loadConfigString<AppConfig>("localize:\n  plane:\n    distance_mm: 2\n    distance_mm: 3\n");
  });
  EXPECT_NE(nested.find("'localize.plane.distance_mm' (line 4): given twice"), std::string::npos)
      << nested;
  // the robot link alone too (its own loader)
  EXPECT_THROW(loadConfigString<RobotLinkConfig>("hses: {retries: 1, retries: 2}\n"), ConfigError);
}

TEST(Config, PathKeysAreResolvedAgainstTheirFileAndMustExist) {
  const fs::path dir = tempDir() / "paths";
  fs::create_directories(dir / "sub");
  std::ofstream(dir / "sub" / "he.yaml") << "T_rob_cam_pvar: [800000, 0, 600000, 1800000, 0, 0]\n";
  std::ofstream(dir / "sub" / "cell.yaml")
      << "base: " << configPath("cell_sim.yaml") << "\ncell:\n  hand_eye:\n    file: he.yaml\n";
  const AppConfig c = loadAppConfig((dir / "sub" / "cell.yaml").string());
  EXPECT_EQ(fs::canonical(c.cell.hand_eye.file), fs::canonical(dir / "sub" / "he.yaml"));
  // the base's model, relative to the base
  EXPECT_EQ(fs::canonical(c.part.model), fs::canonical(configPath("../tests/data/bracket.stl")));
  // a file where a directory or file is expected is fine; a missing one is not
  std::ofstream(dir / "files.yaml") << "camera:\n  kind: files\n  files:\n    path: sub\n";
  EXPECT_NO_THROW(loadAppConfig((dir / "files.yaml").string()));
  std::ofstream(dir / "files.yaml") << "camera:\n  kind: files\n  files:\n    path: nothing\n";
  const std::string msg = configErrorOf([&] { loadAppConfig((dir / "files.yaml").string()); });
  EXPECT_NE(msg.find("'camera.files.path' (line 4): '"), std::string::npos) << msg;
  EXPECT_NE(msg.find("does not exist"), std::string::npos) << msg;
}

TEST(Config, AddressesAreIpv4Ipv6OrHostNames) {
  for (const char* ok : {"127.0.0.1", "0.0.0.0", "192.168.255.1", "::1", "fe80::1", "localhost",
                         "cell-pc", "fs100.cell.example.com", "fs100.local."})
    EXPECT_TRUE(config_detail::validAddress(ok)) << ok;
  for (const char* bad : {"", "999.1.1.1", "1.2.3", "10.0.0.256", "-cell", "cell-", "a..b",
                          "cell pc", "cell_pc", "::g"})
    EXPECT_FALSE(config_detail::validAddress(bad)) << bad;
}

TEST(Config, ValidateChecksAConfigChangedInCode) {
  AppConfig c = loadAppConfig(configPath("cell_sim.yaml"));
  EXPECT_NO_THROW(validate(c));
  c.camera.synthetic.downscale = 0;
  EXPECT_NE(configErrorOf([&] { validate(c); }).find("'camera.synthetic.downscale'"),
            std::string::npos);
  c = AppConfig{};
  c.robot.link.limits.workspace_max_mm.z() = -900;
  EXPECT_NE(configErrorOf([&] { validate(c); }).find("'robot.workspace_min_mm'"),
            std::string::npos);
}

TEST(Config, RunNeedsAModel) {
  const fs::path f = writeFile("nomodel.yaml", "localize:\n  voxel: {leaf_mm: 1}\n");
  EXPECT_NO_THROW(loadAppConfig(f.string()));  // enough for `binpick locate --model`
  EXPECT_NE(configErrorOf([&] { loadCellConfig(f.string()); }).find("'part.model' is empty"),
            std::string::npos);
  EXPECT_NO_THROW(loadCellConfig(configPath("cell_sim.yaml")));
}

TEST(Config, DumpedDefaultsLoadBackIdentically) {
  AppConfig c;
  c.localize.hough.threshold = 7.5;
  std::ostringstream os;
  YamlWriter w(os);
  describe(w, c);
  const auto back = loadConfigString<AppConfig>(os.str());
  EXPECT_DOUBLE_EQ(back.localize.hough.threshold, 7.5);
  std::ostringstream os2;
  YamlWriter w2(os2);
  auto copy = back;
  describe(w2, copy);
  EXPECT_EQ(os.str(), os2.str());
}

TEST(Config, ShippedProfilesLoad) {
  for (const char* name : {"bin_mm.yaml", "bin_bracket.yaml", "bracket_part.yaml", "milk_m.yaml",
                           "cell_sim.yaml", "cell_motoplus.yaml"}) {
    EXPECT_NO_THROW(loadAppConfig(configPath(name))) << name;
  }
  const auto milk = loadAppConfig(configPath("milk_m.yaml"));
  EXPECT_EQ(milk.scene.units, "m");
  // every profile in config/, and the packaged /etc/binpick/cell.yaml on top of the profiles
  // here instead of /usr/share/binpick/config
  int profiles = 0;
  for (const auto& e : fs::directory_iterator(fs::path(configPath("cell_sim.yaml")).parent_path()))
    if (e.path().extension() == ".yaml") {
      EXPECT_NO_THROW(loadAppConfig(e.path().string())) << e.path();
      ++profiles;
    }
  EXPECT_GE(profiles, 4);
  std::ifstream in(std::string(BINPICK_TEST_DATA_DIR) + "/../../packaging/cell.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string installed = "/usr/share/binpick/config/cell_sim.yaml";
  ASSERT_NE(text.find(installed), std::string::npos);
  text.replace(text.find(installed), installed.size(), configPath("cell_sim.yaml"));
  const fs::path etc = writeFile("etc_cell.yaml", text);
  EXPECT_NO_THROW(loadCellConfig(etc.string()));
}

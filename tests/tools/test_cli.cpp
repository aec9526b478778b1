// The command line on bad input, `config --check` against `run`, and the README's demo command:
// each test runs the built binary.
// Kept apart from test_bad_input, whose functions the sanitizer pass checks without the CLI.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "app/app_config.hpp"
#include "app/part_profile_io.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "core/pose_file.hpp"
#include "support/run_process.hpp"

using namespace binpick;
namespace fs = std::filesystem;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

fs::path tmp(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_cli_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

/// Runs the CLI, returns (exit status, stdout+stderr).
std::pair<int, std::string> run(const std::string& args) {
  return binpick::testing::runCli(args, tmp("cli_out.txt"));
}
}  // namespace

TEST(BadInput, CliNamesTheFileAndFails) {
  auto [rc, out] = run("locate --model " + data("bracket.stl") + " --scene /nonexistent.pcd");
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("/nonexistent.pcd"), std::string::npos) << out;
  std::tie(rc, out) = run("locate --model /nope.stl --scene " + data("bin_bracket.pcd"));
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("/nope.stl"), std::string::npos) << out;
  const auto cfg = tmp("bad.yaml");
  std::ofstream(cfg) << "localize:\n  hough:\n    treshold: 5\n";
  std::tie(rc, out) = run("locate --config " + cfg.string() + " --model " + data("bracket.stl") +
                          " --scene " + data("bin_bracket.pcd"));
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("localize.hough.treshold"), std::string::npos) << out;
}

// A result that cannot be written is an error naming the file, not a silent exit 0.
TEST(BadInput, CliJsonThatCannotBeWrittenFails) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full on this machine";
  auto [rc, out] = run("locate --model " + data("bracket.stl") + " --scene " +
                       data("bin_bracket.pcd") + " --config " + data("../../config/bin_bracket.yaml") +
                       " --json /dev/full");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("/dev/full"), std::string::npos) << out;
}

namespace {
/// Places a written file cannot go, each as a path to give for `name`: /dev/full (the write fails
/// at the flush), a folder that is a regular file (for root as for anyone), and, unless root
/// (who writes there anyway), a read-only folder.
std::vector<fs::path> unwritable(const std::string& name) {
  std::vector<fs::path> out;
  if (fs::is_character_file("/dev/full")) out.emplace_back("/dev/full");
  const fs::path plain = tmp("a_plain_file");
  std::ofstream(plain) << "not a folder\n";
  out.push_back(plain / name);
  if (::geteuid() != 0) {
    const fs::path ro = tmp("read_only");
    fs::create_directories(ro);
    fs::permissions(ro, fs::perms(0500));
    out.push_back(ro / name);
  }
  return out;
}

/// A folder whose file `name` is a link to /dev/full: for the commands that write several files
/// into a folder they are given.
fs::path folderWithFullFile(const std::string& folder, const std::string& name) {
  const fs::path dir = tmp(folder);
  fs::create_directories(dir);
  fs::remove(dir / name);
  fs::create_symlink("/dev/full", dir / name);
  return dir;
}

void expectRefusedNaming(const std::string& args, const fs::path& file) {
  const auto [rc, out] = run(args);
  EXPECT_EQ(rc, 2) << args << "\n" << out;
  EXPECT_NE(out.find("cannot write '" + file.string() + "'"), std::string::npos) << args << "\n"
                                                                                 << out;
}
}  // namespace

// Every file a command writes is checked after the write: a full disk or a folder it cannot
// write into is exit status 2 with the file named, for each kind of writer (JSON, PNG through
// OpenCV, PCD through PCL, YAML, Markdown).
TEST(BadInput, EveryWrittenFileIsCheckedNamingIt) {
  const std::string locate = "locate --model " + data("bracket.stl") + " --scene " +
                             data("bin_bracket.pcd") + " --config " +
                             data("../../config/bin_bracket.yaml");
  for (const auto& p : unwritable("found.json"))
    expectRefusedNaming(locate + " --json " + p.string(), p);
  for (const auto& p : unwritable("found.png"))
    expectRefusedNaming(locate + " --png " + p.string(), p);
  const std::string synth = "synth --model " + data("bracket.stl") + " --seed 3 --downscale 4";
  for (const auto& p : unwritable("scene.pcd"))
    expectRefusedNaming(synth + " --out " + p.string(), p);
  for (const auto& p : unwritable("truth.json"))
    expectRefusedNaming(synth + " --out " + tmp("scene.pcd").string() + " --truth " + p.string(),
                        p);
  for (const auto& p : unwritable("ring.yaml"))
    expectRefusedNaming("part --mesh " + data("parts/ring.stl") + " --out " + p.string(), p);

  // teach: the bin YAML, the model cloud, its picture, the reference
  auto [rc, out] = run("synth --count 0 --downscale 4 --out " + tmp("empty_bin.pcd").string());
  ASSERT_EQ(rc, 0) << out;
  for (const auto& p : unwritable("bin.yaml"))
    expectRefusedNaming(
        "teach --empty-bin " + tmp("empty_bin.pcd").string() + " --out " + p.string(), p);
  std::tie(rc, out) = run(synth + " --count 1 --out " + tmp("one_part.pcd").string());
  ASSERT_EQ(rc, 0) << out;
  std::ofstream(tmp("hand_eye.yaml")) << "T_rob_cam:\n  - [1, 0, 0, 500]\n  - [0, -1, 0, 0]\n"
                                         "  - [0, 0, -1, 1500]\n  - [0, 0, 0, 1]\n";
  const std::string teach = "teach --capture " + tmp("one_part.pcd").string() + " --hand-eye " +
                            tmp("hand_eye.yaml").string() +
                            " --pvar 513422 -147647 -445163 -1799952 21 -999981 --out-dir ";
  for (const char* f : {"part_model.pcd", "part_model.png", "reference.yaml"}) {
    const fs::path dir = folderWithFullFile(std::string("taught_") + f, f);
    expectRefusedNaming(teach + dir.string(), dir / f);
  }

  // calibrate: the synthetic dataset, the result, the methods table, the pictures
  std::tie(rc, out) = run("calibrate --synthetic 4 --downscale 4 --out " + tmp("calib").string());
  ASSERT_EQ(rc, 0) << out;
  const std::string calibrate = "calibrate --dataset " + (tmp("calib") / "dataset.yaml").string();
  for (const auto& p : unwritable("hand_eye.yaml"))
    expectRefusedNaming(calibrate + " --out " + p.string(), p);
  const std::string to = calibrate + " --out " + tmp("hand_eye_result.yaml").string();
  for (const auto& p : unwritable("methods.md"))
    expectRefusedNaming(to + " --methods-table " + p.string(), p);
  const fs::path png = folderWithFullFile("calib_png", "pos01.png");
  expectRefusedNaming(to + " --png-dir " + png.string(), png / "pos01.png");
  const fs::path set = folderWithFullFile("calib_set", "truth.yaml");
  expectRefusedNaming("calibrate --synthetic 3 --downscale 4 --out " + set.string(),
                      set / "truth.yaml");
}

// What a command prints is an output too: a full disk behind the standard output is exit 2.
TEST(BadInput, StandardOutputThatCannotBeWrittenFails) {
  if (!fs::is_character_file("/dev/full")) GTEST_SKIP() << "no /dev/full on this machine";
  const fs::path log = tmp("stdout_full.txt");
  const int rc = std::system(
      (std::string(BINPICK_BINARY) + " config --defaults > /dev/full 2> " + log.string()).c_str());
  std::ifstream in(log);
  const std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(WEXITSTATUS(rc), 2) << err;
  EXPECT_NE(err.find("cannot write the standard output"), std::string::npos) << err;
}

// A picture name whose extension OpenCV has no writer for is an error naming the file (it was
// OpenCV's "could not find a writer for the specified extension", no file named).
TEST(BadInput, PictureNameWithoutAnImageExtensionIsNamed) {
  for (const char* name : {"found.xyz", "found"}) {
    const fs::path p = tmp(name);
    expectRefusedNaming("locate --model " + data("bracket.stl") + " --scene " +
                            data("bin_bracket.pcd") + " --png " + p.string(),
                        p);
    EXPECT_FALSE(fs::exists(p));
  }
}

// `binpick pose` takes what a person typed and says when an angle is beyond its range: Ry beyond
// +-90 deg is another solution of the same rotation (given within the range), an angle beyond
// +-180 deg is wrapped.
TEST(PoseCli, AnglesBeyondTheirRangesWarnWithTheEquivalent) {
  auto [rc, out] = run("pose --pvar 500000 0 400000 0 950000 300000");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("warning: Ry = 95 deg is beyond +-90 deg"), std::string::npos) << out;
  EXPECT_NE(out.find("Rx=1800000 Ry=850000 Rz=-1500000"), std::string::npos) << out;
  std::tie(rc, out) = run("pose --pvar 500000 0 400000 36000000 0 0");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("warning: Rx = 3600 deg is beyond +-180 deg: taken as 0 deg"),
            std::string::npos)
      << out;
  std::tie(rc, out) = run("pose --pvar 513422 -147647 -445163 -1799952 21 -999981");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_EQ(out.find("warning"), std::string::npos) << out;
}

TEST(BadInput, CliNoDetectionsIsStatusZeroWithAClearLine) {
  const auto p = tmp("flat.pcd");
  Cloud c;
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) c.push_back(Point(i * 2.f, j * 2.f, 950.f));
  saveCloud(c, p);
  auto [rc, out] = run("locate --model " + data("bracket.stl") + " --scene " + p.string());
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("no detections"), std::string::npos) << out;
}

// README command (1): the demo runs on the embedded data, prints detections for both scenes and
// writes both pictures.
TEST(Demo, RunsOnTheEmbeddedScenes) {
  const auto dir = tmp("demo");
  fs::remove_all(dir);
  auto [rc, out] = run("demo --out-dir " + dir.string());
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("synthetic bin"), std::string::npos) << out;
  EXPECT_NE(out.find("PCL milk scene"), std::string::npos) << out;
  EXPECT_NE(out.find("against the truth"), std::string::npos) << out;
  // the simulated cell plans cup grasps, and none of them collides in the truth
  EXPECT_NE(out.find("cup grasps =="), std::string::npos) << out;
  EXPECT_NE(out.find("grasps: 0 collided in the truth"), std::string::npos) << out;
  for (const char* f : {"bin_bracket.png", "milk.png", "bin_bracket.json", "milk.json"})
    EXPECT_GT(fs::file_size(dir / f), 1000u) << f;
  std::ifstream in(dir / "milk.json");
  const std::string milk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(milk.find("\"rank\": 1"), std::string::npos) << "the milk carton was not found";
}

// A gripper's body mesh, in the flange frame, joins its body as boxes in the TCP frame when the
// config is loaded; a mesh that is missing, reaches past the TCP or into the cup is an error
// naming the key.
TEST(ConfigCheck, AToolBodyMeshJoinsTheBodyAsBoxes) {
  Mesh block;  // 40 x 40 x 100 mm from the flange down to 100 mm before the TCP
  for (int i = 0; i < 8; ++i)
    block.vertices.emplace_back(i & 1 ? 20.f : -20.f, i & 2 ? 20.f : -20.f, i & 4 ? 100.f : 0.f);
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    block.triangles.emplace_back(f[0], f[1], f[2]);
    block.triangles.emplace_back(f[0], f[2], f[3]);
  }
  saveMeshStl(block, tmp("tool_body.stl"));
  const auto cell = [&](const std::string& tcp_z, const std::string& rz = "0") {
    const fs::path f = tmp("tool_body_cell_" + tcp_z + "_" + rz + ".yaml");
    std::ofstream(f)
        << "base: " << configPath("bin_mm.yaml")
        << "\ngrasp:\n  grippers:\n    - {name: cup, body: [], body_mesh: tool_body.stl, "
           "tcp_xyz_mm: [0, 0, "
        << tcp_z << "], tcp_rxyz_deg: [0, 0, " << rz << "]}\n";
    return f.string();
  };
  const AppConfig c = loadAppConfig(cell("200"));
  const std::vector<ToolSolid>& body = c.grasp.grippers.front().body;
  ASSERT_FALSE(body.empty());
  double z_min = 0, z_max = -1e9;
  for (const ToolSolid& b : body)
    z_min = std::min(z_min, b.z_min_mm), z_max = std::max(z_max, b.z_max_mm);
  EXPECT_NEAR(z_min, -200, 2.0 + 1e-6);  // the flange, 200 mm behind the TCP
  EXPECT_NEAR(z_max, -100, 2.0 + 1e-6);
  // the TCP turned 90 deg about z in the flange frame: the block, 20 mm off the flange's axis
  // along its x, lies along the TCP's -y (T_tcp_flange = inverse(T_flange_tcp))
  for (auto& v : block.vertices) v.x() += 20;
  saveMeshStl(block, tmp("tool_body.stl"));
  const std::vector<ToolSolid> turned =
      loadAppConfig(cell("200", "90")).grasp.grippers.front().body;
  double y_mean = 0, x_mean = 0, volume = 0;
  for (const ToolSolid& b : turned) {
    const double v = b.size_x_mm * b.size_y_mm * (b.z_max_mm - b.z_min_mm);
    y_mean += b.y_mm * v, x_mean += b.x_mm * v, volume += v;
  }
  EXPECT_NEAR(y_mean / volume, -20, 1.5);
  EXPECT_NEAR(x_mean / volume, 0, 1.5);
  for (const auto& [yaml, says] : {std::pair{cell("50"), std::string("past the TCP")},
                                   std::pair{cell("120"), std::string("into the cup")},
                                   std::pair{std::string(), std::string("tool_missing.stl")}}) {
    std::string file = yaml;
    if (file.empty()) {
      file = tmp("tool_missing_cell.yaml").string();
      std::ofstream(file)
          << "base: " << configPath("bin_mm.yaml")
          << "\ngrasp:\n  grippers:\n    - {name: cup, body_mesh: tool_missing.stl}\n";
    }
    try {
      loadAppConfig(file);
      ADD_FAILURE() << "taken: " << says;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("grasp.grippers[0].body_mesh"), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  }
}

// `binpick config --check` loads and checks a file as `binpick run` does: what the check
// accepts starts, and what run refuses (exit status 2, the key named) the check refuses too.
TEST(ConfigCheck, RefusesWhatRunRefusesNamingTheKey) {
  const std::string base =
      "base: " + (fs::path(BINPICK_TEST_DATA_DIR) / "../../config/cell_sim.yaml").string() + "\n";
  struct Case {
    const char* name;
    std::string yaml;
    std::string key;
  };
  const Case cases[] = {
      {"no_model_file.yaml", base + "part:\n  model: no_such_part.stl\n", "'part.model' (line 3)"},
      {"no_model.yaml", "localize:\n  voxel: {leaf_mm: 1}\n", "'part.model' is empty"},
      {"cloud_model.yaml", base + "part:\n  model: " + data("pcl/milk.pcd") + "\n",
       "'part.model': binpick run renders the part"},
      {"no_hand_eye.yaml", base + "cell:\n  hand_eye:\n    file: no_such_pose.yaml\n",
       "'cell.hand_eye.file' (line 4)"},
      {"bad_bind.yaml", base + "service:\n  bind: 999.1.1.1\n", "'service.bind' (line 3)"},
      // the robot link's shared secret: required for motoplus, and private to its owner
      {"no_secret.yaml", base + "robot:\n  kind: motoplus\n", "'robot.motoplus.secret_file'"},
      {"open_secret.yaml",
       base + "robot:\n  kind: motoplus\n  motoplus:\n    secret_file: " +
           tmp("open.secret").string() + "\n",
       "'robot.motoplus.secret_file': '" + tmp("open.secret").string() +
           "': readable by group or others"},
  };
  {
    std::ofstream(tmp("open.secret")) << "a-secret-of-sixteen-bytes\n";
    fs::permissions(tmp("open.secret"), fs::perms(0644));
  }
  for (const Case& c : cases) {
    const auto cfg = tmp(c.name);
    std::ofstream(cfg) << c.yaml;
    auto [rc, out] = run("config --check " + cfg.string());
    EXPECT_EQ(rc, 2) << c.name << ": " << out;
    EXPECT_NE(out.find("config key " + c.key), std::string::npos) << c.name << ": " << out;
    EXPECT_EQ(out.find(": ok"), std::string::npos) << out;
    std::tie(rc, out) = run("run --config " + cfg.string());  // refuses before it starts
    EXPECT_EQ(rc, 2) << c.name << ": " << out;
    EXPECT_NE(out.find("config key " + c.key), std::string::npos) << c.name << ": " << out;
  }
  const auto good = data("../../config/cell_sim.yaml");
  auto [rc, out] = run("config --check " + good);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find(": ok"), std::string::npos) << out;
}

// binpick part: a profile that locate reads, and meshes it must refuse (nothing written) or
// warn about, each named with the file and what is wrong.
TEST(PartCli, WritesAProfileThatLocateReads) {
  const fs::path out = tmp("ring_profile.yaml");
  auto [rc, text] = run("part --mesh " + data("parts/ring.stl") + " --out " + out.string());
  ASSERT_EQ(rc, 0) << text;
  std::ifstream in(out);
  const std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(yaml.find("symmetry: group"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("order: 0"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("flip: true"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("min_points:"), std::string::npos) << yaml;
  const fs::path scene = tmp("rings.pcd");
  std::tie(rc, text) = run("synth --model " + data("parts/ring.stl") +
                           " --count 5 --seed 4 --downscale 3 --out " + scene.string());
  ASSERT_EQ(rc, 0) << text;
  std::tie(rc, text) = run("locate --part " + out.string() + " --scene " + scene.string() +
                           " --json " + tmp("rings.json").string());
  ASSERT_EQ(rc, 0) << text;
  std::ifstream j(tmp("rings.json"));
  const std::string json((std::istreambuf_iterator<char>(j)), std::istreambuf_iterator<char>());
  EXPECT_NE(json.find("\"symmetry\": \"Dinf about [0 0 1]\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"rank\": 1"), std::string::npos) << text;
}

TEST(PartCli, CupGraspsReachLocateWithTheirReasons) {
  const fs::path profile = tmp("bracket_grasps.yaml");
  auto [rc, text] = run("part --mesh " + data("bracket.stl") + " --out " + profile.string() +
                        " --cup-diameter 20 --cup-height 60");
  ASSERT_EQ(rc, 0) << text;
  std::ifstream in(profile);
  const std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(yaml.find("  grasps:\n    - {gripper: cup"), std::string::npos) << yaml;
  // the cell's cup: 20 mm on a 60 mm extension, a slim body above
  const fs::path cell = tmp("grasp_cell.yaml");
  std::ofstream(cell) << "base: " << configPath("bin_mm.yaml") << "\npart:\n  profile: "
                      << profile.string()
                      << "\ngrasp:\n  grippers:\n    - {name: cup, cup_diameter_mm: 20, "
                         "cup_height_mm: 60, body: [{radius_mm: 25, z_min_mm: -300, z_max_mm: "
                         "-60}]}\n";
  const fs::path scene = tmp("brackets10.pcd");
  std::tie(rc, text) = run("synth --model " + data("bracket.stl") +
                           " --count 10 --seed 7 --downscale 2 --out " + scene.string());
  ASSERT_EQ(rc, 0) << text;
  const fs::path json = tmp("brackets10.json"), png = tmp("brackets10.png");
  std::tie(rc, text) = run("locate --config " + cell.string() + " --scene " + scene.string() +
                           " --json " + json.string() + " --png " + png.string());
  ASSERT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("grasp: #"), std::string::npos) << text;
  EXPECT_TRUE(fs::file_size(png) > 0);
  std::ifstream j(json);
  const auto doc = nlohmann::json::parse(j);
  ASSERT_TRUE(doc.contains("grasps")) << doc.dump();
  int chosen = 0;
  for (const auto& g : doc["grasps"]) {
    const std::string status = g["status"];
    chosen += status == "chosen";
    const bool known = status == "chosen" || status == "feasible" ||
                       status.rfind("unreachable: ", 0) == 0 ||
                       status.rfind("collision: ", 0) == 0 || status.rfind("covered: ", 0) == 0;
    EXPECT_TRUE(known) << status;
    EXPECT_GE(g["rank"].get<int>(), 1);
  }
  EXPECT_EQ(chosen, 1);
  // a grasp for a gripper the cell does not have is refused naming the key
  std::ofstream(cell) << "base: " << configPath("bin_mm.yaml") << "\npart:\n  profile: "
                      << profile.string() << "\ngrasp:\n  grippers:\n    - {name: jaw, kind: jaw}\n";
  std::tie(rc, text) = run("locate --config " + cell.string() + " --scene " + scene.string());
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find("'part.grasps[0].gripper'"), std::string::npos) << text;
}

// Jaw grasps from the mesh: across the bracket's opposite faces within the opening, read back
// by a cell with a jaw; an opening that is no range is refused.
TEST(PartCli, JawGraspsFromOppositeFaces) {
  const fs::path profile = tmp("bracket_jaw.yaml");
  auto [rc, text] = run("part --mesh " + data("bracket.stl") + " --out " + profile.string() +
                        " --jaw-opening 0 60 --finger-width 10");
  ASSERT_EQ(rc, 0) << text;
  std::ifstream in(profile);
  const std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(yaml.find("    - {gripper: jaw"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("jaw grasps (binpick part --jaw-opening 0 60)"), std::string::npos) << yaml;
  const fs::path cell = tmp("jaw_cell.yaml");
  std::ofstream(cell) << "base: " << configPath("bin_mm.yaml") << "\npart:\n  profile: "
                      << profile.string()
                      << "\ngrasp:\n  grippers:\n    - {name: jaw, kind: jaw, opening_max_mm: 60, "
                         "finger_width_mm: 10}\n";
  std::tie(rc, text) = run("config --check " + cell.string());
  EXPECT_EQ(rc, 0) << text;
  std::tie(rc, text) = run("part --mesh " + data("bracket.stl") + " --out " +
                           tmp("bad_jaw.yaml").string() + " --jaw-opening 50 10");
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find("--jaw-opening"), std::string::npos) << text;
  EXPECT_FALSE(fs::exists(tmp("bad_jaw.yaml")));
}

TEST(PartCli, CupGraspsOnCurvedFacesWithASealTolerance) {
  // the pipe (40 mm across): no flat face takes a 14 mm cup, its side does for a cup that seals
  // on 1.4 mm of depth (the side falls 1.27 mm under the footprint)
  const fs::path flat = tmp("pipe_flat.yaml"), curved = tmp("pipe_curved.yaml");
  auto [rc, text] = run("part --mesh " + data("parts/pipe.stl") + " --out " + flat.string() +
                        " --cup-diameter 14 --cup-height 40");
  ASSERT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("no flat face fits a 14 mm cup"), std::string::npos) << text;
  std::tie(rc, text) = run("part --mesh " + data("parts/pipe.stl") + " --out " + curved.string() +
                           " --cup-diameter 14 --cup-height 40 --seal-tolerance 1.4");
  ASSERT_EQ(rc, 0) << text;
  std::ifstream in(curved);
  const std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(yaml.find("  grasps:\n    - {gripper: cup"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("then the curved ones it seals on"), std::string::npos) << yaml;
}

std::string readText(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The profile's text with a grasp added: each layout a user may have left, the rest as
// written; layouts the line cannot join are an error naming the file.
TEST(PartProfileText, AGraspIsAddedKeepingTheRestAsWritten) {
  GraspConfig g;
  g.position_mm = {1, 2, 3};
  const std::string item = "- " + graspYaml(g);
  EXPECT_EQ(item.rfind("- {gripper: cup, position_mm: [1, 2, 3], approach: [0, 0, -1]", 0), 0u)
      << item;
  // no grasps yet: a list at the end of the part section, before the next section
  const std::string plain = "# mine\npart:\n  model: a.stl   # the mesh\n\nlocalize:\n  x: 1\n";
  EXPECT_EQ(withGraspAdded(plain, "p.yaml", g, "taught"),
            "# mine\npart:\n  model: a.stl   # the mesh\n  grasps:\n    " + item +
                "  # taught\n\nlocalize:\n  x: 1\n");
  // a list whose dashes sit at the key's indentation, items over several lines
  const std::string dashes = "part:\n  grasps:\n  - gripper: cup\n    priority: 0.5\n  units: mm\n";
  EXPECT_EQ(withGraspAdded(dashes, "p.yaml", g, ""),
            "part:\n  grasps:\n  - gripper: cup\n    priority: 0.5\n  " + item + "\n  units: mm\n");
  // no part section at all
  EXPECT_EQ(withGraspAdded("localize:\n  x: 1\n", "p.yaml", g, ""),
            "localize:\n  x: 1\npart:\n  grasps:\n    " + item + "\n");
  // flow style: by hand
  for (const std::string flow : {"part: {model: a.stl}\n", "part:\n  grasps: []\n"}) {
    try {
      withGraspAdded(flow, "p.yaml", g, "");
      ADD_FAILURE() << "joined " << flow;
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("p.yaml: ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find("by hand"), std::string::npos) << e.what();
    }
  }
}

// A grasp taught with the robot: its TCP on the part as it lies in a capture becomes a grasp of
// the profile in the part's frame, the profile's comments and other keys kept as written.
TEST(TeachCli, AGraspTaughtOnAPartJoinsItsProfile) {
  const fs::path profile = tmp("taught_grasp.yaml");
  auto [rc, text] = run("part --mesh " + data("bracket.stl") + " --out " + profile.string() +
                        " --cup-diameter 20 --cup-height 60");
  ASSERT_EQ(rc, 0) << text;
  const std::string before = readText(profile);
  const std::vector<GraspConfig> generated =
      loadAppConfig(configPath("bin_mm.yaml"), profile.string()).part.grasps;
  ASSERT_FALSE(generated.empty());
  const fs::path capture = tmp("taught_grasp.pcd"), truth = tmp("taught_grasp.json");
  std::tie(rc, text) =
      run("synth --model " + data("bracket.stl") + " --count 1 --seed 3 " + "--downscale 2 --out " +
          capture.string() + " --truth " + truth.string());
  ASSERT_EQ(rc, 0) << text;
  std::ifstream tj(truth);
  const auto doc = nlohmann::json::parse(tj);
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = doc["instances"][0]["T_cam_obj"][i].get<double>();
  const Eigen::Isometry3d T_cam_obj(m);
  const fs::path he = tmp("taught_grasp_he.yaml");
  std::ofstream(he) << "T_rob_cam:\n  - [1, 0, 0, 500]\n  - [0, -1, 0, 0]\n"
                       "  - [0, 0, -1, 1500]\n  - [0, 0, 0, 1]\n";
  const Eigen::Isometry3d T_rob_cam = loadPoseFile(he.string(), "T_rob_cam");
  // the taught grasp: the first generated one turned 30 deg about its approach
  const GraspConfig& g0 = generated.front();
  const Eigen::Vector3d z = g0.approach.normalized();
  const Eigen::Vector3d x0 = z.unitOrthogonal();
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
  G.linear() << x0, z.cross(x0), z;
  G.linear() =
      G.linear() * Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  G.translation() = g0.position_mm;
  const auto pvarArgs = [&](const Eigen::Isometry3d& T_rob_tcp) {
    const PVar p = poseToPVar(T_rob_tcp);
    return " --pvar " + std::to_string(p.x) + " " + std::to_string(p.y) + " " +
           std::to_string(p.z) + " " + std::to_string(p.rx) + " " + std::to_string(p.ry) + " " +
           std::to_string(p.rz);
  };
  const std::string teach = "teach --grasp " + profile.string() + " --capture " + capture.string() +
                            " --hand-eye " + he.string();
  // 100 mm above the part: no grasp of it; the profile is left as it was
  std::tie(rc, text) =
      run(teach + pvarArgs(T_rob_cam * T_cam_obj * G * Eigen::Translation3d(0, 0, -100)));
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find(profile.string()), std::string::npos) << text;
  EXPECT_NE(text.find("position_mm"), std::string::npos) << text;
  EXPECT_EQ(readText(profile), before);
  EXPECT_FALSE(fs::exists(profile.string() + ".bak"));
  // on the part: added in the part's frame, within the localization's error
  std::tie(rc, text) = run(teach + pvarArgs(T_rob_cam * T_cam_obj * G));
  ASSERT_EQ(rc, 0) << text;
  const std::string after = readText(profile);
  EXPECT_EQ(readText(profile.string() + ".bak"), before);
  std::istringstream lines(before);
  for (std::string l; std::getline(lines, l);)
    EXPECT_NE(after.find(l + "\n"), std::string::npos) << "lost: " << l;
  const std::vector<GraspConfig> now =
      loadAppConfig(configPath("bin_mm.yaml"), profile.string()).part.grasps;
  ASSERT_EQ(now.size(), generated.size() + 1) << after;
  const GraspConfig& taught = now.back();
  EXPECT_EQ(taught.gripper, "cup");
  EXPECT_LT((taught.position_mm - G.translation()).norm(), 1.0) << after;
  EXPECT_GT(taught.approach.dot(G.linear().col(2)), std::cos(M_PI / 180)) << after;
  EXPECT_GT(taught.closing.dot(G.linear().col(0)), std::cos(M_PI / 180)) << after;
  EXPECT_FALSE(taught.free_turn);
  // a cell whose own file sets part.grasps would not load the profile's: refused, naming it
  const fs::path own = tmp("taught_grasp_cell.yaml");
  std::ofstream(own) << "base: " << configPath("bin_mm.yaml") << "\npart:\n  grasps:\n    - "
                     << "{gripper: cup, position_mm: [0, 0, 0]}\n";
  std::tie(rc, text) =
      run(teach + pvarArgs(T_rob_cam * T_cam_obj * G) + " --config " + own.string());
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find("sets part.grasps"), std::string::npos) << text;
  EXPECT_EQ(readText(profile), after);
  // for a gripper the cell does not have: refused, naming it
  std::tie(rc, text) = run(teach + pvarArgs(T_rob_cam * T_cam_obj * G) + " --gripper jaw");
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find("no gripper named 'jaw'"), std::string::npos) << text;
  EXPECT_EQ(readText(profile), after);
}

TEST(PartCli, APlateOfCupsGetsGraspsAtAFixedTurn) {
  // the square plate's large faces take two 10 mm cups 30 mm apart, each grasp at its turn
  const fs::path out = tmp("plate_cups.yaml");
  auto [rc, text] = run("part --mesh " + data("parts/square_plate.stl") + " --out " + out.string() +
                        " --cup-diameter 10 --cup-offsets -15 0 15 0");
  ASSERT_EQ(rc, 0) << text;
  const std::vector<GraspConfig> grasps =
      loadAppConfig(configPath("bin_mm.yaml"), out.string()).part.grasps;
  ASSERT_GE(grasps.size(), 2u) << readText(out);
  for (const GraspConfig& g : grasps) {
    EXPECT_FALSE(g.free_turn);
    EXPECT_NEAR(g.closing.dot(g.approach), 0.0, 1e-6);
  }
  EXPECT_NE(readText(out).find("--cup-offsets -15 0 15 0"), std::string::npos);
  // overlapping cups, an odd count: refused, nothing written
  for (const std::string bad : {"-3 0 3 0", "-15 0 15"}) {
    std::tie(rc, text) =
        run("part --mesh " + data("parts/square_plate.stl") + " --out " +
            tmp("plate_bad.yaml").string() + " --cup-diameter 10 --cup-offsets " + bad);
    EXPECT_EQ(rc, 2) << text;
    EXPECT_NE(text.find("--cup-offsets"), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(tmp("plate_bad.yaml")));
  }
}

TEST(SynthCli, StructuredLightSensorAndBadSensorNames) {
  const fs::path ideal = tmp("sl_ideal.pcd"), sl = tmp("sl.pcd");
  auto [rc, text] = run("synth --model " + data("bracket.stl") +
                        " --count 4 --seed 2 --downscale 4 --out " + ideal.string());
  ASSERT_EQ(rc, 0) << text;
  std::tie(rc, text) = run("synth --model " + data("bracket.stl") +
                           " --count 4 --seed 2 --downscale 4 --sensor structured_light "
                           "--material polished --out " + sl.string());
  ASSERT_EQ(rc, 0) << text;
  const auto returns = [](const fs::path& f) {
    const CloudPtr c = loadCloud(f.string(), Units::Millimetres, CloudRole::Scene);
    return std::count_if(c->begin(), c->end(), [](const Point& p) { return std::isfinite(p.z); });
  };
  EXPECT_LT(returns(sl), returns(ideal));
  std::tie(rc, text) = run("synth --count 0 --sensor lidar --out " + tmp("x.pcd").string());
  EXPECT_NE(rc, 0) << text;  // refused by the option's check, as every option's bad value
  EXPECT_NE(text.find("--sensor"), std::string::npos) << text;
}

TEST(PartCli, RefusesBrokenMeshesNamingTheFileAndWritesNothing) {
  const Mesh ring = loadMesh(data("parts/ring.stl"));
  struct Case {
    std::string name, expect;
    Mesh mesh;
    int rc;
  };
  Mesh inverted = ring, flipped = ring, metres = ring, open = ring;
  for (auto& t : inverted.triangles) std::swap(t[1], t[2]);
  std::swap(flipped.triangles[7][1], flipped.triangles[7][2]);
  for (auto& v : metres.vertices) v *= 0.001f;
  open.triangles.pop_back();
  const std::vector<Case> cases = {{"inverted.stl", "wound inwards", inverted, 2},
                                   {"flipped.stl", "faces are flipped", flipped, 2},
                                   {"metres.stl", "looks like metres", metres, 2},
                                   {"open.stl", "not watertight", open, 0}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path mesh = tmp(c.name), out = tmp(c.name + ".yaml");
    fs::remove(out);
    saveMeshStl(c.mesh, mesh);
    auto [rc, text] = run("part --mesh " + mesh.string() + " --out " + out.string());
    EXPECT_EQ(rc, c.rc) << text;
    EXPECT_NE(text.find(mesh.string()), std::string::npos) << text;
    EXPECT_NE(text.find(c.expect), std::string::npos) << text;
    EXPECT_EQ(fs::exists(out), c.rc == 0);
  }
  std::ofstream(tmp("empty.stl")).close();
  auto [rc, text] = run("part --mesh " + tmp("empty.stl").string() + " --out " +
                        tmp("empty.yaml").string());
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find("empty.stl"), std::string::npos) << text;
  EXPECT_FALSE(fs::exists(tmp("empty.yaml")));
}

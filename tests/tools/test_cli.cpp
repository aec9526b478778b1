// The command line on bad input, `config --check` against `run`, and the README's demo command:
// each test runs the built binary.
// Kept apart from test_bad_input, whose functions the sanitizer pass checks without the CLI.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <tuple>
#include <utility>

#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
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
  for (const char* f : {"bin_bracket.png", "milk.png", "bin_bracket.json", "milk.json"})
    EXPECT_GT(fs::file_size(dir / f), 1000u) << f;
  std::ifstream in(dir / "milk.json");
  const std::string milk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(milk.find("\"rank\": 1"), std::string::npos) << "the milk carton was not found";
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

// Bad input gets a clear message or an empty result, never a crash (also run under ASan/UBSan).
#include "app/app_config.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "app/model_io.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace binpick;
namespace fs = std::filesystem;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

fs::path tmp(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_bad_input_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

LocalizeConfig binConfig() { return loadAppConfig(data("../../config/bin_bracket.yaml")).localize; }
}  // namespace

TEST(BadInput, MissingFileIsNamed) {
  const auto msg = messageOf([] { loadCloud("/nonexistent/scene.pcd", Units::Millimetres, CloudRole::Scene); });
  EXPECT_NE(msg.find("/nonexistent/scene.pcd"), std::string::npos);
  EXPECT_NE(msg.find("no such file"), std::string::npos);
  EXPECT_NE(messageOf([] { loadMesh("/nonexistent/part.stl"); }).find("part.stl"), std::string::npos);
}

TEST(BadInput, EmptyFile) {
  const auto p = tmp("empty.pcd");
  std::ofstream(p).close();
  EXPECT_NE(messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); }).find("empty"),
            std::string::npos);
}

TEST(BadInput, TruncatedPcdIsRefused) {
  const auto src = data("pcl/milk_cartoon_all_small_clorox.pcd");
  for (double keep : {0.5, 0.95}) {
    const auto p = tmp("truncated.pcd");
    fs::copy_file(src, p, fs::copy_options::overwrite_existing);
    fs::resize_file(p, static_cast<std::uintmax_t>(fs::file_size(src) * keep));
    const auto msg = messageOf([&] { loadCloud(p, Units::Metres, CloudRole::Scene); });
    EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  }
  // An ASCII PCD cut in the middle of its points.
  const auto p = tmp("truncated_ascii.pcd");
  std::ofstream(p) << "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\n"
                      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 10\nDATA ascii\n1 2 3\n4 5 6\n";
  EXPECT_FALSE(messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); }).empty());
}

// A header that promises more points than its file can hold is refused, naming the file, before
// anything is allocated for them (a 100-byte file promising 10^8 points would take gigabytes).
TEST(BadInput, HeaderCountsAreHeldAgainstTheFileSize) {
  const std::string head =
      "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 100000000\n"
      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 100000000\n";
  for (const std::string kind : {"ascii", "binary", "binary_compressed"}) {
    const auto p = tmp("lying_" + kind + ".pcd");
    std::ofstream(p, std::ios::binary) << head << "DATA " << kind << "\n"
                                       << (kind == "ascii" ? "1 2 3\n4 5 6\n"
                                                           : std::string(24, '\0'));
    const auto msg = messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); });
    EXPECT_NE(msg.find(p.string()), std::string::npos) << kind << ": " << msg;
    EXPECT_NE(msg.find("100000000 points"), std::string::npos) << kind << ": " << msg;
  }
  // The shipped clouds (binary_compressed) still load.
  EXPECT_GT(loadCloud(data("pcl/milk.pcd"), Units::Metres, CloudRole::Model)->size(), 10000u);
  EXPECT_GT(loadCloud(data("bin_bracket.pcd"), Units::Millimetres, CloudRole::Scene)->size(), 0u);
}

TEST(BadInput, GarbageFileIsRefused) {
  const auto p = tmp("garbage.pcd");
  std::ofstream(p) << "this is not a point cloud\n\x01\x02\x03";
  EXPECT_FALSE(messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); }).empty());
}

TEST(BadInput, AllNaNCloudGivesEmptyResultWithReason) {
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto nan = std::make_shared<Cloud>(64, 48, Point(NAN, NAN, NAN));
  const auto r = localize(nan, model, binConfig());
  EXPECT_TRUE(r.detections.empty());
  EXPECT_NE(r.reason.find("no finite points"), std::string::npos) << r.reason;
  const auto empty = localize(std::make_shared<Cloud>(), model, binConfig());
  EXPECT_TRUE(empty.detections.empty());
  EXPECT_FALSE(empty.reason.empty());
  const auto null = localize(nullptr, model, binConfig());
  EXPECT_FALSE(null.reason.empty());
}

TEST(BadInput, PartlyNaNAndInfCloudDoesNotCrash) {
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto c = std::make_shared<Cloud>(80, 60, Point(0, 0, 900));
  for (std::size_t i = 0; i < c->size(); ++i) {
    auto& p = (*c)[i];
    p.x = static_cast<float>(i % 80) - 40.f;
    p.y = static_cast<float>(i / 80) - 30.f;
    if (i % 3 == 0) p.z = NAN;
    if (i % 7 == 0) p.x = INFINITY;
  }
  const auto r = localize(c, model, binConfig());
  EXPECT_TRUE(r.detections.empty());
}

TEST(BadInput, TruncatedGridAndSceneBehindTheCameraAreHandled) {
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto grid = std::make_shared<Cloud>(80, 60, Point(0, 0, 900));
  grid->points.resize(1000);  // the header says 80 x 60, the list holds less
  const auto truncated = localize(grid, model, binConfig());
  EXPECT_TRUE(truncated.detections.empty());
  EXPECT_NE(truncated.reason.find("truncated"), std::string::npos) << truncated.reason;
  // A grid behind the camera (a sign error upstream): the pixel-window searches refuse it and
  // the k-d trees run; nothing is found, nothing crashes.
  auto behind = std::make_shared<Cloud>(80, 60);
  for (int v = 0; v < 60; ++v)
    for (int u = 0; u < 80; ++u) behind->at(u, v) = Point(0.5f * (u - 40), 0.5f * (v - 30), -900.f);
  LocalizeConfig cfg = binConfig();
  cfg.crop_box.enabled = false;
  cfg.plane.enabled = false;
  const auto r = localize(behind, model, cfg);
  EXPECT_TRUE(r.detections.empty());
}

TEST(BadInput, ModelLargerThanTheSceneFindsNothing) {
  // The bracket's scene is a 20 x 20 mm patch: far smaller than the part.
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) c->push_back(Point(i * 0.5f, j * 0.5f, 900.f + 0.01f * i * j));
  const auto r = localize(c, model, binConfig());
  EXPECT_TRUE(r.detections.empty());
  EXPECT_FALSE(r.reason.empty());
}

TEST(BadInput, MetresDeclaredAsMillimetresWarnsAndFindsNothing) {
  std::vector<std::string> warnings;
  const auto scene = loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Millimetres,
                               CloudRole::Scene, &warnings);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("was it metres"), std::string::npos) << warnings[0];
  const auto milk = loadAppConfig(data("../../config/milk_m.yaml"));
  std::vector<std::string> mw;
  // The model in metres declared as mm has no usable descriptors at millimetre radii.
  const auto msg = messageOf([&] { loadModel(data("pcl/milk.pcd"), Units::Millimetres, milk.localize, &mw); });
  EXPECT_FALSE(msg.empty() && mw.empty());
}

// The YAML configuration: defaults, unknown keys, wrong types, shipped profiles.
#include <gtest/gtest.h>

#include <initializer_list>
#include <sstream>

#include "app/app_config.hpp"

using namespace binpick;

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

TEST(Config, ValidateNamesBadValues) {
  auto c = loadConfigString<AppConfig>("localize: {shot: {descriptor_radius_mm: -1}}");
  try {
    validate(c);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("descriptor_radius_mm"), std::string::npos);
  }
  c = loadConfigString<AppConfig>("scene: {units: cm}");
  EXPECT_THROW(validate(c), ConfigError);
  // Each of `bad` is refused by validate(), with `key` in the message.
  const auto refusedNaming = [](std::initializer_list<const char*> bad, const std::string& key) {
    for (const char* yaml : bad) {
      const auto config = loadConfigString<AppConfig>(yaml);
      try {
        validate(config);
        ADD_FAILURE() << yaml;
      } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      }
    }
  };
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
  for (const char* name : {"bin_mm.yaml", "milk_m.yaml"}) {
    EXPECT_NO_THROW(loadAppConfig(configPath(name))) << name;
  }
  const auto milk = loadAppConfig(configPath("milk_m.yaml"));
  EXPECT_EQ(milk.scene.units, "m");
}

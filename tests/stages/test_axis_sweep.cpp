// The polish's axis sweep (icp.axis_sweep, stages/polish.cpp) on the four-hole flange of the
// part library (tests/data/parts/flange4.stl, C4): a round part whose turn about its axis only
// its bolt holes tell.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "app/app_config.hpp"
#include "app/model_io.hpp"
#include "app/part_profile_io.hpp"
#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "sim/synth.hpp"
#include "stages/localize.hpp"
#include "support/mesh_checks.hpp"

using namespace binpick;

namespace {

std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

/// A closed solid of revolution about z: the closed profile (r, z), counter-clockwise in the
/// (r, z) plane, turned in `segments` steps.
Mesh lathe(const std::vector<std::pair<float, float>>& profile, int segments) {
  Mesh m;
  const auto n = static_cast<int>(profile.size());
  for (int j = 0; j < segments; ++j) {
    const double a = 2 * kPi * j / segments;
    for (const auto& [r, z] : profile)
      m.vertices.emplace_back(r * static_cast<float>(std::cos(a)),
                              r * static_cast<float>(std::sin(a)), z);
  }
  const auto at = [&](int j, int i) { return (j % segments) * n + i % n; };
  for (int j = 0; j < segments; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.emplace_back(at(j, i), at(j + 1, i), at(j + 1, i + 1));
      m.triangles.emplace_back(at(j, i), at(j + 1, i + 1), at(j, i + 1));
    }
  if (binpick::testing::volumeCentroid(m).first < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

/// The flange without its bolt holes: its disc (100 x 12 mm), hub (50 x 10 mm) and bore (25 mm),
/// the measures scripts/make_parts.py gives it. Every turn about its axis fits this surface.
Mesh flangeWithoutHoles() {
  return lathe({{12.5f, 0.f}, {50.f, 0.f}, {50.f, 12.f}, {25.f, 12.f}, {25.f, 22.f}, {12.5f, 22.f}},
               64);
}

struct Flange {
  LocalizeConfig config;
  Model model;
};
Flange flange() {
  Flange f;
  const std::string file = data("parts/flange4.stl");
  f.config = loadAppConfig(data("../../config/bin_mm.yaml")).localize;
  makePartProfile(loadMesh(file), "mm", f.config);
  f.model = loadModel(file, Units::Millimetres, f.config);
  return f;
}

/// The pose turned by `angle` about the model's symmetry axis.
Eigen::Isometry3d turned(const Model& model, const Eigen::Isometry3d& T, double angle) {
  const SymmetryGroup& g = model.symmetry;
  return T * (Eigen::Translation3d(g.center) * Eigen::AngleAxisd(angle, g.axis) *
              Eigen::Translation3d(-g.center));
}

/// A bin of five of `mesh` (seed 501, 960x600) searched cluster by cluster, with one part's
/// detection staged: the first part `wanted` picks that has an accepted detection within 5 mm
/// of its centre. Its accepted detections are replaced by one at `moved(truth)`.
struct Staged {
  SynthScene scene;
  PreparedScene prepared;
  std::vector<ClusterSearch> searches;
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
  bool staged = false;
};
std::unique_ptr<Staged> stagePart(
    const Mesh& mesh, const Model& model, const LocalizeConfig& config,
    const std::function<bool(const SynthInstance&, const Eigen::Vector3d& axis)>& wanted,
    const std::function<Eigen::Isometry3d(const Eigen::Isometry3d&)>& moved) {
  auto b = std::make_unique<Staged>();
  SynthConfig sc;
  sc.count = 5;
  sc.seed = 501;
  sc.downscale = 2;
  b->scene = synthesizeScene(mesh, sc);
  b->prepared = prepareScene(b->scene.cloud, config);
  for (std::size_t ci = 0; ci < b->prepared.clusters.size(); ++ci)
    b->searches.push_back(searchCluster(b->prepared, ci, model, config));
  ClusterSearch* owner = nullptr;
  for (auto& s : b->searches)
    for (const auto& d : s.accepted)
      for (const auto& in : b->scene.instances) {
        const double apart = (d.T_cam_obj * model.centroid - in.T_cam_obj * model.centroid).norm();
        if (!owner && apart <= 5.0 && wanted(in, in.T_cam_obj.linear() * model.symmetry.axis)) {
          owner = &s;
          b->truth = in.T_cam_obj;
        }
      }
  if (!owner) return b;
  const Eigen::Vector3d centre = b->truth * model.centroid;
  const auto near_it = [&](const Detection& d) {
    return (d.T_cam_obj * model.centroid - centre).norm() <= 0.3 * model.diameter;
  };
  Detection off = owner->accepted.front();
  for (const auto& d : owner->accepted)
    if (near_it(d)) off = d;
  off.T_cam_obj = moved(b->truth);
  for (auto& s : b->searches)
    s.accepted.erase(std::remove_if(s.accepted.begin(), s.accepted.end(), near_it),
                     s.accepted.end());
  owner->accepted.push_back(off);
  b->staged = true;
  return b;
}

/// What the staged part gets from gatherDetections: per accepted detection near it, its error
/// (mm, deg) modulo the part's symmetry.
std::vector<std::pair<double, double>> whatThePartGets(const Staged& b, const Model& model,
                                                       const LocalizeConfig& config) {
  const Eigen::Vector3d centre = b.truth * model.centroid;
  std::vector<std::pair<double, double>> out;
  for (const auto& d : gatherDetections(b.prepared, b.searches, model, config).detections)
    if ((d.T_cam_obj * model.centroid - centre).norm() <= 0.3 * model.diameter) {
      const auto [t, rot] = poseError(model, d.T_cam_obj, b.truth);
      out.emplace_back(t, rad2deg(rot));
    }
  return out;
}

}  // namespace

// A flange lying flat, its pose turned 8 deg about its axis off where its holes are (the fault
// the library suites showed: ICP stops 5-36 deg off, and verification passes the pose). Without
// the sweep the turned pose is what the part gets; with it, the pose within 1 mm / 1 deg.
TEST(AxisSweep, AFlangeTurnedOffItsHolesIsTurnedBack) {
  const Flange f = flange();
  ASSERT_TRUE(f.config.icp.axis_sweep) << "the shipped camera profile sweeps";
  ASSERT_EQ(f.model.symmetry.order, 4);
  // A part seen from above, its holes in view.
  const auto bin = stagePart(
      loadMesh(data("parts/flange4.stl")), f.model, f.config,
      [](const SynthInstance& in, const Eigen::Vector3d& axis) {
        return std::abs(axis.z()) > std::cos(deg2rad(15)) && in.visible_fraction > 0.9;
      },
      [&](const Eigen::Isometry3d& truth) { return turned(f.model, truth, deg2rad(8.0)); });
  ASSERT_TRUE(bin->staged) << "no flange seen from above was found";
  LocalizeConfig without = f.config;
  without.icp.axis_sweep = false;
  const auto before = whatThePartGets(*bin, f.model, without);
  ASSERT_EQ(before.size(), 1u);
  ASSERT_GT(before[0].second, 3.0) << "the polish alone turned it back: the fault is not staged";
  const auto after = whatThePartGets(*bin, f.model, f.config);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_LE(after[0].first, 1.0);
  EXPECT_LE(after[0].second, 1.0);
}

// Flanges with no bolt holes in the scene, localized with the four-hole flange's model: every
// turn about the axis fits what the camera sees, so whatever turn the search ends on is a guess.
// Without the sweep such guesses are accepted; with it each part is ambiguous and none is.
TEST(AxisSweep, AFlangeWhoseTurnNothingShowsIsAmbiguous) {
  const Flange f = flange();
  const Mesh plain = flangeWithoutHoles();
  ASSERT_EQ(binpick::testing::unpairedEdges(plain), 0);
  SynthConfig sc;
  sc.count = 5;
  sc.seed = 502;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(plain, sc);
  LocalizeConfig without = f.config;
  without.icp.axis_sweep = false;
  const LocalizeResult guessed = localize(scene.cloud, f.model, without);
  ASSERT_GE(guessed.detections.size(), 2u) << "no turned guess was accepted: nothing is staged";
  const LocalizeResult swept = localize(scene.cloud, f.model, f.config);
  EXPECT_EQ(swept.detections.size(), 0u);
  int ambiguous = 0;
  for (const auto& d : swept.rejected)
    ambiguous += d.reason.rfind("ambiguous: turned", 0) == 0 ? 1 : 0;
  EXPECT_GE(ambiguous, static_cast<int>(guessed.detections.size()));
}

// A pipe lying in full view (both ends seen), its pose slid 10 mm along its axis (the fault the
// library suites showed: poses 7-14 mm along accepted, since only the ends tell the place).
// Without the sweep the slid pose is what the part gets; with it, the pose within 1 mm / 1 deg.
TEST(AxisSweep, APipeSlidAlongItsAxisIsSlidBack) {
  const std::string file = data("parts/pipe.stl");
  const Mesh mesh = loadMesh(file);
  LocalizeConfig config = loadAppConfig(data("../../config/bin_mm.yaml")).localize;
  makePartProfile(mesh, "mm", config);
  const Model model = loadModel(file, Units::Millimetres, config);
  ASSERT_EQ(model.symmetry.order, 0);
  // A pipe lying, both ends in view.
  const auto bin = stagePart(
      mesh, model, config,
      [](const SynthInstance& in, const Eigen::Vector3d& axis) {
        return std::abs(axis.z()) < std::sin(deg2rad(15)) && in.visible_fraction > 0.95;
      },
      [&](const Eigen::Isometry3d& truth) {
        return truth * Eigen::Translation3d(10.0 * model.symmetry.axis);
      });
  ASSERT_TRUE(bin->staged) << "no pipe lying in full view was found";
  LocalizeConfig without = config;
  without.icp.axis_sweep = false;
  const auto before = whatThePartGets(*bin, model, without);
  ASSERT_EQ(before.size(), 1u);
  ASSERT_GT(before[0].first, 3.0) << "the polish alone slid it back: the fault is not staged";
  const auto after = whatThePartGets(*bin, model, config);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_LE(after[0].first, 1.0);
  EXPECT_LE(after[0].second, 1.0);
}

// The whole localization on real data (PCL's milk scene) and on synthetic bins with known truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <optional>
#include <random>
#include <utility>

#include "app/app_config.hpp"
#include "cloud/mesh.hpp"
#include "app/model_io.hpp"
#include "app/part_profile_io.hpp"
#include "core/pose.hpp"
#include "stages/features.hpp"
#include "stages/localize.hpp"
#include "stages/pixel_grid.hpp"
#include "stages/point_index.hpp"
#include "stages/ppf.hpp"
#include "stages/refine.hpp"
#include "sim/synth.hpp"

using namespace binpick;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

struct Match {
  int found = 0;           ///< true parts with an accepted detection within 1 mm and 1 deg
  double worst_false = 0;  ///< largest distance of an accepted detection to its nearest part
  int off = 0;             ///< accepted detections more than 1 mm or 1 deg from every part
};
Match compare(const LocalizeResult& r, const SynthScene& truth, const SymmetryGroup& sym) {
  Match m;
  std::vector<bool> hit(truth.instances.size(), false);
  for (const auto& d : r.detections) {
    double nearest = INFINITY;
    bool right = false;
    for (std::size_t k = 0; k < truth.instances.size(); ++k) {
      const auto [t, rot] = poseError(sym, d.T_cam_obj, truth.instances[k].T_cam_obj);
      nearest = std::min(nearest, t);
      if (t <= 1.0 && rot <= deg2rad(1.0)) hit[k] = right = true;
    }
    m.worst_false = std::max(m.worst_false, nearest);
    m.off += !right;
  }
  for (bool h : hit) m.found += h;
  return m;
}
}  // namespace

TEST(RealData, MilkCartonFoundAtIdentity) {
  const auto cfg = loadAppConfig(data("../../config/milk_m.yaml"));
  const Model model = loadModel(data("pcl/milk.pcd"), Units::Metres, cfg.localize);
  const CloudPtr scene =
      loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Metres, CloudRole::Scene);
  const auto r = localize(scene, model, cfg.localize);
  ASSERT_FALSE(r.detections.empty()) << r.reason;
  const auto [t, rot] = poseError(model, r.detections[0].T_cam_obj, Eigen::Isometry3d::Identity());
  RecordProperty("milk_error_mm", std::to_string(t));
  RecordProperty("milk_error_deg", std::to_string(rad2deg(rot)));
  std::printf("milk: %.3f mm, %.3f deg, score %.3f, %zu rejected, %.0f ms\n", t, rad2deg(rot),
              r.detections[0].score, r.rejected.size(), r.total_ms());
  EXPECT_LT(t, 5.0);
  EXPECT_LT(rot, deg2rad(2.0));
  EXPECT_EQ(r.detections.size(), 1u) << "a second detection passed verification";
}

/// Five brackets dropped into the bin with `seed`, rendered at 960x600, localized.
Match runSeed(std::uint64_t seed) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Mesh mesh = loadMesh(data("bracket.stl"));
  SynthConfig sc;
  sc.count = 5;
  sc.seed = seed;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(mesh, sc);
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  const auto r = localize(scene.cloud, model, cfg.localize);
  const Match m = compare(r, scene, model.symmetry);
  std::printf("seed %llu: %d of 5 within 1 mm / 1 deg, %zu accepted, worst %.3f mm, %.0f ms\n",
              static_cast<unsigned long long>(seed), m.found, r.detections.size(), m.worst_false,
              r.total_ms());
  return m;
}

class SyntheticBin : public ::testing::TestWithParam<std::uint64_t> {};

// The target on 5 L-brackets (8 mm plates, seen mostly as flat faces) at 960x600: at
// least 4 parts within 1 mm and 1 deg, and never an accepted detection away from every part.
// Seeds 4 and 6 also give 4 of 5; seed 5 gives 3 (one part stands on end and shows only a flat
// rectangle, another is ambiguous with a flipped pose and rejected as such): bench/RESULTS.md.
TEST_P(SyntheticBin, FourOfFivePartsWithinOneMillimetreAndDegree) {
  const Match m = runSeed(GetParam());
  EXPECT_GE(m.found, 4);
  EXPECT_LE(m.worst_false, 5.0) << "an accepted detection is not on any part";
}

INSTANTIATE_TEST_SUITE_P(Seeds, SyntheticBin, ::testing::Values(1u, 2u, 3u));

// A bracket standing on its short leg, the long one pointing up at the camera, shows two faces
// that do not touch: the long leg's end, 55 mm above the rest, and the short leg on the floor.
// Euclidean clusters split them, and neither alone fixes the pose; the residual search
// (matcher.residual_hypotheses: the points no detection explains, together) spans both. Bin 104
// of the tuned suite (8 parts at 960x600) has two such parts; with the clusters alone, neither
// was found.
TEST(SyntheticBin, StandingPartsWhoseFacesDoNotTouchAreFound) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 104;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(mesh, sc);
  std::vector<std::size_t> standing;  // the model's +x (the long leg's end) faces the camera
  for (std::size_t k = 0; k < scene.instances.size(); ++k) {
    const Eigen::Vector3d to_camera =
        scene.instances[k].T_cam_obj.linear().transpose() * -Eigen::Vector3d::UnitZ();
    if (to_camera.x() > 0.9 && scene.instances[k].visible_fraction >= 0.5) standing.push_back(k);
  }
  ASSERT_GE(standing.size(), 2u) << "the scene no longer has the standing parts";
  const auto r = localize(scene.cloud, model, cfg.localize);
  for (const std::size_t k : standing) {
    bool found = false;
    for (const auto& d : r.detections) {
      const auto [t, rot] = poseError(model.symmetry, d.T_cam_obj, scene.instances[k].T_cam_obj);
      found = found || (t <= 1.0 && rot <= deg2rad(1.0));
    }
    EXPECT_TRUE(found) << "standing part " << k << " not found";
  }
  EXPECT_LE(compare(r, scene, model.symmetry).worst_false, 5.0);
}

// The residual search's input: with every part's true pose accepted, next to nothing is left
// unexplained; with none, every finite point; with all but the two standing parts, what is
// left lies on those two.
TEST(SyntheticBin, UnexplainedPointsAreThoseNoAcceptedPartCovers) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  ASSERT_GT(cfg.matcher.residual_hypotheses, 0);
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg);
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 104;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(mesh, sc);
  const PreparedScene prepared = prepareScene(scene.cloud, cfg);
  ASSERT_TRUE(prepared.searched);
  const Cloud& searched = *prepared.searched;
  const std::size_t finite = static_cast<std::size_t>(std::count_if(
      searched.begin(), searched.end(), [](const Point& p) { return pcl::isFinite(p); }));
  ASSERT_GT(finite, 1000u);
  std::vector<Detection> all, lying, standing;
  for (const auto& inst : scene.instances) {
    Detection d;
    d.T_cam_obj = inst.T_cam_obj;
    all.push_back(d);
    const Eigen::Vector3d to_camera =
        inst.T_cam_obj.linear().transpose() * -Eigen::Vector3d::UnitZ();
    (to_camera.x() > 0.9 ? standing : lying).push_back(d);
  }
  ASSERT_EQ(standing.size(), 2u);
  const pcl::Indices none = unexplainedPoints(searched, {}, model, 3.0);
  EXPECT_EQ(none.size(), finite);
  EXPECT_TRUE(std::is_sorted(none.begin(), none.end()));
  const pcl::Indices rest = unexplainedPoints(searched, all, model, 3.0);
  std::printf("unexplained: %zu of %zu with every part, ", rest.size(), finite);
  EXPECT_LT(static_cast<double>(rest.size()), 0.01 * static_cast<double>(finite));
  const pcl::Indices left = unexplainedPoints(searched, lying, model, 3.0);
  const pcl::Indices on_standing = unexplainedPoints(searched, standing, model, 3.0);
  std::size_t off_standing = 0;  // left, but not near a standing part
  for (const auto i : left)
    off_standing += std::binary_search(on_standing.begin(), on_standing.end(), i);
  std::printf("%zu without the standing parts (%zu of them elsewhere)\n", left.size(),
              off_standing);
  EXPECT_GT(left.size(), 200u);
  EXPECT_LT(static_cast<double>(off_standing), 0.05 * static_cast<double>(left.size()));
  cfg.matcher.residual_hypotheses = 0;
  EXPECT_TRUE(prepareScene(scene.cloud, cfg).searched) << "the polish searches the whole scene";
  EXPECT_TRUE(prepareScene(scene.cloud, cfg).dropped);
  cfg.outliers.enabled = false;
  EXPECT_FALSE(prepareScene(scene.cloud, cfg).dropped) << "nothing dropped";
  cfg.outliers.enabled = true;
  cfg.icp.polish_on_scene = false;
  const auto on_regions = prepareScene(scene.cloud, cfg);
  EXPECT_FALSE(on_regions.searched) << "kept with no search of it";
  EXPECT_FALSE(on_regions.dropped) << "kept with no polish of the whole scene";
}

// The demo's scene (seed 7) has two partly covered parts (74 % and 89 % visible).
TEST(SyntheticBin, ShippedDemoSceneMatchesItsTruth) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  const CloudPtr cloud = loadCloud(data("bin_bracket.pcd"), Units::Millimetres, CloudRole::Scene);
  const SynthScene truth = readTruthJson(data("bin_bracket_truth.json"));
  const auto r = localize(cloud, model, cfg.localize);
  const Match m = compare(r, truth, model.symmetry);
  // Measured: 4 of 5 (the 74 % visible one missed); 3 of 5 before the residual search, which
  // found the 89 % visible one.
  EXPECT_GE(m.found, 4);
  EXPECT_LE(m.worst_false, 5.0);
}

namespace {
/// 0.9 mm and 2 deg off: a start that ICP must bring back.
Eigen::Isometry3d smallOffset() {
  Eigen::Isometry3d off = Eigen::Isometry3d::Identity();
  off.linear() =
      Eigen::AngleAxisd(deg2rad(2.0), Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  off.translation() = Eigen::Vector3d(0.6, -0.5, 0.5);
  return off;
}
}  // namespace

// ICP (with the polish) on one noise-free synthetic part: started at the truth it must stay
// within 0.2 mm / 0.2 deg (the pixel pitch at the part's edges biases point to point by about
// 0.15 mm), started 0.9 mm / 2 deg away it must come back within 0.5 mm / 1 deg (a flat face
// leaves a shallow valley in its plane). Self-occluded model points left in, or the final
// pass moving in unobserved directions, break it.
TEST(SyntheticBin, IcpConvergesToTheTruthOnANoiseFreePart) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  for (std::uint64_t seed : {5u, 8u}) {
    SynthConfig sc;
    sc.count = 1;
    sc.seed = seed;
    sc.downscale = 2;
    sc.noise_mm = 0;
    const SynthScene scene = synthesizeScene(mesh, sc);
    const Eigen::Isometry3d truth = scene.instances[0].T_cam_obj;
    auto cloud = cropBox(*scene.cloud, cfg.localize.crop_box);
    auto planes = removePlanes(*cloud, cfg.localize.plane);
    const ScenePatch patch = makeScenePatch(planes.cloud);
    const Eigen::Isometry3d off = smallOffset();
    for (const bool at_truth : {true, false}) {
      const Eigen::Isometry3d start = at_truth ? truth : truth * off;
      const auto icp = refineIcp(model, patch, start, cfg.localize.icp);
      ASSERT_TRUE(icp.converged);
      const auto polished = polishIcp(model, patch, icp.T, cfg.localize.icp);
      ASSERT_TRUE(polished.converged);
      const auto [t, rot] = poseError(model, polished.T, truth);
      std::printf("seed %llu: %.3f mm %.3f deg\n", static_cast<unsigned long long>(seed), t,
                  rad2deg(rot));
      EXPECT_LT(t, at_truth ? 0.2 : 0.5);
      EXPECT_LT(rot, deg2rad(at_truth ? 0.2 : 1.0));
    }
  }
}

// The polish's own, denser surface sample (model.polish_spacing_mm): on a bin of the held-out
// suite (seed 205, 9 parts) three accepted detections were 1.0-1.3 deg off with the 1 mm
// sample alone (one now), each turned about the viewing ray (the in-plane position of a face seen
// head on rests on the model points at its edges). With the profile's sample (0.45 mm within
// model.polish_edge_band_mm of an edge, sparser inside the faces; the case was found with an even
// 0.5 mm sample) none is, and no part is lost.
TEST(SyntheticBin, DensePolishSampleSettlesTheInPlanePose) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Mesh mesh = loadMesh(data("bracket.stl"));
  SynthConfig sc;
  sc.count = 9;
  sc.seed = 205;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(mesh, sc);
  const double profile_spacing = cfg.localize.model.polish_spacing_mm;
  ASSERT_LE(profile_spacing, 0.5);
  // The case was found with the coarse pass on every pixel; on every second one (the profile's
  // icp.coarse_scene_spacing_mm) the sparse sample leaves one pose of this bin imprecise, not two.
  cfg.localize.icp.coarse_scene_spacing_mm = 0;
  struct Outcome {
    int accepted = 0, right = 0;
  };
  const auto run = [&](double spacing) {
    cfg.localize.model.polish_spacing_mm = spacing;
    const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
    EXPECT_EQ(model.polish_points != nullptr, spacing > 0);
    if (spacing > 0) {
      EXPECT_FALSE(model.edges.points.empty());
    }
    if (spacing > 0 && !model.edges.points.empty()) {
      // Near the edges about (1 / spacing)^2 = 4-5 times the points of the 1 mm sample; inside
      // the faces (model.polish_edge_band_mm) fewer than it.
      const double band = cfg.localize.model.polish_edge_band_mm;
      const auto near = [&](const Cloud& c) {
        std::size_t n = 0;
        for (const auto& p : c) {
          double best = INFINITY;
          for (const auto& e : model.edges.points)
            best = std::min(best, (p.getVector3fMap().cast<double>() - e).norm());
          n += best <= band ? 1 : 0;
        }
        return n;
      };
      const std::size_t polish_near = near(*model.polish_points), points_near = near(*model.points);
      EXPECT_GT(polish_near, 3 * points_near);
      if (band > 0) {
        EXPECT_LT(model.polish_points->size() - polish_near, model.points->size() - points_near);
      }
    }
    const auto r = localize(scene.cloud, model, cfg.localize);
    Outcome o;
    for (const auto& d : r.detections) {
      ++o.accepted;
      for (const auto& inst : scene.instances) {
        const auto [t, rot] = poseError(model.symmetry, d.T_cam_obj, inst.T_cam_obj);
        o.right += t <= 1.0 && rot <= deg2rad(1.0);
      }
    }
    std::printf("polish sample %.2f mm: %d accepted, %d within 1 mm / 1 deg\n", spacing, o.accepted,
                o.right);
    return o;
  };
  const Outcome sparse = run(0.0), dense = run(profile_spacing);
  // The case this guards: imprecise without it (two poses until the polish searched the whole
  // scene, with the outlier filter's drops in its final pass; one since).
  EXPECT_GE(sparse.accepted - sparse.right, 1);
  EXPECT_GE(dense.accepted, sparse.accepted);
  EXPECT_EQ(dense.right, dense.accepted);
}

// The polish's final pass also takes what the outlier filter drops (icp.polish_unfiltered_final).
// On bin 304 at full resolution one part shows its bottom at 41 deg and the back of its upright
// plate at 49 deg. The grid samples both sparsely, and the filter's threshold, set by the faces
// seen head on, kept 60 of the back face's 1,565 points; only that face sees the part's turn
// about its z axis, and its pose was 1.08 deg off. With the dropped points (those off the bin
// floor) in the final pass, all 8 parts are found and none is off.
TEST(SyntheticBin, PolishFinalPassTakesBackWhatTheOutlierFilterDrops) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  ASSERT_TRUE(cfg.localize.icp.polish_on_scene);
  ASSERT_TRUE(cfg.localize.icp.polish_unfiltered_final);
  const Mesh mesh = loadMesh(data("bracket.stl"));
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 304;
  sc.downscale = 1;
  const SynthScene scene = synthesizeScene(mesh, sc);
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  const auto prep = prepareScene(scene.cloud, cfg.localize, scene.intrinsics);
  ASSERT_TRUE(prep.dropped);
  ASSERT_GT(prep.dropped->size(), 1000u);  // the slanted faces' points, among others
  ASSERT_EQ(prep.view.support_planes.size(), 1u);
  const Eigen::Vector4d floor = prep.view.support_planes[0];
  for (const auto& p : *prep.dropped)
    ASSERT_GT(std::abs(floor.head<3>().dot(p.getVector3fMap().cast<double>()) + floor.w()),
              cfg.localize.plane.distance_mm - 1e-6);  // the plane is normalised again
  const auto run = [&](bool unfiltered) {
    cfg.localize.icp.polish_unfiltered_final = unfiltered;
    const auto r = localize(scene.cloud, model, cfg.localize);
    const Match m = compare(r, scene, model.symmetry);
    std::printf("dropped points %s the final pass: %zu accepted, %d right, %d off\n",
                unfiltered ? "in" : "not in", r.detections.size(), m.found, m.off);
    return std::pair{m.found, m.off};
  };
  const auto [found_without, off_without] = run(false);
  const auto [found_with, off_with] = run(true);
  // The case this guards: without them that part is off (the dense fine pass) or not found (the
  // profile's sparse one).
  EXPECT_GT(found_with - off_with, found_without - off_without);
  EXPECT_EQ(off_with, 0);
  EXPECT_EQ(found_with, 8);
}

// A part lying on its side shows one flat face: its point pairs all lie in the table's crowded
// face-to-face cells, which do not vote, and nothing else says how the part is turned. The
// surface-to-boundary pairs (ppf.boundary_regions: all) pair the face with its outline. Bin 316
// (12 parts, 960x600): the parts lying on their side that are at least half visible, and how
// many of them have a hypothesis within 5 mm and 10 deg, without and with the boundary pairs.
TEST(SyntheticBin, BoundaryPairsGiveHypothesesForPartsOnTheirSide) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Mesh mesh = loadMesh(data("bracket.stl"));
  SynthConfig sc;
  sc.count = 12;
  sc.seed = 316;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(mesh, sc);
  std::vector<std::size_t> sideways;
  for (std::size_t k = 0; k < scene.instances.size(); ++k) {
    const auto& inst = scene.instances[k];
    const Eigen::Vector3d z = inst.T_cam_obj.linear() * Eigen::Vector3d::UnitZ();
    if (inst.visible_fraction >= 0.5 &&
        std::abs(z.dot(inst.T_cam_obj.translation().normalized())) < 0.3)
      sideways.push_back(k);
  }
  ASSERT_GE(sideways.size(), 3u);
  const auto covered = [&](const char* regions) {
    cfg.localize.ppf.boundary_regions = regions;
    const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
    EXPECT_EQ(model.ppf->edge_entries.empty(), std::string(regions) == "none");
    const auto r = localize(scene.cloud, model, cfg.localize);
    std::size_t n = 0;
    for (const std::size_t k : sideways) {
      bool near = false;
      for (const auto* list : {&r.detections, &r.rejected})
        for (const auto& d : *list) {
          const auto [t, rot] = poseError(model.symmetry, d.T_init, scene.instances[k].T_cam_obj);
          near |= t <= 5.0 && rot <= deg2rad(10.0);
        }
      n += near;
    }
    std::printf("boundary pairs in %s: %zu of %zu parts on their side have a hypothesis\n", regions,
                n, sideways.size());
    return n;
  };
  const std::size_t without = covered("none"), with = covered("all");
  EXPECT_GE(with, without + 2);
  EXPECT_GE(with, sideways.size() - 1);
}

// ppf.spread_angles: a scene pair near a cell border also votes in the neighbouring cell along
// the distance (the profile's false), or along the three angles too (true, as before e97f898;
// up to 16 cells instead of 2). Either way the bin's parts are found and nothing wrong is
// accepted, and the two vote differently (the setting reaches the voting: seed 3's hypotheses
// hold 3,859 votes in all without the angle spreading, 2,184 with it; their sum need not grow,
// for each reference point keeps only its strongest peak).
TEST(SyntheticBin, PpfSpreadingAlongTheAnglesOrNotFindsTheParts) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  ASSERT_FALSE(cfg.localize.ppf.spread_angles);
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  SynthConfig sc;
  sc.count = 5;
  sc.seed = 3;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  long votes[2] = {0, 0};
  for (const bool spread : {false, true}) {
    cfg.localize.ppf.spread_angles = spread;
    const auto r = localize(scene.cloud, model, cfg.localize);
    const Match m = compare(r, scene, model.symmetry);
    for (const auto* list : {&r.detections, &r.rejected})
      for (const auto& d : *list) votes[spread] += d.correspondences;
    std::printf("spread_angles %d: %d of 5 within 1 mm / 1 deg, worst %.3f mm, %ld votes\n",
                static_cast<int>(spread), m.found, m.worst_false, votes[spread]);
    EXPECT_GE(m.found, 4);
    EXPECT_LT(m.worst_false, 1.0);
  }
  EXPECT_NE(votes[1], votes[0]);
}

// The point pair table stores, of the model pairs with one reference point and one alpha bin in
// a cell, only the first and the last by alpha: whatever a scene pair's alpha, the run's votes
// land in the bins of those two (at most two neighbouring bins), and a scene pair votes once per
// bin. Putting the pairs between them back changes no hypothesis, to the bit; leaving out the last
// of each run does (so the comparison can tell).
TEST(SyntheticBin, PpfTableKeepsTheEndsOfEachAlphaRunAndVotesTheSame) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  const PpfModel& m = *model.ppf;
  ASSERT_EQ(m.pairs.size() + 1, m.first.size());
  std::size_t pairs = 0, runs_of_two = 0;
  for (std::size_t c = 0; c < m.pairs.size(); ++c) {
    pairs += m.pairs[c];
    ASSERT_LE(m.first[c + 1] - m.first[c], m.pairs[c]);
    for (std::uint32_t q = m.first[c] + 1; q < m.first[c + 1]; ++q) {
      const auto& a = m.entries[q - 1];
      const auto& b = m.entries[q];
      ASSERT_TRUE(a.cell < b.cell || (a.cell == b.cell && a.alpha <= b.alpha));
      const bool same =
          a.cell == b.cell && (a.alpha >> m.alpha_shift) == (b.alpha >> m.alpha_shift);
      if (same && q + 1 < m.first[c + 1]) {  // never three of one run
        const auto& n = m.entries[q + 1];
        ASSERT_FALSE(n.cell == b.cell && (n.alpha >> m.alpha_shift) == (b.alpha >> m.alpha_shift));
      }
      runs_of_two += same && b.alpha > a.alpha + 1;
    }
  }
  std::printf("%zu model pairs stored as %zu entries (%zu runs with room between their ends)\n",
              pairs, m.entries.size(), runs_of_two);
  ASSERT_LT(m.entries.size(), pairs);
  ASSERT_GT(runs_of_two, 100u);

  // Each cell's entries rebuilt: `middle` puts a pair between the ends of every run back,
  // `drop_last` leaves out the last entry of every run of two.
  const auto rebuilt = [&](bool middle, bool drop_last) {
    PpfModel r = m;
    r.entries.clear();
    for (std::size_t c = 0; c < m.pairs.size(); ++c) {
      r.first[c] = static_cast<std::uint32_t>(r.entries.size());
      for (std::uint32_t q = m.first[c]; q < m.first[c + 1]; ++q) {
        const auto& b = m.entries[q];
        const bool second = q > m.first[c] && m.entries[q - 1].cell == b.cell &&
                            (m.entries[q - 1].alpha >> m.alpha_shift) == (b.alpha >> m.alpha_shift);
        if (second && drop_last) continue;
        if (second && middle && b.alpha > m.entries[q - 1].alpha + 1)
          r.entries.push_back(
              {b.cell, static_cast<std::uint16_t>((m.entries[q - 1].alpha + b.alpha) / 2)});
        r.entries.push_back(b);
      }
    }
    r.first.back() = static_cast<std::uint32_t>(r.entries.size());
    return r;
  };
  const PpfModel with_middle = rebuilt(true, false), without_last = rebuilt(false, true);
  EXPECT_GT(with_middle.entries.size(), m.entries.size());
  EXPECT_LT(without_last.entries.size(), m.entries.size());

  SynthConfig sc;
  sc.count = 5;
  sc.seed = 3;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  const PreparedScene p = prepareScene(scene.cloud, cfg.localize);
  ASSERT_FALSE(p.clusters.empty());
  const auto normals = estimateNormals(*p.clusters[0], cfg.localize.normals, p.grid);
  const auto stored = matchPpf(m, *p.clusters[0], *normals, cfg.localize.ppf);
  const auto full = matchPpf(with_middle, *p.clusters[0], *normals, cfg.localize.ppf);
  const auto fewer = matchPpf(without_last, *p.clusters[0], *normals, cfg.localize.ppf);
  ASSERT_FALSE(stored.empty());
  ASSERT_EQ(full.size(), stored.size());
  for (std::size_t k = 0; k < stored.size(); ++k) {
    EXPECT_EQ(full[k].votes, stored[k].votes);
    EXPECT_TRUE(full[k].T_init.isApprox(stored[k].T_init, 0.0));
  }
  const auto total = [](const std::vector<Hypothesis>& h) {
    long v = 0;
    for (const auto& x : h) v += x.votes;
    return v;
  };
  std::printf("votes: stored %ld, with the middles %ld, without the last %ld\n", total(stored),
              total(full), total(fewer));
  EXPECT_NE(total(fewer), total(stored));
}

// The residual search's normals come from the clusters' (plus the fragments'), not a second
// estimate over the whole cloud, and are that estimate to the bit; with a normal radius wider
// than the clusters' tolerance they cannot be, and are not offered.
TEST(SyntheticBin, ResidualNormalsFromTheClustersAreTheWholeCloudsNormals) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 7;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  const PreparedScene p = prepareScene(scene.cloud, cfg.localize);
  ASSERT_GE(p.clusters.size(), 2u);
  ASSERT_TRUE(p.searched);
  std::vector<ClusterSearch> searches;
  std::size_t in_clusters = 0;
  for (std::size_t c = 0; c < p.clusters.size(); ++c) {
    searches.push_back(searchCluster(p, c, model, cfg.localize));
    in_clusters += p.clusters[c]->size();
  }
  const auto assembled = searchedNormals(p, searches, cfg.localize);
  ASSERT_TRUE(assembled);
  const auto direct = estimateNormals(*p.searched, cfg.localize.normals, p.grid);
  ASSERT_EQ(assembled->size(), direct->size());
  std::size_t finite = 0, differ = 0;
  for (std::size_t i = 0; i < direct->size(); ++i) {
    const auto& a = (*assembled)[i];
    const auto& b = (*direct)[i];
    const bool fa = std::isfinite(a.normal_x), fb = std::isfinite(b.normal_x);
    finite += fb;
    differ += fa != fb || (fb && (a.normal_x != b.normal_x || a.normal_y != b.normal_y ||
                                  a.normal_z != b.normal_z || a.curvature != b.curvature));
  }
  std::printf("%zu points, %zu in clusters, %zu finite normals, %zu differ\n", direct->size(),
              in_clusters, finite, differ);
  EXPECT_GT(finite, in_clusters / 2);
  std::size_t points = 0;
  for (const auto& q : *p.searched) points += pcl::isFinite(q);
  EXPECT_LT(in_clusters, points);  // there are fragments, estimated on their own
  EXPECT_EQ(differ, 0u);

  cfg.localize.normals.radius_mm = cfg.localize.clusters.tolerance_mm + 0.5;
  EXPECT_FALSE(searchedNormals(p, searches, cfg.localize));
}

// A hypothesis whose coarse pose lands where an earlier one ended gets no dense pass
// (icp.settled_mm / settled_deg), and only then: a settled pose 10 mm away, or the check turned
// off, leaves the refinement as it was, to the bit.
TEST(SyntheticBin, IcpStopsWhereAnEarlierHypothesisEnded) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  SynthConfig sc;
  sc.count = 1;
  sc.seed = 5;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  auto planes = removePlanes(*cropBox(*scene.cloud, cfg.localize.crop_box), cfg.localize.plane);
  const ScenePatch patch = makeScenePatch(planes.cloud);
  const Eigen::Isometry3d off = smallOffset();
  const Eigen::Isometry3d start = scene.instances[0].T_cam_obj * off;
  const IcpConfig& icp = cfg.localize.icp;
  ASSERT_GT(icp.settled_mm, 0);
  const auto first = refineIcp(model, patch, start, icp);
  ASSERT_TRUE(first.converged);

  const auto again = refineIcp(model, patch, start, icp, {first.T});
  EXPECT_FALSE(again.converged);
  EXPECT_NE(again.reason.find("from where an earlier hypothesis ended"), std::string::npos)
      << again.reason;
  const auto [t, rot] = poseError(model, again.T, first.T);
  EXPECT_LT(t, icp.settled_mm);
  EXPECT_LT(rad2deg(rot), icp.settled_deg);

  Eigen::Isometry3d far = first.T;
  far.translation() += Eigen::Vector3d(10, 0, 0);
  IcpConfig off_cfg = icp;
  off_cfg.settled_mm = 0;
  for (const auto& r : {refineIcp(model, patch, start, icp, {far}),
                        refineIcp(model, patch, start, off_cfg, {first.T})}) {
    ASSERT_TRUE(r.converged) << r.reason;
    EXPECT_TRUE(r.T.matrix() == first.T.matrix()) << r.T.matrix() << "\n" << first.T.matrix();
  }
}

namespace {
/// Bin 1 of five brackets at 960x600 (the first of runSeed's).
SynthScene fiveBrackets() {
  SynthConfig sc;
  sc.count = 5;
  sc.seed = 1;
  sc.downscale = 2;
  return synthesizeScene(loadMesh(data("bracket.stl")), sc);
}

/// fiveBrackets searched cluster by cluster with `cfg` (gatherDetections not yet run), and the
/// first accepted detection that lies within 1 mm / 1 deg of a part: its search and that part.
struct SearchedBrackets {
  Model model;
  SynthScene scene;
  PreparedScene prepared;
  std::vector<ClusterSearch> searches;
  ClusterSearch* owner = nullptr;  ///< into `searches`; null: no such detection
  std::size_t part = 0;
};
/// Takes out of every search the accepted detections whose centre lies within 0.3 diameters
/// (rank.merge_fraction) of `centre`: those of one part.
void dropAcceptedNear(std::vector<ClusterSearch>& searches, const Model& model,
                      const Eigen::Vector3d& centre) {
  for (auto& s : searches)
    s.accepted.erase(std::remove_if(s.accepted.begin(), s.accepted.end(),
                                    [&](const Detection& d) {
                                      return (d.T_cam_obj * model.centroid - centre).norm() <=
                                             0.3 * model.diameter;
                                    }),
                     s.accepted.end());
}
std::unique_ptr<SearchedBrackets> searchFiveBrackets(const LocalizeConfig& cfg) {
  auto b = std::make_unique<SearchedBrackets>();
  b->model = loadModel(data("bracket.stl"), Units::Millimetres, cfg);
  b->scene = fiveBrackets();
  b->prepared = prepareScene(b->scene.cloud, cfg);
  for (std::size_t ci = 0; ci < b->prepared.clusters.size(); ++ci)
    b->searches.push_back(searchCluster(b->prepared, ci, b->model, cfg));
  for (auto& s : b->searches)
    for (std::size_t k = 0; k < b->scene.instances.size() && !b->owner && !s.accepted.empty();
         ++k) {
      const auto [t, rot] =
          poseError(b->model, s.accepted[0].T_cam_obj, b->scene.instances[k].T_cam_obj);
      if (t <= 1.0 && rot <= deg2rad(1.0)) b->owner = &s, b->part = k;
    }
  return b;
}
}  // namespace

// A hypothesis whose coarse pose lands on one that this cluster already refined gets no dense
// pass: as a duplicate when that one was accepted. With the check off (icp.settled_mm: 0) every
// hypothesis gets every pass; the accepted detections must be the same parts at the same poses.
TEST(SyntheticBin, DuplicateHypothesesShareTheirPartsRefinement) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg);
  const SynthScene scene = fiveBrackets();
  const auto shared = localize(scene.cloud, model, cfg);
  const auto duplicates =
      std::count_if(shared.rejected.begin(), shared.rejected.end(), [](const Detection& d) {
        return d.reason.rfind("duplicate: after the coarse ICP pass", 0) == 0;
      });
  EXPECT_GE(duplicates, 2);
  cfg.icp.settled_mm = 0;
  const auto every = localize(scene.cloud, model, cfg);
  EXPECT_EQ(
      std::count_if(every.rejected.begin(), every.rejected.end(),
                    [](const Detection& d) { return d.reason.rfind("duplicate: after", 0) == 0; }),
      0);
  ASSERT_EQ(shared.detections.size(), every.detections.size());
  ASSERT_GE(shared.detections.size(), 4u);
  for (const auto& d : shared.detections) {
    double best = INFINITY;
    for (const auto& e : every.detections) {
      const auto [t, rot] = poseError(model, d.T_cam_obj, e.T_cam_obj);
      if (rot < deg2rad(0.5)) best = std::min(best, t);
    }
    EXPECT_LT(best, 0.5) << "a detection without its counterpart when every hypothesis is refined";
  }
}

// The polish for near misses (icp.rescue_inlier_fraction): a part whose only refined pose was
// left 1-2 mm and 1-2 deg off across the view ray (verification refuses it) is polished, then
// verified and accepted near its true pose. Without it the part has no detection; a near miss on
// a part that already has a verified detection is not polished (its verdict stands).
TEST(SyntheticBin, NearMissOnAPartWithoutDetectionIsPolishedAndAccepted) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  cfg.matcher.residual_hypotheses = 0;  // the residual search would find the part again
  // The case was set up with the coarse pass on every pixel. The chosen part may have more than
  // one accepted pose; the test takes all of them.
  cfg.icp.coarse_scene_spacing_mm = 0;
  const auto bin = searchFiveBrackets(cfg);
  const Model& model = bin->model;
  const SynthScene& scene = bin->scene;
  const PreparedScene& prepared = bin->prepared;
  std::vector<ClusterSearch>& searches = bin->searches;
  // The first accepted detection within 1 mm / 1 deg of a part becomes a near miss.
  ClusterSearch* const owner = bin->owner;
  const std::size_t part = bin->part;
  ASSERT_NE(owner, nullptr);
  // The smallest of these nudges that verification refuses: moved across the view ray by
  // `step` mm and turned by `step` deg about it.
  Detection miss = owner->accepted[0];
  const Eigen::Isometry3d truth_pose = miss.T_cam_obj;
  const Eigen::Vector3d c = truth_pose * model.centroid;
  const Eigen::Vector3d ray = c.normalized();
  const Eigen::Vector3d across = ray.cross(Eigen::Vector3d::UnitY()).normalized();
  Verification before;
  for (double step = 1.0; step <= 3.0 && !(before.inlier_fraction > 0 && !before.accepted);
       step += 0.25) {
    Eigen::Isometry3d nudge = Eigen::Isometry3d::Identity();
    nudge.linear() = Eigen::AngleAxisd(deg2rad(step), ray).toRotationMatrix();
    nudge.translation() = step * across;
    miss.T_cam_obj = Eigen::Translation3d(c) * nudge * Eigen::Translation3d(-c) * truth_pose;
    before = verifyHypothesis(model, miss.T_cam_obj, prepared.view, cfg.verify);
  }
  ASSERT_GT(cfg.icp.rescue_inlier_fraction, 0);
  ASSERT_FALSE(before.accepted) << "every nudged pose passes as it is: no near miss";
  ASSERT_GE(before.inlier_fraction, cfg.icp.rescue_inlier_fraction);
  miss.accepted = miss.verified = false;
  miss.inlier_fraction = before.inlier_fraction;
  miss.reason = before.reason;
  const Detection kept = owner->accepted[0];
  // The part's other accepted detections go too (its duplicates in other clusters, or a second
  // refined pose of it): the near miss is then the part's only pose.
  dropAcceptedNear(searches, model, c);
  owner->rejected.push_back(miss);

  const auto near_part = [&](const LocalizeResult& r) {
    int n = 0;
    for (const auto& d : r.detections) {
      const auto [t, rot] = poseError(model, d.T_cam_obj, scene.instances[part].T_cam_obj);
      if (t <= 5.0) {
        ++n;
        EXPECT_TRUE(d.rescued);
        EXPECT_LE(t, 1.0);
        EXPECT_LE(rot, deg2rad(1.0));
      }
    }
    return n;
  };
  EXPECT_EQ(near_part(gatherDetections(prepared, searches, model, cfg)), 1);
  LocalizeConfig off = cfg;
  off.icp.rescue_inlier_fraction = 0;
  EXPECT_EQ(near_part(gatherDetections(prepared, searches, model, off)), 0);
  // With the verified detection back on the part, the near miss stays rejected.
  owner->accepted.push_back(kept);
  const auto both = gatherDetections(prepared, searches, model, cfg);
  EXPECT_TRUE(std::none_of(both.detections.begin(), both.detections.end(),
                           [](const Detection& d) { return d.rescued; }));
}

// The coarse pass's fit test with icp.coarse_fit_hidden_mm: at the true poses of the parts of
// a bin, the model points that other parts hide, or that the camera has no return for, leave
// the fraction. A part under others then fits on what the camera sees of it (the test
// without it stopped such parts: bench/RESULTS.md); a part in full view fits the same.
TEST(SyntheticBin, CoarseFitLeavesOutWhatTheSceneHides) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg);
  SynthConfig sc;
  sc.count = 12;
  sc.seed = 11;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  const PreparedScene prepared = prepareScene(scene.cloud, cfg);
  ASSERT_TRUE(prepared.searched && prepared.grid);
  const ScenePatch patch = makeScenePatch(
      prepared.searched, estimateNormals(*prepared.searched, cfg.normals, prepared.grid),
      prepared.grid);
  IcpConfig all = cfg.icp, seen = cfg.icp;
  all.coarse_fit_hidden_mm = 0;
  seen.coarse_fit_hidden_mm = 3.0;
  ASSERT_GT(all.coarse_fit_fraction, 0);
  int hidden_parts = 0, open_parts = 0;
  for (const auto& part : scene.instances) {
    if (part.visible_fraction < 0.3) continue;
    const IcpResult a = coarseIcp(model, patch, part.T_cam_obj, all, nullptr, &prepared.view);
    const IcpResult b = coarseIcp(model, patch, part.T_cam_obj, seen, nullptr, &prepared.view);
    ASSERT_GE(a.fit, 0);
    ASSERT_GE(b.fit, 0);
    EXPECT_GE(b.fit, a.fit - 1e-9) << "leaving out hidden points lowered the fit";
    if (part.visible_fraction < 0.8) {
      ++hidden_parts;
      EXPECT_GT(b.fit, a.fit + 0.1) << "visible " << part.visible_fraction;
      EXPECT_GE(b.fit, 0.8) << "visible " << part.visible_fraction;
    } else if (part.visible_fraction > 0.99) {
      ++open_parts;
      EXPECT_NEAR(b.fit, a.fit, 0.05) << "a part in full view";
    }
  }
  EXPECT_GT(hidden_parts, 0);
  EXPECT_GT(open_parts, 0);
}

// The rival polish (icp.rival_coverage_ratio). The fault it answers (bench/RESULTS.md): a pose
// flipped onto one face of a part passed verification, and the part's true pose, refined from
// another hypothesis, had failed it short of the polish. Staged here on one part: the accepted
// detection turned 180 deg about the view ray through its centre, and the true pose rejected.
// With the rival polish the true pose is polished, verified and kept; without it the flipped
// pose is what the part gets; and if the polished true pose still fails verification close to
// passing, the part gets no pick at all. The other way round (true pose accepted, the flipped one a
// rejected rival covering as much) the true pose stays.
TEST(SyntheticBin, RivalOfAnAcceptedPoseIsPolishedAndTheBetterOfTheTwoKept) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  cfg.matcher.residual_hypotheses = 0;  // the residual search would find the part again
  ASSERT_GT(cfg.icp.rival_coverage_ratio, 0);
  ASSERT_LE(cfg.icp.rival_coverage_ratio, 1.0);  // the staged rivals cover at least as much
  ASSERT_LT(cfg.icp.rival_inlier_fraction, 1.0);
  const auto bin = searchFiveBrackets(cfg);
  const Model& model = bin->model;
  const SynthScene& scene = bin->scene;
  const PreparedScene& prepared = bin->prepared;
  std::vector<ClusterSearch>& searches = bin->searches;
  ClusterSearch* const owner = bin->owner;
  const std::size_t part = bin->part;
  ASSERT_NE(owner, nullptr);
  const Detection right = owner->accepted[0];
  ASSERT_GT(right.coverage, 0);
  const Eigen::Vector3d c = right.T_cam_obj * model.centroid;
  Detection flipped = right;
  flipped.T_cam_obj = Eigen::Translation3d(c) * Eigen::AngleAxisd(M_PI, c.normalized()) *
                      Eigen::Translation3d(-c) * right.T_cam_obj;
  // The rival machinery on its own: the twin step (each accepted pose also tried turned about
  // the principal axes, polish.cpp) would turn the flipped pose back as well; it is checked
  // below with the model's twin turns.
  Model no_twins = model;
  no_twins.twin_turns.clear();
  const auto what_the_part_gets = [&](const LocalizeConfig& config, int& wrong,
                                      const Model* with = nullptr) {
    const auto r = gatherDetections(prepared, searches, with ? *with : no_twins, config);
    int good = 0;
    wrong = 0;
    for (const auto& d : r.detections) {
      if ((d.T_cam_obj * model.centroid - c).norm() > 0.3 * model.diameter) continue;
      const auto [t, rot] = poseError(model, d.T_cam_obj, scene.instances[part].T_cam_obj);
      (t <= 1.0 && rot <= deg2rad(1.0) ? good : wrong) += 1;
    }
    return good;
  };
  LocalizeConfig off = cfg;
  off.icp.rival_coverage_ratio = 0;
  int wrong = 0;

  // The fault: the flipped pose accepted (at half the true coverage), the true one rejected
  // with an inlier fraction far below the near-miss rescue.
  Detection lost = right;
  lost.accepted = lost.verified = false;
  lost.inlier_fraction = 0.5;
  lost.reason = "inlier fraction 0.500 < 0.950";
  ASSERT_LT(lost.inlier_fraction, cfg.icp.rescue_inlier_fraction);
  flipped.score = flipped.coverage = 0.5 * right.coverage;
  // Every other accepted detection of the part goes: the flipped pose is the part's only one.
  dropAcceptedNear(searches, model, c);
  owner->accepted.push_back(flipped);
  owner->rejected.push_back(lost);
  EXPECT_EQ(what_the_part_gets(off, wrong), 0);
  EXPECT_EQ(wrong, 1) << "without the rival polish the flipped pose stands";
  EXPECT_EQ(what_the_part_gets(cfg, wrong), 1);
  EXPECT_EQ(wrong, 0);
  ASSERT_FALSE(model.twin_turns.empty());
  EXPECT_EQ(what_the_part_gets(off, wrong, &model), 1) << "the twin step turns it back alone";
  EXPECT_EQ(wrong, 0);

  // The veto (icp.rival_inlier_fraction): when the polished true pose still fails (here under a
  // stricter inlier fraction) but covers more than the flipped one, the part gets no pick.
  LocalizeConfig strict = cfg;
  strict.verify.min_inlier_fraction = 0.9999;
  EXPECT_EQ(what_the_part_gets(strict, wrong), 0);
  EXPECT_EQ(wrong, 0) << "the flipped pose stands against a rival covering more";
  strict.icp.rival_inlier_fraction = 1.0;
  EXPECT_EQ(what_the_part_gets(strict, wrong), 0);
  EXPECT_EQ(wrong, 1) << "without the veto the flipped pose stands";

  // The other way round: the true pose accepted, the flipped one rejected with as much coverage.
  flipped.accepted = flipped.verified = false;
  flipped.coverage = right.coverage;
  flipped.reason = "inlier fraction 0.500 < 0.950";
  owner->accepted.back() = right;
  owner->rejected.back() = flipped;
  EXPECT_EQ(what_the_part_gets(cfg, wrong), 1);
  EXPECT_EQ(wrong, 0);
}

// The polish can make a near miss pass as well as a detection: on this full frame (drop seed
// 312, 8 parts), with the dense fine pass off, a near miss of 0.84 inliers on the part half under
// others is a pose flipped 180 deg onto one face of it; the polish brings it to 0.98 and it
// passes, 17 mm from the part. With its rivals polished and judged as an accepted detection's
// (icp.near_miss_rivals), no accepted pose is more than 5 mm / 5 deg off.
TEST(SyntheticBin, NearMissFlippedOntoOneFaceIsJudgedAgainstItsRivals) {
  auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  cfg.icp.dense_fine_pass = false;
  ASSERT_GT(cfg.icp.rival_coverage_ratio, 0);
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg);
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 312;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  const auto count = [&](const LocalizeConfig& config, int& far) {
    const auto r = localize(scene.cloud, model, config);
    int right = 0;
    far = 0;
    for (const auto& d : r.detections) {
      bool near = false, hit = false;
      for (const auto& part : scene.instances) {
        const auto [t, rot] = poseError(model, d.T_cam_obj, part.T_cam_obj);
        near = near || (t <= 5.0 && rot <= deg2rad(5.0));
        hit = hit || (t <= 1.0 && rot <= deg2rad(1.0));
      }
      far += !near;
      right += hit;
    }
    return right;
  };
  LocalizeConfig without = cfg;
  without.icp.near_miss_rivals = false;
  int far = 0;
  const int right_without = count(without, far);
  EXPECT_EQ(far, 1) << "the flipped near miss passes when only accepted detections have rivals";
  const int right = count(cfg, far);
  EXPECT_EQ(far, 0);
  EXPECT_GE(right, right_without);
  EXPECT_GE(right, 5);
}

// The outlier filter's pixel windows must give the k-d tree's distances exactly: on a
// synthetic bin cropped to a grid (with the bin walls' NaNs), on the same grid with flying
// pixels that only the tree can serve, on PCL's Kinect scene, and on a grid that is no pinhole
// (shuffled), which must go to the tree whole.
TEST(OutlierRemoval, GridWindowsGiveTheTreeDistancesExactly) {
  const auto cfg = loadAppConfig(data("../../config/bin_bracket.yaml"));
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 104;
  sc.downscale = 2;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  CloudPtr grid = cropBox(*scene.cloud, cfg.localize.crop_box, true);
  ASSERT_TRUE(grid->isOrganized());
  const std::size_t k = 16;
  GridSearchStats st;
  const auto on_grid = meanNeighbourDistancesOnGrid(*grid, k, 48, &st);
  EXPECT_TRUE(st.on_grid);
  EXPECT_LT(st.residual_px, 0.1);
  EXPECT_GT(st.grown, 0u);  // slanted faces need more than 5x5
  EXPECT_EQ(on_grid, meanNeighbourDistances(*grid, k, 100000));
  const std::size_t cropped = cropBox(*scene.cloud, cfg.localize.crop_box)->size();
  EXPECT_EQ(st.points, cropped);

  // Flying pixels: points on their ray, far in front of the surface.
  std::mt19937 rng(3);
  std::size_t flying = 0;
  for (std::size_t i = 0; i < grid->size(); i += 997) {
    Point& p = (*grid)[i];
    if (!pcl::isFinite(p)) continue;
    const float s = std::uniform_real_distribution<float>(0.6f, 0.9f)(rng);
    p.x *= s, p.y *= s, p.z *= s;
    ++flying;
  }
  ASSERT_GT(flying, 100u);
  const auto with_flying = meanNeighbourDistancesOnGrid(*grid, k, 48, &st);
  EXPECT_GT(st.beyond, 100u);  // more than a few: one k-d tree for them
  EXPECT_EQ(with_flying, meanNeighbourDistances(*grid, k, 100000));
  // ... and the filter drops them, as it does for the unorganized points.
  Cloud unorganized;
  for (const Point& p : *grid)
    if (pcl::isFinite(p)) unorganized.push_back(p);
  const auto kept_grid =
      removeOutliers(*grid, cfg.localize.outliers, cfg.localize.mixed_pixels.max_incidence_deg);
  const auto kept_tree = removeOutliers(unorganized, cfg.localize.outliers,
                                        cfg.localize.mixed_pixels.max_incidence_deg);
  ASSERT_EQ(kept_grid->size(), kept_tree->size());
  for (std::size_t i = 0; i < kept_grid->size(); ++i)
    ASSERT_EQ((*kept_grid)[i].getVector3fMap(), (*kept_tree)[i].getVector3fMap()) << i;
  EXPECT_LT(kept_grid->size(), unorganized.size());

  const CloudPtr milk =
      loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Metres, CloudRole::Scene);
  ASSERT_TRUE(milk->isOrganized());
  const auto milk_grid = meanNeighbourDistancesOnGrid(*milk, k, 48, &st);
  EXPECT_TRUE(st.on_grid);
  EXPECT_GT(st.beyond, 0u);  // a few specks, each compared with every point
  EXPECT_LE(st.beyond, 100u);
  EXPECT_EQ(milk_grid, meanNeighbourDistances(*milk, k, 100000));

  // Not a pinhole grid: the same points shuffled over the pixels.
  Cloud shuffled = *milk;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  const auto from_shuffled = meanNeighbourDistancesOnGrid(shuffled, k, 48, &st);
  EXPECT_FALSE(st.on_grid);
  EXPECT_EQ(st.beyond, st.points);
  EXPECT_EQ(from_shuffled, meanNeighbourDistances(shuffled, k, 100000));
}

namespace {
/// A camera grid and its profile, preprocessed up to plane removal: the 12-bracket bin at
/// 960x600 (radius normals) and PCL's Kinect scene (k-nearest normals).
struct GridCase {
  LocalizeConfig config;
  std::optional<Intrinsics> K;  ///< fitted to the grid
  CloudPtr rest;                ///< after crop, outlier filter and plane removal, unorganized
};
std::vector<GridCase> gridCases() {
  SynthConfig sc;
  sc.count = 12;
  sc.seed = 11;
  sc.downscale = 2;
  const CloudPtr bin = synthesizeScene(loadMesh(data("bracket.stl")), sc).cloud;
  const CloudPtr milk =
      loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Metres, CloudRole::Scene);
  std::vector<GridCase> cases;
  for (const auto& [grid, profile] :
       {std::pair{bin, "bin_bracket.yaml"}, std::pair{milk, "milk_m.yaml"}}) {
    GridCase c;
    c.config = loadAppConfig(data(std::string("../../config/") + profile)).localize;
    c.K = estimateIntrinsics(*grid);
    const auto cropped = cropBox(*grid, c.config.crop_box);
    c.rest = removePlanes(*removeOutliers(*cropped, c.config.outliers,
                                          c.config.mixed_pixels.max_incidence_deg),
                          c.config.plane)
                 .cloud;
    cases.push_back(c);
  }
  return cases;
}
}  // namespace

// Clustering in pixel windows must give the k-d tree's clusters point for point: on the
// plane-removed synthetic bin (its points unorganized, placed back on the grid through its
// intrinsics) and on PCL's Kinect scene; and a grid whose pixels are too coarse for the points
// (two on one pixel) must fall back to the tree.
TEST(Clustering, PixelWindowsGiveTheTreeClustersExactly) {
  for (const GridCase& c : gridCases()) {
    ASSERT_TRUE(c.K);
    const auto& K = c.K;
    bool on_grid = false;
    const auto from_grid = clusterEuclidean(*c.rest, c.config.clusters, K, &on_grid);
    EXPECT_TRUE(on_grid);
    const auto from_tree = clusterEuclidean(*c.rest, c.config.clusters);
    ASSERT_EQ(from_grid.size(), from_tree.size());
    EXPECT_GE(from_grid.size(), 3u);
    for (std::size_t i = 0; i < from_grid.size(); ++i) {
      ASSERT_EQ(from_grid[i]->size(), from_tree[i]->size()) << i;
      for (std::size_t j = 0; j < from_grid[i]->size(); ++j)
        ASSERT_EQ((*from_grid[i])[j].getVector3fMap(), (*from_tree[i])[j].getVector3fMap());
    }
    // A grid of a quarter of the pixels: points share pixels, so the tree must do it.
    Intrinsics coarse = *K;
    coarse.fx /= 4, coarse.fy /= 4, coarse.cx /= 4, coarse.cy /= 4;
    coarse.width /= 4, coarse.height /= 4;
    const auto from_coarse = clusterEuclidean(*c.rest, c.config.clusters, coarse, &on_grid);
    EXPECT_FALSE(on_grid);
    EXPECT_EQ(from_coarse.size(), from_tree.size());
  }
}

// Normals from pixel-window neighbourhoods must be the k-d tree's: with a radius (the bin
// profile) the neighbourhoods are the same sets and are summed in the same order, so the
// normals are equal bit for bit; with k nearest (the milk profile) a tie at the k-th distance
// may pick another point of the same distance, so nearly all are equal and none is far off.
TEST(Normals, PixelWindowsGiveTheTreeNormals) {
  for (const GridCase& c : gridCases()) {
    ASSERT_TRUE(c.K);
    const auto& K = c.K;
    const auto clusters = clusterEuclidean(*c.rest, c.config.clusters);
    ASSERT_FALSE(clusters.empty());
    const bool by_radius = c.config.normals.k_neighbors == 0;
    std::size_t points = 0, equal = 0;
    double worst_deg = 0;
    for (const CloudPtr& cluster : clusters) {
      const auto grid = estimateNormals(*cluster, c.config.normals, K);
      const auto tree = estimateNormals(*cluster, c.config.normals);
      ASSERT_EQ(grid->size(), tree->size());
      for (std::size_t i = 0; i < grid->size(); ++i) {
        const Eigen::Vector3f a = (*grid)[i].getNormalVector3fMap(),
                              b = (*tree)[i].getNormalVector3fMap();
        ++points;
        if (a == b || (!a.allFinite() && !b.allFinite())) {
          ++equal;
          continue;
        }
        ASSERT_TRUE(a.allFinite() && b.allFinite()) << i;
        worst_deg = std::max(worst_deg, rad2deg(std::acos(std::clamp(a.dot(b), -1.0f, 1.0f))));
      }
    }
    std::printf("%s: %zu of %zu normals equal, worst %.4f deg\n",
                by_radius ? "radius" : "k nearest", equal, points, worst_deg);
    if (by_radius) {
      EXPECT_EQ(equal, points);
      continue;
    }
    // k nearest: the distances are the tree's exactly, for every point; only which point of a
    // tie is taken may differ, and that may turn an ill-conditioned normal (few points on the
    // Kinect's depth steps), so the normals are compared by count only.
    EXPECT_GE(equal, points * 98 / 100);
    const auto k = static_cast<std::size_t>(c.config.normals.k_neighbors);
    std::size_t ties = 0;
    for (const CloudPtr& cluster : clusters) {
      const PixelGrid pixels(*cluster, *K);
      ASSERT_TRUE(pixels.ok());
      const PointIndex tree(cluster);
      std::vector<std::size_t> gi, ti(k);
      std::vector<float> gd, td(k);
      for (std::size_t i = 0; i < cluster->size(); ++i) {
        ASSERT_TRUE(pixels.nearestK(i, k, 48, gi, gd));
        const std::size_t n =
            tree.nearestK((*cluster)[i].getVector3fMap(), k, ti.data(), td.data());
        ASSERT_EQ(gd.size(), n);
        for (std::size_t j = 0; j < n; ++j) ASSERT_EQ(gd[j], td[j]) << i << " " << j;
        std::sort(gi.begin(), gi.end());
        std::sort(ti.begin(), ti.begin() + static_cast<std::ptrdiff_t>(n));
        ties += !std::equal(gi.begin(), gi.end(), ti.begin());
      }
    }
    std::printf("k nearest: %zu points took another point of a tie\n", ties);
    EXPECT_LE(ties, points / 50);
  }
}

// The ICP's nearest-point queries (PointIndex::nearestKWithin / nearestWithin on a scene patch)
// in pixel windows around the query's projection must give the k-d tree's answers: the same
// number within the radius, the same squared distances to the bit, the same points unless two
// are equally far. Queries on the surface, a little and far off it (ICP's model points, poses
// off by a few mm), and beyond the window limit or behind the camera (answered by the tree).
TEST(PointIndex, PixelWindowsGiveTheTreeNearestPoints) {
  for (const GridCase& c : gridCases()) {
    ASSERT_TRUE(c.K);
    const auto clusters = clusterEuclidean(*c.rest, c.config.clusters);
    ASSERT_GE(clusters.size(), 2u);
    std::mt19937_64 rng(3);
    std::normal_distribution<float> g(0.f, 1.f);
    std::size_t queries = 0, found = 0, answered = 0, ties = 0;
    for (std::size_t ci = 0; ci < std::min<std::size_t>(clusters.size(), 4); ++ci) {
      const CloudConstPtr cluster = clusters[ci];
      const PointIndex grid(cluster, c.K), tree(cluster);
      const PixelGrid pixels(*cluster, *c.K);
      ASSERT_TRUE(pixels.ok());
      std::uniform_int_distribution<std::size_t> pick(0, cluster->size() - 1);
      for (int q = 0; q < 1500; ++q) {
        const float spread = q % 5 == 4 ? 200.f : q % 5 == 3 ? 6.f : q % 5 == 2 ? 2.f : 0.3f;
        Eigen::Vector3f p = (*cluster)[pick(rng)].getVector3fMap();
        p += spread * Eigen::Vector3f(g(rng), g(rng), g(rng));
        if (q % 97 == 0) p.z() = -p.z();  // behind the camera
        for (const double radius : {1.5, 5.0, 10.0}) {
          for (const std::size_t k : {std::size_t{1}, std::size_t{5}}) {
            std::size_t gi[5], ti[5], pi[5], pn = 0;
            float gd[5], td[5], pd[5];
            const double r2 = radius * radius;
            const std::size_t gn = grid.nearestKWithin(p.cast<double>(), k, r2, gi, gd);
            const std::size_t tn = tree.nearestKWithin(p.cast<double>(), k, r2, ti, td);
            answered += pixels.nearestKWithin(p, k, r2, 28, pi, pd, pn) > 0;
            ++queries;
            ASSERT_EQ(gn, tn) << "query " << q << " radius " << radius << " k " << k;
            found += gn > 0;
            for (std::size_t m = 0; m < gn; ++m) {
              ASSERT_EQ(gd[m], td[m]) << m;
              const bool tie = (m > 0 && gd[m - 1] == gd[m]) || (m + 1 < gn && gd[m + 1] == gd[m]);
              ties += tie && gi[m] != ti[m];
              if (!tie) {
                EXPECT_EQ(gi[m], ti[m]);
              }
            }
            std::size_t gj = 0, tj = 0;
            double gd2 = 0, td2 = 0;
            const bool gw = grid.nearestWithin(p.cast<double>(), r2, gj, gd2);
            ASSERT_EQ(gw, tree.nearestWithin(p.cast<double>(), r2, tj, td2));
            if (gw) {
              EXPECT_EQ(gd2, td2);
              if (gn > 1 && gd[0] != gd[1]) {
                EXPECT_EQ(gj, tj);
              }
            }
          }
        }
      }
    }
    std::printf("%zu queries: %zu found something, %zu answered by the windows, %zu ties\n",
                queries, found, answered, ties);
    EXPECT_GT(found, queries / 3);            // the surface cases
    EXPECT_LT(found, queries - queries / 5);  // and the far ones, which find nothing
    EXPECT_GT(answered, queries * 3 / 4);     // the windows served most; the rest went to the tree
    EXPECT_LT(answered, queries);
    EXPECT_LT(ties, queries / 1000 + 1);
  }
}

// The coarse ICP pass's patch (icp.coarse_scene_spacing_mm: 1.4, step 2 on the 0.7 mm bin and
// 1 on the Kinect's 2 mm grid): a quarter of the region's points, each
// one of the region's with its own normal, still a grid through the halved intrinsics (distinct
// pixels), whose window searches give the k-d tree's answers over those points.
TEST(ScenePatch, CoarsePatchIsEverySecondPixelAndSearchesLikeItsTree) {
  for (const GridCase& c : gridCases()) {
    ASSERT_TRUE(c.K);
    const auto clusters = clusterEuclidean(*c.rest, c.config.clusters);
    ASSERT_FALSE(clusters.empty());
    const CloudPtr cluster = clusters[0];
    auto normals = std::make_shared<NormalCloud>();
    normals->resize(cluster->size());
    for (std::size_t i = 0; i < cluster->size(); ++i)
      normals->at(i).normal_x = static_cast<float>(i);
    const ScenePatch patch = makeScenePatch(cluster, normals, c.K);
    const ScenePatch coarse = makeCoarsePatch(patch, *c.K, 2);
    ASSERT_TRUE(coarse.cloud && coarse.normals);
    ASSERT_EQ(coarse.normals->size(), coarse.cloud->size());
    const double fraction =
        static_cast<double>(coarse.cloud->size()) / static_cast<double>(cluster->size());
    EXPECT_GT(fraction, 0.18);
    EXPECT_LT(fraction, 0.32);
    for (std::size_t j = 0; j < coarse.cloud->size(); ++j) {
      const auto i = static_cast<std::size_t>(coarse.normals->at(j).normal_x);  // its source
      ASSERT_LT(i, cluster->size());
      ASSERT_EQ(coarse.cloud->at(j).getVector3fMap(), cluster->at(i).getVector3fMap());
    }
    Intrinsics half = *c.K;
    half.fx /= 2, half.fy /= 2, half.cx /= 2, half.cy /= 2;
    half.width = (half.width + 1) / 2, half.height = (half.height + 1) / 2;
    EXPECT_TRUE(PixelGrid(*coarse.cloud, half).ok());  // no two points on one coarse pixel
    const PointIndex tree(coarse.cloud);
    std::mt19937_64 rng(5);
    std::normal_distribution<float> g(0.f, 3.f);
    std::uniform_int_distribution<std::size_t> pick(0, cluster->size() - 1);
    for (int q = 0; q < 500; ++q) {
      const Eigen::Vector3d p =
          (cluster->at(pick(rng)).getVector3fMap() + Eigen::Vector3f(g(rng), g(rng), g(rng)))
              .cast<double>();
      std::size_t gi = 0, ti = 0;
      double gd = 0, td = 0;
      const bool found = coarse.index.nearestWithin(p, 25.0, gi, gd);
      ASSERT_EQ(found, tree.nearestWithin(p, 25.0, ti, td)) << q;
      if (found) {
        EXPECT_EQ(gd, td) << q;
      }
    }
    // Step 1 is the patch itself.
    EXPECT_EQ(makeCoarsePatch(patch, *c.K, 1).cloud, patch.cloud);
    const bool bin = c.config.matcher.method == "ppf";
    EXPECT_EQ(coarseStep(*cluster, *c.K, 1.4), bin ? 2 : 1);
    EXPECT_EQ(coarseStep(*cluster, *c.K, 0.0), 1);
    EXPECT_EQ(coarseStep(Cloud(), *c.K, 1.4), 1);
  }
}

// Bins of library parts with the profile binpick part derives (app/part_profile_io.hpp), one
// part per symmetry kind, at 640x400: a continuous
// group (the ring, D-infinity) and a discrete one (the 18-tooth gear, D18, whose axis is along no
// coordinate axis of its file). Errors modulo the part's group; no accepted pose may be a wrong
// pick (5 mm / 5 deg); 85 % of the parts at least half visible are found within 1 mm / 1 deg and
// 85 % of the accepted poses are that close (the targets of 95 % and all are not yet held).
TEST(PartLibrary, BinsOfSymmetricPartsAreFoundWithTheirDerivedProfile) {
  for (const char* part : {"ring", "gear"}) {
    SCOPED_TRACE(part);
    const std::string file = data(std::string("parts/") + part + ".stl");
    const Mesh mesh = loadMesh(file);
    LocalizeConfig config = loadAppConfig(data("../../config/bin_mm.yaml")).localize;
    const PartProfile profile = makePartProfile(mesh, "mm", config);
    ASSERT_FALSE(profile.symmetry.group.trivial());
    const Model model = loadModel(file, Units::Millimetres, config);
    int visible = 0, found = 0, accepted = 0, precise = 0, wrong = 0;
    for (int i = 0; i < 4; ++i) {
      SynthConfig sc;
      sc.count = 6 + i;
      sc.seed = static_cast<std::uint64_t>(601 + i);
      sc.downscale = 3;
      const SynthScene scene = synthesizeScene(mesh, sc);
      const LocalizeResult r = localize(scene.cloud, model, config);
      std::vector<bool> hit(scene.instances.size(), false);
      for (const auto& d : r.detections) {
        ++accepted;
        bool near = false, exact = false;
        for (std::size_t k = 0; k < scene.instances.size(); ++k) {
          const auto [t, rot] = poseError(model, d.T_cam_obj, scene.instances[k].T_cam_obj);
          if (t <= 1.0 && rot <= deg2rad(1.0)) exact = hit[k] = true;
          near = near || (t <= 5.0 && rot <= deg2rad(5.0));
        }
        precise += exact;
        wrong += !near;
      }
      for (std::size_t k = 0; k < scene.instances.size(); ++k)
        if (scene.instances[k].visible_fraction >= 0.5) {
          ++visible;
          found += hit[k];
        }
    }
    EXPECT_EQ(wrong, 0);
    EXPECT_GE(found, 0.85 * visible) << found << " of " << visible;
    EXPECT_GE(precise, 0.85 * accepted) << precise << " of " << accepted;
  }
}

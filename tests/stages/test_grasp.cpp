// Grasp planning on rendered bins of boxes (sim/synth.hpp: the Zivid-like camera 1 m above the
// floor, the bin's floor and walls in the cloud): a part against a wall, a part under another, a
// grasp face down, a jaw without room for a finger, a symmetric part's least wrist turn, and the
// config errors between grasps, grippers and the bin.
#include <gtest/gtest.h>

#include <functional>

#include "cloud/mesh.hpp"
#include "core/config_io.hpp"
#include "core/pose.hpp"
#include "sim/synth.hpp"
#include "stages/grasp.hpp"
#include "stages/model.hpp"
#include "stages/symmetry.hpp"
#include "support/box_mesh.hpp"

namespace {

using namespace binpick;

using binpick::testing::box;

const Mesh kPart = box(60, 40, 20);

/// The part's model as the planner needs it: its surface and the nearest-point index.
Model model(const SymmetryGroup& symmetry = {}) {
  Model m;
  m.points = sampleSurface(kPart, 30000).points;
  m.nearest = PointIndex(m.points, 2.0);
  m.symmetry = symmetry;
  return m;
}

/// Lying flat at (x, y) on `below` mm of other parts, turned `yaw` about the vertical.
Eigen::Isometry3d flat(double x, double y, double below = 0, double yaw = 0) {
  return Eigen::Translation3d(x, y, below + 10) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
}

struct Bin {
  SynthScene scene;
  std::vector<Detection> detections;
  GraspWorld world;
};

/// Every part of `scene` (rendered with `cfg`) detected exactly, with `score` of its instance;
/// the bin's truth as the taught bin, the camera over robot x = 800 mm (the shipped cell's
/// hand-eye).
Bin detectedBin(SynthScene scene, const SynthConfig& cfg,
                const std::function<double(const SynthInstance&)>& score) {
  Bin b;
  b.scene = std::move(scene);
  for (const SynthInstance& in : b.scene.instances) {
    Detection d;
    d.T_cam_obj = in.T_cam_obj;
    d.score = score(in);
    d.accepted = true;
    b.detections.push_back(d);
  }
  GraspWorld& w = b.world;
  w.cloud = b.scene.cloud;
  w.intrinsics = b.scene.intrinsics;
  const double hx = cfg.bin.inner_length_mm / 2, hy = cfg.bin.inner_width_mm / 2;
  w.bin = truthBin(cfg.bin, b.scene.T_cam_world);
  w.bin.inside_min = Eigen::Vector3d(-hx, -hy, 700);
  w.bin.inside_max = Eigen::Vector3d(hx, hy, 1005);
  w.T_rob_cam =
      Eigen::Translation3d(800, 0, 600) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  w.R_rob_ref = w.T_rob_cam.linear();
  w.approach_mm = 100;
  return b;
}

/// The bin with the boxes at `poses` at 960x600, each detected exactly (detectedBin).
Bin render(const std::vector<Eigen::Isometry3d>& poses) {
  SynthConfig cfg;
  cfg.downscale = 2;
  cfg.noise_mm = 0.1;
  return detectedBin(renderScene(kPart, poses, cfg), cfg, [](const SynthInstance&) { return 0.9; });
}

GraspConfig cup(double x, double y, double priority = 1) {
  GraspConfig g;
  g.position_mm = {x, y, 10};  // on the top face
  g.approach = {0, 0, -1};
  g.priority = priority;
  return g;
}

/// The plan's candidate for (detection, grasp).
const GraspCandidate& find(const GraspPlan& p, int det, int grasp) {
  for (const GraspCandidate& c : p.candidates)
    if (c.detection == det && c.grasp == grasp) return c;
  throw std::runtime_error("no such candidate");
}

TEST(Grasp, APartAgainstAWallTakesTheGraspAwayFromIt) {
  // 2 mm from wall_1 (world x = +280): a cup over the centre puts the tool body (r 40 mm) into
  // the wall; a cup 20 mm further in keeps it clear.
  const Bin b = render({flat(280 - 30 - 2, 0)});
  const Model m = model();
  const std::vector<GraspConfig> grasps{cup(0, 0, 1.0), cup(-20, 0, 0.8)};
  const GraspPlan plan = planGrasps(b.detections, m, grasps, GraspPlanConfig{}, b.world, 1.0);
  EXPECT_EQ(find(plan, 0, 0).refusal, "collision: wall 1");
  ASSERT_EQ(plan.chosen(), 0) << find(plan, 0, 1).refusal;
  EXPECT_EQ(plan.candidates.front().grasp, 1);
  // the same part in the middle of the bin: the preferred grasp
  const Bin free = render({flat(0, 0)});
  const GraspPlan p2 = planGrasps(free.detections, m, grasps, GraspPlanConfig{}, free.world, 1.0);
  ASSERT_EQ(p2.chosen(), 0);
  EXPECT_EQ(p2.candidates.front().grasp, 0);
  EXPECT_NEAR(p2.candidates.front().tilt_deg, 0.0, 0.5);
}

TEST(Grasp, APartUnderAnotherWaitsUntilTheTopOneIsGone) {
  // the top part lies across the bottom one's centre
  const Bin b = render({flat(0, 0), flat(0, 0, 20, M_PI / 2)});
  const Model m = model();
  const std::vector<GraspConfig> grasps{cup(0, 0)};
  const GraspPlan plan = planGrasps(b.detections, m, grasps, GraspPlanConfig{}, b.world, 1.0);
  EXPECT_EQ(find(plan, 0, 0).refusal, "covered: part #2");  // the top one, rank 2
  ASSERT_EQ(plan.chosen(), 0);
  EXPECT_EQ(plan.candidates.front().detection, 1);
  // once the top one is picked, the bottom one is free
  const Bin after = render({flat(0, 0)});
  EXPECT_EQ(planGrasps(after.detections, m, grasps, GraspPlanConfig{}, after.world, 1.0).chosen(),
            0);
}

/// The pixel the point p_tcp of the TCP frame of `g` on detection 0 is seen at.
std::pair<int, int> pixelOf(const Bin& b, const GraspConfig& g, const Eigen::Vector3d& p_tcp) {
  const Eigen::Vector3d q = b.detections[0].T_cam_obj * graspFrame(g) * p_tcp;
  const Intrinsics& K = b.world.intrinsics;
  return {static_cast<int>(std::lround(K.fx * q.x() / q.z() + K.cx)),
          static_cast<int>(std::lround(K.fy * q.y() / q.z() + K.cy))};
}

/// Pixel (u, v) of `cloud` (b's, copied) seeing `height` mm above the face of `g` along its ray
/// (NaN: no return).
void setPixel(const Bin& b, Cloud& cloud, const GraspConfig& g, int u, int v, double height) {
  Point& pt = cloud.at(static_cast<std::size_t>(v) * cloud.width + static_cast<std::size_t>(u));
  if (std::isnan(height)) {
    pt.x = pt.y = pt.z = std::numeric_limits<float>::quiet_NaN();
    return;
  }
  const Intrinsics& K = b.world.intrinsics;
  const double z = (b.detections[0].T_cam_obj * graspFrame(g)).translation().z() - height;
  pt = Point(static_cast<float>((u - K.cx) / K.fx * z), static_cast<float>((v - K.cy) / K.fy * z),
             static_cast<float>(z));
}

TEST(Grasp, EveryPixelOfANeighbourOverTheCupsRimCounts) {
  // A neighbour's edge 10 mm over the face, just outside the cup's rim (radius 15 mm, inside
  // the 3 mm clearance), as thin as the sensor leaves an edge: a run of pixels across the
  // radius. collision_points (3) of them refuse the cup; fewer are noise.
  const Model m = model();
  const GraspConfig g = cup(0, 0);
  for (const int run : {2, 3}) {
    Bin b = render({flat(0, 0)});
    const auto [u, v] = pixelOf(b, g, {16.5, 0, 0});
    auto cloud = std::make_shared<Cloud>(*b.world.cloud);
    for (int k = 0; k < run; ++k) setPixel(b, *cloud, g, u, v - 1 + k, 10.0);
    b.world.cloud = cloud;
    const GraspPlan plan = planGrasps(b.detections, m, {g}, GraspPlanConfig{}, b.world, 1.0);
    if (run < 3)
      EXPECT_EQ(plan.chosen(), 0) << find(plan, 0, 0).refusal;
    else
      EXPECT_EQ(find(plan, 0, 0).refusal, "covered: scene");
  }
}

TEST(Grasp, ACupOverAFaceTheCameraDoesNotSeeBesideANeighbourIsRefused) {
  // No return over a third of the cup's footprint. Beside a neighbour's edge over the face (a
  // strip 10 mm up, 20-26 mm from the cup's axis: outside its column and clearance), the
  // neighbour may lie over the dark part too, its edge lost by the sensor: refused. With nothing
  // over the face around it, the dark pixels are dropouts or the part's own shadow: taken. A
  // sliver of dark pixels is taken either way.
  const Model m = model();
  const GraspConfig g = cup(0, 0);
  for (const double dark_from : {5.0, 13.0})  // mm from the cup's axis, along +x
    for (const bool neighbour : {false, true}) {
      Bin b = render({flat(0, 0)});
      auto cloud = std::make_shared<Cloud>(*b.world.cloud);
      const auto fill = [&](const Eigen::Vector3d& from, const Eigen::Vector3d& to, double h) {
        const auto [u0, v0] = pixelOf(b, g, from);
        const auto [u1, v1] = pixelOf(b, g, to);
        for (int u = std::min(u0, u1); u <= std::max(u0, u1); ++u)
          for (int v = std::min(v0, v1); v <= std::max(v0, v1); ++v)
            setPixel(b, *cloud, g, u, v, h);
      };
      fill({dark_from, -15, 0}, {15, 15, 0}, std::numeric_limits<double>::quiet_NaN());
      if (neighbour) fill({20, -15, 0}, {26, 15, 0}, 10.0);
      b.world.cloud = cloud;
      const GraspPlan plan = planGrasps(b.detections, m, {g}, GraspPlanConfig{}, b.world, 1.0);
      const std::string why = find(plan, 0, 0).refusal;
      if (dark_from > 10 || !neighbour)
        EXPECT_EQ(plan.chosen(), 0) << why << " (dark from " << dark_from << ")";
      else
        EXPECT_EQ(why.rfind("covered: face ", 0), 0u) << why;
    }
}

TEST(Grasp, AnOnlyGraspFaceDownIsNotPicked) {
  const Bin b = render({flat(0, 0)});
  GraspConfig under = cup(0, 0);
  under.position_mm = {0, 0, -10};  // the bottom face, on the floor
  under.approach = {0, 0, 1};
  const GraspPlan plan =
      planGrasps(b.detections, model(), {under}, GraspPlanConfig{}, b.world, 1.0);
  EXPECT_EQ(plan.chosen(), -1);
  EXPECT_EQ(find(plan, 0, 0).refusal, "unreachable: tilt 180 deg");
}

TEST(Grasp, AJawWithoutRoomForAFingerIsRefused) {
  // two parts side by side along y, 10 mm apart: a finger (10 mm + 3 mm clearance each side)
  // does not fit between them; across the length (x) there is room
  const Bin b = render({flat(0, 0), flat(0, 50)});
  GraspPlanConfig c;
  GripperConfig jaw;
  jaw.name = "jaw";
  jaw.kind = "jaw";
  jaw.opening_max_mm = 80;
  jaw.finger_thickness_mm = 10;
  jaw.finger_length_mm = 40;
  jaw.body = {};
  c.grippers = {jaw};
  GraspConfig across_y;
  across_y.gripper = "jaw";
  across_y.position_mm = {0, 0, 0};
  across_y.approach = {0, 0, -1};
  across_y.closing = {0, 1, 0};
  across_y.width_mm = 40;
  across_y.priority = 1.0;
  GraspConfig across_x = across_y;
  across_x.closing = {1, 0, 0};
  across_x.width_mm = 60;
  across_x.priority = 0.5;
  const GraspPlan plan = planGrasps(b.detections, model(), {across_y, across_x}, c, b.world, 1.0);
  EXPECT_EQ(find(plan, 0, 0).refusal, "collision: part #2");
  EXPECT_TRUE(find(plan, 0, 1).feasible()) << find(plan, 0, 1).refusal;
  // a grasp whose width is the part's length closes on the part itself
  GraspConfig too_narrow = across_x;
  too_narrow.width_mm = 40;
  const GraspPlan p2 = planGrasps(b.detections, model(), {too_narrow}, c, b.world, 1.0);
  EXPECT_EQ(find(p2, 0, 0).refusal, "collision: own part");
}

TEST(Grasp, ASymmetricPartIsGraspedWithTheLeastWristTurn) {
  // turned 170 deg: without its symmetry the wrist turns 170 deg; the box's D2 gives the
  // equivalent pose turned -10 deg
  const Bin b = render({flat(0, 0, 0, 170.0 * M_PI / 180.0)});
  GraspConfig g = cup(0, 0);
  g.free_turn = false;
  const GraspPlan none = planGrasps(b.detections, model(), {g}, GraspPlanConfig{}, b.world, 1.0);
  ASSERT_EQ(none.chosen(), 0);
  EXPECT_NEAR(none.candidates.front().wrist_turn_deg, 170.0, 1.0);
  SymmetryGroup d2;
  d2.order = 2;
  d2.flip = true;
  const GraspPlan sym = planGrasps(b.detections, model(d2), {g}, GraspPlanConfig{}, b.world, 1.0);
  ASSERT_EQ(sym.chosen(), 0);
  EXPECT_NEAR(sym.candidates.front().wrist_turn_deg, 10.0, 1.0);
  // a wrist that turns 90 deg at most: without the symmetry the grasp is out of its reach,
  // with it the equivalent 10 deg turn is taken
  GraspPlanConfig stiff;
  stiff.max_wrist_turn_deg = 90;
  const GraspPlan far = planGrasps(b.detections, model(), {g}, stiff, b.world, 1.0);
  EXPECT_EQ(far.chosen(), -1);
  EXPECT_EQ(find(far, 0, 0).refusal, "unreachable: wrist turn 170 deg");
  const GraspPlan near = planGrasps(b.detections, model(d2), {g}, stiff, b.world, 1.0);
  ASSERT_EQ(near.chosen(), 0);
  EXPECT_NEAR(near.candidates.front().wrist_turn_deg, 10.0, 1.0);
}

TEST(Grasp, TheWorkspaceAndTheTiltLimitRefuse) {
  const Bin b = render({flat(0, 0)});
  GraspWorld w = b.world;
  w.workspace_max = {700, 1000, 1000};  // the part lies at robot x = 800
  const GraspPlan out = planGrasps(b.detections, model(), {cup(0, 0)}, GraspPlanConfig{}, w, 1.0);
  EXPECT_EQ(find(out, 0, 0).refusal, "unreachable: workspace");
  // a side grasp (approach along the part's x): 90 deg from straight down
  GraspConfig side = cup(0, 0);
  side.position_mm = {-30, 0, 0};
  side.approach = {1, 0, 0};
  const GraspPlan tilt = planGrasps(b.detections, model(), {side}, GraspPlanConfig{}, b.world, 1.0);
  EXPECT_EQ(find(tilt, 0, 0).refusal, "unreachable: tilt 90 deg");
}

// Jaw grasps from the mesh: across the opposite faces the opening spans, the largest pair
// first; none where the opening or the faces are too small.
TEST(Grasp, JawGraspsComeFromOppositeFacesWithinTheOpening) {
  const Mesh b = box(80, 30, 50);  // widths 80 (x), 30 (y), 50 (z)
  GripperConfig jaw;
  jaw.name = "jaw";
  jaw.kind = "jaw";
  jaw.opening_max_mm = 60;
  jaw.finger_width_mm = 16;
  jaw.finger_thickness_mm = 8;
  jaw.finger_length_mm = 40;
  const std::vector<GraspConfig> both = jawGrasps(b, jaw, 8);
  ASSERT_EQ(both.size(), 2u);
  EXPECT_NEAR(both[0].width_mm, 30, 1e-6);  // faces 80 x 50 before 80 x 30
  EXPECT_NEAR(both[1].width_mm, 50, 1e-6);
  EXPECT_DOUBLE_EQ(both[0].priority, 1.0);
  for (const GraspConfig& g : both) {
    EXPECT_EQ(g.gripper, "jaw");
    EXPECT_FALSE(g.free_turn);
    EXPECT_NEAR(std::abs(g.closing.dot(g.approach)), 0.0, 1e-9);
    EXPECT_NO_THROW(check(g));
  }
  EXPECT_NEAR(std::abs(both[0].closing.y()), 1.0, 1e-9);
  jaw.opening_max_mm = 40;
  const std::vector<GraspConfig> narrow = jawGrasps(b, jaw, 8);
  ASSERT_EQ(narrow.size(), 1u);
  EXPECT_NEAR(narrow[0].width_mm, 30, 1e-6);
  jaw.opening_max_mm = 20;  // narrower than every pair
  EXPECT_TRUE(jawGrasps(b, jaw, 8).empty());
  jaw.finger_width_mm = 90;  // a pad wider than any face
  jaw.opening_max_mm = 60;
  EXPECT_TRUE(jawGrasps(b, jaw, 8).empty());
}

std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

TEST(GraspLibrary, PlannedGraspsNeverCollideInTheTruth) {
  // Three parts of the library (tests/data/parts: a 6-fold nut, a 2-fold channel, a 4-fold
  // plate), three bins each seen by the structured-light sensor model, the tool sized from the
  // part; every part given where it lies. The best feasible grasp of each part, its tool swept
  // along the approach, must hold none of the other parts' surfaces and stay inside the bin.
  for (const std::string part : {"hex_nut", "u_channel", "square_plate"}) {
    const Mesh mesh = loadMesh(data("parts/" + part + ".stl"));
    Model m;
    m.points = sampleSurface(mesh, 30000).points;
    m.nearest = PointIndex(m.points, 2.0);
    m.symmetry = findSymmetry(mesh).group;
    const GripperConfig tool = cupSizedFor(mesh);
    const std::vector<GraspConfig> grasps = cupGrasps(mesh, tool, 8);
    ASSERT_FALSE(grasps.empty()) << part;
    GraspPlanConfig config;
    config.grippers = {tool};
    const SurfaceSample sample = sampleSurface(mesh, 2000, 7);
    int planned = 0;
    for (const std::uint64_t seed : {801, 802, 803}) {
      SynthConfig sc;
      sc.count = 10;
      sc.seed = seed;
      sc.downscale = 2;
      sc.sensor.kind = "structured_light";
      const Bin b = detectedBin(synthesizeScene(mesh, sc), sc, [](const SynthInstance& in) {
        return 0.5 + 0.5 * in.visible_fraction;
      });
      const SynthScene& scene = b.scene;
      const GraspWorld& w = b.world;
      const GraspPlan plan = planGrasps(b.detections, m, grasps, config, w, 1.0);
      std::vector<bool> done(b.detections.size(), false);
      for (const GraspCandidate& c : plan.candidates) {
        const auto k = static_cast<std::size_t>(c.detection);
        if (!c.feasible() || done[k]) continue;
        done[k] = true;
        ++planned;
        std::vector<Eigen::Vector3d> others;
        for (std::size_t o = 0; o < scene.instances.size(); ++o)
          if (o != k)
            for (const Point& p : sample.points->points)
              others.push_back(scene.instances[o].T_cam_obj * Eigen::Vector3d(p.x, p.y, p.z));
        EXPECT_EQ(toolCollision(tool, grasps[static_cast<std::size_t>(c.grasp)], c.T_cam_tcp,
                                w.approach_mm, others, w.bin),
                  "")
            << part << ", bin " << seed << ", part " << k << ", grasp " << c.grasp;
      }
    }
    EXPECT_GT(planned, 6) << part;  // a third of the parts or so lie free
  }
}

TEST(Grasp, ABellowsCupSealsOnAPipesSide) {
  // The library's pipe (tests/data/parts/pipe.stl): 40 mm across, no flat face a 14 mm cup fits
  // on. Across the footprint its side falls 20 - sqrt(20^2 - 7^2) = 1.27 mm below the tangent
  // plane: a cup that seals on 1.4 mm of depth takes it there, one that seals on 1 mm does not.
  const Mesh pipe = loadMesh(data("parts/pipe.stl"));
  const Eigen::AlignedBox3f box = meshBounds(pipe);
  Eigen::Vector3d::Index longest;
  box.sizes().cast<double>().maxCoeff(&longest);
  const Eigen::Vector3d axis = Eigen::Vector3d::Unit(longest);
  const Eigen::Vector3d centre = box.center().cast<double>();
  GripperConfig cup;
  cup.cup_diameter_mm = 14;
  cup.cup_height_mm = 40;
  EXPECT_TRUE(cupGrasps(pipe, cup, 8).empty());
  cup.seal_tolerance_mm = 1.0;
  EXPECT_TRUE(cupGrasps(pipe, cup, 8).empty());
  cup.seal_tolerance_mm = 1.4;
  const std::vector<GraspConfig> grasps = cupGrasps(pipe, cup, 8);
  ASSERT_FALSE(grasps.empty());
  for (const GraspConfig& g : grasps) {
    Eigen::Vector3d radial = g.position_mm - centre;
    radial -= radial.dot(axis) * axis;
    EXPECT_NEAR(radial.norm(), 20.0, 0.5);              // on the outside of the wall
    EXPECT_GT(-g.approach.dot(radial.normalized()), 0.98);  // into the pipe, across its axis
    EXPECT_GT(g.priority, 0.0);
    EXPECT_LE(g.priority, 0.5);
  }
  for (std::size_t i = 0; i < grasps.size(); ++i)
    for (std::size_t j = i + 1; j < grasps.size(); ++j)
      EXPECT_GE((grasps[i].position_mm - grasps[j].position_mm).norm(), 14.0 - 1e-9);
}

TEST(Grasp, ACupAtMoreThanItsSealTiltToTheFaceIsRefused) {
  // A 12 mm cup taught at 10 deg and at 25 deg to the box's top face (about the box's x): the
  // face the camera sees under its footprint is tilted that much to its axis, and the seal holds
  // 20 deg (max_seal_tilt_deg).
  const Bin b = render({flat(0, 0)});
  GraspPlanConfig c;
  c.grippers.front().cup_diameter_mm = 12;
  for (const double tilt : {10.0, 25.0}) {
    GraspConfig g = cup(0, 0);
    g.approach = {0, std::sin(tilt * M_PI / 180), -std::cos(tilt * M_PI / 180)};
    const GraspPlan plan = planGrasps(b.detections, model(), {g}, c, b.world, 1.0);
    if (tilt < 20)
      EXPECT_EQ(plan.chosen(), 0) << find(plan, 0, 0).refusal;
    else
      EXPECT_EQ(find(plan, 0, 0).refusal, "unreachable: seal tilt 25 deg");
  }
}

TEST(Grasp, AToolEndCrossingAWallsTopIsACollision) {
  // A wall at x = 100 mm (normal into the bin, -x), 100 mm high over the floor z = 0. The
  // tool's 80 mm box, tilted 20 deg, has the near end's inner corner 25 mm inside the wall and
  // 10 mm below its top, the outer corner over the rim 17 mm above the top: its end's edge
  // crosses the top 2.4 mm beyond the wall. No edge along the tool axis meets the wall below
  // the top; the end's edge does.
  BinModel bin;
  bin.floor = {{0, 0, 1}, 0};
  bin.wall_1 = {{-1, 0, 0}, 100};
  bin.wall_2 = {{1, 0, 0}, 1000};
  bin.wall_3 = {{0, 1, 0}, 1000};
  bin.wall_4 = {{0, -1, 0}, 1000};
  bin.wall_height_mm = 100;
  GripperConfig g;
  g.cup_diameter_mm = 2;
  g.cup_height_mm = 1;
  g.body = {ToolSolid{}};
  g.body[0].shape = "box";
  g.body[0].size_x_mm = 80;
  g.body[0].size_y_mm = 20;
  g.body[0].x_mm = 100;
  g.body[0].z_min_mm = -60;
  g.body[0].z_max_mm = -40;
  const double a = 20 * M_PI / 180;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = Eigen::Vector3d(std::cos(a), 0, std::sin(a));
  T.linear().col(1) = Eigen::Vector3d(0, -1, 0);
  T.linear().col(2) = Eigen::Vector3d(std::sin(a), 0, -std::cos(a));
  // the near end's centre at (112.6, 0, 103.7): TCP = centre - 100 x + 40 z
  T.translation() =
      Eigen::Vector3d(112.59, 0, 103.68) - 100 * T.linear().col(0) + 40 * T.linear().col(2);
  EXPECT_EQ(toolCollision(g, GraspConfig{}, T, 0, {}, bin), "collision: wall 1");
  T.translation().x() -= 5;  // 2.6 mm clear of it
  EXPECT_EQ(toolCollision(g, GraspConfig{}, T, 0, {}, bin), "");
}

/// `m` moved by (x, y, z).
Mesh moved(Mesh m, float x, float y, float z) {
  for (auto& v : m.vertices) v += Eigen::Vector3f(x, y, z);
  return m;
}

/// An L-shaped tool body in the TCP frame: a 30 x 30 mm block from z = -100 to -10 and an arm
/// 60 mm long along +x, 20 mm wide, from z = -30 to -10 (two closed boxes, overlapping).
Mesh lBody() {
  Mesh m = moved(box(30, 30, 90), 0, 0, -55);
  const Mesh arm = moved(box(60, 20, 20), 45, 0, -20);
  const auto base = static_cast<int>(m.vertices.size());
  m.vertices.insert(m.vertices.end(), arm.vertices.begin(), arm.vertices.end());
  for (const auto& t : arm.triangles) m.triangles.push_back(t + Eigen::Vector3i::Constant(base));
  return m;
}

TEST(Grasp, AToolMeshBecomesBoxesThatCoverIt) {
  const Mesh body = lBody();
  const std::vector<ToolSolid> boxes = boxesFromMesh(body, 2.0);
  ASSERT_FALSE(boxes.empty());
  EXPECT_LE(boxes.size(), 12u);  // a block and an arm, and the cells of their edges
  const auto inAny = [&](const Eigen::Vector3d& p) {
    return std::any_of(boxes.begin(), boxes.end(), [&](const ToolSolid& b) {
      return b.shape == "box" && std::abs(p.x() - b.x_mm) <= b.size_x_mm / 2 + 1e-6 &&
             std::abs(p.y() - b.y_mm) <= b.size_y_mm / 2 + 1e-6 && p.z() >= b.z_min_mm - 1e-6 &&
             p.z() <= b.z_max_mm + 1e-6;
    });
  };
  const SurfaceSample surface = sampleSurface(body, 5000, 3);
  for (const Point& p : surface.points->points)
    ASSERT_TRUE(inAny(Eigen::Vector3d(p.x, p.y, p.z))) << p.x << " " << p.y << " " << p.z;
  EXPECT_TRUE(inAny({0, 0, -60}));    // inside the block
  EXPECT_TRUE(inAny({60, 0, -20}));   // inside the arm
  EXPECT_FALSE(inAny({0, 20, -60}));  // 5 mm beside the block
  EXPECT_FALSE(inAny({45, 0, -60}));  // under the arm: free
  EXPECT_FALSE(inAny({80, 0, -20}));  // 5 mm past the arm's end
  for (const Mesh& bad : {moved(box(10, 10, 10), 0, 0, 0), Mesh{}})
    EXPECT_THROW(boxesFromMesh(bad, 2.0), std::invalid_argument);
  // faces at a slant (a block turned 37 deg about x and 23 deg about y): its surface still lies
  // in its boxes
  Mesh slanted = box(30, 20, 40);
  const Eigen::Matrix3f turn = (Eigen::AngleAxisf(0.65f, Eigen::Vector3f::UnitX()) *
                                Eigen::AngleAxisf(0.4f, Eigen::Vector3f::UnitY()))
                                   .toRotationMatrix();
  for (auto& v : slanted.vertices) v = turn * v + Eigen::Vector3f(0, 0, -60);
  const std::vector<ToolSolid> tilted = boxesFromMesh(slanted, 2.0);
  const SurfaceSample s2 = sampleSurface(slanted, 5000, 4);
  for (const Point& p : s2.points->points)
    ASSERT_TRUE(std::any_of(tilted.begin(), tilted.end(),
                            [&](const ToolSolid& b) {
                              return std::abs(p.x - b.x_mm) <= b.size_x_mm / 2 + 1e-6 &&
                                     std::abs(p.y - b.y_mm) <= b.size_y_mm / 2 + 1e-6 &&
                                     p.z >= b.z_min_mm - 1e-6 && p.z <= b.z_max_mm + 1e-6;
                            }))
        << p.x << " " << p.y << " " << p.z;
}

TEST(Grasp, AToolBodyFromAMeshTurnsItsArmAwayFromANeighbour) {
  // A cup 10 mm tall under the L-shaped body; the neighbour lies 20 mm higher beside the part,
  // from 30 mm along +x: with the arm over it (turned 0 or 30 deg), the arm meets it; turned
  // 60 deg it clears it. A round body of the block's size turns not at all.
  const Bin b = render({flat(0, 0), flat(60, 0, 20)});
  GraspPlanConfig c;
  GripperConfig& g = c.grippers.front();
  g.cup_diameter_mm = 20;
  g.cup_height_mm = 10;
  g.body = boxesFromMesh(lBody(), 2.0);
  const GraspPlan plan = planGrasps({b.detections[0]}, model(), {cup(0, 0)}, c, b.world, 1.0);
  ASSERT_EQ(plan.chosen(), 0) << find(plan, 0, 0).refusal;
  EXPECT_GE(plan.candidates.front().wrist_turn_deg, 45.0);
  // the truth's check with the arm over the neighbour
  const Eigen::Isometry3d over = b.detections[0].T_cam_obj * graspFrame(cup(0, 0));
  const SurfaceSample n = sampleSurface(kPart, 3000, 5);
  std::vector<Eigen::Vector3d> neighbour;
  for (const Point& p : n.points->points)
    neighbour.push_back(b.detections[1].T_cam_obj * Eigen::Vector3d(p.x, p.y, p.z));
  EXPECT_EQ(toolCollision(g, cup(0, 0), over, 100, neighbour, b.world.bin), "collision: part");
  g.body = {ToolSolid{}};
  g.body[0].radius_mm = 15;
  g.body[0].z_min_mm = -100;
  g.body[0].z_max_mm = -10;
  const GraspPlan round = planGrasps({b.detections[0]}, model(), {cup(0, 0)}, c, b.world, 1.0);
  ASSERT_EQ(round.chosen(), 0) << find(round, 0, 0).refusal;
  EXPECT_NEAR(round.candidates.front().wrist_turn_deg, 0.0, 1.0);
}

/// The bin with the boxes at `poses`, each detected exactly with its score in `scores`.
Bin renderScored(const std::vector<Eigen::Isometry3d>& poses, const std::vector<double>& scores) {
  SynthConfig cfg;
  cfg.downscale = 2;
  cfg.noise_mm = 0.1;
  Bin b = detectedBin(renderScene(kPart, poses, cfg), cfg, [](const SynthInstance&) { return 0; });
  for (std::size_t i = 0; i < b.detections.size(); ++i) b.detections[i].score = scores[i];
  return b;
}

/// The detection the plan picks.
int pickOf(const GraspPlan& p) { return p.chosen() < 0 ? -1 : p.candidates.front().detection; }

TEST(Grasp, TheTopOfThePileIsTakenFirst) {
  // Part 0 on the floor, scored 0.9; part 2 on part 1, 20 mm higher, scored 0.85. By the
  // detection score alone part 0 is the pick; with the height term the higher one.
  const Bin b = renderScored({flat(-100, 0), flat(100, 0), flat(100, 0, 20)}, {0.9, 0.5, 0.85});
  GraspPlanConfig c;
  c.height_weight = 0;
  EXPECT_EQ(pickOf(planGrasps(b.detections, model(), {cup(0, 0)}, c, b.world, 1.0)), 0);
  c.height_weight = 0.25;
  const GraspPlan plan = planGrasps(b.detections, model(), {cup(0, 0)}, c, b.world, 1.0);
  EXPECT_EQ(pickOf(plan), 2);
  EXPECT_NEAR(find(plan, 2, 0).height_mm - find(plan, 0, 0).height_mm, 20.0, 1.0);
  EXPECT_EQ(find(plan, 1, 0).refusal, "covered: part #3");
}

TEST(Grasp, AGraspWithRoomToSpareScoresHigher) {
  // Part 0 (scored 0.9) has a neighbour on a stack beside it, 20 mm over its face and 25 mm
  // from the cup's axis: 10 mm from the 15 mm cup, inside the band of clearance_mm (3) +
  // clearance_score_mm (10). Part 1 (0.88) lies free. By the score alone part 0 is the pick;
  // with the room term part 1.
  const Bin b = renderScored({flat(-100, 0), flat(100, 0), flat(-100, 45), flat(-100, 45, 20)},
                             {0.9, 0.88, 0.5, 0.5});
  GraspPlanConfig c;
  c.height_weight = 0;
  const GraspPlan room = planGrasps(b.detections, model(), {cup(0, 0)}, c, b.world, 1.0);
  EXPECT_NEAR(find(room, 0, 0).room_mm, 10.0, 1.5);
  EXPECT_DOUBLE_EQ(find(room, 1, 0).room_mm, c.clearance_mm + c.clearance_score_mm);
  EXPECT_EQ(pickOf(room), 1);
  c.clearance_weight = 0;
  EXPECT_EQ(pickOf(planGrasps(b.detections, model(), {cup(0, 0)}, c, b.world, 1.0)), 0);
}

/// A plate of two cups 24 mm across, their axes 70 mm apart along the TCP's x, on a body.
GripperConfig twoCups() {
  GripperConfig g;
  g.name = "plate";
  g.cup_diameter_mm = 24;
  g.cup_height_mm = 20;
  g.cups = {{-35, 0}, {35, 0}};
  g.body = {ToolSolid{}};
  g.body[0].shape = "box";
  g.body[0].size_x_mm = 100;
  g.body[0].size_y_mm = 30;
  g.body[0].z_min_mm = -40;
  g.body[0].z_max_mm = -20;
  return g;
}

TEST(Grasp, APlateOfCupsTakesALongFaceAlongItsLength) {
  const GripperConfig plate = twoCups();
  EXPECT_EQ(cupPatternOrder(plate), 2);
  EXPECT_EQ(cupPatternOrder(GripperConfig{}), 0);  // one cup at the TCP: every turn
  GripperConfig square = plate;
  square.cups = {{30, 30}, {-30, 30}, {-30, -30}, {30, -30}};
  EXPECT_EQ(cupPatternOrder(square), 4);
  square.cups.pop_back();
  EXPECT_EQ(cupPatternOrder(square), 1);
  // From the mesh: a 120 x 40 x 20 bar takes the plate on its two large faces, along its
  // length; the 60 x 40 x 20 box, shorter than the plate, on none.
  const std::vector<GraspConfig> bar = cupGrasps(box(120, 40, 20), plate, 8);
  ASSERT_EQ(bar.size(), 2u);
  for (const GraspConfig& g : bar) {
    EXPECT_EQ(g.gripper, "plate");
    EXPECT_FALSE(g.free_turn);
    EXPECT_NEAR(std::abs(g.closing.x()), 1.0, 1e-6);
    EXPECT_NEAR(std::abs(g.approach.z()), 1.0, 1e-6);
  }
  EXPECT_TRUE(cupGrasps(kPart, plate, 8).empty());
  // Planned on the 60 x 40 box turned 170 deg, the plate along its 60 mm (cups at +-20 mm, so
  // they fit): the pattern's half turn is its own, so the wrist turns 10 deg. Across the box,
  // its cups hang over the floor: refused.
  GripperConfig short_plate = plate;
  short_plate.cup_diameter_mm = 16;
  short_plate.cups = {{-20, 0}, {20, 0}};
  GraspPlanConfig c;
  c.grippers = {short_plate};
  GraspConfig along = cup(0, 0);
  along.gripper = "plate";
  along.closing = {1, 0, 0};
  GraspConfig across = along;
  across.closing = {0, 1, 0};
  const Bin b = render({flat(0, 0, 0, 170.0 * M_PI / 180.0)});
  const GraspPlan plan = planGrasps(b.detections, model(), {along, across}, c, b.world, 1.0);
  ASSERT_TRUE(find(plan, 0, 0).feasible()) << find(plan, 0, 0).refusal;
  EXPECT_NEAR(find(plan, 0, 0).wrist_turn_deg, 10.0, 1.0);
  EXPECT_EQ(find(plan, 0, 1).refusal.rfind("covered: face ", 0), 0u) << find(plan, 0, 1).refusal;
  // a neighbour over one cup's footprint (the second's) refuses the plate, though the first is
  // free
  const Bin over = render({flat(0, 0), flat(45, 0, 20, M_PI / 2)});
  const GraspPlan p2 = planGrasps(over.detections, model(), {along}, c, over.world, 1.0);
  EXPECT_EQ(find(p2, 0, 0).refusal, "covered: part #2");
  // the truth's check sweeps every cup
  EXPECT_EQ(
      toolCollision(short_plate, along, over.detections[0].T_cam_obj * graspFrame(along), 100,
                    {over.detections[0].T_cam_obj * Eigen::Vector3d(20, 0, 15)}, over.world.bin),
      "collision: part");
}

TEST(GraspConfigErrors, NameTheKey) {
  GraspPlanConfig c;
  BinModel bin;
  const auto message = [&](const std::vector<GraspConfig>& grasps) {
    try {
      checkGrasps(grasps, c, bin);
    } catch (const KeyError& e) {
      return e.key() + ": " + e.what();
    }
    return std::string();
  };
  GraspConfig g;
  g.gripper = "jaw";
  EXPECT_EQ(message({g}).rfind("grasps[0].gripper: no gripper named 'jaw'", 0), 0u) << message({g});
  c.grippers.push_back(c.grippers.front());
  EXPECT_EQ(message({}).rfind("grippers[1].name", 0), 0u) << message({});
  c.grippers.pop_back();
  bin.floor.normal = {0, 0, -1};
  bin.floor.d = 1000;
  bin.inside_min = {-10, -10, 700};
  bin.inside_max = {10, 10, 1000};  // a 20 mm bin for a 30 mm cup
  EXPECT_EQ(message({}).rfind("grippers[0].cup_diameter_mm", 0), 0u) << message({});
  bin.inside_max = {100, 100, 1000};  // 110 mm wide: the cup fits, a plate 130 mm across does not
  c.grippers[0].cups = {{-50, 0}, {50, 0}};
  EXPECT_EQ(message({}).rfind("grippers[0].cups", 0), 0u) << message({});
  c.grippers[0].cups.clear();
  EXPECT_EQ(message({}), "");
  bin.inside_max = {10, 10, 1000};
  // a grasp away from the part
  GraspConfig far = cup(0, 0);
  far.position_mm = {0, 0, 60};
  try {
    checkGraspsOnPart({cup(0, 0), far}, model(), 2.0);
    ADD_FAILURE() << "a grasp 50 mm above the part was taken";
  } catch (const KeyError& e) {
    EXPECT_EQ(e.key(), "grasps[1].position_mm");
  }
  EXPECT_NO_THROW(checkGraspsOnPart({cup(0, 0)}, model(), 2.0));
}

TEST(GraspConfigErrors, ListsInYamlNameTheElement) {
  GraspPlanConfig c;
  try {
    applyConfig(YAML::Load("grippers:\n  - {name: a, cup_diameter_mm: -5}\n"), c, "cell.yaml");
    ADD_FAILURE() << "a negative cup was taken";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'grippers[0].cup_diameter_mm'"), std::string::npos)
        << e.what();
  }
  try {
    applyConfig(YAML::Load("grippers:\n  - {name: a, body: [{z_min_mm: -10, z_max_mm: -20}]}\n"), c,
                "cell.yaml");
    ADD_FAILURE() << "a solid upside down was taken";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'grippers[0].body[0].z_min_mm'"), std::string::npos)
        << e.what();
  }
  try {
    applyConfig(YAML::Load("grippers:\n  - {name: a, cup_diameter_mm: 20, cups: [{x_mm: -5}, "
                           "{x_mm: 5}]}\n"),
                c, "cell.yaml");
    ADD_FAILURE() << "two overlapping cups were taken";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'grippers[0].cups[1]'"), std::string::npos) << e.what();
  }
  applyConfig(YAML::Load("grippers:\n  - {name: a}\n  - {name: b, kind: jaw}\n"), c, "cell.yaml");
  ASSERT_EQ(c.grippers.size(), 2u);
  EXPECT_EQ(c.grippers[1].kind, "jaw");
  EXPECT_EQ(c.grippers[1].body.size(), 1u);  // the element's default
}

}  // namespace

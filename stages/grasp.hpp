#pragma once
/// \file grasp.hpp
/// Grasp planning: for every accepted detection and every grasp of the part, is the grasp
/// reachable (workspace, approach tilt), does the tool collide along its whole approach with the
/// taught bin or with scene points that are not the target's own, is the grasp face covered; and
/// which of the feasible grasps is the pick. The tool is a set of solids (cylinders and boxes) in
/// the TCP frame, whose z axis is the approach direction, into the part (a Yaskawa tool frame:
/// z out of the flange); the tool lies at z <= 0. Its sweep along the approach is the same solid
/// lengthened by the approach distance towards the flange.
///
/// Conventions: millimetres and radians inside, degrees in the config; T_a_b maps points of
/// frame b into frame a.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "cloud/types.hpp"
#include "core/describe.hpp"
#include "stages/bin.hpp"
#include "stages/detection.hpp"
#include "stages/symmetry.hpp"

namespace binpick {

struct Model;

/// One solid of a tool body in the TCP frame: a cylinder about the TCP's z axis shifted by
/// (x_mm, y_mm), or a box with its edges along the TCP axes centred there, from z_min_mm to
/// z_max_mm along z (negative: towards the flange).
struct ToolSolid {
  std::string shape = "cylinder";
  double radius_mm = 40;
  double size_x_mm = 80;
  double size_y_mm = 80;
  double x_mm = 0;
  double y_mm = 0;
  double z_min_mm = -250;
  double z_max_mm = -30;
};
template <class V>
void describe(V& v, ToolSolid& c) {
  BINPICK_KEY(v, c, shape, "", OneOf{"cylinder", "box"}, "cylinder about z, or a box");
  BINPICK_KEY(v, c, radius_mm, "mm", Range{0.1, 1000}, "cylinder radius");
  BINPICK_KEY(v, c, size_x_mm, "mm", Range{0.1, 2000}, "box size along the TCP's x");
  BINPICK_KEY(v, c, size_y_mm, "mm", Range{0.1, 2000}, "box size along the TCP's y");
  BINPICK_KEY(v, c, x_mm, "mm", Range{-1000, 1000}, "centre's offset from the TCP's axis, x");
  BINPICK_KEY(v, c, y_mm, "mm", Range{-1000, 1000}, "centre's offset from the TCP's axis, y");
  BINPICK_KEY(v, c, z_min_mm, "mm", Range{-3000, 0},
              "end towards the flange (negative: behind the TCP)");
  BINPICK_KEY(v, c, z_max_mm, "mm", Range{-3000, 0}, "end towards the part (0: at the TCP)");
}
/// z_min_mm below z_max_mm.
void check(const ToolSolid& c);

/// One cup of several on a plate: its axis's offset from the TCP, across the approach.
struct CupOffset {
  double x_mm = 0;
  double y_mm = 0;
};
template <class V>
void describe(V& v, CupOffset& c) {
  BINPICK_KEY(v, c, x_mm, "mm", Range{-1000, 1000}, "the cup's axis from the TCP, along x");
  BINPICK_KEY(v, c, y_mm, "mm", Range{-1000, 1000}, "the cup's axis from the TCP, along y");
}

/// A gripper: a vacuum cup (its lip at the TCP, the cup and bellows up to cup_height_mm behind
/// it), several such cups on a plate (`cups`: their axes' offsets from the TCP, all lips in the
/// TCP's z = 0 plane, all on one face), or a parallel jaw (two fingers closing along the TCP's
/// x, their tips at the TCP's z = 0, their palm finger_length_mm behind), and the rest of the
/// tool (a plate, the body) as solids. The flange is T_flange_tcp away (tcp_xyz_mm,
/// tcp_rxyz_deg, R = Rz*Ry*Rx as the robot writes a tool).
struct GripperConfig {
  std::string name = "cup";
  std::string kind = "vacuum";
  double cup_diameter_mm = 30;
  double cup_height_mm = 30;
  double max_seal_tilt_deg = 20;
  double seal_tolerance_mm = 0;
  double opening_min_mm = 0;
  double opening_max_mm = 80;
  double finger_width_mm = 20;
  double finger_thickness_mm = 10;
  double finger_length_mm = 50;
  std::vector<CupOffset> cups;
  std::string body_mesh;
  double body_mesh_cell_mm = 2;
  Eigen::Vector3d tcp_xyz_mm{0, 0, 150};
  Eigen::Vector3d tcp_rxyz_deg{0, 0, 0};
  std::vector<ToolSolid> body{ToolSolid{}};
};
template <class V>
void describe(V& v, GripperConfig& c) {
  BINPICK_KEY(v, c, name, "", Any{} /* any name; grasps refer to it */,
              "the name grasps give in part.grasps[].gripper");
  BINPICK_KEY(v, c, kind, "", OneOf{"vacuum", "jaw"}, "vacuum cup or parallel jaw");
  BINPICK_KEY(v, c, cup_diameter_mm, "mm", Range{1, 500}, "vacuum: the cup's outer diameter");
  BINPICK_KEY(v, c, cup_height_mm, "mm", Range{1, 1000},
              "vacuum: lip to the cup's mount (bellows and stroke)");
  BINPICK_KEY(v, c, max_seal_tilt_deg, "deg", Range{0, 60},
              "vacuum: the largest angle between the cup's axis and the face it seals on");
  BINPICK_KEY(v, c, seal_tolerance_mm, "mm", Range{0, 100},
              "vacuum: the largest depth of a curved face under the cup's footprint that its lip "
              "(a bellows) still seals on; grasp generation only (0: flat faces only)");
  BINPICK_KEY(v, c, opening_min_mm, "mm", Range{0, 1000}, "jaw: the narrowest opening");
  BINPICK_KEY(v, c, opening_max_mm, "mm", Range{0.1, 1000}, "jaw: the widest opening");
  BINPICK_KEY(v, c, finger_width_mm, "mm", Range{0.1, 500}, "jaw: a finger's size along y");
  BINPICK_KEY(v, c, finger_thickness_mm, "mm", Range{0.1, 500},
              "jaw: a finger's size along the closing axis x");
  BINPICK_KEY(v, c, finger_length_mm, "mm", Range{0.1, 1000}, "jaw: tips to the palm");
  BINPICK_LIST(v, c, cups,
               "vacuum: several cups on a plate, each cup_diameter_mm across, their lips on one "
               "face; the grasp turns only by the pattern's own symmetry (empty: one cup at the "
               "TCP)");
  BINPICK_KEY(v, c, tcp_xyz_mm, "mm", Range{-2000, 2000}, "the TCP in the flange frame");
  BINPICK_KEY(v, c, tcp_rxyz_deg, "deg", Range{-360, 360},
              "the TCP's orientation in the flange frame (R = Rz*Ry*Rx)");
  BINPICK_LIST(v, c, body, "the tool body behind the cup or the fingers' palm, as solids");
  BINPICK_KEY(v, c, body_mesh, "", Path{Path::File, Path::Optional},
              "the tool body's mesh (STL/PLY, mm, in the flange frame), added to body as boxes "
              "when the config is loaded (boxesFromMesh; none: body only)");
  BINPICK_KEY(v, c, body_mesh_cell_mm, "mm", Range{0.5, 50},
              "body_mesh: the boxes' grid; the body grows by up to this much across the approach");
}
/// opening_min_mm not above opening_max_mm; no two cups of a plate overlapping; cups only on a
/// vacuum gripper.
void check(const GripperConfig& c);

/// A tool body's mesh (TCP frame, mm) as boxes for GripperConfig::body, covering it: on a grid
/// of `cell_mm` across the TCP's z axis, each cell's column from the least to the greatest z of
/// the mesh's surface over the cell (its vertices, points along its edges half a cell apart,
/// the grid's corners under its triangles), rounded out to a cell; cells with the same column
/// merged into boxes along x, then along y. A hollow the z axis sees through stays free; a
/// concavity across z is filled. Throws std::invalid_argument when the mesh is empty, reaches
/// past the TCP (z > 0: the body lies behind it) or needs more than a million cells.
std::vector<ToolSolid> boxesFromMesh(const Mesh& mesh_tcp, double cell_mm);

/// T_flange_tcp of a gripper (tcp_xyz_mm, tcp_rxyz_deg with R = Rz*Ry*Rx).
Eigen::Isometry3d flangeToTcp(const GripperConfig& g);

/// The cups' axes in the TCP frame (x, y): `cups`, or one cup at the TCP when it is empty.
std::vector<Eigen::Vector2d> cupCentres(const GripperConfig& g);

/// How many turns about the approach (through the TCP) map the cup pattern onto itself (within
/// 0.1 mm): 1 for a pattern with no symmetry, 2 for two cups either side of the TCP, n for n cups
/// evenly on a circle about it; 0 for one cup at the TCP (every turn).
int cupPatternOrder(const GripperConfig& g);

/// One grasp on the part, in the part's (model) frame: the TCP's position, the approach
/// direction (into the part; for a cup, against the face's outward normal), for a jaw the axis
/// the fingers close along and the part's width there; the gripper it is for; whether any turn
/// about the approach works (a cup on a face larger than its footprint); its priority.
struct GraspConfig {
  std::string gripper = "cup";
  Eigen::Vector3d position_mm{0, 0, 0};
  Eigen::Vector3d approach{0, 0, -1};
  Eigen::Vector3d closing{1, 0, 0};
  double width_mm = 0;
  bool free_turn = true;
  double priority = 1;
};
template <class V>
void describe(V& v, GraspConfig& c) {
  BINPICK_KEY(v, c, gripper, "", Any{} /* a name of grasp.grippers[] */,
              "the gripper (grasp.grippers[].name) this grasp is for");
  BINPICK_KEY(v, c, position_mm, "mm", Range{-5000, 5000}, "the TCP, part frame");
  BINPICK_KEY(v, c, approach, "", Range{-1, 1},
              "approach direction, part frame (unit, into the part)");
  BINPICK_KEY(v, c, closing, "", Range{-1, 1},
              "jaw: the closing axis; a plate of cups: the plate's x axis (part frame, "
              "perpendicular to approach)");
  BINPICK_KEY(v, c, width_mm, "mm", Range{0, 2000}, "jaw: the part's width between the fingers");
  BINPICK_KEY(v, c, free_turn, "", Any{},
              "any turn about the approach works (one cup; a plate of cups turns only by its "
              "pattern's symmetry)");
  BINPICK_KEY(v, c, priority, "", Range{0, 1}, "preference among grasps that are all feasible");
}
/// approach is a unit vector; for a jaw, closing is a unit vector perpendicular to it.
void check(const GraspConfig& c);

/// How grasps are checked and chosen.
struct GraspPlanConfig {
  double max_tilt_deg = 45;
  double max_wrist_turn_deg = 180;
  double clearance_mm = 3;
  int collision_points = 3;
  double min_face_seen = 0.8;
  int turn_steps = 12;
  double own_tolerance_mm = 0;
  double clearance_score_mm = 10;
  double clearance_weight = 0.25;
  double height_weight = 0.25;
  std::vector<GripperConfig> grippers{GripperConfig{}};
};
template <class V>
void describe(V& v, GraspPlanConfig& c) {
  BINPICK_KEY(v, c, max_tilt_deg, "deg", Range{0, 180},
              "the largest angle between the approach and straight down (robot -z)");
  BINPICK_KEY(v, c, max_wrist_turn_deg, "deg", Range{0, 180},
              "the largest turn of the tool from the taught reference orientation (the wrist's "
              "range, or a hose that must not wind up); 180: any, the least of the equivalent "
              "grasps is taken");
  BINPICK_KEY(v, c, clearance_mm, "mm", Range{0, 100},
              "the tool keeps this far from the bin and from every point not the target's");
  BINPICK_KEY(v, c, collision_points, "", Range{1, 100000},
              "scene points inside the tool that make a collision (fewer: noise)");
  // A cup seals on its whole footprint: where the camera has no return there, a neighbour's
  // edge (lost to its shadow or mixed pixels) may lie over the face. Dropouts on the face pass.
  BINPICK_KEY(v, c, min_face_seen, "", Range{0, 1},
              "vacuum: the least fraction of the cup's footprint on which the camera sees the "
              "grasp face (0: not checked)");
  BINPICK_KEY(v, c, turn_steps, "", Range{1, 360},
              "turns tried about the approach of a free-turn grasp or a continuous symmetry");
  BINPICK_KEY(v, c, own_tolerance_mm, "mm", Range{0, 100},
              "a scene point this close to the target's posed model is its own (0: 3 x "
              "verify.inlier_mm)");
  // Score terms (planGrasps): a pick with room to spare is the safer one when the pose or the
  // robot is a millimetre off, and the top of the pile is taken first (a lower part's pick
  // disturbs the parts over and beside it, and the next frame sees it better).
  BINPICK_KEY(v, c, clearance_score_mm, "mm", Range{0, 1000},
              "free room beyond clearance_mm, up to this much, raises a grasp's score (the "
              "tool's least distance to a foreign point or a wall; 0: not scored)");
  BINPICK_KEY(v, c, clearance_weight, "", Range{0, 1},
              "the score of a grasp with no room beyond clearance_mm, relative to one with "
              "clearance_score_mm of it, is 1 - this");
  BINPICK_KEY(v, c, height_weight, "", Range{0, 1},
              "the score of the frame's lowest feasible grasp, relative to its highest (height "
              "over the taught floor, else the robot's z), is 1 - this");
  BINPICK_LIST(v, c, grippers, "the grippers the cell has (a tool changer may hold several)");
}

/// The world of one frame, as the planner needs it: the organized scene in the camera frame, its
/// intrinsics, the bin, the camera in the robot base and the robot's workspace box there, the
/// taught tool orientation (the least wrist turn is counted from it) and the approach distance.
struct GraspWorld {
  CloudConstPtr cloud;
  Intrinsics intrinsics;
  BinModel bin;
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d R_rob_ref = Eigen::Matrix3d::Identity();
  Eigen::Vector3d workspace_min{-1e9, -1e9, -1e9};
  Eigen::Vector3d workspace_max{1e9, 1e9, 1e9};
  double approach_mm = 100;
};

/// One grasp of one detection, checked.
struct GraspCandidate {
  int detection = -1;  ///< index into the detections given
  int grasp = -1;      ///< index into the grasps given
  Eigen::Isometry3d T_cam_tcp = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_rob_tcp = Eigen::Isometry3d::Identity();
  double tilt_deg = 0;        ///< approach vs straight down
  double wrist_turn_deg = 0;  ///< from the taught tool orientation
  /// The tool's least distance to a foreign scene point or a wall over its whole approach, up
  /// to clearance_mm + clearance_score_mm (feasible candidates).
  double room_mm = 0;
  double height_mm = 0;  ///< the TCP over the taught floor (else the robot's z)
  double score = 0;
  /// "" when feasible, else why not: "unreachable: tilt 52 deg", "unreachable: workspace",
  /// "unreachable: wrist turn 150 deg" (the least turn of its equivalents), "unreachable: seal
  /// tilt 25 deg" (a cup's axis against the face the camera sees under it),
  /// "unreachable: opening 95 mm", "collision: wall 2", "collision: floor", "collision: part #3"
  /// (the detection of rank 3, counted from 1 as the tools' tables and pictures do),
  /// "collision: scene", "covered: part #3", "covered: scene",
  /// "collision: own part" (a jaw that would close on the part's own surface).
  std::string refusal;
  bool feasible() const { return refusal.empty(); }
};

/// Every (detection, grasp) pair, the feasible ones first by score, the refused ones after.
struct GraspPlan {
  std::vector<GraspCandidate> candidates;
  /// The pick: the first candidate when it is feasible, else -1 (nothing pickable).
  int chosen() const { return !candidates.empty() && candidates.front().feasible() ? 0 : -1; }
};

/// The truth's check of a pick (the simulated robot's): "" when the tool of `gripper` at
/// `grasp`, posed at T_cam_tcp and swept `approach_mm` along its approach, holds none of
/// `obstacles` (camera frame: the other parts' surfaces) and stays inside the bin's planes; else
/// "collision: part", "collision: floor" or "collision: wall k". No clearance: the truth.
std::string toolCollision(const GripperConfig& gripper, const GraspConfig& grasp,
                          const Eigen::Isometry3d& T_cam_tcp, double approach_mm,
                          const std::vector<Eigen::Vector3d>& obstacles, const BinModel& bin);

/// A vacuum tool sized from the part (measurePart), of the slim kind bin picking uses to reach
/// between parts: a cup a quarter of the part's diameter (its bounding-box diagonal) across,
/// smaller by steps of a fifth (down to a sixteenth of the diameter) until a flat face of the
/// part takes it (cupGrasps), or for a part with none, a curved one; a bellows cup that seals on
/// a tenth of its diameter's depth (seal_tolerance_mm); an extension (cup_height_mm) of three quarters of the diameter; a
/// body of a third of the diameter in radius from there to four diameters behind the TCP. What
/// `binpick demo`, the grasp benchmark and the tests give a part when no tool is configured; a
/// cell configures its own.
GripperConfig cupSizedFor(const Mesh& mesh);

/// Cup grasps generated from the part's mesh (for a plate of cups, the flat faces that hold all
/// of its cups' footprints at one of 24 steps of the turns the pattern's symmetry leaves, that
/// turn fixed in the grasp's closing; no curved faces): its flat faces
/// (coplanar triangles, normals within 0.5 deg, offsets within 0.05 mm) on which the cup's whole
/// footprint (its diameter) lies, the TCP at the point of the face nearest its centroid where it
/// does, the approach against the face's normal, and no surface of the part itself in the cup's
/// column (cup_height_mm above the face). At most `max_grasps`, the largest faces first; priority =
/// face area / largest area. With the cup's seal_tolerance_mm, gently curved faces too, after the
/// flat ones: points of a sample of the surface where the whole footprint (3 rings of 16 points)
/// has the surface under it within the tolerance of the tangent plane and facing the cup, and no
/// surface in the column; the flattest first, a cup diameter apart, priority 0.5 x (1 - depth /
/// tolerance) (below every flat face half as large as the largest).
std::vector<GraspConfig> cupGrasps(const Mesh& mesh, const GripperConfig& cup,
                                   std::size_t max_grasps);

/// Jaw grasps generated from the part's mesh: pairs of opposite flat faces (normals within
/// 2 deg of opposite) whose distance is within the jaw's opening, closing across them at a point
/// of the mid-plane whose projections lie on both faces; the approach, one of 8 directions in
/// the mid-plane, such that both finger pads (finger_width_mm wide) lie on both faces and no
/// surface of the part is where a finger goes. One grasp per face pair, at most `max_grasps`,
/// the largest pairs (by the smaller face) first; priority = that area / the largest's.
std::vector<GraspConfig> jawGrasps(const Mesh& mesh, const GripperConfig& jaw,
                                   std::size_t max_grasps);

/// T_obj_tcp of a grasp: origin at position_mm, z along approach, x along closing (made
/// perpendicular; for a cup whose closing is parallel to the approach, any perpendicular).
Eigen::Isometry3d graspFrame(const GraspConfig& g);

/// Plans the grasps of `detections` (accepted, the best first) of `model` in `world`. For each
/// detection and grasp it tries the part's symmetric equivalents and, for a free turn, turns about
/// the approach (a plate of cups: by its pattern's symmetry), in order of the least wrist turn,
/// and keeps the first that is reachable and free of collisions (or, when none is, the least
/// turned one with its reason). The score of a feasible grasp: priority x detection score x
/// (1 - 0.5 tilt / max_tilt) (a steep approach is the less certain one) x (1 - clearance_weight
/// x (1 - room)) x (1 - height_weight x (1 - height)), room the fraction of clearance_score_mm
/// free beyond clearance_mm, height the grasp's place between the frame's lowest (0) and
/// highest (1) feasible grasp; ties go to the higher part. `grippers` must name every grasp's
/// gripper (check before: checkGrasps).
GraspPlan planGrasps(const std::vector<Detection>& detections, const Model& model,
                     const std::vector<GraspConfig>& grasps, const GraspPlanConfig& config,
                     const GraspWorld& world, double verify_inlier_mm);

/// Config errors between the grasps, the grippers and the bin: a grasp for a gripper that is not
/// configured, a gripper wider than the taught bin, two grippers of one name. Throws KeyError
/// naming the key relative to its section ("grasps[2].gripper", "grippers[0].cup_diameter_mm").
void checkGrasps(const std::vector<GraspConfig>& grasps, const GraspPlanConfig& config,
                 const BinModel& bin);

/// A grasp outside the part: its TCP farther than `tolerance_mm` from the model's surface.
/// Throws KeyError naming "grasps[i].position_mm".
void checkGraspsOnPart(const std::vector<GraspConfig>& grasps, const Model& model,
                       double tolerance_mm);

}  // namespace binpick

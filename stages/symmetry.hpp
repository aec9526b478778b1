#pragma once
/// \file symmetry.hpp
/// A part's rotational symmetry: the proper rotations that map its surface onto itself, found
/// from its mesh, and what follows from it for poses: two poses that differ by such a rotation
/// put the part's surface in the same place, so they are one detection, their error is measured
/// modulo the group, and the pose reported is a fixed representative of the class.
///
/// The groups a rigid part can have and binpick represents (Hinterstoisser et al. 2012 and
/// Hodan et al. 2016 for the evaluation side):
///   C1  no symmetry (order 1, no flip)            the L-bracket, a smooth cover
///   Cn  n-fold about an axis (order n)            a flange with n holes and a hub on one side
///   Dn  Cn and n 2-fold axes across it (flip)     a hex nut (D6), a square plate (D4), a gear
///   C∞  every turn about an axis (order 0)        a stepped shaft, a flanged bushing
///   D∞  C∞ and a turn-over (order 0, flip)        a ring, a washer, a pipe, a rod
/// The polyhedral groups (a cube's, an icosahedron's) are not represented: findSymmetry says so.

#include <Eigen/Geometry>

#include <string>
#include <utility>
#include <vector>

#include "cloud/types.hpp"
#include "core/describe.hpp"

namespace binpick {

/// The group, in the model frame. Every element fixes `center` (a rotation's axis passes
/// through it); the elements are the turns about `axis` by multiples of 2 pi / order (any turn
/// when order is 0), and, with `flip`, each of those followed by the half turn about
/// `flip_axis`. For order n the other 2-fold axes lie at multiples of pi / n about `axis`.
struct SymmetryGroup {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();       ///< unit
  int order = 1;                                         ///< 0: continuous; n >= 1
  bool flip = false;
  Eigen::Vector3d flip_axis = Eigen::Vector3d::UnitX();  ///< unit, perpendicular to axis

  bool trivial() const { return order == 1 && !flip; }
  bool continuous() const { return order == 0; }
  /// Elements of a finite group: order (x 2 with flip) rigid motions of the model frame,
  /// identity first. For a continuous group, `steps` turns per branch (evenly spaced).
  std::vector<Eigen::Isometry3d> elements(int steps = 36) const;
  /// "none", "C6", "D6", "Cinf about [0 0 1]" and the like, for logs and reports.
  std::string name() const;
};

/// The model.symmetry_group keys: the group written in a part profile (binpick part), read when
/// model.symmetry is "group".
struct SymmetryKeys {
  Eigen::Vector3d axis{0, 0, 1};
  Eigen::Vector3d center{0, 0, 0};
  int order = 1;
  bool flip = false;
  Eigen::Vector3d flip_axis{1, 0, 0};
};
template <class V>
void describe(V& v, SymmetryKeys& c) {
  BINPICK_KEY(v, c, axis, "", Range{-1, 1},
              "the main symmetry axis in the model frame (normalised when read)");
  BINPICK_KEY(v, c, center, "mm", Range{-1e4, 1e4},
              "a point on the axis, model frame: the point every symmetry fixes (the centroid)");
  BINPICK_KEY(v, c, order, "", Range{0, 360},
              "0: the part looks the same at every turn about the axis; n: at every 1/n turn; "
              "1: at no turn about it");
  BINPICK_KEY(v, c, flip, "", Any{},
              "the part also looks the same turned over: a half turn about flip_axis");
  BINPICK_KEY(v, c, flip_axis, "", Range{-1, 1},
              "an axis of that half turn, perpendicular to axis (made so when read)");
}
/// Axis and flip_axis not zero, and not parallel when flip is set.
void check(const SymmetryKeys& c);

/// The group the keys describe: axes normalised, flip_axis made perpendicular to axis.
SymmetryGroup symmetryFromKeys(const SymmetryKeys& keys);
/// The keys that describe `g` (for writing a profile).
SymmetryKeys keysFromSymmetry(const SymmetryGroup& g);

/// Pose error modulo the group: (distance of the two images of the group's centre in mm, the
/// least rotation angle in rad between `a` and any pose equivalent to `b`). For a continuous
/// group that angle is the one between the two images of the axis (the turn about it is free),
/// or its supplement with a flip, whichever is smaller.
std::pair<double, double> poseError(const SymmetryGroup& g, const Eigen::Isometry3d& a,
                                    const Eigen::Isometry3d& b);

/// The pose equivalent to `T_cam_obj` (T_cam_obj times an element) whose composed rotation
/// R_target^T * R(T_cam_obj * element) * R_obj_frame turns least (largest trace): with
/// R_target and R_obj_frame identity, the representative binpick reports (the equivalent pose
/// whose model axes lie closest to the camera's); with a tool frame on the part and the tool's
/// current orientation, the pick that turns the wrist least. Continuous groups in closed form
/// (the turn about the axis that maximises the trace), finite ones by trying every element.
Eigen::Isometry3d nearestEquivalent(const SymmetryGroup& g, const Eigen::Isometry3d& T_cam_obj,
                                    const Eigen::Matrix3d& R_target = Eigen::Matrix3d::Identity(),
                                    const Eigen::Matrix3d& R_obj_frame =
                                        Eigen::Matrix3d::Identity());

/// How findSymmetry tests a candidate rotation: it maps an even sample of the surface and asks
/// of each mapped point whether the surface is there, facing the same way.
struct SymmetrySearchConfig {
  /// A mapped point lies on the surface when within this of a surface point's tangent plane
  /// (and within two reference spacings of it). 0: max(0.1 mm, 0.002 x diameter), the chord
  /// tolerance of a CAD export at its finest or relative to the part: a faceted circle turned
  /// by a fraction of a facet deviates by its sag, which must not break a continuous symmetry.
  double tolerance_mm = 0;
  /// At most this fraction of the mapped sample may miss: a feature smaller than this (a hole
  /// off centre, a notch) breaks the symmetry; one below it is not seen by a camera either.
  double max_miss_fraction = 0.005;
  /// A turn that holds with at most this fraction missing is a near symmetry (a plate whose one
  /// hole is off centre): the localization tries each detection turned by it as well.
  double near_miss_fraction = 0.05;
  int max_order = 72;             ///< n-fold tested up to this n
  int test_points = 3000;         ///< points mapped per candidate
  int reference_points = 150000;  ///< points of the surface they are looked up in
  /// Two principal moments closer than this fraction of the largest are taken as equal (a
  /// rotation of order 3 or more makes the two moments across its axis equal).
  double equal_moments = 0.02;
};

struct SymmetryFound {
  SymmetryGroup group;
  /// A larger group that holds but for a small feature (near_miss_fraction), trivial when none:
  /// its turns beyond `group` are the poses a camera can mistake the part for.
  SymmetryGroup near;
  double deviation_mm = 0;   ///< the worst candidate kept: 99th percentile of its misses
  bool complete = true;      ///< false: all three principal moments equal (see note)
  std::string note;          ///< how it was found, for the profile's comment
};

/// The proper rotation group of a closed mesh (model frame, mm). The candidate axes follow from
/// the surface's second moments (a symmetry maps the inertia ellipsoid onto itself, so its axis
/// is a principal axis, or any axis of a plane of equal moments): with two equal moments the
/// third axis is tested for every turn (three turns at irrational fractions), else for n-fold
/// turns from max_order down, and the axes across it for half turns; with three distinct
/// moments each principal axis is tested for a half turn. With three equal moments (a cube, a
/// sphere) only the principal axes are tested and `complete` is false. Throws
/// std::invalid_argument for an empty mesh or one without area.
SymmetryFound findSymmetry(const Mesh& mesh, const SymmetrySearchConfig& config = {});

/// The turns a camera may mistake a part for from some side, beyond its own symmetry: the
/// near symmetry's turns (a hole off centre), and the half turns about the surface's principal
/// axes through its centroid (a part seen from a face whose outline is symmetric, such as a
/// domed cover from below). Those that `symmetry` already makes equivalent are left out.
std::vector<Eigen::Isometry3d> twinTurns(const Mesh& mesh, const SymmetryGroup& symmetry,
                                         const SymmetryGroup& near);

/// Area-weighted centroid and second-moment tensor (about that centroid, per unit area) of a
/// mesh's surface, exact per triangle: E[x x^T] over a triangle is (sum v v^T + s s^T) / 12 with
/// s the sum of its vertices.
std::pair<Eigen::Vector3d, Eigen::Matrix3d> surfaceMoments(const Mesh& mesh);

}  // namespace binpick

#pragma once
/// \file model.hpp
/// A part model prepared once and reused for every scene: dense surface points with normals,
/// a kd-tree for ICP, a subsample for verification, keypoints, SHOT descriptors and their index.

#include "stages/features.hpp"
#include "stages/point_index.hpp"
#include "stages/matching.hpp"
#include "stages/ppf.hpp"
#include "stages/symmetry.hpp"

#include <pcl/search/kdtree.h>

#include <optional>
#include <string>

#include "core/describe.hpp"

namespace binpick {

struct ModelConfig {
  double sample_spacing_mm = 1.0;
  int max_samples = 200000;
  double verify_spacing_mm = 2.0;
  std::string symmetry = "none";
  SymmetryKeys symmetry_group;
  SymmetryKeys near_symmetry_group;
  int views = 40;
  double view_cell_mm = 1.0;
  double polish_spacing_mm = 0.5;
  double polish_edge_band_mm = 0;
  double polish_interior_spacing_mm = 1.0;
};
template <class V>
void describe(V& v, ModelConfig& c) {
  BINPICK_KEY(v, c, sample_spacing_mm, "mm", Range{0.01, 100},
              "mesh models: surface sampling spacing");
  BINPICK_KEY(v, c, max_samples, "", Range{1, 1e8},
              "mesh models: at most this many surface samples");
  BINPICK_KEY(v, c, verify_spacing_mm, "mm", Range{0.01, 100},
              "voxel size of the verification subsample");
  BINPICK_KEY(v, c, symmetry, "", OneOf{"none", "axial_z", "auto", "group"},
              "the part's rotational symmetry: \"none\"; \"axial_z\" (every turn about the "
              "model's z axis through its origin); \"auto\" (found from the mesh when the model "
              "is prepared, stages/symmetry.hpp); \"group\" (as symmetry_group gives it, which "
              "binpick part writes)");
  BINPICK_SECTION(v, c, symmetry_group, "the symmetry group when symmetry is \"group\"");
  BINPICK_SECTION(v, c, near_symmetry_group,
                  "turns under which the part looks the same but for a small feature (a hole off "
                  "centre; binpick part finds them): each accepted pose is tried turned by them "
                  "too, and kept only when it explains the scene clearly better; order 1 and no "
                  "flip: none");
  BINPICK_KEY(v, c, views, "", Range{0, 1000},
              "mesh models: SHOT computed on this many simulated views (0: whole surface)");
  BINPICK_KEY(v, c, view_cell_mm, "mm", Range{0.01, 100},
              "mesh models: z-buffer cell size of a simulated view");
  BINPICK_KEY(
      v, c, polish_spacing_mm, "mm", Range{0, 100},
      "mesh models: the polish's point-to-point pass uses a second, denser and even surface sample "
      "(one point per voxel of this size; when below sample_spacing_mm and the polish runs): the "
      "position in the plane of a face seen head on rests on the model points at its edges, which "
      "the sparse random sample leaves ragged; 0: the model points");
  BINPICK_KEY(
      v, c, polish_edge_band_mm, "mm", Range{0, 100},
      "the polish's sample is that dense only within this distance of the model's convex edges "
      "(their points, one per verify_spacing_mm), and polish_interior_spacing_mm apart elsewhere: "
      "inside a face each point pulls towards its nearest scene point, off by up to half the "
      "scene's spacing along the face, and the fewer such pulls, the less they drown the edges' "
      "pull that settles the pose along the face; 0: the dense sample everywhere");
  BINPICK_KEY(v, c, polish_interior_spacing_mm, "mm", Range{0.01, 100},
              "the polish's sample beyond polish_edge_band_mm of an edge: one point per voxel of "
              "this size");
}

/// The group that model.symmetry names: "none" and "auto" (not yet resolved from a mesh) give
/// the trivial group, "axial_z" every turn about the z axis through the origin, "group" the
/// symmetry_group keys. Throws std::invalid_argument for another value.
SymmetryGroup symmetryFromConfig(const ModelConfig& config);

struct Model {
  std::string name;
  CloudPtr points;                   ///< dense surface, model frame, mm
  NormalCloudPtr normals;            ///< outward (mesh) or towards the capturing camera (cloud)
  CloudPtr verify_points;            ///< subsample used by verification
  NormalCloudPtr verify_normals;
  CloudPtr polish_points;  ///< denser surface sample for the polish; null: `points`
  NormalCloudPtr polish_normals;
  std::shared_ptr<pcl::search::KdTree<Point>> tree;  ///< over points (PCL searches)
  PointIndex nearest;                ///< over points: the ICP's nearest neighbours
  Features features;                 ///< keypoints, SHOT, frames
  std::shared_ptr<DescriptorIndex> index;
  std::shared_ptr<const PpfModel> ppf;  ///< point pair feature table (matcher "ppf")
  PpfLines edges;  ///< convex edges, one per verify_spacing_mm (verification's silhouette test)
  std::shared_ptr<const Mesh> mesh;  ///< the part's mesh (model frame, mm); null for a cloud model
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double diameter = 0;               ///< largest extent (bounding-box diagonal), mm
  SymmetryGroup symmetry;            ///< the part's rotational symmetry (model frame)
  SymmetryGroup near_symmetry;       ///< model.near_symmetry_group (trivial: none)
  /// Turns under which a view of the part may look the same (twinTurns): each accepted pose is
  /// also tried turned by them (polish.cpp, twins). Empty for a cloud model.
  std::vector<Eigen::Isometry3d> twin_turns;
};

struct LocalizeConfig;
/// Builds every model-side structure once. `normals` may be null: they are then estimated with
/// the scene normal parameters (viewpoint at the camera that captured the model), and the cloud
/// is described as the single view it is. With normals (a sampled mesh) and `views` > 0 the
/// descriptors are computed on simulated views: a camera sees only one side of a part, and a
/// SHOT support that contains the hidden back faces would never match a scene (multi-view model
/// descriptions as in Aldoma et al. 2012, "Tutorial: Point Cloud Library", sec. 4).
/// Throws std::invalid_argument when the cloud is empty or yields no descriptors.
Model prepareModel(const CloudConstPtr& points, const NormalCloudConstPtr& normals,
                   const LocalizeConfig& config, std::string name = "model");

/// The polish's surface sample of a mesh model (model.polish_spacing_mm): sets
/// m.polish_points and m.polish_normals, which polishIcp's point-to-point pass uses, to an even
/// sample of `mesh` (one point per voxel of polish_spacing_mm), or, with
/// model.polish_edge_band_mm, to that sample within the band of the model's convex edges and a
/// sparser one (polish_interior_spacing_mm) elsewhere. `m` is prepareModel's result for a sample
/// of `mesh` (its edges, or its points and normals to find them). Leaves `m` as it is unless
/// polish_spacing_mm is above 0 and below sample_spacing_mm and the polish runs
/// (icp.polish_iterations > 0).
void samplePolishPoints(Model& m, const Mesh& mesh, const LocalizeConfig& config);

/// The points of a dense surface sample visible from direction `view` (unit, pointing from the
/// camera into the scene): front-facing and nearest in a z-buffer of `cell_mm` cells.
pcl::Indices visibleFrom(const Cloud& points, const NormalCloud& normals,
                         const Eigen::Vector3d& view, double cell_mm);

/// The points of a surface sample of `mesh` (model frame, outward normals) that a pinhole camera
/// at the origin sees with the model at T_cam_obj: front-facing, and not behind the mesh. The
/// mesh is rendered with the exact ray-plane depth at each pixel centre (stages/raster.hpp) on
/// a grid whose pixels are pixel_mm wide at the part's nearest depth, at most 2048 on a side;
/// a point is seen when it lies no deeper than the depth rendered at its nearest pixel centre
/// plus what its own face's slope gives over half a pixel's diagonal (on a convex edge the
/// neighbouring face lies behind the point's plane, so this covers the pixels it shares with
/// it). Unlike visibleFrom's z-buffer cells, which hide up to a cell beside an occluding edge and
/// the far side of every cell on a steep face, this is exact to half a pixel. Empty when a
/// vertex lies at or behind the camera's plane.
pcl::Indices visibleOnMesh(const Cloud& points, const NormalCloud& normals, const Mesh& mesh,
                           const Eigen::Isometry3d& T_cam_obj, double pixel_mm);

/// Pose error modulo the model's symmetry (stages/symmetry.hpp poseError).
std::pair<double, double> poseError(const Model& model, const Eigen::Isometry3d& a,
                                    const Eigen::Isometry3d& b);
/// How far `b` is turned from `a` as a rival pose on the same part (rad): modulo the symmetry,
/// and modulo the near symmetry too, whose twins the polish tells apart on their own feature
/// (polish.cpp, twins) rather than the ranking by score.
double rivalTurn(const Model& model, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

}  // namespace binpick

#pragma once
/// \file ppf.hpp
/// Point pair features (Drost, Ulrich, Navab, Ilic 2010, "Model globally, match locally"), with
/// two of the improvements of Vidal, Lin, Marti 2018 ("6D pose estimation using an improved
/// method based on point pair features"): votes also go to the neighbouring quantization cells,
/// and a scene pair votes at most once per model reference point and angle. A second matcher
/// beside SHOT + Hough: it needs no local reference frames, which are not repeatable on the flat
/// faces that dominate machined parts.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cloud/types.hpp"
#include "stages/matching.hpp"
#include "stages/symmetry.hpp"
#include "core/describe.hpp"

namespace binpick {

struct PpfConfig {
  double sampling_fraction = 0.05;
  int angle_bins = 30;
  int reference_stride = 2;
  int max_bucket = 400;
  int max_cell_pairs = 1500;
  bool spread_angles = false;
  double cluster_translation_fraction = 0.1;
  double cluster_rotation_deg = 12.0;
  int max_hypotheses = 20;
  int peaks_per_reference = 1;
  double peak_ratio = 0.7;
  bool sample_crowded = false;
  std::string boundary_regions = "none";
  double boundary_weight = 1.0;
  double edge_angle_deg = 60.0;
  double boundary_jump_mm = 4.0;
};
template <class V>
void describe(V& v, PpfConfig& c) {
  BINPICK_KEY(v, c, sampling_fraction, "", Range{0.01, 0.5},
              "sampling distance / model diameter (Drost: 0.05)");
  BINPICK_KEY(v, c, angle_bins, "", Range{4, 360}, "quantization steps of each angle (30: 12 deg)");
  BINPICK_KEY(v, c, reference_stride, "", Range{1, 1000},
              "every n-th scene sample is a reference point");
  BINPICK_KEY(v, c, max_bucket, "", Range{1, 1e8},
              "feature cells with more model pairs than this vote with weight max_bucket / size");
  BINPICK_KEY(
      v, c, max_cell_pairs, "", Range{0, 1e9},
      "feature cells with more model pairs than this do not vote (0: every cell votes); they hold "
      "the face-to-face pairs of flat faces, which fit every face point at every angle");
  BINPICK_KEY(
      v, c, spread_angles, "", Any{},
      "a scene pair whose feature lies within a third of a step of a cell border also votes in the "
      "neighbouring cell (Vidal et al. 2018): always along the distance; true: along the three "
      "angles too (up to 16 cells instead of 2)");
  BINPICK_KEY(v, c, cluster_translation_fraction, "", Range{0, 1},
              "pose clustering: same pose within this fraction of the diameter");
  BINPICK_KEY(v, c, cluster_rotation_deg, "deg", Range{0, 180},
              "pose clustering: same pose within this rotation");
  BINPICK_KEY(v, c, max_hypotheses, "", Range{1, 10000},
              "keep at most this many pose clusters per scene cluster");
  BINPICK_KEY(v, c, peaks_per_reference, "", Range{1, 100},
              "accumulator peaks kept per reference point");
  BINPICK_KEY(v, c, peak_ratio, "", Range{0, 1},
              "a further peak needs this fraction of the first one's votes");
  BINPICK_KEY(
      v, c, sample_crowded, "", Any{},
      "a cell with more than max_bucket model pairs: every k-th of them votes with weight 1 (the "
      "same "
      "vote mass as weighting all of them, k times less work); false: all vote, weighted");
  BINPICK_KEY(
      v, c, boundary_regions, "", OneOf{"none", "residual", "all"},
      "where surface-to-boundary pairs (Choi 2012) vote: a scene surface point and a point of the "
      "region's silhouette vote for the model poses that put a model edge there (a part that shows "
      "one flat face has no other pair that says how it is turned): \"none\", \"residual\" (only "
      "in the second search of the points no detection explains, matcher.residual_hypotheses) or "
      "\"all\" (the clusters too)");
  BINPICK_KEY(
      v, c, boundary_weight, "", Range{0, 100},
      "weight of a surface-to-boundary pair's vote, against 1 for a surface pair's; 0: none");
  BINPICK_KEY(
      v, c, edge_angle_deg, "deg", Range{1, 179},
      "model edges for the boundary pairs and the silhouette test (verify.max_edge_continued): "
      "convex "
      "creases whose two faces turn by more than this");
  BINPICK_KEY(
      v, c, boundary_jump_mm, "mm", Range{0.01, 100},
      "scene silhouette for the boundary pairs: a point is on it when the raw scene beside it "
      "lies this much deeper, or holds no point (about 1 mm beside it)");
}

/// Points on lines, each with the line's direction (unit, sign arbitrary): a model's convex
/// edges, or the silhouette of a scene region.
struct PpfLines {
  std::vector<Eigen::Vector3d> points, directions;
  /// Model edges: the outward normals of the two faces that meet there (empty for a scene).
  std::vector<Eigen::Vector3d> face_a, face_b;
  std::size_t size() const { return points.size(); }
};

/// The model's table of quantized point pair features, built once: a dense array over the
/// quantized feature space (distance x three angles, about 90 k cells for 30 angle steps), each
/// cell's model pairs stored together (compressed rows), so a lookup is an index, not a hash.
struct PpfModel {
  struct Entry {
    std::uint32_t cell;   ///< accumulator row of the model reference point: reference * angle_bins
    std::uint16_t alpha;  ///< pair angle about the reference normal, in alpha_steps of 2 pi
  };
  CloudPtr points;  ///< sampled model points
  NormalCloudPtr normals;
  std::vector<Eigen::Isometry3d> to_local;  ///< per point: moves it to the origin, normal to +x
  /// Cell c's pairs are entries[first[c]] .. entries[first[c + 1]], by reference point and alpha;
  /// of a run with one reference point and one alpha bin only the first and the last are stored
  /// (they cast the votes of the whole run, fillTable in ppf.cpp).
  std::vector<std::uint32_t> first;
  std::vector<Entry> entries;
  /// Cell c's model pairs before those that repeat one (same reference point, same alpha bin)
  /// were merged: the count that weights and limits its votes (PpfConfig::max_bucket,
  /// max_cell_pairs).
  std::vector<std::uint32_t> pairs;
  /// Surface-to-boundary pairs (reference: a sampled point, second: a point of `edges`), in the
  /// same layout; their features have unsigned line angles (boundaryFeature).
  PpfLines edges;
  std::vector<std::uint32_t> edge_first;
  std::vector<Entry> edge_entries;
  std::vector<std::uint32_t> edge_pairs;
  double distance_step = 1;  ///< mm
  double diameter = 0;
  SymmetryGroup symmetry;  ///< the part's: poses it makes equivalent are one pose cluster
  int angle_bins = 30;
  int distance_cells = 0;  ///< quantization cells along the distance (the diameter, plus 2)
  int angle_cells = 0;     ///< along each angle in [0, pi] (angle_bins / 2, plus 2)
  int alpha_steps = 0;     ///< fine steps of alpha over 2 pi: angle_bins << alpha_shift
  int alpha_shift = 0;
  /// Cell of a quantized feature, or -1 outside the table.
  long cellOf(int d, int a1, int a2, int a3) const {
    if (d < 0 || a1 < 0 || a2 < 0 || a3 < 0 || d >= distance_cells || a1 >= angle_cells ||
        a2 >= angle_cells || a3 >= angle_cells)
      return -1;
    return ((static_cast<long>(d) * angle_cells + a1) * angle_cells + a2) * angle_cells + a3;
  }
};

/// One point per voxel of size `step` (the finite point with a finite normal nearest the voxel
/// centre), as indices in ascending order: PPF's sampling (Drost et al. sec. 3.1), and an even
/// thinning of a dense random surface sample.
std::vector<int> voxelSample(const Cloud& cloud, const NormalCloud& normals, double step);

/// The convex edges of a dense surface sample with exact normals (a mesh's): where a point has a
/// neighbour within 2.5 sample spacings (the median distance to the nearest point) whose normal
/// turns by more than `edge_angle_deg` away from its own plane, the point's projection onto the
/// two planes' intersection line, with that line's direction and the two normals; thinned to one
/// per voxel of `step`.
PpfLines modelEdges(const Cloud& points, const NormalCloud& normals, double step,
                    double edge_angle_deg);

/// The silhouette of a scene region (points of the organized `raw` scene, or a subset of them,
/// `K` its intrinsics): points beside which, about 1 mm away in the image, the raw scene holds
/// no point or one more than `jump_mm` deeper (the region lies in front there: an outline of
/// the part, not of what hides it), with the direction of the outline (principal axis of the
/// silhouette points within `step`; corners and scatter, without one, are left out); thinned to
/// one per voxel of `step`.
PpfLines sceneBoundary(const Cloud& region, const Cloud& raw, const Intrinsics& K, double step,
                       double jump_mm);

/// Samples the model surface and fills the table. Throws std::invalid_argument on empty input.
std::shared_ptr<const PpfModel> buildPpfModel(const Cloud& points, const NormalCloud& normals,
                                              double diameter, const PpfConfig& config,
                                              const SymmetryGroup& symmetry = {});

/// Pose hypotheses for one scene cluster (points with normals facing the camera), most votes
/// first, clustered as in Drost et al. sec. 3.4. With `boundary` (the cluster's silhouette,
/// sceneBoundary) and boundary_weight > 0, each reference point also pairs with the silhouette
/// points, against the model's surface-to-boundary table.
std::vector<Hypothesis> matchPpf(const PpfModel& model, const Cloud& scene,
                                 const NormalCloud& normals, const PpfConfig& config,
                                 const PpfLines* boundary = nullptr);

}  // namespace binpick

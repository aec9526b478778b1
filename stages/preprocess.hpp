#pragma once
/// \file preprocess.hpp
/// Scene preprocessing stages (thesis sec. 6.1, steps 3-6): crop box, statistical outlier
/// removal, RANSAC plane removal, Euclidean clustering. Each is a free function over clouds
/// with a plain config struct; PCL's filter objects stay inside the functions.

#include "cloud/types.hpp"

#include <optional>
#include <string>
#include <vector>

#include "core/describe.hpp"

namespace binpick {

/// Before everything (not in the thesis): mixed ("flying") pixels. Where a ray grazes a depth
/// edge, a structured-light or time-of-flight camera returns a depth between the two surfaces
/// (docs/sensor.md), a veil of points in free space along the outline that pulls fits and
/// verification towards it. A pixel is one when, along its row or its column, both neighbours
/// lie steeper than `max_incidence_deg` off the pixel's ray (in front, behind, or one of each:
/// both sides of an edge can be mixed): no surface the camera can see is that steep (a real
/// surface at that slope returns no light), so the pixel sits on no surface it could see. A
/// surface pixel at an edge has a neighbour on its own surface and stays. The test needs only the points (the lateral spacing
/// is measured, not derived from intrinsics) and is set by the camera, not the part.
struct MixedPixelConfig {
  bool enabled = true;
  double max_incidence_deg = 85.0;
};
template <class V>
void describe(V& v, MixedPixelConfig& c) {
  BINPICK_KEY(v, c, enabled, "", Any{},
              "drop mixed pixels of an organized cloud before anything else (unorganized "
              "clouds are kept as they are)");
  BINPICK_KEY(v, c, max_incidence_deg, "deg", Range{45, 89.9},
              "the steepest incidence at which the camera still sees a surface (its grazing "
              "limit); a pixel whose neighbours on both sides are steeper is mixed");
}
/// `organized` without its mixed pixels (NaN there; the same grid), or `organized` itself
/// when disabled, unorganized or none is found. `removed` gets their count.
CloudConstPtr removeMixedPixels(const CloudConstPtr& organized, const MixedPixelConfig& config,
                                std::size_t* removed = nullptr);

/// Before step 3 (not in the thesis): keep every f-th pixel of every f-th row of an organized
/// cloud, as a camera's subsampling mode does, so that a full-resolution frame is searched at the
/// point spacing the parts need. Each kept point is one the camera measured: an average of the
/// block would mix two surfaces at a depth jump. f = round(target / the grid's spacing).
struct SubsampleConfig {
  double target_spacing_mm = 0.0;
};
template <class V>
void describe(V& v, SubsampleConfig& c) {
  BINPICK_KEY(
      v, c, target_spacing_mm, "mm", Range{0, 20},
      "keep every f-th pixel of every f-th row, f = round(target / the grid's point spacing), when "
      "that "
      "is 2 or more; 0 keeps every pixel (thesis); unorganized clouds are never subsampled");
}
/// Median distance between horizontally adjacent finite pixels (a sample of the rows), or 0
/// for an unorganized cloud or one without such pairs.
double gridSpacing(const Cloud& in);
/// The subsampling factor f for this cloud (1: none).
int subsampleFactor(const Cloud& in, const SubsampleConfig& config);
/// The subsampled organized cloud (width / f x height / f: pixel (f u, f v), NaN where that one
/// is), or `in` itself when f is 1.
CloudConstPtr subsampleGrid(const CloudConstPtr& in, const SubsampleConfig& config);

/// Step 3: keep the points inside one axis-aligned box of the camera frame (one box instead of
/// the thesis' three pass-through passes). Non-finite points are always dropped.
struct CropBoxConfig {
  bool enabled = true;
  Eigen::Vector3d min{-1e5, -1e5, -1e5};
  Eigen::Vector3d max{1e5, 1e5, 1e5};
};
template <class V>
void describe(V& v, CropBoxConfig& c) {
  BINPICK_KEY(v, c, enabled, "", Any{},
              "crop to the box; when false only non-finite points are dropped");
  BINPICK_KEY(v, c, min, "mm", Range{-1e5, 1e5},
              "lower corner of the region of interest, camera frame");
  BINPICK_KEY(v, c, max, "mm", Range{-1e5, 1e5},
              "upper corner of the region of interest, camera frame");
}
/// The box is not empty: min below max on every axis.
inline void check(const CropBoxConfig& c) { checkBelow(c.min, c.max, "min", "max"); }
/// The finite points inside the box, unorganized. With `keep_organized` and an organized input,
/// the same grid instead, NaN wherever a point is dropped (pcl::CropBox::setKeepOrganized): the
/// outlier filter then searches pixel windows instead of a k-d tree.
CloudPtr cropBox(const Cloud& in, const CropBoxConfig& config, bool keep_organized = false);

/// Step 4: outlier removal on each point's mean distance to its k nearest neighbours (Rusu et
/// al. 2008). `threshold: statistic` (the thesis): a point whose mean exceeds mean +
/// stddev_mult * sigma over the cloud is removed. That threshold is set by the faces seen head
/// on (the bin floor holds most points), so a face seen obliquely, whose grid points lie 1 /
/// cos(incidence) farther apart along its slope, is stripped although nothing on it is an
/// outlier. `threshold: grazing`: a point is removed when its mean exceeds what a surface at
/// the camera's grazing limit gives at its depth (grazingMeanDistance): no surface the camera
/// can see is thinned, and a point with no surface around it still goes.
struct OutlierConfig {
  bool enabled = true;
  int mean_k = 15;            // thesis value
  double stddev_mult = 1.0;   // thesis value
  std::string threshold = "statistic";  // thesis
};
template <class V>
void describe(V& v, OutlierConfig& c) {
  BINPICK_KEY(v, c, enabled, "", Any{}, "run statistical outlier removal");
  BINPICK_KEY(v, c, mean_k, "", Range{2, 200},
              "neighbours for each point's mean distance (thesis: 15)");
  BINPICK_KEY(v, c, stddev_mult, "sigma", Range{0, 10},
              "threshold: statistic: the limit above the mean distance (thesis: 1.0)");
  BINPICK_KEY(v, c, threshold, "", OneOf{"statistic", "grazing"},
              "statistic: mean + stddev_mult sigma over the cloud (thesis); grazing: per point, "
              "the mean distance of a surface at the camera's grazing limit "
              "(mixed_pixels.max_incidence_deg) at the point's depth, on an organized cloud "
              "(an unorganized one has no pixel spacing and gets the statistic)");
}
/// The finite points of `in` that pass the filter, unorganized, in the order of `in` (all of
/// them when disabled). An organized `in` is searched on its grid (meanNeighbourDistancesOnGrid:
/// the same statistic, exactly), anything else with k-d trees. `rejected`, when given, gets the
/// finite points the filter drops appended, in the order of `in`. `grazing_limit_deg` is the
/// camera's grazing limit (mixed_pixels.max_incidence_deg), which `threshold: grazing` takes;
/// that threshold with a limit outside (0, 90) is an std::invalid_argument.
CloudPtr removeOutliers(const Cloud& in, const OutlierConfig& config, double grazing_limit_deg,
                        Cloud* rejected = nullptr);
/// The mean distance from a point of a square grid of unit spacing to its `others` nearest
/// other points when the grid is stretched by 1 / cos(incidence) along one axis: what a plane
/// seen at that incidence gives, in units of the pixel spacing at its depth (the camera's grid
/// projected onto the plane). 1.62 head on for 15 others, 4.27 at 85 deg.
double grazingMeanDistance(std::size_t others, double incidence_deg);
/// The statistic behind removeOutliers: each point's mean distance to its k - 1 nearest other
/// points (k counts the point itself; -1 for a point that is not finite). Above `split_above`
/// finite points the search uses two k-d trees built in parallel, with the same distances.
std::vector<float> meanNeighbourDistances(const Cloud& in, std::size_t k, std::size_t split_above);

/// What meanNeighbourDistancesOnGrid did, for tests and profiling.
struct GridSearchStats {
  bool on_grid = false;    ///< false: not a pinhole grid, every point went to the k-d tree
  double residual_px = 0;  ///< worst distance of a point's projection from its pixel
  std::size_t points = 0;  ///< finite points
  std::size_t grown = 0;   ///< points whose window had to grow past 5x5
  std::size_t beyond = 0;  ///< points no window up to max_half could vouch for: searched
                           ///< over the whole cloud (all of them when not on a grid)
};
/// meanNeighbourDistances on an organized cloud (NaN where there is no point), with the same
/// distances, but most points search rings of pixels around them (nearestKOnOrganized, whose
/// bound, PixelGrid's, proves that no point outside the rings can be nearer) and no k-d tree is
/// built. A point still unsure at `max_half` rings is compared with every point (up to 100 such
/// points; more share one k-d tree). A grid that fits no pinhole within 4 px
/// (estimateIntrinsics, stages/pixel_grid.hpp) goes to meanNeighbourDistances whole.
std::vector<float> meanNeighbourDistancesOnGrid(const Cloud& organized, std::size_t k,
                                                int max_half = 48,
                                                GridSearchStats* stats = nullptr);

/// Step 5: RANSAC plane removal (Fischler & Bolles 1981). Removes up to max_planes dominant
/// planes, each only while it holds at least min_fraction of the remaining points, so that a
/// part's flat face is not mistaken for the bin floor.
struct PlaneConfig {
  bool enabled = true;
  double distance_mm = 2.0;   // thesis value
  int max_iterations = 500;
  int max_planes = 1;
  double min_fraction = 0.2;
  int sample_points = 20000;  // RANSAC scores on every n-th point, at most this many
};
template <class V>
void describe(V& v, PlaneConfig& c) {
  BINPICK_KEY(v, c, enabled, "", Any{}, "remove dominant planes (bin floor, table)");
  BINPICK_KEY(v, c, distance_mm, "mm", Range{0.01, 100}, "RANSAC inlier distance (thesis: 2 mm)");
  BINPICK_KEY(v, c, max_iterations, "", Range{1, 100000}, "RANSAC iterations per plane");
  BINPICK_KEY(v, c, max_planes, "", Range{0, 20}, "at most this many planes are removed");
  BINPICK_KEY(v, c, min_fraction, "", Range{0, 1},
              "a plane is removed only with this fraction of the points");
  BINPICK_KEY(
      v, c, sample_points, "", Range{0, 1e8},
      "RANSAC finds and fits the plane on every n-th point, at most this many; the plane's "
      "distance "
      "is then tested once on every point (a plane of 20 % of 300 k points is still 4,000 sampled "
      "points); 0: RANSAC scores every point");
}
struct PlaneRemovalResult {
  CloudPtr cloud;                          ///< what is left
  std::vector<Eigen::Vector4d> planes;     ///< removed planes, ax + by + cz + d = 0
  bool floor_refined = false;  ///< with a taught bin: the floor is the frame's refined plane,
                               ///< not the taught one (removeBinFloor, stages/bin.hpp)
};
/// RANSAC planes (Fischler & Bolles 1981), largest first, each fitted by least squares to its
/// inliers (PCL's SACSegmentation with optimized coefficients). With `sample_points`, RANSAC
/// and the fit run on an evenly strided subset and the inliers are then every point within
/// distance_mm of the fitted plane: the same test PCL applies after its fit, on a plane whose
/// parameters come from fewer points (a large plane's fit gains nothing from all of them).
PlaneRemovalResult removePlanes(const Cloud& in, const PlaneConfig& config);
/// The points of `in` farther than `distance_mm` from every plane (unit normals), in order: the
/// test removePlanes applies to the points of each plane it removes.
CloudPtr offPlanes(const Cloud& in, const std::vector<Eigen::Vector4d>& planes, double distance_mm);

/// Step 6: Euclidean clustering (Rusu 2009, sec. 6.2); every cluster is searched on its own.
struct ClusterConfig {
  bool enabled = true;
  double tolerance_mm = 4.0;
  int min_points = 100;
  int max_points = 5000000;
};
template <class V>
void describe(V& v, ClusterConfig& c) {
  BINPICK_KEY(v, c, enabled, "", Any{},
              "split the scene into clusters; when false one cluster is used");
  BINPICK_KEY(v, c, tolerance_mm, "mm", Range{0.01, 100}, "points closer than this join a cluster");
  BINPICK_KEY(v, c, min_points, "", Range{1, 1e8}, "smaller clusters are dropped");
  BINPICK_KEY(v, c, max_points, "", Range{1, 1e8}, "larger clusters are dropped");
}
inline void check(const ClusterConfig& c) {
  checkNotAbove(c.min_points, c.max_points, "min_points", "max_points");
}
/// Clusters, largest first. With `grid`, the intrinsics of the camera grid the points came from
/// (any points, in any order), the neighbours come from pixel windows (PixelGrid) instead of a
/// k-d tree, with the same clusters. Two points on one pixel, a depth not above the tolerance
/// or a window wider than 2 * 48 + 1 pixels: the k-d tree after all. `on_grid` (when given)
/// says which ran. `indices` (when given) receives each cluster's points as indices into `in`,
/// ascending.
std::vector<CloudPtr> clusterEuclidean(const Cloud& in, const ClusterConfig& config,
                                       const std::optional<Intrinsics>& grid = std::nullopt,
                                       bool* on_grid = nullptr,
                                       std::vector<pcl::Indices>* indices = nullptr);

}  // namespace binpick

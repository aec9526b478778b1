#pragma once
/// \file detection.hpp
/// What the localization produces and hands between its steps: a detection (a pose with its
/// verification), the stage timings, the result of a whole localization, a prepared scene
/// (steps 3-6) and what the search of one region of it found (steps 7-13). Types only; the
/// steps are declared in localize.hpp, region_search.hpp, rank.hpp and polish.hpp.

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "cloud/types.hpp"
#include "stages/refine.hpp"
#include "stages/verify.hpp"

namespace binpick {

/// One pose of the model in the scene, from its hypothesis through ICP and verification.
struct Detection {
  Eigen::Isometry3d T_cam_obj = Eigen::Isometry3d::Identity();  ///< T (eq. 18), model -> camera
  Eigen::Isometry3d T_init = Eigen::Isometry3d::Identity();     ///< Hough hypothesis
  Eigen::Isometry3d T_icp = Eigen::Isometry3d::Identity();      ///< ICP correction
  double score = 0, inlier_fraction = 0, coverage = 0, rmse_mm = 0;
  int supported = 0, violated = 0, occluded = 0, judged = 0;  ///< verification counts
  int correspondences = 0;   ///< votes of the Hough bin
  int cluster = -1;
  bool accepted = false;
  bool refined = false;      ///< its own ICP converged (not a duplicate of another's result)
  bool verified = false;     ///< ... and passed verification (ranking may still reject it)
  bool rescued = false;      ///< passed only after the polish (a near miss or a rival)
  bool coarse_only = false;  ///< stopped after the coarse ICP pass (T_cam_obj: where it ended)
  std::string reason;        ///< why rejected / merged
};

/// Time spent in one stage (ms), summed over the regions searched.
struct StageTiming {
  std::string stage;
  double ms = 0;
};

/// A whole localization's result (localize, gatherDetections).
struct LocalizeResult {
  std::vector<Detection> detections;   ///< accepted, best first, duplicates merged
  std::vector<Detection> rejected;     ///< failed verification or merged
  std::vector<StageTiming> timings;    ///< in pipeline order, summed over clusters
  std::string reason;                  ///< why there is nothing (empty input, no clusters...)
  std::size_t input_points = 0, preprocessed_points = 0, clusters = 0, hypotheses = 0;
  std::size_t scene_keypoints = 0;   ///< with a finite descriptor, over all clusters
  std::size_t matches = 0;           ///< descriptor correspondences, over all clusters
  double wall_ms = 0;                ///< elapsed, start to end (stages of parallel clusters overlap)
  double total_ms() const;           ///< sum of the stage timings (CPU-side work; >= wall_ms when parallel)
};

/// Steps 3-6 of one scene, shared read-only by the searches of its clusters.
struct PreparedScene {
  std::vector<CloudPtr> clusters;   ///< step 6, each searched on its own
  SceneView view;                   ///< for verification (whole filtered scene)
  CloudPtr searched;                ///< after plane removal (clusters' source): the residual
                                    ///< search and the polish (icp.polish_on_scene)
  CloudPtr dropped;                 ///< what outlier removal dropped, off the removed planes
                                    ///< (icp.polish_unfiltered_final; null when unused)
  std::vector<pcl::Indices> cluster_indices;  ///< each cluster's points in `searched`
  std::optional<Intrinsics> grid;   ///< of the camera grid the points came from (subsampled):
                                    ///< clusters and normals search its pixel windows
  std::vector<StageTiming> timings;
  std::string reason;               ///< non-empty when there is nothing to search
  std::size_t input_points = 0, preprocessed_points = 0;
};

/// What the search of one region of a scene (a cluster, or the residual: searchRegion) found,
/// with what the later steps reuse of it.
struct ClusterSearch {
  std::vector<Detection> accepted, rejected;
  ScenePatch patch;                 ///< the cluster's kd-tree, reused by the polish when it
                                    ///< searches the region (icp.polish_on_scene: false)
  NormalCloudPtr normals;           ///< the cluster's normals, reused by the residual search
  std::vector<StageTiming> timings;
  std::size_t hypotheses = 0, scene_keypoints = 0, matches = 0;
};

}  // namespace binpick

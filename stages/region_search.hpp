#pragma once
/// \file region_search.hpp
/// Steps 7-13 on one region of a scene: normals, pose hypotheses (SHOT + Hough or point pair
/// features), the check before ICP, ICP and verification (searchRegion, which searchCluster runs
/// on each cluster). And the residual search: the points that the clusters' detections leave
/// unexplained, searched once more as one region (matcher.residual_hypotheses), with the
/// normals the cluster searches computed.

#include <cstddef>
#include <optional>
#include <vector>

#include "stages/detection.hpp"
#include "stages/model.hpp"
#include "stages/verify.hpp"

namespace binpick {

struct LocalizeConfig;
namespace localize_detail {
class Timings;  // gatherDetections' stage timings (localize_detail.hpp)
}

/// Steps 7-13 on one region of the scene (a cluster, or the residual), `ci` its number. With
/// `subset`, the hypotheses come from those points of `cluster` only, and ICP still sees all of
/// it (the residual: a part's points next to a found one are explained, but still its surface).
/// `given_normals`, when they are `cluster`'s (as many), are used instead of estimating them.
ClusterSearch searchRegion(const CloudPtr& cluster, const SceneView& view,
                           const std::optional<Intrinsics>& grid, std::size_t ci,
                           const Model& model, const LocalizeConfig& config,
                           const pcl::Indices* subset = nullptr,
                           NormalCloudPtr given_normals = nullptr);

/// The normals of every point of `scene.searched` (the residual search's region, and the
/// polish's with icp.polish_on_scene) from those the
/// cluster searches computed, the points in no cluster (fragments, parts too large) estimated on
/// their own; nullptr when that would not give the normals of the whole cloud. It does when the
/// normals' neighbourhood (a radius) is no wider than the clusters' tolerance: a point's
/// neighbours then lie in its own cluster, are summed in the same (index) order, and so give
/// the same normal.
NormalCloudPtr searchedNormals(const PreparedScene& scene,
                               const std::vector<ClusterSearch>& searches,
                               const LocalizeConfig& config);

/// The indices of the points of `scene` farther than radius_mm from the model surface
/// (model.verify_points) of every detection in `accepted`: what they leave unexplained, in
/// order. Non-finite points are left out.
pcl::Indices unexplainedPoints(const Cloud& scene, const std::vector<Detection>& accepted,
                               const Model& model, double radius_mm);

/// The residual search, a step of gatherDetections: every point after plane removal
/// (`scene.searched`) that no detection in `accepted` explains (unexplainedPoints within
/// matcher.explained_mm), the fragments too small for a cluster included, searched as one region
/// (searchRegion, number scene.clusters.size(), those points its subset) with at most
/// matcher.residual_hypotheses point pair hypotheses. A part that the clusters split (standing
/// on end: its top and its base do not touch) is whole again here, and the parts already found
/// no longer crowd its point pairs. Runs with matcher.method "ppf" and
/// matcher.residual_hypotheses > 0 on a scene with clusters and a searched cloud; nothing when it
/// does not run, or when fewer than clusters.min_points points (at least 1) are unexplained.
/// Adds to `timings` the time to find the unexplained points ("residual") and, when the cluster
/// searches' normals give them (searchedNormals), to assemble their normals ("normals"); the
/// search's own stages are in the result's timings.
std::optional<ClusterSearch> searchResidual(const PreparedScene& scene,
                                            const std::vector<ClusterSearch>& searches,
                                            const std::vector<Detection>& accepted,
                                            const Model& model, const LocalizeConfig& config,
                                            localize_detail::Timings& timings);

}  // namespace binpick

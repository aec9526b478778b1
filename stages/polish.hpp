#pragma once
/// \file polish.hpp
/// The polish (icp.polish_iterations), the step of gatherDetections after the ranking: the
/// accepted detections get a longer fine ICP pass (polishIcp) and are verified again. With
/// icp.rescue_inlier_fraction so does the best near miss of each part without a verified
/// detection, and with icp.rival_coverage_ratio the best rivals of each detection (poses on the
/// same part, turned, that failed verification); those that pass are ranked with the others, so
/// the better of a detection and its rival is kept, and a rival that still fails but nearly
/// passes while covering more of the scene leaves its part ambiguous.

#include <vector>

#include "stages/detection.hpp"
#include "stages/model.hpp"
#include "stages/refine.hpp"

namespace binpick {

struct LocalizeConfig;
namespace localize_detail {
class Timings;  // gatherDetections' stage timings (localize_detail.hpp)
}

/// Polishes and verifies again the ranked `accepted`, and the near misses and rivals it picks
/// from `rejected`. A rescued one that passes joins `accepted` (Detection::rescued), one that
/// passes but is vetoed by its own rival stays in `rejected` with its polished pose; a detection
/// vetoed by a rival moves to `rejected`. `accepted` is then ranked again (rankDetections), or
/// only sorted by score when nothing moved. A detection is polished on `scene.searched` whole
/// (icp.polish_on_scene; the final pass with `scene.dropped` added, icp.polish_unfiltered_final),
/// whose normals come from `residual_search` or from the cluster `searches` (searchedNormals)
/// or are estimated; or else on its own region, patch_of[d.cluster] (not at all without one).
/// Adds the stages "rivals", "normals" (when estimated) and "polish" to `timings`.
void polishDetections(const PreparedScene& scene, const std::vector<ClusterSearch>& searches,
                      const ClusterSearch& residual_search,
                      const std::vector<const ScenePatch*>& patch_of,
                      std::vector<Detection>& accepted, std::vector<Detection>& rejected,
                      const Model& model, const LocalizeConfig& config,
                      localize_detail::Timings& timings);

}  // namespace binpick

#include "stages/rank.hpp"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "core/pose.hpp"
#include "stages/localize_detail.hpp"

namespace binpick {

using localize_detail::overlapFraction;

void rankDetections(std::vector<Detection>& accepted, std::vector<Detection>& rejected,
                    const Model& model, const RankConfig& config) {
  std::stable_sort(accepted.begin(), accepted.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  std::vector<Detection> kept;
  std::vector<bool> ambiguous;
  const double merge = config.merge_fraction * model.diameter;
  for (auto& d : accepted) {
    const Eigen::Vector3d c = d.T_cam_obj * model.centroid;
    int same = -1;
    for (std::size_t k = 0; k < kept.size() && same < 0; ++k)
      if ((kept[k].T_cam_obj * model.centroid - c).norm() < merge) same = static_cast<int>(k);
    if (same >= 0) {
      const auto& best = kept[static_cast<std::size_t>(same)];
      if (d.score >= config.ambiguity_ratio * best.score &&
          rivalTurn(model, best.T_cam_obj, d.T_cam_obj) > deg2rad(config.ambiguity_deg))
        ambiguous[static_cast<std::size_t>(same)] = true;
      d.accepted = false;
      d.reason = "duplicate of a better detection";
      rejected.push_back(d);
    } else {
      kept.push_back(d);
      ambiguous.push_back(false);
    }
  }
  // Rigid parts do not overlap: of two that would, at least one pose is wrong.
  std::vector<std::string> conflict(kept.size());
  if (config.max_interpenetration < 1.0)
    for (std::size_t j = 1; j < kept.size(); ++j)
      for (std::size_t i = 0; i < j; ++i) {
        if (ambiguous[i] || !conflict[i].empty()) continue;
        const double overlap = overlapFraction(model, kept[i].T_cam_obj, kept[j].T_cam_obj,
                                               config.interpenetration_mm);
        if (overlap <= config.max_interpenetration) continue;
        char why[160];
        std::snprintf(why, sizeof why, "would overlap %s detection (%.0f %% of a surface inside)",
                      kept[j].score >= config.ambiguity_ratio * kept[i].score
                          ? "another, nearly as good,"
                          : "a better",
                      100.0 * overlap);
        conflict[j] = why;
        if (kept[j].score >= config.ambiguity_ratio * kept[i].score) conflict[i] = why;
        break;
      }
  accepted.clear();
  for (std::size_t k = 0; k < kept.size(); ++k) {
    if (!conflict[k].empty()) {
      kept[k].accepted = false;
      kept[k].reason = conflict[k];
      rejected.push_back(kept[k]);
    } else if (ambiguous[k]) {
      kept[k].accepted = false;
      kept[k].reason = "ambiguous: a rival pose on the same part scores nearly as well";
      rejected.push_back(kept[k]);
    } else if (static_cast<int>(accepted.size()) >= config.max_detections) {
      kept[k].accepted = false;
      kept[k].reason = "beyond max_detections";
      rejected.push_back(kept[k]);
    } else {
      accepted.push_back(kept[k]);
    }
  }
}

}  // namespace binpick

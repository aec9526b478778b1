#pragma once
/// \file rank.hpp
/// Step 14, the ranking: detections best first, duplicates (two hypotheses on one part) merged,
/// ambiguous parts (a rival pose nearly as good) and interpenetrating pairs (rigid parts cannot
/// overlap) rejected, at most rank.max_detections kept.

#include <vector>

#include "stages/detection.hpp"
#include "stages/model.hpp"
#include "core/describe.hpp"

namespace binpick {

/// Step 14 (ranking): best score first; a detection whose model centre lies within
/// merge_fraction * diameter of a better one is the same part and is merged into it. When a
/// merged rival scores nearly as well with a clearly different rotation (an L seen from the
/// side it shares with its mirror pose, say), the part is ambiguous and rejected: better no
/// pick than a wrong one.
struct RankConfig {
  double merge_fraction = 0.3;
  int max_detections = 50;
  double ambiguity_ratio = 0.8;
  double ambiguity_deg = 10.0;
  double max_interpenetration = 1.0;
  double interpenetration_mm = 1.5;
};
template <class V>
void describe(V& v, RankConfig& c) {
  BINPICK_KEY(v, c, merge_fraction, "", Range{0, 1},
              "duplicates: centres closer than this x diameter");
  BINPICK_KEY(v, c, max_detections, "", Range{1, 10000},
              "report at most this many accepted detections");
  BINPICK_KEY(v, c, ambiguity_ratio, "", Range{0, 1},
              "reject a part when a rival pose on it scores at least this fraction of the best");
  BINPICK_KEY(v, c, ambiguity_deg, "deg", Range{0, 180},
              "rival poses closer than this in rotation agree");
  BINPICK_KEY(
      v, c, max_interpenetration, "", Range{0, 1},
      "two accepted detections whose parts would overlap, one with more than this fraction of its "
      "surface inside the other (rigid parts cannot): the weaker one is rejected, or both when it "
      "scores at least ambiguity_ratio of the other; 1 disables");
  BINPICK_KEY(
      v, c, interpenetration_mm, "mm", Range{0, 100},
      "a surface point counts as inside another part when it lies deeper than this below its "
      "surface");
}

/// The ranking step alone (sorted, merged), exposed for tests and the cell's pick choice: sorts
/// `accepted` by score and moves the duplicates, the ambiguous, the interpenetrating and those
/// beyond max_detections to `rejected`, each with its reason.
void rankDetections(std::vector<Detection>& accepted, std::vector<Detection>& rejected,
                    const Model& model, const RankConfig& config);

}  // namespace binpick

#pragma once
/// \file truth_localizer.hpp
/// A Localizer (cell/cell.hpp) for tests and the cycle benchmark that answers with the synthetic
/// truth instead of running PCL.

#include <algorithm>
#include <chrono>
#include <thread>
#include <vector>

#include "cell/cell.hpp"

namespace binpick {

/// A stand-in that returns the synthetic truth of a frame as detections (parts at least
/// `min_visible` visible, score = visible fraction), after sleeping the given times: fast and
/// deterministic for tests, and a pipeline-only load for the cycle benchmark.
struct TruthLocalizerOptions {
  double min_visible = 0.3;
  double prepare_ms = 0, search_ms = 0, gather_ms = 0;  ///< search_ms per cluster (one per part)
  double diameter_mm = 78.0;
};

namespace detail {
/// Sleeps `ms` milliseconds (a stage's stand-in load).
inline void sleepMs(double ms) {
  if (ms > 0) std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(ms * 1e3)));
}
/// Indices of the truth parts the camera sees at all: one cluster each.
inline std::vector<std::size_t> visibleParts(const Frame& f) {
  std::vector<std::size_t> v;
  for (std::size_t i = 0; i < f.truth.size(); ++i)
    if (f.truth[i].visible_fraction > 0) v.push_back(i);
  return v;
}
}  // namespace detail

/// The truth of each visible part as a detection, after the configured sleeps.
inline Localizer truthLocalizer(const TruthLocalizerOptions& o) {
  Localizer l;
  l.prepare = [o](const Frame& f) {
    detail::sleepMs(o.prepare_ms);
    PreparedScene p;
    p.clusters.resize(detail::visibleParts(f).size());  // one (empty) cluster per visible part
    p.input_points = f.cloud ? f.cloud->size() : 0;
    return p;
  };
  l.search = [o](const Frame& f, const PreparedScene&, std::size_t i) {
    detail::sleepMs(o.search_ms);
    ClusterSearch s;
    const TruthPart& t = f.truth.at(detail::visibleParts(f).at(i));
    if (t.visible_fraction >= o.min_visible) {
      Detection d;
      d.T_cam_obj = t.T_cam_obj;
      d.score = t.visible_fraction;
      d.inlier_fraction = 1.0;
      d.cluster = static_cast<int>(i);
      d.accepted = true;
      s.accepted.push_back(d);
    }
    return s;
  };
  l.gather = [o](const Frame&, PreparedScene p, std::vector<ClusterSearch> searches) {
    detail::sleepMs(o.gather_ms);
    LocalizeResult r;
    r.clusters = p.clusters.size();
    for (auto& s : searches)
      for (auto& d : s.accepted) r.detections.push_back(d);
    std::stable_sort(r.detections.begin(), r.detections.end(),
                     [](const Detection& a, const Detection& b) { return a.score > b.score; });
    if (r.clusters == 0) r.reason = "no clusters";
    return r;
  };
  l.diameter_mm = o.diameter_mm;
  return l;
}

}  // namespace binpick

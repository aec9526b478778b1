#pragma once
/// \file metrics.hpp
/// Prometheus text exposition (version 0.0.4) of the cell's counters and latency histograms.

#include <array>
#include <cstdint>
#include <map>
#include <string>

namespace binpick {

/// A cumulative histogram of durations in seconds with fixed buckets (5 ms ... 60 s).
class Histogram {
 public:
  static constexpr std::array<double, 14> kBounds = {0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5,
                                                     1,     2.5,  5,     10,   20,  30,  60};
  void observe(double seconds);
  std::uint64_t count() const { return count_; }
  double sum() const { return sum_; }
  /// Lines `name_bucket{labels,le="..."} n`, `name_sum`, `name_count`; `labels` is either
  /// empty or like `stage="search"`.
  std::string text(const std::string& name, const std::string& labels) const;

 private:
  std::array<std::uint64_t, kBounds.size()> buckets_{};
  std::uint64_t count_ = 0;
  double sum_ = 0;
};

/// What /metrics shows. Not thread-safe: the cell guards it with its own mutex.
struct CellMetrics {
  Histogram cycle;                          ///< between the starts of consecutive picks
  std::map<std::string, Histogram> stages;  ///< capture, prepare, search, gather, choose, vision
  std::uint64_t frames = 0, picks = 0, failures = 0, rejections = 0, empty_bin_events = 0,
                stuck_events = 0, shakes = 0, camera_errors = 0, localize_errors = 0,
                dispatched = 0;
  int frames_in_flight = 0;
  std::string state;
  /// The whole exposition, every metric prefixed `binpick_`.
  std::string text() const;
};

}  // namespace binpick

/// \file metrics.cpp
#include "cell/metrics.hpp"

#include <sstream>

namespace binpick {

void Histogram::observe(double s) {
  for (std::size_t i = 0; i < kBounds.size(); ++i)
    if (s <= kBounds[i]) ++buckets_[i];
  ++count_;
  sum_ += s;
}

std::string Histogram::text(const std::string& name, const std::string& labels) const {
  std::ostringstream os;
  const std::string sep = labels.empty() ? "" : labels + ",";
  for (std::size_t i = 0; i < kBounds.size(); ++i)
    os << name << "_bucket{" << sep << "le=\"" << kBounds[i] << "\"} " << buckets_[i] << "\n";
  os << name << "_bucket{" << sep << "le=\"+Inf\"} " << count_ << "\n";
  const std::string l = labels.empty() ? "" : "{" + labels + "}";
  os << name << "_sum" << l << " " << sum_ << "\n";
  os << name << "_count" << l << " " << count_ << "\n";
  return os.str();
}

std::string CellMetrics::text() const {
  std::ostringstream os;
  const auto counter = [&](const char* name, std::uint64_t v, const char* help) {
    os << "# HELP binpick_" << name << " " << help << "\n# TYPE binpick_" << name
       << " counter\nbinpick_" << name << " " << v << "\n";
  };
  os << "# HELP binpick_cycle_seconds time between the starts of consecutive picks\n"
        "# TYPE binpick_cycle_seconds histogram\n"
     << cycle.text("binpick_cycle_seconds", "");
  os << "# HELP binpick_stage_seconds latency of each stage of a frame\n"
        "# TYPE binpick_stage_seconds histogram\n";
  for (const auto& [stage, h] : stages)
    os << h.text("binpick_stage_seconds", "stage=\"" + stage + "\"");
  counter("frames_total", frames, "frames captured and localized");
  counter("picks_total", picks, "parts picked and placed");
  counter("pick_failures_total", failures, "picks that failed (missed grasp, aborted)");
  counter("pick_rejections_total", rejections, "picks the robot refused before moving");
  counter("picks_dispatched_total", dispatched, "pick requests sent to the robot");
  counter("empty_bin_events_total", empty_bin_events, "times the bin was found empty");
  counter("stuck_events_total", stuck_events, "times parts were seen but none was pickable");
  counter("bin_shakes_total", shakes, "times the bin was shaken");
  counter("camera_errors_total", camera_errors, "failed captures (errors and timeouts)");
  counter("localize_errors_total", localize_errors, "frames whose localization threw");
  os << "# HELP binpick_frames_in_flight frames captured and not finished\n"
        "# TYPE binpick_frames_in_flight gauge\nbinpick_frames_in_flight "
     << frames_in_flight << "\n";
  os << "# HELP binpick_state current state of the cell (1 for the current one)\n"
        "# TYPE binpick_state gauge\nbinpick_state{state=\""
     << state << "\"} 1\n";
  return os.str();
}

}  // namespace binpick

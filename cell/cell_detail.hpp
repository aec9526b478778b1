#pragma once
/// \file cell_detail.hpp
/// Internal to the cell's own files (cell.cpp, graph.cpp, capture.cpp, supervisor.cpp): what a
/// frame carries through the flow graph to the supervisor, and the camera thread's notes. Not
/// for other layers; nothing here is part of the cell's interface (cell.hpp).

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cell/cell.hpp"

namespace binpick::cell_detail {

using Clock = std::chrono::steady_clock;

/// Milliseconds from `a` to `b`.
inline double msBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

/// A detection the supervisor may send: above cell.min_score and inside the PC's workspace.
struct Candidate {
  int rank = 0;  ///< of the detection in its frame
  Detection det;
  Eigen::Isometry3d T_rob_pick = Eigen::Isometry3d::Identity();
  int grasp = -1;  ///< the part grasp (part.grasps) the pick executes; -1: the taught reference
  bool used = false;  ///< a request was sent for it (one per candidate, ever)
};

/// A frame's way through the graph. Each node owns it in turn, then the supervisor; the frame
/// itself is shared and immutable.
struct Job {
  std::uint64_t seq = 0;  ///< the cell's frame number (sequencer key)
  FramePtr frame;
  PreparedScene prepared;               ///< prepare -> search -> gather
  std::vector<ClusterSearch> searches;  ///< search -> gather
  LocalizeResult result;
  std::vector<Candidate> candidates;  ///< by rank
  FrameRecord rec;
  Clock::time_point t_start, t_ready;  ///< capture start; candidates ready
  std::string error;                   ///< a stage threw: the frame gives no pick
};
using JobPtr = std::shared_ptr<Job>;

/// From the camera thread: a capture failed (`consecutive` in a row), or one succeeded after
/// failures (`ok`).
struct CameraNote {
  bool ok = true;
  std::string error;
  int consecutive = 0;
};

}  // namespace binpick::cell_detail

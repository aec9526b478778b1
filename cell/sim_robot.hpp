#pragma once
/// \file sim_robot.hpp
/// An in-process simulated robot behind the RobotLink interface: timed motions, a reachability
/// box, missed grasps drawn from a seed, and a grasp hook through which it tells the scene
/// (the synthetic cell camera) which part it took.

#include "cell/cell_config.hpp"
#include "robot_link/robot.hpp"

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

namespace binpick {

/// One pick: Accepted, [pick_ms], Picked or Failed, [clear_ms], Clear, [place_ms], Placed,
/// [return_ms]; a request outside the reachability box (grasp or approach point) is Rejected
/// "unreachable" when its turn comes. Before that, RobotLink's PC checks (ids, pose, the
/// PoseLimits box) refuse as they do for a real link. While one pick runs, one more may wait;
/// a third is Rejected "busy".
class SimRobot : public RobotLink {
 public:
  /// Called at the moment of the grasp (on the robot's thread). Returns true when the gripper
  /// reached a part, which it then holds; false: the grasp fails ("nothing to grasp").
  using GraspHook = std::function<bool(const PickRequest&)>;

  struct Stats {
    /// rejected: by the robot ("busy", "unreachable"); the PC checks' refusals are not counted
    std::uint64_t accepted = 0, picked = 0, placed = 0, failed = 0, rejected = 0;
    double busy_ms = 0;  ///< time spent moving (all four motions), wall clock
  };

  /// Starts the robot's thread. limits and approach_mm: the PC checks of RobotLink, as for a
  /// real link (buildCell passes config.robot.link.limits and .approach_mm).
  explicit SimRobot(const SimRobotConfig& config, GraspHook grasp = {},
                    const PoseLimits& limits = {}, double approach_mm = -1.0);
  ~SimRobot() override;
  SimRobot(const SimRobot&) = delete;
  SimRobot& operator=(const SimRobot&) = delete;

  /// True until stop().
  bool ready() const override;
  std::string describeState() const override;

  Stats stats() const;
  /// The motion time of one successful pick (the four durations, scaled), ms.
  double cycleMs() const;

 protected:
  /// Queues a checked request, or returns "busy" (two already wait or run).
  std::string enqueue(const PickRequest& request, double approach_mm) override;
  /// Aborts the pick in progress and joins the robot's thread.
  void halt() override;

 private:
  /// A queued request and the approach distance RobotLink chose for it.
  struct Queued {
    PickRequest request;
    double approach_mm = 0.0;
  };

  void run();
  /// Sleeps `ms` (scaled); false when stop() interrupted it.
  bool wait(double ms);
  void report(RobotEventKind kind, std::uint64_t id, std::string reason = "");

  SimRobotConfig config_;
  GraspHook grasp_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Queued> queue_;
  bool stop_ = false;
  bool moving_ = false;
  std::string phase_ = "waiting";
  Stats stats_;
  std::mt19937_64 draw_;
  std::thread thread_;
};

}  // namespace binpick

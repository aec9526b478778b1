#pragma once
/// \file cell.hpp
/// The headless cell: a oneTBB flow graph that overlaps capture, localization and robot
/// motion (Eye-to-Hand: the camera may capture as soon as the arm has left its view).
///
///   request queue -> limiter(frames_in_flight) -> capture (async, camera thread)
///     -> prepare (crop, SOR, plane, clusters) -> search (clusters of a frame in parallel)
///     -> gather (rank, polish) -> sequencer(frame seq) -> choose (pick frames, reachability)
///     -> supervisor (dispatch, robot events, faults) -> limiter decrement when a frame is done
///
/// The supervisor is the only place that sends picks: one request per candidate at most, from
/// the newest frame only, at most one request waiting at the robot while another runs. The
/// robot's `clear` (or, with pipelined: false, its `placed`) releases the next capture.
///
/// The parts, internal to the cell: graph.hpp (the flow graph), capture.hpp (the camera thread,
/// retries), supervisor.hpp (picks, scans, robot events, the state machine), status.hpp (the
/// /status JSON); pick_frames.hpp (hand-eye and reference from the config) is public.

#include "cell/camera.hpp"
#include "cell/cell_config.hpp"
#include "cell/metrics.hpp"
#include "cell/pick_frames.hpp"
#include "core/pose.hpp"
#include "robot_link/robot.hpp"
#include "stages/grasp.hpp"
#include "stages/localize.hpp"

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace spdlog {
class logger;
}

namespace binpick {

/// The localization as the graph runs it, injectable (tests and the cycle benchmark use a fake:
/// tests/support/truth_localizer.hpp).
/// `search` is called once per cluster of `prepare`'s result, concurrently (searchClusters).
struct Localizer {
  std::function<PreparedScene(const Frame&)> prepare;
  std::function<ClusterSearch(const Frame&, const PreparedScene&, std::size_t)> search;
  std::function<LocalizeResult(const Frame&, PreparedScene, std::vector<ClusterSearch>)> gather;
  double diameter_mm = 100.0;  ///< the part's diameter (neighbourhoods of picks)
  SymmetryGroup symmetry;      ///< the part's (the pick that turns the wrist least)
  /// With grasps (part.grasps): plans them for a frame's detections (stages/grasp.hpp). The
  /// graph fills the world's robot side (T_rob_cam, R_rob_ref, approach_mm), this the scene's.
  /// Empty: the pick is the taught reference (eqs. 17-19) that turns the wrist least.
  std::function<GraspPlan(const Frame&, const std::vector<Detection>&, GraspWorld)> plan_grasps;
};

/// The PCL pipeline of stages/localize.hpp. PCL's OpenMP classes get one thread: the graph
/// already runs the clusters in parallel.
Localizer pclLocalizer(std::shared_ptr<const Model> model, LocalizeConfig config);

enum class CellState {
  Starting,
  Running,
  BinEmpty,          ///< the last scan showed no part: polling at empty_poll_ms
  NothingPickable,   ///< bin_not_empty_but_nothing_pickable: parts seen, none picked
  CameraError,       ///< captures keep failing: retrying with backoff
  RobotError,        ///< the link is down or refused a request it should take
  Stopping,
  Stopped,
};
const char* toString(CellState s);

/// Per frame: what the log line and /status show.
struct FrameRecord {
  std::uint64_t seq = 0;       ///< the cell's frame number (sequencer key, from 0)
  std::uint64_t id = 0;        ///< the camera's frame id
  std::string source;
  std::size_t clusters = 0, detections = 0, candidates = 0;
  double capture_ms = 0, prepare_ms = 0, search_ms = 0, gather_ms = 0, choose_ms = 0;
  double vision_ms = 0;        ///< capture start to candidates ready
  double hidden_ms = 0;        ///< part of vision_ms during which the robot was moving
  std::string error;           ///< localization error, if any
  /// With grasps: the detections without a feasible grasp, each "rank N: reason" (N from 1, the
  /// reason of its least turned first grasp).
  std::vector<std::string> grasp_refusals;
  /// With grasps: the frame's plan, its candidates' `detection` indexing the frame's detections
  /// (for the status picture). Only the newest frame's record keeps it, not the history.
  std::shared_ptr<const GraspPlan> grasp_plan;
};

enum class PickOutcome { Pending, Placed, Failed, Rejected };

struct PickRecord {
  std::uint64_t request = 0;   ///< request id (unique, increasing)
  std::uint64_t frame_seq = 0, frame_id = 0;
  int rank = 0;                ///< rank of the detection in its frame
  int nth_in_scan = 0;         ///< 0 for the first pick from a scan
  double score = 0;
  Eigen::Isometry3d T_cam_obj = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_rob_pick = Eigen::Isometry3d::Identity();
  PickOutcome outcome = PickOutcome::Pending;
  std::string reason;
  bool picked = false;         ///< the grasp held (Picked seen)
  double cycle_ms = 0;         ///< since the previous pick's start (Accepted); 0 for the first
  double motion_ms = 0;        ///< Accepted to the last event
};

struct CellStatus {
  CellState state = CellState::Starting;
  std::string reason;          ///< why (camera error text, bin empty, stuck...)
  std::optional<FrameRecord> last_frame;
  std::vector<Detection> last_detections;
  std::optional<PickRecord> last_pick;
  CellMetrics metrics;         ///< counters (histograms included)
  int frames_in_flight = 0, max_frames_in_flight = 0;
  std::string robot;           ///< the link's describeState()
  double uptime_s = 0;
};

/// Everything the cell needs besides the camera, robot and localizer.
struct CellSettings {
  CellConfig cell;
  CameraConfig camera;          ///< retries and backoff
  PickFrames frames;            ///< hand-eye and reference
  bool log_cycles = true;
  std::shared_ptr<spdlog::logger> log;  ///< null: a private logger writing to stderr
};

/// Hooks into the cell's life, called on the supervisor thread (keep them short).
struct CellHooks {
  /// The cell is stuck (parts seen, none pickable) and no pick is under way: shake the bin.
  /// False when it cannot.
  std::function<bool()> shake_bin;
  /// A scan found no part in the bin and no pick is under way (called for every such scan; the
  /// cell polls on): a synthetic bin refills here.
  std::function<void()> bin_empty;
  /// A scan left the cell given up on the bin (bin_not_empty_but_nothing_pickable), no pick
  /// under way (called for every such scan): an operator is needed; a synthetic bin refills here.
  std::function<void()> nothing_pickable;
  /// The robot reported Picked for a request (the part left the bin).
  std::function<void(const PickRequest&)> on_picked;
  /// A pick ended (Placed, Failed or Rejected).
  std::function<void(const PickRecord&)> on_pick_done;
  /// A frame was localized (on the graph thread that chose the picks).
  std::function<void(const Frame&, const LocalizeResult&, const FrameRecord&)> on_frame;
};

class Cell {
 public:
  /// The camera and robot must outlive the cell. Nothing runs before start().
  Cell(CellSettings settings, Camera& camera, RobotLink& robot, Localizer localizer,
       CellHooks hooks = {});
  ~Cell();
  Cell(const Cell&) = delete;
  Cell& operator=(const Cell&) = delete;

  /// Builds the graph in its arena and requests the first capture.
  void start();
  /// Stops: no new capture or pick; waits up to `finish` for the pick in progress, then stops
  /// the robot (which aborts it) and the camera, cancels the graph and waits for it until
  /// `deadline`. Returns false when a localization was still running at the deadline (it
  /// finishes in the background; the destructor waits for it). Idempotent.
  bool stop(std::chrono::milliseconds finish = std::chrono::milliseconds(1000),
            std::chrono::milliseconds deadline = std::chrono::milliseconds(1800));

  CellStatus status() const;
  std::string statusJson() const;
  std::string metricsText() const;
  /// Picks so far (the last 1000).
  std::vector<PickRecord> picks() const;
  /// Frames so far (the last 1000).
  std::vector<FrameRecord> frames() const;
  /// Waits until `pred(status())` holds; false on timeout.
  bool waitFor(const std::function<bool(const CellStatus&)>& pred,
               std::chrono::milliseconds timeout) const;
  /// The supervisor's last loop, for the watchdog: steady_clock time of the last turn.
  std::chrono::steady_clock::time_point lastHeartbeat() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick

#pragma once
/// \file supervisor.hpp
/// The cell's supervisor: the only place that sends picks, on a thread of its own. Its inputs
/// arrive in an inbox from other threads (robot link, graph, camera thread) and are handled in
/// batches, each batch followed by a tick (at least every kTick): a localized frame opens it for
/// picks; robot events move the picks along; camera notes report failures and the recovery; the
/// tick sends a pick from the newest scan, asks for the next capture once that scan has nothing
/// more to give, and lets finished frames leave the limiter. Every change of CellState goes
/// through transition(). Internal to the cell.
///
/// Pick rules: one request per candidate at most, from the newest frame only, at most one
/// request waiting at the robot while another runs, at most cell.picks_per_scan picks from one
/// scan and none within cell.neighbourhood of a part already grasped at. The next capture waits
/// for `clear` (pipelined) or for `placed` (sequential).

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "cell/cell_detail.hpp"

namespace binpick::cell_detail {

class Supervisor {
 public:
  using Input = std::variant<RobotEvent, JobPtr, CameraNote>;

  /// The longest wait for input: the tick runs at least this often.
  static constexpr std::chrono::milliseconds kTick{20};

  /// What the supervisor drives in the graph.
  struct Outputs {
    std::function<void(std::uint64_t seq)> request_capture;  ///< a capture of frame `seq`
    std::function<void()> frame_done;  ///< a frame left the cell: the limiter admits one more
  };

  /// The robot must outlive the supervisor. `hooks.on_frame` is not used (the graph calls it).
  Supervisor(const CellSettings& settings, double part_diameter_mm, RobotLink& robot,
             CellHooks hooks, Outputs outputs);
  /// Joins the thread.
  ~Supervisor();
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  // ---- inputs, from any thread
  /// Queues an input for the supervisor's thread.
  void post(Input in);
  /// The requested capture has passed the limiter: a frame in flight (the graph's thread).
  void captureAdmitted();

  // ---- lifecycle, from Cell::start and Cell::stop
  /// Running; starts the thread, which asks for the first capture at once.
  void start();
  /// Stopping: no new capture or pick. Waits until no pick is moving, or until `finish_by`.
  void beginStop(Clock::time_point finish_by);
  /// Ends the thread once it has handled what is queued.
  void join();
  /// Stopped (`began`: when stop() was called, for the log).
  void endStop(bool drained, Clock::time_point began);

  // ---- reads, from any thread
  CellStatus status() const;
  /// The last 1000 picks and frames.
  std::vector<PickRecord> picks() const;
  std::vector<FrameRecord> frames() const;
  /// Waits until `pred(status())` holds; false on timeout.
  bool waitFor(const std::function<bool(const CellStatus&)>& pred,
               std::chrono::milliseconds timeout) const;
  /// steady_clock time of the thread's last turn (for the watchdog).
  Clock::time_point lastHeartbeat() const;

 private:
  /// A frame the supervisor may still pick from, or whose picks are still running.
  struct FrameState {
    JobPtr job;
    bool retired = false;  ///< a newer capture was requested: no more picks from it
    int outstanding = 0;   ///< its picks not yet ended
    int active = 0;        ///< its picks that hold or may still hold a part
    int picked = 0;        ///< its picks whose grasp held
    std::vector<Eigen::Vector3d> disturbed;  ///< camera-frame origins of parts grasped at
  };

  struct PickState {
    PickRequest request;
    PickRecord rec;
    bool cleared = false, accepted = false;
    Clock::time_point t_accepted;
  };
  using Picks = std::map<std::uint64_t, PickState>;  ///< outstanding, by request id

  /// A stretch of robot motion (from the first Accepted to the moment no pick moves).
  struct Interval {
    Clock::time_point start, end;
    bool open = true;
  };

  /// What moves the state; transition() says from where to where.
  enum class Trigger {
    Started,          ///< start()
    CameraFailing,    ///< more failed captures in a row than camera.retries
    CameraRecovered,  ///< a capture succeeded after failures
    BinFoundEmpty,    ///< a scan retired without a cluster (and without an error)
    PartsSeen,        ///< a frame with clusters
    Stuck,            ///< cell.stuck_scans scans with parts but no pick, no shake left
    PartPicked,       ///< a grasp held
    RobotDown,        ///< the link disconnected, or refused a request (it is stopped)
    RobotAnswering,   ///< the robot accepted a pick
    StopRequested,    ///< stop()
    Halted,           ///< stop() is done
  };

  // ---- the thread
  void run();
  /// Waits up to kTick for input and takes it all; false once join() was called and the inbox
  /// is empty.
  bool nextBatch(std::deque<Input>& batch);
  void handle(Input in);

  // ---- the four inputs (mu_ held)
  void onFrame(JobPtr j);
  void onRobotEvent(const RobotEvent& e);
  void onCameraNote(const CameraNote& n);
  void onTick(Clock::time_point now);

  // ---- the state machine (mu_ held)
  /// The state `t` moves the cell to from `from`; nullopt: it stays (and keeps its reason).
  static std::optional<CellState> next(CellState from, Trigger t);
  /// The only place the state changes: to next(state, t) with reason `why`, unless stopping
  /// (then only the stop itself moves it). Entering BinEmpty or NothingPickable counts an event.
  void transition(Trigger t, std::string why);
  /// Stopping or stopped: no pick and no capture any more.
  bool stopping() const;

  // ---- a localized frame
  void captureArrived();
  void bookFrame(const Job& j);
  void logFrame(const Job& j, Clock::time_point now) const;
  void openFrame(JobPtr j);
  /// How long the robot was moving between `a` and `b`.
  double robotOverlapMs(Clock::time_point a, Clock::time_point b) const;

  // ---- robot events
  void unknownRequest(const RobotEvent& e);
  void pickAccepted(PickState& p);
  void pickHeld(PickState& p);
  /// The pick ended: books its outcome, frees its frame's share, records it, calls the hook.
  void endPick(Picks::iterator it, PickOutcome outcome, const std::string& why);
  void releaseFromFrame(const PickState& p);
  void bookOutcome(const PickRecord& rec);
  void robotMoving(Clock::time_point now);
  void robotStill(Clock::time_point now);

  // ---- the tick
  void dispatchFromNewestScan();
  void captureWhenScanSpent(Clock::time_point now);
  void releaseDoneFrames();
  void dispatch(FrameState& f, int candidate);
  PickState newPick(const FrameState& f, const Candidate& c);
  /// A newer capture is wanted: the open frames take no more picks; books each scan's outcome.
  void retireOpenFrames(Clock::time_point now);
  void bookScan(std::uint64_t seq, const FrameState& f, Clock::time_point now);
  /// Shakes the bin when the hook can and shakes are left; true when it did.
  bool shakeBin();
  void pollLater(Clock::time_point now);
  void requestCapture();

  // ---- questions (mu_ held)
  FrameState* current();
  int nextCandidate(const FrameState& f) const;
  FrameState* frameOf(const PickState& p);
  bool allCleared() const;
  bool anyPickMoving() const;
  bool robotCanTake() const;
  int framesInFlight() const;
  void updateInFlight();

  // ---- configuration and collaborators
  const CellSettings settings_;
  const double reach_mm_;  ///< cell.neighbourhood x the part's diameter
  RobotLink& robot_;
  const CellHooks hooks_;
  const Outputs out_;
  const std::shared_ptr<spdlog::logger> log_;

  // ---- the inbox (robot listener, graph, camera thread -> supervisor)
  std::thread thread_;
  std::mutex in_mu_;
  std::condition_variable in_cv_;
  std::deque<Input> inbox_;
  bool quit_ = false;
  std::atomic<Clock::rep> heartbeat_{0};
  std::atomic<bool> admitted_{false};  ///< the requested capture has passed the limiter

  // ---- state, guarded by mu_ (mutable: locked by the const reads, which change nothing)
  mutable std::mutex mu_;
  mutable std::condition_variable changed_;  ///< after each turn and at stop
  CellState state_ = CellState::Starting;
  std::string reason_;
  const Clock::time_point t0_ = Clock::now();
  std::map<std::uint64_t, FrameState> frames_;  ///< by seq, in flight
  Picks picks_;
  std::uint64_t next_seq_ = 0, next_request_ = 1;
  bool capture_pending_ = false;
  Clock::time_point poll_at_{};
  int unproductive_ = 0, shakes_ = 0;
  int max_in_flight_ = 0;
  std::optional<Clock::time_point> last_accept_, last_plan_;
  std::deque<Interval> busy_;        ///< robot motion, last 64
  std::deque<std::uint64_t> ended_;  ///< requests that ended lately
  CellMetrics metrics_;
  std::optional<FrameRecord> last_frame_;
  std::vector<Detection> last_detections_;
  std::deque<PickRecord> history_;
  std::deque<FrameRecord> frame_history_;
};

}  // namespace binpick::cell_detail

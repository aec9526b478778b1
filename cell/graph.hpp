#pragma once
/// \file graph.hpp
/// The cell's oneTBB flow graph, in a task arena of its own (cell.threads):
///
///   requests -> limiter(frames_in_flight) -> capture (async: the camera thread)
///     -> prepare -> search (the frame's clusters in parallel: searchClusters)
///     -> gather -> sequencer(frame seq) -> choose (candidates: score, pick frames, workspace)
///
/// The nodes run the Localizer's steps and nothing else of the localization; choose hands each
/// frame, in frame order, to the supervisor. Once `cancel` is set the bodies skip their work.
/// Internal to the cell.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>

#include "cell/capture.hpp"
#include "cell/cell_detail.hpp"

namespace binpick::cell_detail {

class CellGraph {
 public:
  struct Wiring {
    /// The capture node's body, once a request has passed the limiter: the capture goes to the
    /// camera thread (the node waits for its release).
    std::function<void(CaptureRequest)> capture;
    /// After choose, in frame order: the frame goes to the supervisor.
    std::function<void(JobPtr)> chosen;
  };

  /// Builds the graph in its arena. `on_frame` (may be empty) is called from choose. `robot`
  /// (whose refusal() keeps a pick it would refuse from being a candidate) and `cancel` must
  /// outlive the graph.
  CellGraph(const CellSettings& settings, Localizer localizer,
            decltype(CellHooks::on_frame) on_frame, Wiring wiring, const RobotLink& robot,
            const std::atomic<bool>& cancel);
  /// Waits for the graph, then destroys it in its arena.
  ~CellGraph();
  CellGraph(const CellGraph&) = delete;
  CellGraph& operator=(const CellGraph&) = delete;

  /// Asks for the capture of frame `seq` (from any thread: the work goes to the arena).
  void requestCapture(std::uint64_t seq);
  /// A frame left the cell (no pick of it pending): the limiter admits one more.
  void frameDone();
  /// Waits until every node is idle.
  void waitForAll();

 private:
  struct Nodes;
  std::unique_ptr<Nodes> nodes_;
};

}  // namespace binpick::cell_detail

/// \file graph.cpp
/// The cell's flow graph: its nodes, their wiring, and the bodies that run the Localizer's steps
/// on a frame (prepare, the clusters through searchClusters, gather) and choose its candidates.

#include "cell/graph.hpp"

#include <spdlog/spdlog.h>
#include <tbb/flow_graph.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <exception>
#include <string>
#include <utility>


namespace binpick {

Localizer pclLocalizer(std::shared_ptr<const Model> model, LocalizeConfig config) {
  // The graph runs clusters in parallel on the arena; OpenMP inside would oversubscribe.
  config.normals.threads = 1;
  config.shot.threads = 1;
  auto c = std::make_shared<const LocalizeConfig>(std::move(config));
  Localizer l;
  l.prepare = [c](const Frame& f) { return prepareScene(f.cloud, *c, f.intrinsics); };
  l.search = [c, model](const Frame&, const PreparedScene& p, std::size_t i) {
    return searchCluster(p, i, *model, *c);
  };
  l.gather = [c, model](const Frame&, PreparedScene p, std::vector<ClusterSearch> s) {
    return gatherDetections(std::move(p), std::move(s), *model, *c);
  };
  l.diameter_mm = model->diameter;
  l.symmetry = model->symmetry;
  return l;
}

namespace cell_detail {

namespace flow = tbb::flow;

namespace {

/// A capture request: the frame number it will carry.
struct Token {
  std::uint64_t seq = 0;
};

/// Runs `step`; an exception becomes the frame's error, "<name>: <what>" (the frame then skips
/// the other stages and gives no pick).
template <class F>
void guarded(Job& j, const char* name, F&& step) {
  try {
    step();
  } catch (const std::exception& e) {
    j.error = std::string(name) + ": " + e.what();
  }
}

}  // namespace

struct CellGraph::Nodes {
  using CaptureNode = flow::async_node<Token, JobPtr>;
  using Gateway = CaptureNode::gateway_type;
  using Stage = flow::function_node<JobPtr, JobPtr>;

  Nodes(const CellSettings& settings, Localizer loc, decltype(CellHooks::on_frame) hook, Wiring w,
        const RobotLink& r, const std::atomic<bool>& c)
      : cell(settings.cell),
        frames(settings.frames),
        robot(r),
        log(settings.log),
        localizer(std::move(loc)),
        on_frame(std::move(hook)),
        wiring(std::move(w)),
        cancel(c),
        arena(std::max(1, settings.cell.threads)) {}

  // ---- what the bodies use
  const CellConfig cell;
  const PickFrames frames;
  const RobotLink& robot;
  const std::shared_ptr<spdlog::logger> log;
  const Localizer localizer;
  const decltype(CellHooks::on_frame) on_frame;
  const Wiring wiring;
  const std::atomic<bool>& cancel;

  // ---- the graph, built, run and destroyed in the arena
  tbb::task_arena arena;
  std::unique_ptr<flow::graph> graph;
  std::unique_ptr<flow::queue_node<Token>> requests;
  std::unique_ptr<flow::limiter_node<Token>> limiter;
  std::unique_ptr<CaptureNode> capture;
  std::unique_ptr<Stage> prepare, search, gather;
  std::unique_ptr<flow::sequencer_node<JobPtr>> sequencer;
  std::unique_ptr<flow::function_node<JobPtr, flow::continue_msg>> choose;

  void build() {
    arena.execute([&] {
      graph = std::make_unique<flow::graph>();
      auto& g = *graph;
      requests = std::make_unique<flow::queue_node<Token>>(g);
      limiter = std::make_unique<flow::limiter_node<Token>>(
          g, static_cast<std::size_t>(std::max(1, cell.frames_in_flight)));
      capture = std::make_unique<CaptureNode>(g, flow::serial, [this](const Token& t, Gateway& gw) {
        gw.reserve_wait();  // released by the camera thread
        wiring.capture(CaptureRequest{t.seq, [&gw](JobPtr j) { gw.try_put(std::move(j)); },
                                      [&gw] { gw.release_wait(); }});
      });
      prepare = std::make_unique<Stage>(g, flow::unlimited,
                                        [this](JobPtr j) { return runPrepare(std::move(j)); });
      search = std::make_unique<Stage>(g, flow::unlimited,
                                       [this](JobPtr j) { return runSearch(std::move(j)); });
      gather = std::make_unique<Stage>(g, flow::unlimited,
                                       [this](JobPtr j) { return runGather(std::move(j)); });
      sequencer = std::make_unique<flow::sequencer_node<JobPtr>>(
          g, [](const JobPtr& j) { return static_cast<std::size_t>(j->seq); });
      choose = std::make_unique<flow::function_node<JobPtr, flow::continue_msg>>(
          g, flow::serial, [this](JobPtr j) {
            runChoose(std::move(j));
            return flow::continue_msg();
          });
      flow::make_edge(*requests, *limiter);
      flow::make_edge(*limiter, *capture);
      flow::make_edge(*capture, *prepare);
      flow::make_edge(*prepare, *search);
      flow::make_edge(*search, *gather);
      flow::make_edge(*gather, *sequencer);
      flow::make_edge(*sequencer, *choose);
    });
  }

  void teardown() {
    arena.execute([&] {
      if (graph) graph->wait_for_all();
      choose.reset();
      sequencer.reset();
      gather.reset();
      search.reset();
      prepare.reset();
      capture.reset();
      limiter.reset();
      requests.reset();
      graph.reset();
    });
  }

  /// Stopping, or an earlier stage failed: the frame passes through untouched.
  bool skip(const Job& j) const { return cancel || !j.error.empty(); }

  JobPtr runPrepare(JobPtr j) {
    if (skip(*j)) return j;
    const auto t = Clock::now();
    guarded(*j, "prepare", [&] { j->prepared = localizer.prepare(*j->frame); });
    j->rec.prepare_ms = msBetween(t, Clock::now());
    j->rec.clusters = j->prepared.clusters.size();
    return j;
  }

  JobPtr runSearch(JobPtr j) {
    if (skip(*j)) return j;
    const auto t = Clock::now();
    guarded(*j, "search", [&] {
      // The clusters of one frame in parallel, on the cell's arena.
      j->searches = searchClusters(
          j->prepared.clusters.size(),
          [&](std::size_t i) { return localizer.search(*j->frame, j->prepared, i); }, &cancel);
    });
    j->rec.search_ms = msBetween(t, Clock::now());
    return j;
  }

  JobPtr runGather(JobPtr j) {
    if (skip(*j)) return j;
    const auto t = Clock::now();
    guarded(*j, "gather", [&] {
      j->result = localizer.gather(*j->frame, std::move(j->prepared), std::move(j->searches));
    });
    j->prepared = PreparedScene{};
    j->searches.clear();
    j->rec.gather_ms = msBetween(t, Clock::now());
    return j;
  }

  /// The detections a pick may be sent for, by rank: at least cell.min_score, and a pick pose
  /// the robot link would not refuse (RobotLink::refusal, the check its submit() makes).
  std::vector<Candidate> candidatesOf(const Frame& frame, const std::vector<Detection>& detections,
                                      FrameRecord& rec) const {
    if (localizer.plan_grasps) return graspCandidatesOf(frame, detections, rec);
    std::vector<Candidate> candidates;
    int rank = 0;
    for (const auto& d : detections) {
      Candidate c;
      c.rank = rank++;
      c.det = d;
      if (d.score < cell.min_score) continue;
      c.T_rob_pick = leastTurnPick(frames, localizer.symmetry, d.T_cam_obj);
      if (!robot.refusal({0, 0, c.rank, c.T_rob_pick, cell.approach_mm}).empty()) continue;
      candidates.push_back(c);
    }
    return candidates;
  }

  /// With grasps: per detection its best feasible grasp (the plan's order: by score), the pick
  /// pose that grasp's TCP; a detection with none is noted with the reason of its first grasp.
  std::vector<Candidate> graspCandidatesOf(const Frame& frame,
                                           const std::vector<Detection>& detections,
                                           FrameRecord& rec) const {
    GraspWorld world;
    world.T_rob_cam = frames.T_rob_cam;
    world.R_rob_ref = frames.T_rob_ref.linear();
    world.approach_mm = cell.approach_mm;
    std::vector<Detection> pickable;
    std::vector<int> ranks;
    for (std::size_t i = 0; i < detections.size(); ++i)
      if (detections[i].score >= cell.min_score) {
        pickable.push_back(detections[i]);
        ranks.push_back(static_cast<int>(i));
      }
    const GraspPlan plan = localizer.plan_grasps(frame, pickable, world);
    auto shown = std::make_shared<GraspPlan>(plan);  // by the frame's own detection indices
    for (GraspCandidate& g : shown->candidates) g.detection = ranks[static_cast<std::size_t>(g.detection)];
    rec.grasp_plan = std::move(shown);
    std::vector<Candidate> candidates;
    std::vector<bool> taken(pickable.size(), false), noted(pickable.size(), false);
    for (const GraspCandidate& g : plan.candidates) {
      const auto d = static_cast<std::size_t>(g.detection);
      if (taken[d]) continue;
      if (!g.feasible()) {
        if (!noted[d])
          rec.grasp_refusals.push_back("rank " + std::to_string(ranks[d] + 1) + ": " + g.refusal);
        noted[d] = true;
        continue;
      }
      Candidate c;
      c.rank = ranks[d];
      c.det = pickable[d];
      c.T_rob_pick = g.T_rob_tcp;
      c.grasp = g.grasp;
      const std::string why = robot.refusal({0, 0, c.rank, c.T_rob_pick, cell.approach_mm});
      if (!why.empty()) continue;
      taken[d] = true;
      candidates.push_back(c);
    }
    return candidates;
  }

  void runChoose(JobPtr j) {
    const auto t = Clock::now();
    if (j->error.empty() && !cancel)
      guarded(*j, "grasps", [&] { j->candidates = candidatesOf(*j->frame, j->result.detections, j->rec); });
    j->t_ready = Clock::now();
    FrameRecord& rec = j->rec;
    rec.choose_ms = msBetween(t, j->t_ready);
    rec.detections = j->result.detections.size();
    rec.candidates = j->candidates.size();
    rec.vision_ms = msBetween(j->t_start, j->t_ready);
    rec.error = j->error;
    if (on_frame && !cancel) {
      try {
        on_frame(*j->frame, j->result, rec);
      } catch (const std::exception& e) {
        log->warn("frame hook: {}", e.what());
      }
    }
    wiring.chosen(std::move(j));
  }
};

CellGraph::CellGraph(const CellSettings& settings, Localizer localizer,
                     decltype(CellHooks::on_frame) on_frame, Wiring wiring,
                     const RobotLink& robot, const std::atomic<bool>& cancel)
    : nodes_(std::make_unique<Nodes>(settings, std::move(localizer), std::move(on_frame),
                                     std::move(wiring), robot, cancel)) {
  nodes_->build();
}

CellGraph::~CellGraph() { nodes_->teardown(); }

void CellGraph::requestCapture(std::uint64_t seq) {
  nodes_->requests->try_put(Token{seq});  // graph tasks go to the graph's arena, from any thread
}

void CellGraph::frameDone() { nodes_->limiter->decrementer().try_put(flow::continue_msg()); }

void CellGraph::waitForAll() {
  nodes_->arena.execute([&] { nodes_->graph->wait_for_all(); });
}

}  // namespace cell_detail
}  // namespace binpick

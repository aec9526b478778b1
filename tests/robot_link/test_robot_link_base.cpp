// The RobotLink base (robot_link/robot.hpp) with a fake implementation and no network: the
// checks every link shares (stopped, ids, approach override, pose), the events held before
// setListener, a listener that calls back into submit, and refusal() for the cell's planner.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <string>
#include <vector>

#include "robot_link/robot.hpp"
#include "support/link_test_support.hpp"

namespace {

using namespace binpick;
using binpick::testing::Recorder;
using K = RobotEventKind;

/// Records what reaches enqueue; refuses with `refuse` when it is set.
class FakeLink final : public RobotLink {
 public:
  explicit FakeLink(const PoseLimits& limits = {}, double approach_mm = -1.0,
                    std::uint64_t max_id = kNoIdCap)
      : RobotLink(limits, approach_mm, max_id) {}
  ~FakeLink() override { stop(); }

  bool ready() const override { return true; }
  std::string describeState() const override { return "fake"; }

  /// An event from "the link's thread" (here: the caller's).
  void report(const RobotEvent& e) { emit(e); }

  struct Queued {
    std::uint64_t id;
    double approach_mm;
  };
  std::vector<Queued> queued() const {
    std::lock_guard<std::mutex> lk(mu_);
    return queued_;
  }
  int halts() const {
    std::lock_guard<std::mutex> lk(mu_);
    return halts_;
  }
  std::string refuse;

 private:
  std::string enqueue(const PickRequest& r, double approach_mm) override {
    std::lock_guard<std::mutex> lk(mu_);
    if (!refuse.empty()) return refuse;
    queued_.push_back({r.id, approach_mm});
    return "";
  }
  void halt() override {
    std::lock_guard<std::mutex> lk(mu_);
    ++halts_;
  }

  mutable std::mutex mu_;
  std::vector<Queued> queued_;
  int halts_ = 0;
};

/// A pick straight down at (x, y, z) mm, inside the default workspace.
PickRequest down(std::uint64_t id, double x = 600, double y = 0, double z = -300,
                 double approach = 80) {
  return binpick::testing::downPick(id, x, y, z, approach);
}

TEST(RobotLinkBase, IdsMustBePositiveIncreasingAndUnderTheCap) {
  FakeLink link({}, -1.0, 100);
  Recorder rec;
  link.setListener(rec.listener());
  EXPECT_TRUE(link.submit(down(0)));
  EXPECT_TRUE(link.submit(down(101)));
  EXPECT_TRUE(link.submit(down(7)));
  EXPECT_TRUE(link.submit(down(7)));  // reused
  EXPECT_TRUE(link.submit(down(3)));  // smaller
  EXPECT_TRUE(link.submit(down(8)));
  ASSERT_EQ(link.queued().size(), 2u);
  EXPECT_EQ(link.queued()[0].id, 7u);
  EXPECT_EQ(link.queued()[1].id, 8u);
  // Rejected is delivered before submit returns
  EXPECT_EQ(rec.reason(K::Rejected, 0), "bad_id: request id must be 1..100 (PC check)");
  EXPECT_EQ(rec.reason(K::Rejected, 101), "bad_id: request id must be 1..100 (PC check)");
  EXPECT_EQ(rec.kinds(7), std::vector<K>{K::Rejected});  // the second 7 only
  EXPECT_EQ(rec.reason(K::Rejected, 7), "bad_id: request ids must increase (PC check)");
  EXPECT_EQ(rec.count(K::Rejected, 3), 1);
  EXPECT_EQ(rec.count(K::Rejected, 8), 0);

  FakeLink uncapped;  // no id cap
  Recorder rec2;
  uncapped.setListener(rec2.listener());
  EXPECT_TRUE(uncapped.submit(down(0)));
  EXPECT_TRUE(uncapped.submit(down(5'000'000'000ULL)));
  EXPECT_EQ(rec2.reason(K::Rejected, 0), "bad_id: request id must be > 0 (PC check)");
  ASSERT_EQ(uncapped.queued().size(), 1u);
  EXPECT_EQ(uncapped.queued()[0].id, 5'000'000'000ULL);
}

TEST(RobotLinkBase, PoseRefusalIsRejectedAndTheIdMayBeUsedAgain) {
  FakeLink link;
  Recorder rec;
  link.setListener(rec.listener());
  link.submit(down(1, 9000));         // outside the box
  link.submit(down(1, 600, 0, 450));  // approach point above the box
  PickRequest nan = down(1);
  nan.T_rob_pick.translation().x() = std::nan("");
  link.submit(nan);
  link.submit(down(1));  // refused requests left no trace: 1 is still free
  EXPECT_EQ(rec.count(K::Rejected, 1), 3) << rec.dump();
  EXPECT_EQ(rec.events()[0].reason.rfind("workspace: grasp", 0), 0u);
  EXPECT_EQ(rec.events()[1].reason.rfind("workspace: approach", 0), 0u);
  EXPECT_EQ(rec.events()[2].reason.rfind("nan", 0), 0u);
  ASSERT_EQ(link.queued().size(), 1u);
  EXPECT_EQ(link.queued()[0].approach_mm, 80.0);  // the request's own
}

TEST(RobotLinkBase, ApproachOverrideIsWhatIsCheckedAndQueued) {
  PoseLimits lim;
  lim.max_approach_mm = 200;
  FakeLink link(lim, 150.0);
  Recorder rec;
  link.setListener(rec.listener());
  link.submit(down(1, 600, 0, -300, 400));  // 400 > 200, but the link uses 150
  ASSERT_EQ(link.queued().size(), 1u);
  EXPECT_EQ(link.queued()[0].approach_mm, 150.0);
  // refusal() uses the override too: 420 + 150 leaves the box (z max 500), 420 + 50 would not
  EXPECT_EQ(link.refusal(down(0, 600, 0, 420, 50)).rfind("workspace: approach", 0), 0u);
  FakeLink plain(lim);
  EXPECT_EQ(plain.refusal(down(0, 600, 0, 420, 50)), "");
  EXPECT_EQ(plain.refusal(down(0, 600, 0, -300, 400)).rfind("approach", 0), 0u);
  EXPECT_EQ(link.refusal(down(0)), "");  // ids are not looked at
  EXPECT_EQ(rec.events().size(), 0u);    // refusal() emits nothing
}

TEST(RobotLinkBase, EnqueueRefusalIsRejectedAndFreesTheId) {
  FakeLink link;
  Recorder rec;
  link.setListener(rec.listener());
  link.refuse = "busy";
  link.submit(down(4));
  link.refuse.clear();
  link.submit(down(4));
  EXPECT_EQ(rec.kinds(4), std::vector<K>{K::Rejected});
  EXPECT_EQ(rec.reason(K::Rejected, 4), "busy");
  ASSERT_EQ(link.queued().size(), 1u);
}

TEST(RobotLinkBase, EventsBeforeTheListenerAreHeldInOrder) {
  FakeLink link;
  link.report({K::Disconnected, 0, "connect: refused"});
  link.submit(down(0));  // Rejected, held
  link.report({K::Accepted, 1, ""});
  Recorder rec;
  link.setListener(rec.listener());
  const auto ev = rec.events();
  ASSERT_EQ(ev.size(), 3u) << rec.dump();
  EXPECT_EQ(ev[0].kind, K::Disconnected);
  EXPECT_EQ(ev[1].kind, K::Rejected);
  EXPECT_EQ(ev[2].kind, K::Accepted);
}

TEST(RobotLinkBase, ListenerMaySubmitTheNextCandidateFromARejected) {
  FakeLink link;
  std::vector<std::uint64_t> seen;
  link.setListener([&](const RobotEvent& e) {
    seen.push_back(e.request_id);
    if (e.kind == K::Rejected && e.request_id < 3) link.submit(down(e.request_id + 1, 9000));
  });
  link.submit(down(1, 9000));  // 1, 2 and 3 are refused, each submitted from the listener
  EXPECT_EQ(seen, (std::vector<std::uint64_t>{1, 2, 3}));
  link.submit(down(1));
  EXPECT_EQ(link.queued().size(), 1u);
}

TEST(RobotLinkBase, StopRefusesLaterSubmitsWithoutEventsAndIsIdempotent) {
  FakeLink link;
  Recorder rec;
  link.setListener(rec.listener());
  ASSERT_TRUE(link.submit(down(1)));
  link.stop();
  link.stop();
  EXPECT_EQ(link.halts(), 2);
  EXPECT_FALSE(link.submit(down(2)));
  EXPECT_FALSE(link.submit(down(3, 9000)));  // stopped comes first: no Rejected either
  EXPECT_EQ(rec.events().size(), 0u);
  EXPECT_EQ(link.queued().size(), 1u);
}

}  // namespace

// The status page of `binpick run`: what the endpoint serves (HTML with every asset
// inline, /frame.png, /history.json, the version in /status), and what a headless Chromium
// shows after the page's JS ran: the last frame's picture loaded, the state in words and
// colour, the plots, all changing as frames come in.
#include <gtest/gtest.h>

#include "app/app_config.hpp"
#include "support/run_process.hpp"

#include <httplib.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <thread>

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

const char* const kChromium = "/usr/bin/chromium";

/// `binpick run` on a small, quick synthetic cell: 4 parts at 384x240 (clusters from 60 points;
/// the first frame takes about 6 s here), a fast simulated robot, and a short empty-bin poll so
/// that frames keep coming after the bin is empty.
fs::path quickCellConfig() {
  const fs::path p =
      fs::temp_directory_path() / ("binpick_page_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(p) << "base: " << binpick::configPath("cell_sim.yaml") << R"(
camera:
  synthetic: {parts: 4, downscale: 5, seed: 2}
localize:
  clusters: {min_points: 60}
robot:
  sim: {time_scale: 0.2, fail_rate: 0}
cell:
  empty_poll_ms: 300
  stuck_scans: 100
service:
  port: 0
)";
  return p;
}

using binpick::testing::RunProcess;

/// The status page's port from the service's log line (-1 on timeout).
int pagePort(RunProcess& run, std::chrono::seconds timeout) {
  const std::string port = run.waitFor(std::regex("status page http://127.0.0.1:(\\d+)/"), timeout);
  return port.empty() ? -1 : std::stoi(port);
}

/// /status as JSON (null when it does not answer).
nlohmann::json status(int port) {
  httplib::Client http("127.0.0.1", port);
  auto r = http.Get("/status");
  if (!r || r->status != 200) return nullptr;
  return nlohmann::json::parse(r->body, nullptr, false);
}

/// Waits until /status counts more than `frames` frames; returns the count (or -1).
long waitForFrames(int port, long frames, std::chrono::seconds timeout) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    const auto s = status(port);
    if (s.is_object()) {
      const long n = s["counters"]["frames"].get<long>();
      if (n > frames) return n;
    }
    std::this_thread::sleep_for(200ms);
  }
  return -1;
}

/// The DOM after the page's JS ran for a few (virtual) seconds.
std::string dumpDom(int port) {
  char dir[] = "/tmp/binpick_chromium_XXXXXX";
  if (!mkdtemp(dir)) return "";
  const std::string cmd =
      std::string("timeout 90 ") + kChromium +
      " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run"
      " --disable-background-networking --disable-component-update --disable-sync"
      " --disable-dev-shm-usage --user-data-dir=" + dir +
      " --virtual-time-budget=4000 --dump-dom http://127.0.0.1:" + std::to_string(port) +
      "/ 2>/dev/null";
  std::string out;
  if (FILE* f = popen(cmd.c_str(), "r")) {
    char buf[4096];
    std::size_t n;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
    pclose(f);
  }
  fs::remove_all(dir);
  return out;
}

/// The opening tag of the element with this id ("" when absent).
std::string tagWithId(const std::string& dom, const std::string& id) {
  std::smatch m;
  if (std::regex_search(dom, m, std::regex("<[a-z]+[^>]*\\bid=\"" + id + "\"[^>]*>"))) return m[0];
  return "";
}
std::string attr(const std::string& tag, const std::string& name) {
  std::smatch m;
  if (std::regex_search(tag, m, std::regex("\\b" + name + "=\"([^\"]*)\""))) return m[1];
  return "";
}
/// The text of a leaf element with this id.
std::string textOf(const std::string& dom, const std::string& id) {
  std::smatch m;
  if (std::regex_search(dom, m, std::regex("\\bid=\"" + id + "\"[^>]*>([^<]*)<"))) return m[1];
  return "";
}
long number(const std::string& s) { return s.empty() ? -1 : std::stol(s); }

struct PageView {
  std::string state, state_class, img_key;
  bool img_loaded = false;
  long img_width = -1, frames = -1, stage_points = -1, polls = -1;
};
PageView readPage(const std::string& dom) {
  PageView v;
  v.state = textOf(dom, "state");
  v.state_class = attr(tagWithId(dom, "state"), "class");
  const std::string img = tagWithId(dom, "frame");
  v.img_loaded = attr(img, "data-loaded") == "1";
  v.img_width = number(attr(img, "data-width"));
  v.img_key = attr(img, "data-key");
  v.frames = number(textOf(dom, "counter-frames"));
  v.stage_points = number(attr(tagWithId(dom, "stageplot"), "data-points"));
  std::smatch m;
  if (std::regex_search(dom, m, std::regex("<body[^>]*data-polls=\"(\\d+)\"")))
    v.polls = std::stol(m[1]);
  return v;
}

TEST(StatusPage, ServesSelfContainedPageFramePictureHistoryAndVersion) {
  const fs::path cfg = quickCellConfig();
  RunProcess run(cfg);
  const int port = pagePort(run, 30s);
  ASSERT_GT(port, 0) << run.log;
  httplib::Client http("127.0.0.1", port);
  auto page = http.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->get_header_value("Content-Type").find("text/html"), std::string::npos);
  EXPECT_NE(page->body.find("<script>"), std::string::npos);
  EXPECT_NE(page->body.find("/frame.png"), std::string::npos);
  // every asset inline: no external script, stylesheet or image
  EXPECT_FALSE(std::regex_search(page->body, std::regex("(src|href)=\"?(https?:)?//")));
  EXPECT_EQ(page->body.find("<link"), std::string::npos);

  const auto s = status(port);
  ASSERT_TRUE(s.is_object());
  EXPECT_EQ(s["version"], BINPICK_VERSION);

  ASSERT_GT(waitForFrames(port, 0, 90s), 0) << run.log;
  auto png = http.Get("/frame.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  ASSERT_GT(png->body.size(), 8u);
  EXPECT_EQ(png->body.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  auto hist = http.Get("/history.json");
  ASSERT_TRUE(hist);
  const auto h = nlohmann::json::parse(hist->body, nullptr, false);
  ASSERT_TRUE(h.is_object()) << hist->body;
  ASSERT_TRUE(h["frames"].is_array());
  EXPECT_GE(h["frames"].size(), 1u);
  EXPECT_TRUE(h["frames"][0].contains("search"));
  EXPECT_TRUE(h["cycle_ms"].is_array());
  fs::remove(cfg);
}

TEST(StatusPage, HeadlessChromiumShowsPictureStateAndPlotsThatChange) {
  if (!fs::exists(kChromium))
    GTEST_SKIP() << kChromium << " is not installed (apt-get install chromium)";
  const fs::path cfg = quickCellConfig();
  RunProcess run(cfg);
  const int port = pagePort(run, 30s);
  ASSERT_GT(port, 0) << run.log;
  const long f0 = waitForFrames(port, 0, 90s);
  ASSERT_GT(f0, 0) << "no frame within 90 s\n" << run.log;

  const std::string dom1 = dumpDom(port);
  ASSERT_FALSE(dom1.empty()) << "chromium printed nothing";
  const PageView a = readPage(dom1);
  const std::set<std::string> states = {"starting", "running", "bin_empty",
                                        "bin_not_empty_but_nothing_pickable", "camera_error",
                                        "robot_error", "stopping", "stopped"};
  EXPECT_EQ(states.count(a.state), 1u) << "state word '" << a.state << "'\n" << dom1;
  EXPECT_EQ(a.state_class, a.state) << "the state's colour class";
  EXPECT_TRUE(a.img_loaded) << dom1;
  EXPECT_GT(a.img_width, 0) << dom1;
  EXPECT_GE(a.frames, f0) << dom1;
  EXPECT_GT(a.stage_points, 0) << dom1;
  EXPECT_GE(a.polls, 1) << dom1;

  // More frames, then the page again: counters, plot and picture moved on.
  run.drain(50);
  ASSERT_GT(waitForFrames(port, a.frames + 1, 90s), a.frames + 1) << run.log;
  const std::string dom2 = dumpDom(port);
  const PageView b = readPage(dom2);
  EXPECT_GT(b.frames, a.frames) << dom2;
  EXPECT_GT(b.stage_points, a.stage_points) << dom2;
  EXPECT_TRUE(b.img_loaded) << dom2;
  EXPECT_NE(b.img_key, a.img_key) << "the picture was not reloaded for the new frame";
  EXPECT_EQ(states.count(b.state), 1u) << b.state;
  RecordProperty("frames", std::to_string(a.frames) + " -> " + std::to_string(b.frames));
  fs::remove(cfg);
}

}  // namespace

// The GenICam camera (camera.kind: genicam) against Aravis' fake GigE Vision camera on the
// loopback interface, serving depth frames rendered by the synthesis with the structured-light
// sensor model: triggered frames in order and exact to the depth count, the errors a camera
// can cause, and the cell capturing, localizing and picking through it while the camera is
// stopped and started again.
#include <gtest/gtest.h>

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

#include "app/app_config.hpp"
#include "app/cell_rig.hpp"
#include "cell/genicam_camera.hpp"
#include "cloud/mesh.hpp"
#include "sim/synth.hpp"
#include "support/fake_gige.hpp"
#include "support/link_test_support.hpp"

namespace {

using namespace binpick;
using binpick::testing::FakeGigeCamera;
using binpick::testing::depthCounts;
using binpick::testing::waitUntil;
namespace fs = std::filesystem;

/// How long a test waits for what it expects (a loaded 2-core machine runs everything slowly).
/// A wait ends as soon as its condition holds: this bounds only a failing test.
constexpr std::chrono::seconds kWait{60};
constexpr double kScaleMm = 0.05;  // mm per count: 1 m is 20,000 counts

/// Five brackets at 480x300, seen through the structured-light model at its defaults.
SynthScene scene() {
  SynthConfig sc;
  sc.count = 5;
  sc.seed = 7;
  sc.downscale = 4;
  sc.sensor.kind = "structured_light";
  return synthesizeScene(loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl"), sc);
}

GenicamCameraConfig configFor(const FakeGigeCamera& fake, const Intrinsics& K) {
  GenicamCameraConfig c;
  c.device = fake.deviceId();
  c.pixel_format = "Mono16";  // the fake camera's depth: it offers no Coord3D formats
  c.depth_scale_mm = kScaleMm;
  c.fx_px = K.fx;
  c.fy_px = K.fy;
  c.cx_px = K.cx;
  c.cy_px = K.cy;
  c.width = K.width;
  c.height = K.height;
  return c;
}

std::string errorOf(GenicamCamera& cam) {
  try {
    cam.capture();
  } catch (const CameraError& e) {
    return e.what();
  }
  return "";
}

TEST(Genicam, TriggeredFramesArriveInOrderExactToTheCount) {
  const SynthScene s = scene();
  FakeGigeCamera fake;
  ASSERT_TRUE(fake.running());
  fake.setDepth(depthCounts(*s.cloud, kScaleMm));
  GenicamCamera cam(configFor(fake, s.intrinsics), 5000);
  for (int k = 0; k < 5; ++k) {
    const Frame f = cam.capture();
    EXPECT_EQ(f.id, static_cast<std::uint64_t>(k));
    ASSERT_TRUE(f.cloud);
    ASSERT_EQ(f.cloud->width, static_cast<std::uint32_t>(s.intrinsics.width));
    ASSERT_EQ(f.cloud->height, static_cast<std::uint32_t>(s.intrinsics.height));
    ASSERT_TRUE(f.intrinsics);
    EXPECT_DOUBLE_EQ(f.intrinsics->fx, s.intrinsics.fx);
    // every return where the scene has one, within half a count of its depth
    std::size_t returns = 0, wrong = 0;
    for (std::size_t i = 0; i < s.cloud->size(); ++i) {
      const auto& a = (*s.cloud)[i];
      const auto& b = (*f.cloud)[i];
      const bool has = std::isfinite(a.z) && a.z > 0;
      if (has != std::isfinite(b.z)) {
        ++wrong;
        continue;
      }
      if (!has) continue;
      ++returns;
      if (std::abs(a.z - b.z) > kScaleMm / 2 + 1e-3 || std::abs(a.x - b.x) > 0.01 ||
          std::abs(a.y - b.y) > 0.01)
        ++wrong;
    }
    EXPECT_GT(returns, s.cloud->size() / 2);
    EXPECT_EQ(wrong, 0u) << "frame " << k;
  }
  const auto st = cam.stats();
  EXPECT_EQ(st.frames, 5u);
  EXPECT_EQ(st.connects, 1u);
  EXPECT_EQ(st.lost, 0u);
  EXPECT_EQ(st.timeouts, 0u);
  // triggered: one frame per capture, none in between (and one per incomplete frame asked
  // for again, on a loaded machine)
  EXPECT_EQ(fake.fills(), static_cast<int>(st.frames + st.incomplete));
}

TEST(Genicam, AFormatWeDoNotReadIsAnErrorNamingItThenTheCameraIsSetUpAgain) {
  const SynthScene s = scene();
  FakeGigeCamera fake;
  ASSERT_TRUE(fake.running());
  fake.setDepth(depthCounts(*s.cloud, kScaleMm));
  GenicamCamera cam(configFor(fake, s.intrinsics), 5000);
  ASSERT_NO_THROW(cam.capture());
  // someone switches the camera to 8-bit grey behind binpick's back
  ASSERT_TRUE(arv_fake_camera_write_register(fake.fake(), ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT,
                                             ARV_PIXEL_FORMAT_MONO_8));
  const std::string e = errorOf(cam);
  EXPECT_NE(e.find(fake.deviceId()), std::string::npos) << e;
  EXPECT_NE(e.find("sends pixel format Mono8"), std::string::npos) << e;
  EXPECT_NE(e.find("camera.genicam.pixel_format"), std::string::npos) << e;
  // the next capture connects again and sets Mono16
  const Frame f = cam.capture();
  EXPECT_EQ(f.cloud->size(), s.cloud->size());
  EXPECT_EQ(cam.stats().connects, 2u);
}

TEST(Genicam, ErrorsNameTheDeviceAndTheKey) {
  FakeGigeCamera fake;
  ASSERT_TRUE(fake.running());
  Intrinsics K;
  K.width = 64;
  K.height = 48;
  {  // no such camera
    GenicamCameraConfig c = configFor(fake, K);
    c.device = "Aravis-Fake-NOSUCH";
    GenicamCamera cam(c, 1000);
    const std::string e = errorOf(cam);
    EXPECT_NE(e.find("'Aravis-Fake-NOSUCH': not found"), std::string::npos) << e;
    EXPECT_NE(e.find("camera.genicam.device"), std::string::npos) << e;
  }
  {  // no scale given, and the camera has no Scan3dCoordinateScale
    GenicamCameraConfig c = configFor(fake, K);
    c.depth_scale_mm = 0;
    GenicamCamera cam(c, 1000);
    const std::string e = errorOf(cam);
    EXPECT_NE(e.find("camera.genicam.depth_scale_mm"), std::string::npos) << e;
  }
  {  // no intrinsics given, and none on the camera
    GenicamCameraConfig c = configFor(fake, K);
    c.fx_px = 0;
    GenicamCamera cam(c, 1000);
    const std::string e = errorOf(cam);
    EXPECT_NE(e.find("camera.genicam.fx_px"), std::string::npos) << e;
  }
  {  // a format the camera does not offer
    GenicamCameraConfig c = configFor(fake, K);
    c.pixel_format = "Coord3D_ABC32f";
    GenicamCamera cam(c, 1000);
    const std::string e = errorOf(cam);
    EXPECT_NE(e.find("refuses Coord3D_ABC32f"), std::string::npos) << e;
    EXPECT_NE(e.find("Mono16"), std::string::npos) << e;  // what it offers
  }
}

TEST(Genicam, TheCellCapturesLocalizesAndPicksThroughItAcrossACameraRestart) {
  const SynthScene s = scene();
  FakeGigeCamera fake;
  ASSERT_TRUE(fake.running());
  fake.setDepth(depthCounts(*s.cloud, kScaleMm));
  const GenicamCameraConfig g = configFor(fake, s.intrinsics);
  const fs::path cfg = fs::temp_directory_path() / ("binpick_genicam_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(cfg) << "base: " << configPath("cell_sim.yaml") << "\n"
                     << "camera:\n  kind: genicam\n  timeout_ms: 2000\n  retries: 1\n"
                     << "  backoff_min_ms: 50\n  backoff_max_ms: 200\n  genicam:\n"
                     << "    device: " << g.device << "\n    pixel_format: Mono16\n"
                     << "    depth_scale_mm: " << kScaleMm << "\n    fx_px: " << g.fx_px
                     << "\n    fy_px: " << g.fy_px << "\n    cx_px: " << g.cx_px
                     << "\n    cy_px: " << g.cy_px << "\n    width: " << g.width
                     << "\n    height: " << g.height << "\n"
                     << "robot:\n  sim: {time_scale: 0.05, fail_rate: 0}\n"
                     << "service:\n  port: 0\n";
  const AppConfig config = loadAppConfig(cfg.string());
  RigOptions opt;
  opt.log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  auto rig = buildCell(config, std::move(opt));
  auto* cam = dynamic_cast<GenicamCamera*>(rig->camera.get());
  ASSERT_NE(cam, nullptr);
  rig->cell->start();
  // a real localization of the camera's frames gives picks
  ASSERT_TRUE(rig->cell->waitFor([](const CellStatus& st) { return st.metrics.picks >= 1; }, kWait))
      << rig->cell->status().reason;
  // the camera goes away: the cell shows camera_error with the device in the reason
  fake.stop();
  ASSERT_TRUE(rig->cell->waitFor(
      [](const CellStatus& st) { return st.state == CellState::CameraError; }, kWait))
      << toString(rig->cell->status().state);
  EXPECT_NE(rig->cell->status().reason.find(g.device), std::string::npos)
      << rig->cell->status().reason;
  const auto picks_before = rig->cell->status().metrics.picks;
  // it comes back: the cell reconnects and picks again
  ASSERT_TRUE(fake.start());
  fake.setDepth(depthCounts(*s.cloud, kScaleMm));
  ASSERT_TRUE(rig->cell->waitFor(
      [&](const CellStatus& st) {
        return st.state == CellState::Running && st.metrics.picks > picks_before;
      },
      kWait))
      << toString(rig->cell->status().state) << " " << rig->cell->status().reason;
  EXPECT_TRUE(rig->cell->stop(kWait, kWait));
  EXPECT_GE(cam->stats().connects, 2u);
  EXPECT_GE(rig->cell->status().metrics.camera_errors, 1u);
  fs::remove(cfg);
}

}  // namespace

#pragma once
/// \file genicam_camera.hpp
/// A GigE Vision 3D camera through Aravis (Debian's libaravis-dev): depth maps (Coord3D_C16,
/// Mono16, Coord3D_C32f) back-projected through the camera's intrinsics, or point maps
/// (Coord3D_ABC32f) taken as they are; software-triggered or free-running. It connects on the
/// first capture and again after any failure (a pulled cable, a camera restarted), so the
/// cell's retries with backoff (capture.hpp) are its reconnect loop. docs/cameras.md.

#include <cstdint>
#include <memory>
#include <string>

#include "cell/camera.hpp"
#include "cell/cell_config.hpp"

namespace binpick {

class GenicamCamera : public Camera {
 public:
  /// What the camera did so far (tests, the benchmark and /status).
  struct Stats {
    std::uint64_t frames = 0;      ///< frames returned
    std::uint64_t connects = 0;    ///< connections made (1 + reconnects)
    std::uint64_t timeouts = 0;    ///< captures with no frame within the timeout
    std::uint64_t incomplete = 0;  ///< frames the stream gave up on (missing packets)
    std::uint64_t lost = 0;        ///< gaps in the camera's block ids between returned frames
    std::uint64_t stale = 0;       ///< frames that were there before the trigger (dropped)
  };

  /// `timeout_ms`: how long a capture waits for its frame after the trigger (camera.timeout_ms).
  /// Checks nothing on the network yet.
  GenicamCamera(const GenicamCameraConfig& config, double timeout_ms);
  ~GenicamCamera() override;
  GenicamCamera(const GenicamCamera&) = delete;
  GenicamCamera& operator=(const GenicamCamera&) = delete;

  /// Connects when not connected, triggers (software) or waits for the next frame (free run),
  /// converts. An incomplete frame is asked for again, up to 3 tries within the timeout. Throws
  /// CameraError naming the device and what went wrong: no such device, a setting it refuses
  /// (with the config key), no frame in time, 3 incomplete frames, a pixel format or size other
  /// than configured. Any failure but incomplete frames drops the connection, and the next call
  /// connects anew.
  Frame capture() override;
  std::string name() const override { return "genicam"; }
  Stats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick

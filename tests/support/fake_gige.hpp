#pragma once
/// \file fake_gige.hpp
/// Aravis' own fake GigE Vision camera (ArvGvFakeCamera) on 127.0.0.1, streaming the depth
/// image a test sets, as 16-bit counts (Mono16, or whatever format the camera is switched to:
/// the counts' low bytes then). GigE Vision's control port is 3956 on the interface, so one
/// fake camera runs on a machine at a time (the tests using it share a ctest RESOURCE_LOCK).

#include <arv.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <string>
#include <vector>

#include "cloud/types.hpp"

namespace binpick::testing {

/// `cloud`'s depth as counts of `scale_mm` (0 where there is no return).
inline std::vector<std::uint16_t> depthCounts(const Cloud& cloud, double scale_mm) {
  std::vector<std::uint16_t> d(cloud.size(), 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const float z = cloud[i].z;
    if (std::isfinite(z) && z > 0)
      d[i] = static_cast<std::uint16_t>(std::min(65535.0, std::round(z / scale_mm)));
  }
  return d;
}

class FakeGigeCamera {
 public:
  explicit FakeGigeCamera(std::string serial = "BP01") : serial_(std::move(serial)) { start(); }
  ~FakeGigeCamera() { stop(); }
  FakeGigeCamera(const FakeGigeCamera&) = delete;
  FakeGigeCamera& operator=(const FakeGigeCamera&) = delete;

  /// Starts the camera (again, after stop: a restarted camera with fresh registers).
  bool start() {
    stop();
    gv_ = arv_gv_fake_camera_new("127.0.0.1", serial_.c_str());
    if (!gv_) return false;
    ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(gv_);
    arv_fake_camera_set_fill_pattern(fc, &FakeGigeCamera::fill, this);
    // the software trigger is polled at this rate: 1 ms from trigger to frame
    arv_fake_camera_set_trigger_frequency(fc, 1000.0);
    return arv_gv_fake_camera_is_running(gv_);
  }
  /// The camera goes away (a pulled cable, a power cut).
  void stop() {
    if (gv_) g_object_unref(gv_);
    gv_ = nullptr;
  }
  bool running() const { return gv_ && arv_gv_fake_camera_is_running(gv_); }
  /// What binpick's config names it by.
  std::string deviceId() const { return "Aravis-Fake-" + serial_; }
  ArvFakeCamera* fake() const { return gv_ ? arv_gv_fake_camera_get_fake_camera(gv_) : nullptr; }

  void setDepth(std::vector<std::uint16_t> counts) {
    std::lock_guard<std::mutex> lk(mu_);
    depth_ = std::move(counts);
  }
  /// Frames the camera has filled (and sent).
  int fills() const { return fills_.load(); }

 private:
  static void fill(ArvBuffer* b, void* self, guint32, guint32, ArvPixelFormat pf) {
    auto* me = static_cast<FakeGigeCamera*>(self);
    std::size_t n = 0;
    // the buffer the fake camera allocated for its payload; Aravis' API hands it out const
    auto* data = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(b, &n)));
    const std::size_t pixels = static_cast<std::size_t>(arv_buffer_get_image_width(b)) *
                               static_cast<std::size_t>(arv_buffer_get_image_height(b));
    const std::size_t bytes = ARV_PIXEL_FORMAT_BIT_PER_PIXEL(pf) / 8;
    {
      std::lock_guard<std::mutex> lk(me->mu_);
      for (std::size_t i = 0; i < pixels; ++i) {
        const std::uint16_t v = i < me->depth_.size() ? me->depth_[i] : 0;
        if (bytes >= 2)
          std::memcpy(data + 2 * i, &v, 2);
        else
          data[i] = static_cast<std::uint8_t>(v);
      }
    }
    ++me->fills_;
  }

  std::string serial_;
  ArvGvFakeCamera* gv_ = nullptr;
  std::mutex mu_;
  std::vector<std::uint16_t> depth_;
  std::atomic<int> fills_{0};
};

}  // namespace binpick::testing

/// \file zivid_camera.cpp
/// Zivid camera through the Zivid C++ SDK (2.x). Compiled only when find_package(Zivid) finds
/// the SDK (BINPICK_HAVE_ZIVID); not exercised by the test suite (no camera here).

#include "cell/camera.hpp"

#include <Zivid/Zivid.h>

namespace binpick {

struct ZividCamera::Impl {
  Zivid::Application app;
  Zivid::Camera camera;
  Zivid::Settings settings;
  std::uint64_t id = 0;
};

ZividCamera::ZividCamera(const ZividCameraConfig& c) : impl_(std::make_unique<Impl>()) {
  try {
    if (c.serial.empty()) {
      impl_->camera = impl_->app.connectCamera();
    } else {
      bool found = false;
      for (auto& cam : impl_->app.cameras())
        if (cam.info().serialNumber().value() == c.serial) {
          impl_->camera = cam;
          impl_->camera.connect();
          found = true;
          break;
        }
      if (!found) throw CameraError("zivid: no camera with serial " + c.serial);
    }
    if (!c.settings_file.empty()) {
      impl_->settings = Zivid::Settings(c.settings_file);
    } else {
      using A = Zivid::Settings::Acquisition;
      impl_->settings = Zivid::Settings{Zivid::Settings::Acquisitions{
          A{A::ExposureTime{std::chrono::microseconds(static_cast<long>(c.exposure_us))},
            A::Aperture{c.aperture}}}};
    }
  } catch (const CameraError&) {
    throw;
  } catch (const std::exception& e) {
    throw CameraError(std::string("zivid: ") + e.what());
  }
}

ZividCamera::~ZividCamera() = default;

Frame ZividCamera::capture() {
  try {
    const auto zframe = impl_->camera.capture(impl_->settings);
    const auto pc = zframe.pointCloud();
    const auto xyz = pc.copyData<Zivid::PointXYZ>();  // mm, NaN where no return
    auto cloud = std::make_shared<Cloud>();
    cloud->width = static_cast<std::uint32_t>(pc.width());
    cloud->height = static_cast<std::uint32_t>(pc.height());
    cloud->is_dense = false;
    cloud->resize(static_cast<std::size_t>(cloud->width) * cloud->height);
    for (std::size_t i = 0; i < cloud->size(); ++i) {
      const auto& p = xyz.data()[i];
      (*cloud)[i] = Point(p.x, p.y, p.z);
    }
    Frame f;
    f.id = impl_->id++;
    f.stamp = std::chrono::system_clock::now();
    f.cloud = cloud;
    f.source = "zivid:" + impl_->camera.info().serialNumber().value();
    return f;
  } catch (const std::exception& e) {
    throw CameraError(std::string("zivid capture: ") + e.what());
  }
}

}  // namespace binpick

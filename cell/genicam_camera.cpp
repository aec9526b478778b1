/// \file genicam_camera.cpp
/// The GenICam camera through Aravis 0.8: the connection and its settings (each failure names
/// its config key), one triggered frame per capture, the conversion to an organized cloud in mm.
/// Feature names are those of the GenICam Standard Features Naming Convention (SFNC), section
/// "3D Scan Control": Scan3dCoordinateScale/Offset, Scan3dFocalLength, Scan3dPrincipalPointU/V.

#include "cell/genicam_camera.hpp"

#include <arv.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <optional>

#include "cloud/depth_image.hpp"

namespace binpick {

namespace {

/// The formats binpick reads: the wire format, bytes per pixel, whether it is a depth map (to
/// back-project) or a point map, and whether its values are floats.
struct Format {
  const char* name;
  ArvPixelFormat pf;
  std::size_t bytes;
  bool depth;
  bool is_float;
};
constexpr Format kFormats[] = {
    {"Coord3D_C16", ARV_PIXEL_FORMAT_COORD3D_C_16, 2, true, false},
    {"Mono16", ARV_PIXEL_FORMAT_MONO_16, 2, true, false},
    {"Coord3D_C32f", ARV_PIXEL_FORMAT_COORD3D_C_32F, 4, true, true},
    {"Coord3D_ABC32f", ARV_PIXEL_FORMAT_COORD3D_ABC_32F, 12, false, true},
};

Format formatNamed(const std::string& name) {
  for (const Format& f : kFormats)
    if (name == f.name) return f;
  throw CameraError("config key 'camera.genicam.pixel_format': unknown '" + name + "'");
}

std::string pixelFormatName(ArvPixelFormat pf) {
  for (const Format& f : kFormats)
    if (f.pf == pf) return f.name;
  if (pf == ARV_PIXEL_FORMAT_MONO_8) return "Mono8";
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%08x", static_cast<unsigned>(pf));
  return hex;
}

/// The message of `e`, which is then freed.
std::string take(GError*& e) {
  std::string m = e && e->message ? e->message : "unknown error";
  g_clear_error(&e);
  return m;
}

const char* statusName(ArvBufferStatus s) {
  switch (s) {
    case ARV_BUFFER_STATUS_SUCCESS: return "success";
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT: return "timeout: not every packet arrived in time";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size mismatch: the image does not fit the buffer";
    case ARV_BUFFER_STATUS_FILLING: return "still filling";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
    default: return "unknown";
  }
}

}  // namespace

struct GenicamCamera::Impl {
  GenicamCameraConfig cfg;
  double timeout_ms;
  Format fmt;
  mutable std::mutex mu;  // capture() and stats()
  Stats st;
  ArvCamera* cam = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  std::atomic<bool> control_lost{false};
  Intrinsics K;
  double scale = 1, offset = 0;
  std::optional<std::uint64_t> last_block;
  std::uint64_t frame_id = 0;

  Impl(const GenicamCameraConfig& c, double t) : cfg(c), timeout_ms(t), fmt(formatNamed(c.pixel_format)) {}
  ~Impl() { disconnect(); }

  std::string who() const {
    return "genicam camera '" + (cfg.device.empty() ? std::string("(the first found)") : cfg.device) +
           "'";
  }

  static void onControlLost(ArvDevice*, gpointer self) {
    static_cast<Impl*>(self)->control_lost = true;
  }

  void disconnect() {
    if (cam) {
      GError* e = nullptr;
      arv_camera_stop_acquisition(cam, &e);
      g_clear_error(&e);
      if (lost_handler) g_signal_handler_disconnect(arv_camera_get_device(cam), lost_handler);
    }
    lost_handler = 0;
    if (stream) g_object_unref(stream);
    if (cam) g_object_unref(cam);
    stream = nullptr;
    cam = nullptr;
    control_lost = false;
  }

  /// Throws, disconnected, when `e` is set: `key` is the config key that asked for the setting.
  void check(GError*& e, const char* key, const std::string& what) {
    if (!e) return;
    const std::string m = take(e);
    disconnect();
    throw CameraError(who() + ": " + what + (key ? std::string(" (camera.genicam.") + key + ")" : "") +
                      ": " + m);
  }

  std::string offered() {
    guint n = 0;
    GError* e = nullptr;
    const char** names = arv_camera_dup_available_pixel_formats_as_strings(cam, &n, &e);
    g_clear_error(&e);
    std::string s;
    for (guint i = 0; names && i < n; ++i) s += (i ? ", " : "") + std::string(names[i]);
    g_free(names);
    return s.empty() ? "none it names" : s;
  }

  /// A float feature of the camera, when it has it.
  std::optional<double> feature(const char* name) {
    GError* e = nullptr;
    const gboolean there = arv_camera_is_feature_available(cam, name, &e);
    g_clear_error(&e);
    if (!there) return std::nullopt;
    const double v = arv_camera_get_float(cam, name, &e);
    if (e) {
      g_clear_error(&e);
      return std::nullopt;
    }
    return v;
  }

  void connect() {
    GError* e = nullptr;
    cam = arv_camera_new(cfg.device.empty() ? nullptr : cfg.device.c_str(), &e);
    if (!cam)
      throw CameraError(who() + ": not found (" + take(e) +
                        "); camera.genicam.device names it, as arv-tool-0.8 lists the devices");
    g_clear_error(&e);
    arv_camera_set_pixel_format_from_string(cam, fmt.name, &e);
    if (e) check(e, "pixel_format", std::string("refuses ") + fmt.name + " (it offers " + offered() + ")");
    gint x = 0, y = 0, w = 0, h = 0;
    if (cfg.width > 0 || cfg.height > 0) {
      arv_camera_get_region(cam, &x, &y, &w, &h, &e);
      check(e, "width", "cannot read its image size");
      arv_camera_set_region(cam, 0, 0, cfg.width > 0 ? cfg.width : w, cfg.height > 0 ? cfg.height : h,
                            &e);
      check(e, "width", "refuses the image size " + std::to_string(cfg.width) + "x" +
                            std::to_string(cfg.height));
    }
    if (cfg.exposure_us > 0) {
      arv_camera_set_exposure_time(cam, cfg.exposure_us, &e);
      check(e, "exposure_us", "refuses the exposure time");
    }
    if (cfg.trigger == "software") {
      arv_camera_set_trigger(cam, "Software", &e);
      check(e, "trigger", "has no software trigger");
    } else {
      arv_camera_clear_triggers(cam, &e);
      check(e, "trigger", "cannot leave trigger mode");
    }
    arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, &e);
    check(e, nullptr, "refuses continuous acquisition");
    arv_camera_get_region(cam, &x, &y, &w, &h, &e);
    check(e, nullptr, "cannot read its image size");
    K.width = w;
    K.height = h;

    // depth scale and offset, intrinsics: the config's, else the camera's (SFNC 3D Scan Control)
    scale = cfg.depth_scale_mm;
    if (scale == 0) {
      const auto s = feature("Scan3dCoordinateScale");
      if (s && *s > 0) {
        scale = *s;
      } else if (fmt.is_float) {
        scale = 1;
      } else {
        disconnect();
        throw CameraError(who() +
                          ": has no Scan3dCoordinateScale; camera.genicam.depth_scale_mm must give "
                          "the mm per depth count");
      }
    }
    offset = cfg.depth_offset_mm;
    if (offset == 0) offset = feature("Scan3dCoordinateOffset").value_or(0);
    if (fmt.depth) {
      K.fx = cfg.fx_px > 0 ? cfg.fx_px : feature("Scan3dFocalLength").value_or(0);
      if (K.fx <= 0) {
        disconnect();
        throw CameraError(who() +
                          ": has no Scan3dFocalLength; camera.genicam.fx_px (and fy_px, cx_px, "
                          "cy_px) must give its intrinsics at the streamed size");
      }
      K.fy = cfg.fy_px > 0 ? cfg.fy_px : K.fx;
      K.cx = cfg.cx_px > 0 ? cfg.cx_px
                           : feature("Scan3dPrincipalPointU").value_or((K.width - 1) / 2.0);
      K.cy = cfg.cy_px > 0 ? cfg.cy_px
                           : feature("Scan3dPrincipalPointV").value_or((K.height - 1) / 2.0);
    }

    if (arv_camera_is_gv_device(cam)) {
      // Aravis' packet socket sees no traffic on the loopback interface (a camera simulated
      // on this machine): the plain socket does.
      GSocketAddress* a = arv_gv_device_get_device_address(ARV_GV_DEVICE(arv_camera_get_device(cam)));
      if (a && G_IS_INET_SOCKET_ADDRESS(a) &&
          g_inet_address_get_is_loopback(g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(a))))
        arv_camera_gv_set_stream_options(cam, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
      if (cfg.packet_size > 0)
        arv_camera_gv_set_packet_size(cam, cfg.packet_size, &e);
      else
        arv_camera_gv_auto_packet_size(cam, &e);
      check(e, "packet_size", "refuses the packet size");
    }
    lost_handler = g_signal_connect(arv_camera_get_device(cam), "control-lost",
                                    G_CALLBACK(onControlLost), this);
    stream = arv_camera_create_stream(cam, nullptr, nullptr, &e);
    if (!stream) {
      if (!e) e = g_error_new_literal(g_quark_from_static_string("binpick"), 0, "no stream");
      check(e, nullptr, "gives no stream");
    }
    if (arv_camera_is_gv_device(cam) && cfg.socket_buffer_mb > 0)
      g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                   cfg.socket_buffer_mb << 20, nullptr);
    const guint payload = arv_camera_get_payload(cam, &e);
    check(e, nullptr, "cannot tell its payload size");
    const std::size_t need = fmt.bytes * static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    if (payload < need) {
      disconnect();
      throw CameraError(who() + ": its payload of " + std::to_string(payload) + " bytes cannot hold " +
                        std::to_string(w) + "x" + std::to_string(h) + " " + fmt.name);
    }
    for (int i = 0; i < cfg.buffers; ++i) arv_stream_push_buffer(stream, arv_buffer_new_allocate(payload));
    arv_camera_start_acquisition(cam, &e);
    check(e, nullptr, "refuses to start the acquisition");
    ++st.connects;
    last_block.reset();
  }

  /// Counts the block ids the camera sent that were never seen (GigE Vision 1.x ids are 16 bit,
  /// 1..65535, and wrap).
  void seeBlock(std::uint64_t block) {
    if (last_block && block != *last_block) {
      if (block > *last_block)
        st.lost += block - *last_block - 1;
      else if (*last_block <= 0xffff && block <= 0xffff)
        st.lost += (0xffff - *last_block) + (block - 1);
    }
    last_block = block;
  }

  Frame capture() {
    std::lock_guard<std::mutex> lk(mu);
    if (control_lost) {
      disconnect();
      throw CameraError(who() + ": control lost (a cable, the power, or the camera restarted); "
                        "reconnecting");
    }
    if (!cam) connect();
    // what arrived before this capture is not what it asks for (free run, a late frame)
    while (ArvBuffer* b = arv_stream_try_pop_buffer(stream)) {
      if (arv_buffer_get_status(b) == ARV_BUFFER_STATUS_SUCCESS) {
        ++st.stale;
        seeBlock(arv_buffer_get_frame_id(b));
      }
      arv_stream_push_buffer(stream, b);
    }
    // An incomplete frame (packets lost or late) is asked for again while the timeout lasts,
    // three times at most: a busy link loses a frame now and then, and a camera just
    // (re)started often its first.
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::microseconds(static_cast<long>(timeout_ms * 1e3));
    ArvBuffer* b = nullptr;
    for (int attempt = 0;; ++attempt) {
      GError* e = nullptr;
      if (cfg.trigger == "software") {
        arv_camera_software_trigger(cam, &e);
        check(e, "trigger", "refuses the software trigger");
      }
      const auto left = std::chrono::duration_cast<std::chrono::microseconds>(
          deadline - std::chrono::steady_clock::now());
      b = left.count() > 0 ? arv_stream_timeout_pop_buffer(stream, static_cast<guint64>(left.count()))
                           : nullptr;
      if (!b) {
        ++st.timeouts;
        disconnect();
        char ms[32];
        std::snprintf(ms, sizeof ms, "%.0f", timeout_ms);
        throw CameraError(who() + ": no frame within " + ms + " ms (camera.timeout_ms)" +
                          (cfg.trigger == "software" ? " of the trigger" : ""));
      }
      const ArvBufferStatus status = arv_buffer_get_status(b);
      if (status == ARV_BUFFER_STATUS_SUCCESS) break;
      ++st.incomplete;
      arv_stream_push_buffer(stream, b);
      if (attempt + 1 >= 3 || std::chrono::steady_clock::now() >= deadline)
        throw CameraError(who() + ": frame incomplete (" + statusName(status) + ", " +
                          std::to_string(attempt + 1) +
                          " tries); on a busy link lower camera.genicam.packet_size or raise "
                          "socket_buffer_mb");
    }
    struct Requeue {  // the buffer goes back to the stream whatever happens below
      ArvStream* s;
      ArvBuffer* b;
      ~Requeue() {
        if (b) arv_stream_push_buffer(s, b);
      }
    } requeue{stream, b};
    seeBlock(arv_buffer_get_frame_id(b));
    const ArvPixelFormat pf = arv_buffer_get_image_pixel_format(b);
    const int w = arv_buffer_get_image_width(b), h = arv_buffer_get_image_height(b);
    std::size_t n = 0;
    const void* data = arv_buffer_get_image_data(b, &n);
    std::string wrong;
    if (pf != fmt.pf)
      wrong = "sends pixel format " + pixelFormatName(pf) + ", but camera.genicam.pixel_format is " +
              fmt.name + " (binpick reads Coord3D_C16, Mono16, Coord3D_C32f and Coord3D_ABC32f)";
    else if (w != K.width || h != K.height)
      wrong = "sends " + std::to_string(w) + "x" + std::to_string(h) + " images, set up for " +
              std::to_string(K.width) + "x" + std::to_string(K.height);
    else if (!data || n < fmt.bytes * static_cast<std::size_t>(w) * static_cast<std::size_t>(h))
      wrong = "sent " + std::to_string(n) + " bytes for a " + std::to_string(w) + "x" +
              std::to_string(h) + " " + fmt.name + " image";
    if (!wrong.empty()) {
      requeue.b = nullptr;  // the stream goes with the connection
      arv_stream_push_buffer(stream, b);
      disconnect();  // the next capture sets the camera up again
      throw CameraError(who() + ": " + wrong);
    }
    Frame f;
    f.id = frame_id++;
    f.stamp = std::chrono::system_clock::now();
    f.source = "genicam " + (cfg.device.empty() ? std::string("(first found)") : cfg.device);
    if (fmt.depth) {
      f.cloud = fmt.is_float ? depthToCloud(static_cast<const float*>(data), K, scale, offset)
                             : depthToCloud(static_cast<const std::uint16_t*>(data), K, scale, offset);
      f.intrinsics = K;
    } else {  // a point map: x y z per pixel, in the camera's unit times the scale
      auto cloud = std::make_shared<Cloud>(w, h, Point(NAN, NAN, NAN));
      cloud->is_dense = false;
      const float* p = static_cast<const float*>(data);
      for (std::size_t i = 0; i < cloud->size(); ++i, p += 3) {
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]) || p[2] == 0)
          continue;
        (*cloud)[i] = Point(static_cast<float>(p[0] * scale), static_cast<float>(p[1] * scale),
                            static_cast<float>(p[2] * scale + offset));
      }
      f.cloud = cloud;
    }
    ++st.frames;
    return f;
  }
};

GenicamCamera::GenicamCamera(const GenicamCameraConfig& config, double timeout_ms)
    : impl_(std::make_unique<Impl>(config, timeout_ms)) {}

GenicamCamera::~GenicamCamera() = default;

Frame GenicamCamera::capture() { return impl_->capture(); }

GenicamCamera::Stats GenicamCamera::stats() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->st;
}

}  // namespace binpick

#pragma once
/// \file cell_config.hpp
/// Configuration of the headless cell (`binpick run`): the camera source, the robot backend,
/// and the flow graph (the service around it: service/service.hpp). Plain structs with defaults, described for config_io.hpp
/// (every key has a default and a comment; an unknown key is an error naming it). Units: mm
/// and ms; angles in degrees only where a person types them (hand-eye, reference).

#include "robot_link/robot_link_config.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <string>

#include "core/describe.hpp"
#include "sim/sensor_model.hpp"

namespace binpick {

/// The synthetic cell camera: renders a bin of parts with stages/synth.hpp and keeps its state.
struct SyntheticCameraConfig {
  int parts = 12;
  int seed = 1;
  int downscale = 2;
  double noise_mm = 0.15;
  double capture_ms = 0.0;
  double grasp_tolerance_mm = 15.0;
  double settle_radius_mm = 60.0;
  double settle_mm = 0.5;
  bool refill = false;
  std::string stall_file;
  SensorModel sensor;
};
/// Ranges: a bin holds up to a few hundred parts; 1920x1200 / 16 = 120x75 pixels is the coarsest
/// image that still shows a part; a depth noise beyond 10 mm is no camera's.
template <class V>
void describe(V& v, SyntheticCameraConfig& c) {
  BINPICK_KEY(v, c, parts, "", Range{0, 1000}, "parts in the bin at start");
  // Any: every int is a seed.
  BINPICK_KEY(v, c, seed, "", Any{}, "random seed of the drop and the depth noise");
  BINPICK_KEY(v, c, downscale, "", Range{1, 16},
              "image is 1920x1200 / downscale (1 = Zivid One+ resolution)");
  BINPICK_KEY(v, c, noise_mm, "mm", Range{0, 10},
              "Gaussian depth noise, 1 sigma (sensor.kind ideal; structured_light has its own)");
  BINPICK_KEY(v, c, capture_ms, "ms", Range{0, 60000},
              "simulated exposure and transfer time added to rendering");
  BINPICK_KEY(
      v, c, grasp_tolerance_mm, "mm", Range{0.01, 1000},
      "a grasp whose part origin lies this close to a part's takes that part; else it misses");
  BINPICK_KEY(v, c, settle_radius_mm, "mm", Range{0, 1000},
              "neighbours this close to a picked part settle");
  BINPICK_KEY(v, c, settle_mm, "mm", Range{0, 100},
              "largest settling displacement of a neighbour (0: none)");
  BINPICK_KEY(v, c, refill, "", Any{},
              "true: each scan that finds the bin empty, and the cell giving up on it "
              "(bin_not_empty_but_nothing_pickable), tips in `parts` new parts with the ones "
              "left (an operator emptying a box into it), so that a run never ends");
  // Any: the file is a switch that comes and goes, so it need not exist.
  BINPICK_KEY(v, c, stall_file, "", Any{},
              "fault injection: while this file exists a capture does not return (a camera that "
              "stops answering); empty = never");
  BINPICK_SECTION(v, c, sensor,
                  "sensor model: ideal (noise_mm only) or structured_light (docs/sensor.md)");
}

/// File replay: PCD/PLY clouds in order.
struct FileCameraConfig {
  std::string path;
  bool loop = false;
  std::string units = "";
};
template <class V>
void describe(V& v, FileCameraConfig& c) {
  BINPICK_KEY(v, c, path, "", Path{Path::FileOrDir, Path::Optional},
              "directory of .pcd/.ply clouds or .png/.tif depth images (sorted by name), one "
              "such file, or a .txt list of files");
  BINPICK_KEY(v, c, loop, "", Any{}, "replay from the first file after the last one");
  BINPICK_KEY(v, c, units, "", OneOf{"", "mm", "m"},
              "unit of the files: mm or m; empty = scene.units");
}

/// Zivid camera (compiled only with the Zivid SDK; see README).
struct ZividCameraConfig {
  std::string serial;
  std::string settings_file;
  double exposure_us = 10000;
  double aperture = 5.66;
};
template <class V>
void describe(V& v, ZividCameraConfig& c) {
  // Any: the SDK matches the serial against the cameras it finds.
  BINPICK_KEY(v, c, serial, "", Any{}, "camera serial number; empty = the first one found");
  BINPICK_KEY(v, c, settings_file, "", Path{Path::File, Path::Optional},
              "Zivid settings file (.yml); empty = the two keys below");
  // The SDK refuses what a model cannot do; these bound a typo (Zivid exposures are 0.1 to
  // 100 ms, apertures f/1 to f/32).
  BINPICK_KEY(v, c, exposure_us, "us", Range{100, 1000000},
              "exposure time of the single acquisition");
  BINPICK_KEY(v, c, aperture, "", Range{1, 32}, "f-number of the single acquisition");
}

/// A GigE Vision 3D camera through Aravis (cell/genicam_camera.hpp, docs/cameras.md): depth
/// (Coord3D_C16, Mono16 or Coord3D_C32f with a scale) or point maps (Coord3D_ABC32f).
struct GenicamCameraConfig {
  std::string device;
  std::string pixel_format = "Coord3D_C16";
  double depth_scale_mm = 0;
  double depth_offset_mm = 0;
  double fx_px = 0;
  double fy_px = 0;
  double cx_px = 0;
  double cy_px = 0;
  int width = 0;
  int height = 0;
  double exposure_us = 0;
  std::string trigger = "software";
  int packet_size = 0;
  int socket_buffer_mb = 16;
  int buffers = 4;
};
/// Ranges: GigE Vision images are at most 65535 pixels a side; a depth count is below 100 mm
/// on any camera (a 16-bit count of 100 mm would span 6.5 km); GVSP packets fit a 64 KiB
/// datagram; exposures beyond 10 s are a typo.
template <class V>
void describe(V& v, GenicamCameraConfig& c) {
  // Any: Aravis matches the id against the devices it discovers.
  BINPICK_KEY(v, c, device, "", Any{},
              "Aravis device id (arv-tool-0.8 lists them: Vendor-Model-Serial, or the camera's "
              "IP address); empty = the first one found");
  BINPICK_KEY(v, c, pixel_format, "", OneOf{"Coord3D_C16", "Mono16", "Coord3D_C32f", "Coord3D_ABC32f"},
              "what the camera streams: depth counts (C16, Mono16), depth in float (C32f), or "
              "x y z per pixel (ABC32f)");
  BINPICK_KEY(v, c, depth_scale_mm, "mm", Range{0, 100},
              "mm per depth count (and the factor of the float formats); 0 = the camera's "
              "Scan3dCoordinateScale (1 for the float formats when it has none)");
  BINPICK_KEY(v, c, depth_offset_mm, "mm", Range{-100000, 100000},
              "added to every depth (Scan3dCoordinateOffset, if the camera has one, when 0)");
  BINPICK_KEY(v, c, fx_px, "px", Range{0, 1e6},
              "focal length along u of the streamed image; 0 = the camera's Scan3dFocalLength "
              "(depth formats only: a point map needs none)");
  BINPICK_KEY(v, c, fy_px, "px", Range{0, 1e6}, "focal length along v; 0 = as fx_px");
  BINPICK_KEY(v, c, cx_px, "px", Range{0, 65535},
              "principal point u; 0 = the camera's Scan3dPrincipalPointU, else the image centre");
  BINPICK_KEY(v, c, cy_px, "px", Range{0, 65535},
              "principal point v; 0 = the camera's Scan3dPrincipalPointV, else the image centre");
  BINPICK_KEY(v, c, width, "px", Range{0, 65535}, "image width to set; 0 = the camera's");
  BINPICK_KEY(v, c, height, "px", Range{0, 65535}, "image height to set; 0 = the camera's");
  BINPICK_KEY(v, c, exposure_us, "us", Range{0, 10000000},
              "exposure time to set; 0 = the camera's");
  BINPICK_KEY(v, c, trigger, "", OneOf{"software", "free_run"},
              "software: one frame per capture, triggered by binpick; free_run: the newest "
              "frame the camera streams");
  BINPICK_KEY(v, c, packet_size, "B", Range{0, 65000},
              "GVSP packet size; 0 = negotiated with the camera (the largest the path carries)");
  BINPICK_KEY(v, c, socket_buffer_mb, "MiB", Range{0, 1024},
              "receive buffer of the stream socket (a frame arrives in one burst); 0 = Aravis' "
              "own sizing");
  BINPICK_KEY(v, c, buffers, "", Range{2, 64}, "frame buffers queued on the stream");
}

struct CameraConfig {
  std::string kind = "synthetic";
  double timeout_ms = 5000;
  int retries = 3;
  double backoff_min_ms = 100;
  double backoff_max_ms = 5000;
  SyntheticCameraConfig synthetic;
  FileCameraConfig files;
  ZividCameraConfig zivid;
  GenicamCameraConfig genicam;
};
template <class V>
void describe(V& v, CameraConfig& c) {
  BINPICK_KEY(v, c, kind, "", OneOf{"synthetic", "files", "zivid", "genicam"},
              "camera source: synthetic (simulated bin) | files (replay) | zivid | genicam "
              "(GigE Vision 3D camera)");
  BINPICK_KEY(v, c, timeout_ms, "ms", Range{1, 600000},
              "a capture taking longer than this counts as failed");
  BINPICK_KEY(v, c, retries, "", Range{0, 1000},
              "consecutive failures before the state turns camera_error (retrying goes on)");
  BINPICK_KEY(v, c, backoff_min_ms, "ms", Range{1, 600000},
              "first retry delay after a failed capture; doubles");
  BINPICK_KEY(v, c, backoff_max_ms, "ms", Range{1, 600000}, "longest retry delay");
  BINPICK_SECTION(v, c, synthetic, "simulated bin (kind: synthetic)");
  BINPICK_SECTION(v, c, files, "file replay (kind: files)");
  BINPICK_SECTION(v, c, zivid, "Zivid SDK camera (kind: zivid, needs a build with the SDK)");
  BINPICK_SECTION(v, c, genicam, "GigE Vision 3D camera through Aravis (kind: genicam)");
}
inline void check(const CameraConfig& c) {
  checkNotAbove(c.backoff_min_ms, c.backoff_max_ms, "backoff_min_ms", "backoff_max_ms");
  if (c.kind == "files" && c.files.path.empty())
    throw KeyError("files.path", "must name a directory or file (kind: files)");
}

/// The in-process simulated robot (robot.kind: sim).
struct SimRobotConfig {
  double pick_ms = 400;
  double clear_ms = 300;
  double place_ms = 400;
  double return_ms = 300;
  double time_scale = 1.0;
  Eigen::Vector3d reach_min_mm{200.0, -700.0, -700.0};
  Eigen::Vector3d reach_max_mm{1400.0, 700.0, 300.0};
  double fail_rate = 0.0;
  int seed = 1;
};
/// Ranges: a move takes at most a minute; the reach box lies within 10 m of the base, as the
/// workspace box does (robot_link_config.hpp).
template <class V>
void describe(V& v, SimRobotConfig& c) {
  BINPICK_KEY(v, c, pick_ms, "ms", Range{0, 60000}, "approach and pick");
  BINPICK_KEY(v, c, clear_ms, "ms", Range{0, 60000},
              "retract out of the camera's view (then the event clear)");
  BINPICK_KEY(v, c, place_ms, "ms", Range{0, 60000},
              "move to the place position and release (then placed)");
  BINPICK_KEY(v, c, return_ms, "ms", Range{0, 60000},
              "back to the waiting pose before the next pick starts");
  BINPICK_KEY(v, c, time_scale, "", Range{0.01, 100}, "multiplies every duration (1 = real time)");
  BINPICK_KEY(v, c, reach_min_mm, "mm", Range{-10000, 10000},
              "reachability box, lower corner (robot base frame)");
  BINPICK_KEY(v, c, reach_max_mm, "mm", Range{-10000, 10000},
              "reachability box, upper corner; outside: rejected");
  BINPICK_KEY(v, c, fail_rate, "", Range{0, 1},
              "probability 0..1 that a grasp misses (deterministic per seed)");
  // Any: every int is a seed.
  BINPICK_KEY(v, c, seed, "", Any{}, "seed of the failure draw");
}
inline void check(const SimRobotConfig& c) {
  checkBelow(c.reach_min_mm, c.reach_max_mm, "reach_min_mm", "reach_max_mm");
}

/// The robot backend: `kind` and the link keys of robot_link_config.hpp, plus the simulator.
struct RobotConfig {
  RobotLinkConfig link;
  SimRobotConfig sim;
  RobotConfig() { link.kind = "sim"; }
};
template <class V>
void describe(V& v, RobotConfig& c) {
  describe(v, c.link);
  BINPICK_SECTION(v, c, sim, "simulated robot (kind: sim)");
}
/// The link's keys are described among these.
inline void check(const RobotConfig& c) { check(c.link); }

/// A pose typed by a person: a pose file, or position + Yaskawa ZYX angles in degrees.
struct PoseConfig {
  std::string file;
  Eigen::Vector3d xyz_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rxyz_deg = Eigen::Vector3d::Zero();
};
template <class V>
void describe(V& v, PoseConfig& c) {
  BINPICK_KEY(v, c, file, "", Path{Path::File, Path::Optional},
              "pose file (4x4 or P-variable); empty = xyz_mm and rxyz_deg");
  // Within 10 m of the robot base, as the workspace box (robot_link_config.hpp).
  BINPICK_KEY(v, c, xyz_mm, "mm", Range{-10000, 10000}, "translation");
  BINPICK_KEY(v, c, rxyz_deg, "deg", Range{-360, 360},
              "rotation, Yaskawa convention R = Rz * Ry * Rx");
}

/// The flow graph and the pick logic.
struct CellConfig {
  int threads = 2;
  int frames_in_flight = 2;
  bool pipelined = true;
  int picks_per_scan = 3;
  double neighbourhood = 1.2;
  double min_score = 0.0;
  double approach_mm = 100.0;
  int stuck_scans = 3;
  int max_shakes = 2;
  double empty_poll_ms = 2000;
  PoseConfig hand_eye;
  PoseConfig reference;
  CellConfig() {
    // The synthetic cell: camera 1 m above the bin floor, looking down, over robot (800, 0).
    hand_eye.xyz_mm = {800.0, 0.0, 600.0};
    hand_eye.rxyz_deg = {180.0, 0.0, 0.0};
    // T_rob_ref = T_rob_cam: the grasp is the part's own frame (T_rob_pick = T_rob_cam * T).
    reference = hand_eye;
  }
};
/// Ranges: threads beyond 256 are a typo on any cell PC; a few frames in flight keep the arm
/// busy, more only queue; a score is a coverage (0 to 1); approaches as robot.max_approach_mm.
template <class V>
void describe(V& v, CellConfig& c) {
  BINPICK_KEY(v, c, threads, "", Range{1, 256},
              "threads of the task arena that runs the flow graph");
  BINPICK_KEY(v, c, frames_in_flight, "", Range{1, 16},
              "frames captured but not finished (limiter); 1 makes the cell sequential");
  BINPICK_KEY(v, c, pipelined, "", Any{},
              "capture the next scene when the arm leaves the view (clear); false: after placed");
  BINPICK_KEY(v, c, picks_per_scan, "", Range{1, 1000},
              "picks from one scan when the picked parts' neighbourhoods hold no other detection");
  BINPICK_KEY(v, c, neighbourhood, "", Range{0, 10},
              "x part diameter: detections this close to a picked part need a new scan");
  BINPICK_KEY(v, c, min_score, "", Range{0, 1}, "detections scoring below this are never picked");
  BINPICK_KEY(v, c, approach_mm, "mm", Range{0, 1000}, "approach distance along the tool axis");
  BINPICK_KEY(
      v, c, stuck_scans, "", Range{1, 10000},
      "scans in a row that show parts but give no pick: bin_not_empty_but_nothing_pickable");
  BINPICK_KEY(v, c, max_shakes, "", Range{0, 1000},
              "when stuck, shake the bin up to this often before a pick ends the spell "
              "(synthetic: re-drop)");
  BINPICK_KEY(v, c, empty_poll_ms, "ms", Range{1, 600000},
              "capture period while the bin is empty or stuck");
  BINPICK_SECTION(v, c, hand_eye, "hand-eye calibration T_rob_cam (camera in the robot base)");
  BINPICK_SECTION(v, c, reference, "taught reference T_rob_ref (eq. 17: T_cam_ref)");
}

}  // namespace binpick

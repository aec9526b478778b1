#pragma once
/// \file cell_config.hpp
/// Configuration of the headless cell (`binpick run`): the camera source, the robot backend,
/// the flow graph and the service. Plain structs with defaults, described for config_io.hpp
/// (every key has a default and a comment; an unknown key is an error naming it). Units: mm
/// and ms; angles in degrees only where a person types them (hand-eye, reference).

#include "robot_link/robot_link_config.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <string>

#include "core/describe.hpp"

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
};
template <class V>
void describe(V& v, SyntheticCameraConfig& c) {
  BINPICK_KEY(v, c, parts, "", "parts in the bin at start");
  BINPICK_KEY(v, c, seed, "", "random seed of the drop and the depth noise");
  BINPICK_KEY(v, c, downscale, "", "image is 1920x1200 / downscale (1 = Zivid One+ resolution)");
  BINPICK_KEY(v, c, noise_mm, "mm", "Gaussian depth noise, 1 sigma");
  BINPICK_KEY(v, c, capture_ms, "ms", "simulated exposure and transfer time added to rendering");
  BINPICK_KEY(
      v, c, grasp_tolerance_mm, "mm",
      "a grasp whose part origin lies this close to a part's takes that part; else it misses");
  BINPICK_KEY(v, c, settle_radius_mm, "mm", "neighbours this close to a picked part settle");
  BINPICK_KEY(v, c, settle_mm, "mm", "largest settling displacement of a neighbour (0: none)");
}

/// File replay: PCD/PLY clouds in order.
struct FileCameraConfig {
  std::string path;
  bool loop = false;
  std::string units = "";
};
template <class V>
void describe(V& v, FileCameraConfig& c) {
  BINPICK_KEY(v, c, path, "",
              "directory of .pcd/.ply (sorted by name), one cloud file, or a .txt list of files");
  BINPICK_KEY(v, c, loop, "", "replay from the first file after the last one");
  BINPICK_KEY(v, c, units, "", "unit of the files: mm or m; empty = scene.units");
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
  BINPICK_KEY(v, c, serial, "", "camera serial number; empty = the first one found");
  BINPICK_KEY(v, c, settings_file, "", "Zivid settings file (.yml); empty = the two keys below");
  BINPICK_KEY(v, c, exposure_us, "us", "exposure time of the single acquisition");
  BINPICK_KEY(v, c, aperture, "", "f-number of the single acquisition");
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
};
template <class V>
void describe(V& v, CameraConfig& c) {
  BINPICK_KEY(v, c, kind, "", "camera source: synthetic (simulated bin) | files (replay) | zivid");
  BINPICK_KEY(v, c, timeout_ms, "ms", "a capture taking longer than this counts as failed");
  BINPICK_KEY(v, c, retries, "",
              "consecutive failures before the state turns camera_error (retrying goes on)");
  BINPICK_KEY(v, c, backoff_min_ms, "ms", "first retry delay after a failed capture; doubles");
  BINPICK_KEY(v, c, backoff_max_ms, "ms", "longest retry delay");
  BINPICK_SECTION(v, c, synthetic, "simulated bin (kind: synthetic)");
  BINPICK_SECTION(v, c, files, "file replay (kind: files)");
  BINPICK_SECTION(v, c, zivid, "Zivid SDK camera (kind: zivid, needs a build with the SDK)");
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
template <class V>
void describe(V& v, SimRobotConfig& c) {
  BINPICK_KEY(v, c, pick_ms, "ms", "approach and pick");
  BINPICK_KEY(v, c, clear_ms, "ms", "retract out of the camera's view (then the event clear)");
  BINPICK_KEY(v, c, place_ms, "ms", "move to the place position and release (then placed)");
  BINPICK_KEY(v, c, return_ms, "ms", "back to the waiting pose before the next pick starts");
  BINPICK_KEY(v, c, time_scale, "", "multiplies every duration (1 = real time)");
  BINPICK_KEY(v, c, reach_min_mm, "mm", "reachability box, lower corner (robot base frame)");
  BINPICK_KEY(v, c, reach_max_mm, "mm", "reachability box, upper corner; outside: rejected");
  BINPICK_KEY(v, c, fail_rate, "", "probability 0..1 that a grasp misses (deterministic per seed)");
  BINPICK_KEY(v, c, seed, "", "seed of the failure draw");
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

/// A pose typed by a person: a pose file, or position + Yaskawa ZYX angles in degrees.
struct PoseConfig {
  std::string file;
  Eigen::Vector3d xyz_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rxyz_deg = Eigen::Vector3d::Zero();
};
template <class V>
void describe(V& v, PoseConfig& c) {
  BINPICK_KEY(v, c, file, "", "pose file (4x4 or P-variable); empty = xyz_mm and rxyz_deg");
  BINPICK_KEY(v, c, xyz_mm, "mm", "translation");
  BINPICK_KEY(v, c, rxyz_deg, "deg", "rotation, Yaskawa convention R = Rz * Ry * Rx");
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
template <class V>
void describe(V& v, CellConfig& c) {
  BINPICK_KEY(v, c, threads, "", "threads of the task arena that runs the flow graph");
  BINPICK_KEY(v, c, frames_in_flight, "",
              "frames captured but not finished (limiter); 1 makes the cell sequential");
  BINPICK_KEY(v, c, pipelined, "",
              "capture the next scene when the arm leaves the view (clear); false: after placed");
  BINPICK_KEY(v, c, picks_per_scan, "",
              "picks from one scan when the picked parts' neighbourhoods hold no other detection");
  BINPICK_KEY(v, c, neighbourhood, "",
              "x part diameter: detections this close to a picked part need a new scan");
  BINPICK_KEY(v, c, min_score, "", "detections scoring below this are never picked");
  BINPICK_KEY(v, c, approach_mm, "mm", "approach distance along the tool axis");
  BINPICK_KEY(
      v, c, stuck_scans, "",
      "scans in a row that show parts but give no pick: bin_not_empty_but_nothing_pickable");
  BINPICK_KEY(v, c, max_shakes, "", "when stuck, shake the bin this often (synthetic: re-drop)");
  BINPICK_KEY(v, c, empty_poll_ms, "ms", "capture period while the bin is empty or stuck");
  BINPICK_SECTION(v, c, hand_eye, "hand-eye calibration T_rob_cam (camera in the robot base)");
  BINPICK_SECTION(v, c, reference, "taught reference T_rob_ref (eq. 17: T_cam_ref)");
}

/// The service around the cell.
struct ServiceConfig {
  int port = 8090;
  std::string bind = "127.0.0.1";
  double stop_timeout_ms = 1500;
  bool log_cycles = true;
};
template <class V>
void describe(V& v, ServiceConfig& c) {
  BINPICK_KEY(v, c, port, "",
              "HTTP port of the status page (/) and of /healthz, /status, /metrics; 0 = any free; "
              "-1 = off");
  BINPICK_KEY(
      v, c, bind, "",
      "address of the status page and endpoints: 127.0.0.1 = this PC only, 0.0.0.0 = the network");
  BINPICK_KEY(v, c, stop_timeout_ms, "ms",
              "on SIGTERM/SIGINT wait this long for the current pick before aborting it");
  BINPICK_KEY(v, c, log_cycles, "", "log one line per cycle to stderr");
}

}  // namespace binpick

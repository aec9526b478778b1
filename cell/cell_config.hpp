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

namespace binpick {

/// The synthetic cell camera: renders a bin of parts with stages/synth.hpp and keeps its state.
struct SyntheticCameraConfig {
  int parts = 12;               ///< parts dropped into the bin at start
  int seed = 1;                 ///< drop and noise seed (same seed, same bin)
  int downscale = 2;            ///< image is 1920x1200 / downscale
  double noise_mm = 0.15;       ///< depth noise, 1 sigma
  double capture_ms = 0.0;      ///< simulated exposure + transfer time on top of rendering
  double grasp_tolerance_mm = 15.0;  ///< a grasp this close to a part's origin takes it
  double settle_radius_mm = 60.0;    ///< parts this close to a picked one settle ...
  double settle_mm = 0.5;            ///< ... by up to this much (random, downwards and sideways)
};
template <class V>
void describe(V& v, SyntheticCameraConfig& c) {
  v("parts", c.parts, "", "parts in the bin at start");
  v("seed", c.seed, "", "random seed of the drop and the depth noise");
  v("downscale", c.downscale, "", "image is 1920x1200 / downscale (1 = Zivid One+ resolution)");
  v("noise_mm", c.noise_mm, "mm", "Gaussian depth noise, 1 sigma");
  v("capture_ms", c.capture_ms, "ms", "simulated exposure and transfer time added to rendering");
  v("grasp_tolerance_mm", c.grasp_tolerance_mm, "mm",
    "a grasp whose part origin lies this close to a part's takes that part; else it misses");
  v("settle_radius_mm", c.settle_radius_mm, "mm", "neighbours this close to a picked part settle");
  v("settle_mm", c.settle_mm, "mm", "largest settling displacement of a neighbour (0: none)");
}

/// File replay: PCD/PLY clouds in order.
struct FileCameraConfig {
  std::string path;        ///< a directory (its .pcd/.ply files, sorted), one cloud file, or a
                           ///< .txt list (one path per line, relative to the list)
  bool loop = false;       ///< start again after the last file; else the camera reports an error
  std::string units = "";  ///< unit of the files; "" = scene.units
};
template <class V>
void describe(V& v, FileCameraConfig& c) {
  v("path", c.path, "",
    "directory of .pcd/.ply (sorted by name), one cloud file, or a .txt list of files");
  v("loop", c.loop, "", "replay from the first file after the last one");
  v("units", c.units, "", "unit of the files: mm or m; empty = scene.units");
}

/// Zivid camera (compiled only with the Zivid SDK; see README).
struct ZividCameraConfig {
  std::string serial;           ///< "" = first camera found
  std::string settings_file;    ///< Zivid settings YAML (.yml); "" = one 3D acquisition, defaults
  double exposure_us = 10000;   ///< used when no settings file is given
  double aperture = 5.66;       ///< f-number, used when no settings file is given
};
template <class V>
void describe(V& v, ZividCameraConfig& c) {
  v("serial", c.serial, "", "camera serial number; empty = the first one found");
  v("settings_file", c.settings_file, "", "Zivid settings file (.yml); empty = the two keys below");
  v("exposure_us", c.exposure_us, "us", "exposure time of the single acquisition");
  v("aperture", c.aperture, "", "f-number of the single acquisition");
}

struct CameraConfig {
  std::string kind = "synthetic";  ///< synthetic | files | zivid
  double timeout_ms = 5000;        ///< a capture taking longer is an error
  int retries = 3;                 ///< consecutive failures before the cell shows camera_error
  double backoff_min_ms = 100;     ///< first retry delay, doubling per failure ...
  double backoff_max_ms = 5000;    ///< ... up to this
  SyntheticCameraConfig synthetic;
  FileCameraConfig files;
  ZividCameraConfig zivid;
};
template <class V>
void describe(V& v, CameraConfig& c) {
  v("kind", c.kind, "", "camera source: synthetic (simulated bin) | files (replay) | zivid");
  v("timeout_ms", c.timeout_ms, "ms", "a capture taking longer than this counts as failed");
  v("retries", c.retries, "",
    "consecutive failures before the state turns camera_error (retrying goes on)");
  v("backoff_min_ms", c.backoff_min_ms, "ms", "first retry delay after a failed capture; doubles");
  v("backoff_max_ms", c.backoff_max_ms, "ms", "longest retry delay");
  v.section("synthetic", c.synthetic, "simulated bin (kind: synthetic)");
  v.section("files", c.files, "file replay (kind: files)");
  v.section("zivid", c.zivid, "Zivid SDK camera (kind: zivid, needs a build with the SDK)");
}

/// The in-process simulated robot (robot.kind: sim).
struct SimRobotConfig {
  double pick_ms = 400;      ///< approach and pick
  double clear_ms = 300;     ///< retract and leave the camera's view
  double place_ms = 400;     ///< move to the place position and release
  double return_ms = 300;    ///< back to the waiting pose; a queued pick starts after it
  double time_scale = 1.0;   ///< every duration is multiplied by this (tests: 0.01)
  Eigen::Vector3d reach_min_mm{200.0, -700.0, -700.0};  ///< reachability box, robot base
  Eigen::Vector3d reach_max_mm{1400.0, 700.0, 300.0};
  double fail_rate = 0.0;    ///< probability that a grasp on a part misses (vacuum never on)
  int seed = 1;              ///< seed of the failure draw
};
template <class V>
void describe(V& v, SimRobotConfig& c) {
  v("pick_ms", c.pick_ms, "ms", "approach and pick");
  v("clear_ms", c.clear_ms, "ms", "retract out of the camera's view (then the event clear)");
  v("place_ms", c.place_ms, "ms", "move to the place position and release (then placed)");
  v("return_ms", c.return_ms, "ms", "back to the waiting pose before the next pick starts");
  v("time_scale", c.time_scale, "", "multiplies every duration (1 = real time)");
  v("reach_min_mm", c.reach_min_mm, "mm", "reachability box, lower corner (robot base frame)");
  v("reach_max_mm", c.reach_max_mm, "mm", "reachability box, upper corner; outside: rejected");
  v("fail_rate", c.fail_rate, "", "probability 0..1 that a grasp misses (deterministic per seed)");
  v("seed", c.seed, "", "seed of the failure draw");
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
  v.section("sim", c.sim, "simulated robot (kind: sim)");
}

/// A pose typed by a person: a pose file, or position + Yaskawa ZYX angles in degrees.
struct PoseConfig {
  std::string file;  ///< YAML pose file (see README, "Pose files"); overrides the two keys below
  Eigen::Vector3d xyz_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rxyz_deg = Eigen::Vector3d::Zero();  ///< R = Rz * Ry * Rx
};
template <class V>
void describe(V& v, PoseConfig& c) {
  v("file", c.file, "", "pose file (4x4 or P-variable); empty = xyz_mm and rxyz_deg");
  v("xyz_mm", c.xyz_mm, "mm", "translation");
  v("rxyz_deg", c.rxyz_deg, "deg", "rotation, Yaskawa convention R = Rz * Ry * Rx");
}

/// The flow graph and the pick logic.
struct CellConfig {
  int threads = 2;               ///< size of the task arena that runs the graph
  int frames_in_flight = 2;      ///< captured frames not yet finished (1 = sequential)
  bool pipelined = true;         ///< capture at `clear` (arm out of view); false: at `placed`
  int picks_per_scan = 3;        ///< picks from one scan without a new capture (1 = always scan)
  double neighbourhood = 1.2;    ///< x part diameter: a pick disturbs parts this close
  double min_score = 0.0;        ///< detections below this score are never picked
  double approach_mm = 100.0;    ///< approach distance of every pick
  int stuck_scans = 3;           ///< scans in a row with parts but no pick: stuck
  int max_shakes = 2;            ///< synthetic bin: re-drop the rest this often when stuck
  double empty_poll_ms = 2000;   ///< capture period while the bin is empty or stuck
  PoseConfig hand_eye;           ///< T_rob_cam
  PoseConfig reference;          ///< T_rob_ref (eq. 17-19)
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
  v("threads", c.threads, "", "threads of the task arena that runs the flow graph");
  v("frames_in_flight", c.frames_in_flight, "",
    "frames captured but not finished (limiter); 1 makes the cell sequential");
  v("pipelined", c.pipelined, "",
    "capture the next scene when the arm leaves the view (clear); false: after placed");
  v("picks_per_scan", c.picks_per_scan, "",
    "picks from one scan when the picked parts' neighbourhoods hold no other detection");
  v("neighbourhood", c.neighbourhood, "",
    "x part diameter: detections this close to a picked part need a new scan");
  v("min_score", c.min_score, "", "detections scoring below this are never picked");
  v("approach_mm", c.approach_mm, "mm", "approach distance along the tool axis");
  v("stuck_scans", c.stuck_scans, "",
    "scans in a row that show parts but give no pick: bin_not_empty_but_nothing_pickable");
  v("max_shakes", c.max_shakes, "", "when stuck, shake the bin this often (synthetic: re-drop)");
  v("empty_poll_ms", c.empty_poll_ms, "ms", "capture period while the bin is empty or stuck");
  v.section("hand_eye", c.hand_eye, "hand-eye calibration T_rob_cam (camera in the robot base)");
  v.section("reference", c.reference, "taught reference T_rob_ref (eq. 17: T_cam_ref)");
}

/// The service around the cell.
struct ServiceConfig {
  int port = 8090;               ///< status page and endpoints; 0 = any free port; -1 = off
  std::string bind = "127.0.0.1";  ///< their address; loopback: this PC only
  double stop_timeout_ms = 1500; ///< on SIGTERM: wait this long for the current pick
  bool log_cycles = true;        ///< one line per cycle on stderr
};
template <class V>
void describe(V& v, ServiceConfig& c) {
  v("port", c.port, "",
    "HTTP port of the status page (/) and of /healthz, /status, /metrics; 0 = any free; -1 = off");
  v("bind", c.bind, "",
    "address of the status page and endpoints: 127.0.0.1 = this PC only, 0.0.0.0 = the network");
  v("stop_timeout_ms", c.stop_timeout_ms, "ms",
    "on SIGTERM/SIGINT wait this long for the current pick before aborting it");
  v("log_cycles", c.log_cycles, "", "log one line per cycle to stderr");
}

}  // namespace binpick

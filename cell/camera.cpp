/// \file camera.cpp
/// File replay and the synthetic cell camera.

#include "cell/camera.hpp"

#include "cloud/mesh.hpp"
#include "sim/synth.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <thread>

#include <spdlog/spdlog.h>

namespace binpick {

namespace fs = std::filesystem;

FileReplayCamera::FileReplayCamera(const FileCameraConfig& config, Units units,
                                   const SceneGridConfig& grid)
    : loop_(config.loop), units_(units), grid_(grid) {
  const fs::path p(config.path);
  std::error_code ec;
  if (fs::is_directory(p, ec)) {
    for (const auto& e : fs::directory_iterator(p, ec))
      if (e.is_regular_file() && isSceneFile(e.path())) files_.push_back(e.path().string());
    std::sort(files_.begin(), files_.end());
  } else if (p.extension() == ".txt") {
    std::ifstream in(p);
    if (!in) throw CameraError("camera.files.path: cannot read list '" + config.path + "'");
    std::string line;
    while (std::getline(in, line)) {
      line.erase(0, line.find_first_not_of(" \t\r"));
      line.erase(line.find_last_not_of(" \t\r") + 1);
      if (line.empty() || line[0] == '#') continue;
      fs::path f(line);
      if (f.is_relative()) f = p.parent_path() / f;
      files_.push_back(f.lexically_normal().string());
    }
  } else if (fs::is_regular_file(p, ec)) {
    files_.push_back(p.string());
  }
  if (files_.empty())
    throw CameraError("camera.files.path: no .pcd, .ply, .png or .tif file in '" + config.path +
                      "'");
}

Frame FileReplayCamera::capture() {
  std::string file;
  std::uint64_t id;
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (next_ >= files_.size()) {
      if (!loop_) throw CameraError("file replay: no more files (" +
                                    std::to_string(files_.size()) + " replayed, loop off)");
      next_ = 0;
    }
    file = files_[next_++];
    id = id_++;
  }
  Frame f;
  f.id = id;
  f.stamp = std::chrono::system_clock::now();
  f.source = "files:" + fs::path(file).filename().string();
  try {
    std::vector<std::string> warnings;
    f.cloud = loadCloud(file, units_, CloudRole::Scene, &warnings, grid_, &f.intrinsics);
    for (const auto& w : warnings) spdlog::warn("file replay: {}", w);
  } catch (const std::exception& e) {
    throw CameraError(std::string("file replay: ") + e.what());
  }
  return f;
}

// ------------------------------------------------------------------------------------------

namespace {
SynthConfig synthConfig(const SyntheticCameraConfig& c, std::uint64_t seed_offset, int count) {
  SynthConfig s;
  s.count = count;
  s.seed = static_cast<std::uint64_t>(c.seed) + seed_offset;
  s.downscale = c.downscale;
  s.noise_mm = c.noise_mm;
  s.sensor = c.sensor;
  return s;
}

/// Uniform in [0, 1) from the top 53 bits (portable, unlike std::uniform_real_distribution).
double uniform(std::mt19937_64& g) { return static_cast<double>(g() >> 11) * 0x1.0p-53; }
}  // namespace

SyntheticCellCamera::SyntheticCellCamera(Mesh part, const SyntheticCameraConfig& config)
    : part_(std::move(part)), config_(config) {
  T_world_obj_ = dropParts(part_, synthConfig(config_, 0, config_.parts));
  for (std::size_t i = 0; i < T_world_obj_.size(); ++i) ids_.push_back(static_cast<int>(i));
  taken_.assign(T_world_obj_.size(), 0);
  // The camera pose does not depend on the parts: render an empty bin once at a tiny size.
  SynthConfig probe = synthConfig(config_, 0, 0);
  probe.downscale = 16;
  T_cam_world_ = renderScene(part_, {}, probe).T_cam_world;
  // The truth a grasp's tool is checked against: the part's surface and the bin's planes.
  const SurfaceSample sample = sampleSurface(part_, 4000, 7);
  for (const Point& p : sample.points->points) {
    surface_.emplace_back(p.x, p.y, p.z);
    part_radius_mm_ = std::max(part_radius_mm_, surface_.back().norm());
  }
  bin_ = truthBin(probe.bin, T_cam_world_);
}

Frame SyntheticCellCamera::capture() {
  std::vector<Eigen::Isometry3d> poses;
  std::vector<int> ids;
  std::uint64_t id;
  const auto start = std::chrono::steady_clock::now();
  // A stalled camera: no frame while the switch file is there (the capture thread's timeout
  // sees the late frame).
  if (!config_.stall_file.empty()) {
    std::error_code ec;
    while (fs::exists(config_.stall_file, ec))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  {
    std::lock_guard<std::mutex> lk(mu_);
    poses = T_world_obj_;
    ids = ids_;
    id = id_++;
  }
  // The noise differs per frame, as a real camera's does.
  const SynthScene s = renderScene(part_, poses, synthConfig(config_, 1000 + id, 0));
  Frame f;
  f.id = id;
  f.stamp = std::chrono::system_clock::now();
  f.cloud = s.cloud;
  f.intrinsics = s.intrinsics;
  f.source = "synthetic";
  for (std::size_t i = 0; i < s.instances.size(); ++i)
    f.truth.push_back({ids[i], s.instances[i].T_cam_obj, s.instances[i].visible_fraction});
  const auto until = start + std::chrono::microseconds(static_cast<long>(config_.capture_ms * 1e3));
  std::this_thread::sleep_until(until);
  return f;
}

void SyntheticCellCamera::leave(const Eigen::Vector3d& p_world) {
  gone_.push_back({p_world, id_});
  if (gone_.size() > 512) gone_.pop_front();
}

void SyntheticCellCamera::miss(const Eigen::Vector3d& p_world, std::uint64_t frame_id,
                               double reach_mm) {
  ++misses_;
  for (const Gone& g : gone_)
    if (frame_id < g.from_frame && (g.p_world - p_world).norm() <= reach_mm) {
      ++stale_misses_;
      return;
    }
}

int SyntheticCellCamera::takePart(const Eigen::Isometry3d& T_cam_obj, std::uint64_t frame_id) {
  std::lock_guard<std::mutex> lk(mu_);
  const Eigen::Vector3d p_world = T_cam_world_.inverse() * T_cam_obj.translation();
  std::size_t best = T_world_obj_.size();
  double best_d = config_.grasp_tolerance_mm;
  for (std::size_t i = 0; i < T_world_obj_.size(); ++i) {
    const double d = (T_world_obj_[i].translation() - p_world).norm();
    if (d <= best_d) {
      best_d = d;
      best = i;
    }
  }
  if (best == T_world_obj_.size()) {
    miss(p_world, frame_id, config_.grasp_tolerance_mm);
    return -1;
  }
  const int id = ids_[best];
  const Eigen::Vector3d taken_at = T_world_obj_[best].translation();
  leave(taken_at);
  T_world_obj_.erase(T_world_obj_.begin() + static_cast<long>(best));
  ids_.erase(ids_.begin() + static_cast<long>(best));
  ++taken_[static_cast<std::size_t>(id)];
  // Neighbours settle: a small random shift in the floor plane and a turn about the vertical.
  if (config_.settle_mm > 0) {
    std::mt19937_64 g(static_cast<std::uint64_t>(config_.seed) * 7919u + ++draws_);
    for (auto& T : T_world_obj_) {
      const Eigen::Vector3d d = T.translation() - taken_at;
      if (d.head<2>().norm() > config_.settle_radius_mm) continue;
      const double a = 2.0 * 3.14159265358979323846 * uniform(g);
      const double r = config_.settle_mm * uniform(g);
      const double turn = (uniform(g) - 0.5) * 2.0 * config_.settle_mm / 40.0;  // ~40 mm arm
      Eigen::Isometry3d S = Eigen::Isometry3d::Identity();
      S.translation() = T.translation();
      S.rotate(Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()));
      S.translate(-T.translation());
      T = S * T;
      T.translation() += Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.0);
    }
  }
  return id;
}

void SyntheticCellCamera::refill() {
  std::lock_guard<std::mutex> lk(mu_);
  ++draws_;
  ++refills_;
  for (const auto& T : T_world_obj_) leave(T.translation());
  // the parts left (the cell saw none: hidden, or outside its view) go with the new ones
  const int count = static_cast<int>(T_world_obj_.size()) + config_.parts;
  T_world_obj_ = dropParts(part_, synthConfig(config_, 200000 + draws_, count));
  while (ids_.size() < T_world_obj_.size()) {
    ids_.push_back(static_cast<int>(taken_.size()));
    taken_.push_back(0);
  }
}
int SyntheticCellCamera::takeWithTool(const Eigen::Isometry3d& T_cam_tcp,
                                      const GripperConfig& gripper, const GraspConfig& grasp,
                                      double approach_mm, std::uint64_t frame_id) {
  std::lock_guard<std::mutex> lk(mu_);
  const Eigen::Vector3d tcp_world = T_cam_world_.inverse() * T_cam_tcp.translation();
  const double reach = config_.grasp_tolerance_mm + grasp.width_mm / 2;
  std::size_t best = T_world_obj_.size();
  double best_d2 = reach * reach;
  for (std::size_t i = 0; i < T_world_obj_.size(); ++i) {
    const Eigen::Vector3d q = T_world_obj_[i].inverse() * tcp_world;
    for (const Eigen::Vector3d& s : surface_) {
      const double d2 = (s - q).squaredNorm();
      if (d2 < best_d2) {
        best_d2 = d2;
        best = i;
      }
    }
  }
  if (best == T_world_obj_.size()) {
    // a stale grasp lands on where its part was, within the tool's reach of its surface
    miss(tcp_world, frame_id, reach + part_radius_mm_);
    return -1;
  }
  std::vector<Eigen::Vector3d> others;
  for (std::size_t i = 0; i < T_world_obj_.size(); ++i) {
    if (i == best) continue;
    const Eigen::Isometry3d T_cam_obj = T_cam_world_ * T_world_obj_[i];
    for (const Eigen::Vector3d& s : surface_) others.push_back(T_cam_obj * s);
  }
  if (!toolCollision(gripper, grasp, T_cam_tcp, approach_mm, others, bin_).empty()) {
    ++collisions_;
    return -2;
  }
  const int id = ids_[best];
  leave(T_world_obj_[best].translation());
  T_world_obj_.erase(T_world_obj_.begin() + static_cast<long>(best));
  ids_.erase(ids_.begin() + static_cast<long>(best));
  ++taken_[static_cast<std::size_t>(id)];
  return id;
}
std::size_t SyntheticCellCamera::collisions() const {
  std::lock_guard<std::mutex> lk(mu_);
  return collisions_;
}
bool SyntheticCellCamera::shake() {
  std::lock_guard<std::mutex> lk(mu_);
  if (T_world_obj_.empty()) return false;
  ++draws_;
  for (const auto& T : T_world_obj_) leave(T.translation());
  T_world_obj_ = dropParts(
      part_, synthConfig(config_, 100000 + draws_, static_cast<int>(T_world_obj_.size())));
  return true;
}

std::size_t SyntheticCellCamera::partsLeft() const {
  std::lock_guard<std::mutex> lk(mu_);
  return T_world_obj_.size();
}

std::size_t SyntheticCellCamera::refills() const {
  std::lock_guard<std::mutex> lk(mu_);
  return refills_;
}
std::size_t SyntheticCellCamera::misses() const {
  std::lock_guard<std::mutex> lk(mu_);
  return misses_;
}
std::size_t SyntheticCellCamera::staleMisses() const {
  std::lock_guard<std::mutex> lk(mu_);
  return stale_misses_;
}
double SyntheticCellCamera::nearestPartMm(const Eigen::Vector3d& p_cam) const {
  std::lock_guard<std::mutex> lk(mu_);
  const Eigen::Vector3d p_world = T_cam_world_.inverse() * p_cam;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& T : T_world_obj_) best = std::min(best, (T.translation() - p_world).norm());
  return best;
}
std::vector<int> SyntheticCellCamera::takenCounts() const {
  std::lock_guard<std::mutex> lk(mu_);
  return taken_;
}

}  // namespace binpick

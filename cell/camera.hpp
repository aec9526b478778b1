#pragma once
/// \file camera.hpp
/// Camera sources of the cell behind one small interface: file replay, the synthetic cell (a
/// simulated bin that loses the parts the robot picks) and, when built with the Zivid SDK, a
/// Zivid camera. Clouds are organized and in millimetres, camera frame, NaN where no return.

#include "cell/cell_config.hpp"
#include "stages/grasp.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/types.hpp"

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace binpick {

/// A part of a synthetic bin as the camera saw it (tests and the demo compare against it).
struct TruthPart {
  int part = -1;                                                 ///< stable id within the bin
  Eigen::Isometry3d T_cam_obj = Eigen::Isometry3d::Identity();  ///< model -> camera, mm
  double visible_fraction = 0;
};

/// One capture.
struct Frame {
  std::uint64_t id = 0;  ///< increasing per camera
  std::chrono::system_clock::time_point stamp{};
  CloudConstPtr cloud;   ///< organized, mm, camera frame
  std::string source;    ///< camera name and, for files, the file
  std::optional<Intrinsics> intrinsics;
  std::vector<TruthPart> truth;  ///< synthetic sources only: the parts in the bin
};
using FramePtr = std::shared_ptr<const Frame>;

/// A capture that failed (timeout, no device, unreadable file). The cell retries with backoff.
class CameraError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Camera {
 public:
  virtual ~Camera() = default;
  /// Blocks until a frame is there. Throws CameraError on failure or timeout.
  virtual Frame capture() = 0;
  /// A short name for logs and /status.
  virtual std::string name() const = 0;
};

/// Replays scene files in order (a directory sorted by name, one file, or a .txt list): PCD/PLY
/// clouds, organized or not, and 16-bit PNG/TIFF depth images (cloud_io.hpp loadCloud).
class FileReplayCamera : public Camera {
 public:
  /// Throws CameraError when the path holds no cloud file.
  /// `grid`: the camera of the files (cloud/regrid.hpp), for unorganized clouds and depth
  /// images.
  FileReplayCamera(const FileCameraConfig& config, Units units, const SceneGridConfig& grid = {});
  Frame capture() override;
  std::string name() const override { return "files"; }
  const std::vector<std::string>& files() const { return files_; }

 private:
  std::vector<std::string> files_;
  bool loop_;
  Units units_;
  SceneGridConfig grid_;
  std::size_t next_ = 0;
  std::uint64_t id_ = 0;
  std::mutex mu_;
};

/// A simulated bin under a Zivid-like camera (stages/synth.hpp). Keeps the state of the bin:
/// `takePart` removes the part a grasp reaches (its neighbours may settle a little), and every
/// capture renders what is left. An empty bin gives frames with the floor and walls only until
/// `refill` tips in new parts.
class SyntheticCellCamera : public Camera {
 public:
  SyntheticCellCamera(Mesh part, const SyntheticCameraConfig& config);
  Frame capture() override;
  std::string name() const override { return "synthetic"; }

  /// A grasp at the part origin `T_cam_obj` (camera frame), planned from camera frame
  /// `frame_id`: removes the nearest part within grasp_tolerance_mm and returns its id, or -1
  /// when the grasp reaches no part (a miss, see staleMisses).
  int takePart(const Eigen::Isometry3d& T_cam_obj, std::uint64_t frame_id = 0);
  /// A grasp by `gripper` at `grasp` with its TCP at T_cam_tcp (camera frame), come down
  /// `approach_mm` along its approach: takes the part whose surface the TCP touches (within
  /// grasp_tolerance_mm, and half the grasp's width for a jaw) and returns its id; -1 when it
  /// touches none; -2 when the tool would collide, in the truth, with another part or the bin
  /// (counted in collisions(); the part stays).
  int takeWithTool(const Eigen::Isometry3d& T_cam_tcp, const GripperConfig& gripper,
                   const GraspConfig& grasp, double approach_mm, std::uint64_t frame_id = 0);
  /// takeWithTool calls refused because the tool would have collided.
  std::size_t collisions() const;
  /// Shakes the bin: the parts left are dropped again with a new seed. Returns false when the
  /// bin is empty.
  bool shake();
  /// Tips in `parts` new parts (new ids), as an operator empties a box into the bin: they and
  /// any parts left are dropped anew.
  void refill();
  /// Parts still in the bin, how often it was refilled and, per part id (ids continue across
  /// refills), how often it was taken (0 or 1).
  std::size_t partsLeft() const;
  std::size_t refills() const;
  /// takePart calls that reached no part (a grasp at a part that is not, or no longer, there).
  std::size_t misses() const;
  /// The misses at a part that left the bin (taken, or dropped anew by a refill or a shake)
  /// after the grasp's frame was captured: a pick planned from a stale view, a cell's fault.
  /// The others reached where no part has been since that frame: a wrong pose.
  std::size_t staleMisses() const;
  /// Distance from `p_cam` (camera frame, mm) to the nearest part origin in the bin; infinity
  /// when it is empty. What a miss is told with.
  double nearestPartMm(const Eigen::Vector3d& p_cam) const;
  std::vector<int> takenCounts() const;
  /// The camera pose above the bin floor (world frame of synth.hpp).
  Eigen::Isometry3d T_cam_world() const { return T_cam_world_; }

 private:
  Mesh part_;
  SyntheticCameraConfig config_;
  mutable std::mutex mu_;
  std::vector<int> ids_;                       ///< part id per pose
  std::vector<Eigen::Isometry3d> T_world_obj_;  ///< parts still in the bin
  std::vector<int> taken_;
  Eigen::Isometry3d T_cam_world_ = Eigen::Isometry3d::Identity();
  std::uint64_t id_ = 0;
  std::uint64_t draws_ = 0;  ///< settle and shake draws, advance the seed
  std::size_t refills_ = 0;
  std::size_t misses_ = 0;
  std::size_t stale_misses_ = 0;
  /// Where parts left the bin (world frame, their origin) and the first camera frame that no
  /// longer shows them; the newest 512.
  struct Gone {
    Eigen::Vector3d p_world;
    std::uint64_t from_frame;
  };
  std::deque<Gone> gone_;
  void leave(const Eigen::Vector3d& p_world);
  void miss(const Eigen::Vector3d& p_world, std::uint64_t frame_id, double reach_mm);
  std::size_t collisions_ = 0;
  std::vector<Eigen::Vector3d> surface_;  ///< a sample of the part's surface, model frame
  double part_radius_mm_ = 0;             ///< the farthest of it from the part's origin
  BinModel bin_;                           ///< the synthetic bin's planes, camera frame
};

#if BINPICK_HAVE_ZIVID
/// Zivid camera through the Zivid C++ SDK: connects at construction, one 3D capture per call.
class ZividCamera : public Camera {
 public:
  explicit ZividCamera(const ZividCameraConfig& config);
  ~ZividCamera() override;
  Frame capture() override;
  std::string name() const override { return "zivid"; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};
#endif

}  // namespace binpick

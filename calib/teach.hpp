#pragma once
/// \file teach.hpp
/// Teaching a part: its model cloud cut out of one capture (or a CAD mesh) and the reference
/// pose the operator taught with the robot (thesis sec. 6.3, eq. 17).
///
/// With a captured model the model cloud stays in the camera frame of the teaching capture, so a
/// detection's T moves the part from where it was taught to where it lies now, and the pick is
/// T_rob_cam * T * T_cam_ref with T_cam_ref = inverse(T_rob_cam) * T_rob_ref (eqs. 17, 19).
/// With a mesh, T maps the CAD frame into the camera; the same formula then needs
/// T_cam_ref = T_obj_grasp (the grasp in the CAD frame), i.e. T_rob_ref = T_rob_cam * T_obj_grasp.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cloud/types.hpp"
#include "stages/localize.hpp"

namespace binpick {

/// What teaching kept of a capture, and how much each step removed.
struct TeachExtraction {
  CloudPtr part;  ///< the largest cluster, camera frame, mm
  std::size_t input_points = 0, cropped = 0, after_outliers = 0, after_planes = 0;
  std::size_t clusters = 0;
  std::vector<std::string> warnings;  ///< e.g. a second large cluster (two parts?)
};

/// Crop box, statistical outlier removal, plane removal and Euclidean clustering with the
/// cell's localization settings; keeps the largest cluster. Throws std::runtime_error saying
/// which step left nothing.
TeachExtraction extractPart(const Cloud& capture, const LocalizeConfig& config);

/// How far a view of a part extends across its best-fitting plane: four standard deviations
/// along the least principal axis, mm. Under 2 mm, extractPart() warns that the view is one
/// flat face.
double viewThickness(const Cloud& part);

/// A grey depth picture of the capture with the kept points in green (organized captures are
/// drawn through intrinsics estimated from the cloud, others top-down).
void writeTeachPicture(const std::filesystem::path& path, const Cloud& capture, const Cloud& kept,
                       const std::string& title);

/// The taught reference.
struct TaughtReference {
  std::string model;  ///< model file (cloud or mesh)
  std::string kind;   ///< "capture" or "mesh"
  Eigen::Isometry3d T_rob_ref = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_cam_ref = Eigen::Isometry3d::Identity();
};

/// Captured model: T_cam_ref = inverse(T_rob_cam) * T_rob_ref (eq. 17).
TaughtReference referenceFromCapture(const std::string& model, const Eigen::Isometry3d& T_rob_cam,
                                     const Eigen::Isometry3d& T_rob_ref);
/// Mesh model: T_cam_ref = T_obj_grasp, T_rob_ref = T_rob_cam * T_obj_grasp (see above).
TaughtReference referenceFromMesh(const std::string& model, const Eigen::Isometry3d& T_rob_cam,
                                  const Eigen::Isometry3d& T_obj_grasp);

/// Writes `model`, `T_rob_ref` (4x4, mm; `binpick locate --reference` reads it),
/// `T_rob_ref_pvar` and `T_cam_ref`.
void writeReferenceYaml(const std::filesystem::path& path, const TaughtReference& ref,
                        const std::string& source);

/// Writes the bin taught from `source` (an empty-bin capture) as commented YAML: the `bin:`
/// section that a cell config names with `localize.bin.file` (loadBinFile reads it), and the
/// figures of `report` as comments. Written to a temporary file beside `path`, then renamed:
/// an error leaves no half-written file. Throws std::runtime_error naming the file.
void writeBinYaml(const std::filesystem::path& path, const BinModel& bin, const std::string& source,
                  const TeachBinReport& report);

/// Sets dotted keys (e.g. "cell.hand_eye.file") in a cell config YAML file in place, for the
/// keys the cell config (AppConfig) describes; a key it does not describe is left alone and
/// reported. Values that are paths are written relative to the config's folder. Keeps a copy
/// of the old file as FILE.bak. Returns one line per key saying what was done.
std::vector<std::string> updateCellConfig(
    const std::filesystem::path& config,
    const std::vector<std::pair<std::string, std::string>>& keys);

/// The dotted keys the cell config describes (AppConfig's describe()).
std::vector<std::string> cellConfigKeys();

}  // namespace binpick

// Synthetic hand-eye calibration data with known truth: corner sets, and dataset directories
// (pose files in three formats, rendered PNG and PCD captures, camera.yaml, truth.yaml).
#include "calib/synthetic_dataset.hpp"

#include <pcl/conversions.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "calib/calib_util.hpp"
#include "calib/dataset.hpp"
#include "calib/hand_eye.hpp"
#include "app/picture.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/types.hpp"
#include "core/file_write.hpp"
#include "core/pose.hpp"
#include "core/pose_file.hpp"

namespace binpick {

namespace fs = std::filesystem;

SyntheticCalibrationConfig::SyntheticCalibrationConfig() {
  // The cell's default camera: 1 m above the bin floor, over robot (800, 0), looking down.
  T_rob_cam.translation() = Eigen::Vector3d(800.0, 0.0, 600.0);
  T_rob_cam.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(180.0), deg2rad(0.4), deg2rad(-1.2)));
  // The board 60 mm in front of the flange, slightly off its axis and turned.
  T_flange_board.translation() = Eigen::Vector3d(12.0, -8.0, 60.0);
  T_flange_board.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(180.0), 0.0, deg2rad(90.0)));
}

namespace {
Intrinsics syntheticIntrinsics(int downscale) {
  Intrinsics K;  // Zivid One+ Medium-like, 1920x1200
  const double k = downscale;
  K.fx /= k, K.fy /= k;
  K.cx = (K.cx + 0.5) / k - 0.5, K.cy = (K.cy + 0.5) / k - 0.5;
  K.width /= downscale, K.height /= downscale;
  return K;
}

std::vector<Eigen::Isometry3d> boardPoses(const SyntheticCalibrationConfig& c) {
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0), D(700.0, 900.0);
  std::vector<Eigen::Isometry3d> out;
  for (int i = 0; i < c.poses; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    const double z = D(rng);
    T.translation() = Eigen::Vector3d(U(rng) * 0.15 * z, U(rng) * 0.08 * z, z);
    const double phi = U(rng) * kPi;
    const Eigen::Vector3d axis(std::cos(phi), std::sin(phi), 0);
    // The tilts spread over the whole range so that the axes span the plane.
    const double tilt = deg2rad(c.max_tilt_deg) * (0.35 + 0.65 * std::abs(U(rng)));
    T.linear() = (Eigen::AngleAxisd(tilt, axis) *
                  Eigen::AngleAxisd(deg2rad(c.max_spin_deg) * U(rng), Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    out.push_back(T);
  }
  return out;
}
}  // namespace

SyntheticCalibration synthesizeCalibration(const SyntheticCalibrationConfig& c, bool pnp) {
  SyntheticCalibration s;
  s.camera.K = syntheticIntrinsics(c.downscale);
  const auto model = boardCorners(c.board);
  std::mt19937_64 rng(c.seed * 7919 + 17);
  std::normal_distribution<double> n3(0.0, c.noise_mm), n2(0.0, c.noise_px);
  const auto& K = s.camera.K;
  const auto poses = boardPoses(c);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    Observation o;
    char name[32];
    std::snprintf(name, sizeof name, "pos%02zu", i + 1);
    o.name = name;
    o.T_rob_flange = c.T_rob_cam * poses[i] * c.T_flange_board.inverse();
    for (std::size_t k = 0; k < model.size(); ++k) {
      const Eigen::Vector3d q = poses[i] * model[k];
      o.ids.push_back(static_cast<int>(k));
      o.points.push_back(q + Eigen::Vector3d(n3(rng), n3(rng), n3(rng)));
      o.pixels.emplace_back(K.fx * q.x() / q.z() + K.cx + n2(rng),
                            K.fy * q.y() / q.z() + K.cy + n2(rng));
    }
    if (pnp) {
      std::vector<cv::Point3f> obj;
      std::vector<cv::Point2f> img;
      for (std::size_t k = 0; k < model.size(); ++k) {
        obj.emplace_back(static_cast<float>(model[k].x()), static_cast<float>(model[k].y()), 0.f);
        img.emplace_back(static_cast<float>(o.pixels[k].x()), static_cast<float>(o.pixels[k].y()));
      }
      const cv::Matx33d Km(K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1);
      cv::Mat rvec, tvec, R;
      cv::solvePnP(obj, img, Km, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE);
      cv::solvePnPRefineLM(obj, img, Km, cv::noArray(), rvec, tvec);
      cv::Rodrigues(rvec, R);
      o.T_cam_board = fromCv(R, tvec);
      o.points.clear();
    } else {
      o.T_cam_board = fitBoardPose(std::vector<Eigen::Vector3d>(model.begin(), model.end()),
                                   o.points, o.name, &o.fit_rms);
    }
    s.observations.push_back(o);
    s.T_cam_board_true.push_back(poses[i]);
  }
  return s;
}

void writeSyntheticDataset(const fs::path& dir, const SyntheticCalibrationConfig& c) {
  fs::create_directories(dir / "ros");
  fs::create_directories(dir / "pvar");
  const Intrinsics K = syntheticIntrinsics(c.downscale);
  const BoardTexture tex = boardTexture(c.board);
  const auto poses = boardPoses(c);
  std::ostringstream cam;
  cam << std::setprecision(10) << "# pinhole intrinsics of the synthetic camera (no distortion)\n"
      << "fx: " << K.fx << "\nfy: " << K.fy << "\ncx: " << K.cx << "\ncy: " << K.cy
      << "\nwidth: " << K.width << "\nheight: " << K.height << "\ndistortion: []\n";
  writeFileWhole(dir / "camera.yaml", cam.str());
  std::ostringstream ds, dsp, dsv;
  const auto boardYaml = [&](std::ostream& o) {
    o << "board: {type: " << c.board.type << ", squares_x: " << c.board.squares_x
      << ", squares_y: " << c.board.squares_y << ", square_mm: " << c.board.square_mm
      << ", marker_mm: " << c.board.marker_mm << ", dictionary: " << c.board.dictionary << "}\n";
  };
  ds << "# organized PCD captures (XYZRGB, mm) + OpenCV PoseState files (mm)\ncloud_units: mm\n";
  dsp << "# PNG captures + intrinsics (PnP) + ROS-style poses (metres)\nintrinsics: camera.yaml\n";
  dsv << "# organized PCD captures + Yaskawa P-variable values\ncloud_units: mm\n";
  for (auto* o : {&ds, &dsp, &dsv}) boardYaml(*o), *o << "samples:\n";
  for (std::size_t i = 0; i < poses.size(); ++i) {
    char n[24];  // room for any size_t
    std::snprintf(n, sizeof n, "%02zu", i + 1);
    const std::string pos = std::string("pos") + n, img = std::string("img") + n;
    const Eigen::Isometry3d T_rob_flange = c.T_rob_cam * poses[i] * c.T_flange_board.inverse();
    writePoseOpenCv(dir / (pos + ".yaml"), T_rob_flange);
    writePoseRos(dir / "ros" / (pos + ".yaml"), T_rob_flange, true);
    writePosePVar(dir / "pvar" / (pos + ".txt"), T_rob_flange);
    const Capture cap = renderBoardCapture(tex, K, poses[i], c.noise_mm, c.seed * 1000 + i, img);
    writeImage(dir / (img + ".png"), cap.gray);
    pcl::PointCloud<pcl::PointXYZRGB> rgb(cap.cloud->width, cap.cloud->height);
    for (std::size_t k = 0; k < rgb.size(); ++k) {
      auto& q = rgb[k];
      q.x = (*cap.cloud)[k].x, q.y = (*cap.cloud)[k].y, q.z = (*cap.cloud)[k].z;
      const auto g = cap.gray.at<std::uint8_t>(static_cast<int>(k / rgb.width),
                                               static_cast<int>(k % rgb.width));
      q.r = q.g = q.b = g;
    }
    pcl::PCLPointCloud2 blob;
    pcl::toPCLPointCloud2(rgb, blob);
    savePcd(blob, dir / (img + ".pcd"));
    ds << "  - {pose: " << pos << ".yaml, capture: " << img << ".pcd}\n";
    dsp << "  - {name: " << pos << ", pose: ros/" << pos << ".yaml, capture: " << img << ".png}\n";
    dsv << "  - {name: " << pos << ", pose: pvar/" << pos << ".txt, capture: " << img << ".pcd}\n";
  }
  writeFileWhole(dir / "dataset.yaml", ds.str());
  writeFileWhole(dir / "dataset_png.yaml", dsp.str());
  writeFileWhole(dir / "dataset_pvar.yaml", dsv.str());
  std::ostringstream truth;
  truth << std::setprecision(12) << "# the truth this dataset was rendered with (mm)\n"
        << "T_rob_cam:" << yamlMatrix(c.T_rob_cam)
        << "\nT_flange_board:" << yamlMatrix(c.T_flange_board) << "\nposes: " << c.poses
        << "\nseed: " << c.seed << "\nnoise_mm: " << c.noise_mm << "\n";
  writeFileWhole(dir / "truth.yaml", truth.str());
}

}  // namespace binpick

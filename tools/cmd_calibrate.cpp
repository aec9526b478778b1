// binpick calibrate: Eye-to-Hand hand-eye calibration from robot poses and board captures.
#include <filesystem>
#include <fstream>
#include <iostream>

#include "calib/calibration.hpp"
#include "core/config_io.hpp"
#include "core/file_write.hpp"
#include "calib/teach.hpp"
#include "commands.hpp"

namespace binpick::cli {

namespace fs = std::filesystem;

Action addCalibrate(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "calibrate", "Eye-to-Hand hand-eye calibration: T_rob_cam from robot poses + board captures");
  cmd->footer(
      "Examples:\n"
      "  binpick calibrate --synthetic 15 --noise 0.1 --seed 1 --out calib_demo\n"
      "  binpick calibrate --dataset calib_demo/dataset.yaml --out hand_eye.yaml --png-dir check\n"
      "  binpick config --defaults > cell.yaml\n"
      "  binpick calibrate --dataset calib_demo/dataset_png.yaml --squares 9 6 --square-mm 20 "
      "--config cell.yaml\n"
      "Board and method options not given keep the --settings value (without --settings: what\n"
      "`binpick calibrate --defaults` prints); a dataset that names its board sets the board's.\n"
      "A dataset is a YAML file (samples: [{pose: pos01.yaml, capture: img01.pcd}, ...]) or a\n"
      "directory whose pose files and captures pair by number (pos01.yaml <-> img01.pcd).\n"
      "Exit status: 0 calibrated, 2 bad input (the message names the pose or file).");
  struct Args {
    std::string dataset, out, settings, png_dir, config, intrinsics, cloud_units, methods_table;
    std::string board_type, board_pose, residual, initial, dictionary;
    std::vector<int> squares;
    double square_mm = 0, marker_mm = 0;
    int synthetic = 0, downscale = 2;
    double noise = 0.1;
    std::uint64_t seed = 1;
    bool defaults = false;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--dataset", a->dataset,
                  "dataset YAML file or directory of pose files + captures");
  cmd->add_option("--out", a->out,
                  "result YAML (default hand_eye.yaml); with --synthetic: the dataset directory");
  cmd->add_option("--settings", a->settings, "calibration settings YAML (see --defaults)");
  cmd->add_option("--board", a->board_type, "checkerboard | charuco")
      ->check(CLI::IsMember({"checkerboard", "charuco"}));
  cmd->add_option("--squares", a->squares, "squares along x and y (e.g. 9 6)")->expected(2);
  cmd->add_option("--square-mm", a->square_mm, "side of one square, mm");
  cmd->add_option("--marker-mm", a->marker_mm, "charuco: side of one marker, mm");
  cmd->add_option("--dictionary", a->dictionary, "charuco: ArUco dictionary, e.g. DICT_5X5_100");
  cmd->add_option("--intrinsics", a->intrinsics,
                  "camera intrinsics YAML (fx fy cx cy width height distortion)");
  cmd->add_option("--cloud-units", a->cloud_units, "unit of the PCD captures")
      ->check(CLI::IsMember({"mm", "m"}));
  cmd->add_option("--board-pose", a->board_pose, "cloud | pnp | auto")
      ->check(CLI::IsMember({"auto", "cloud", "pnp"}));
  cmd->add_option("--residual", a->residual, "3d | reprojection | auto")
      ->check(CLI::IsMember({"auto", "3d", "reprojection"}));
  cmd->add_option("--initial", a->initial, "OpenCV method of the initial estimate")
      ->check(CLI::IsMember({"tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li"}));
  cmd->add_option("--png-dir", a->png_dir,
                  "write each capture with detected and reprojected corners");
  cmd->add_option(
      "--config", a->config,
      "cell config YAML: set its cell.hand_eye.file to the result (a .bak copy is kept)");
  cmd->add_option("--methods-table", a->methods_table,
                  "also run every OpenCV method alone and write a Markdown comparison table");
  cmd->add_option("--synthetic", a->synthetic, "write a synthetic dataset of N poses to --out")
      ->check(CLI::Range(3, 200));
  cmd->add_option("--noise", a->noise, "synthetic: depth noise of the clouds, mm (1 sigma)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "synthetic: random seed")->capture_default_str();
  cmd->add_option("--downscale", a->downscale, "synthetic: render at 1920x1200 / K")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  cmd->add_flag("--defaults", a->defaults, "print every calibration setting with its default");

  return [a] {
    HandEyeConfig cfg;
    if (a->defaults) {
      YamlWriter w(std::cout);
      describe(w, cfg);
      return 0;
    }
    if (!a->settings.empty()) cfg = loadConfigFile<HandEyeConfig>(a->settings);
    if (a->synthetic > 0) {
      if (a->out.empty()) throw std::runtime_error("--synthetic needs --out DIR");
      SyntheticCalibrationConfig sc;
      sc.poses = a->synthetic, sc.seed = a->seed, sc.noise_mm = a->noise,
      sc.downscale = a->downscale;
      sc.board = cfg.board;
      if (!a->board_type.empty()) sc.board.type = a->board_type;
      if (a->squares.size() == 2)
        sc.board.squares_x = a->squares[0], sc.board.squares_y = a->squares[1];
      if (a->square_mm > 0) sc.board.square_mm = a->square_mm;
      if (a->marker_mm > 0) sc.board.marker_mm = a->marker_mm;
      if (!a->dictionary.empty()) sc.board.dictionary = a->dictionary;
      writeSyntheticDataset(a->out, sc);
      std::cout << "wrote " << a->synthetic << " synthetic poses to " << a->out
                << " (dataset.yaml: PCD + OpenCV poses; dataset_png.yaml: PNG + intrinsics + ROS "
                   "poses; dataset_pvar.yaml: PCD + P-variables; truth.yaml)\n";
      return 0;
    }
    if (a->dataset.empty())
      throw std::runtime_error("give --dataset FILE|DIR (or --synthetic N --out DIR)");
    Dataset ds = loadDataset(a->dataset);
    if (ds.board) cfg.board = *ds.board;
    if (!a->board_type.empty()) cfg.board.type = a->board_type;
    if (a->squares.size() == 2)
      cfg.board.squares_x = a->squares[0], cfg.board.squares_y = a->squares[1];
    if (a->square_mm > 0) cfg.board.square_mm = a->square_mm;
    if (a->marker_mm > 0) cfg.board.marker_mm = a->marker_mm;
    if (!a->dictionary.empty()) cfg.board.dictionary = a->dictionary;
    if (!a->board_pose.empty()) cfg.board_pose = a->board_pose;
    if (!a->residual.empty()) cfg.residual = a->residual;
    if (!a->initial.empty()) cfg.initial = a->initial;
    if (!a->intrinsics.empty()) ds.camera = loadCameraModel(a->intrinsics);
    if (!a->cloud_units.empty()) ds.cloud_scale = a->cloud_units == "m" ? 1000.0 : 1.0;
    try {
      validate(cfg);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("settings: ") + e.what());
    }
    if (ds.samples.empty()) throw std::runtime_error(a->dataset + ": the dataset has no samples");

    std::vector<Observation> obs;
    std::vector<Capture> captures;
    std::vector<std::string> skipped;
    std::optional<CameraModel> camera = ds.camera;
    for (const auto& s : ds.samples) {
      const Eigen::Isometry3d T = loadPoseFile(s.pose_file);
      Capture cap = loadCapture(s.capture_file, ds.cloud_scale);
      if (!camera && cap.cloud) {
        // Reprojection residuals and pictures of a cloud dataset: the cloud's own pinhole.
        CameraModel m;
        m.K = intrinsicsFromCloud(*cap.cloud);
        camera = m;
      }
      std::string reason;
      auto o = observe(cap, T, s.name, cfg, ds.camera ? ds.camera : camera, &reason);
      if (!o) {
        skipped.push_back("pose " + s.name + " (" + s.capture_file.string() + "): " + reason);
        std::cerr << "warning: skipped " << skipped.back() << "\n";
        continue;
      }
      obs.push_back(*o);
      if (!a->png_dir.empty()) captures.push_back(std::move(cap));
    }
    if (obs.size() < 3) {
      std::string msg =
          "only " + std::to_string(obs.size()) + " of " + std::to_string(ds.samples.size()) +
          " poses are usable: hand-eye calibration needs at least 3 (10-20 recommended)";
      for (const auto& s : skipped) msg += "\n  " + s;
      throw std::runtime_error(msg);
    }
    HandEyeResult res = calibrateEyeToHand(obs, cfg, camera);
    for (const auto& s : skipped) res.warnings.push_back("skipped " + s);
    const std::string out = a->out.empty() ? "hand_eye.yaml" : a->out;
    writeHandEyeYaml(out, res, cfg, a->dataset);
    std::cout << formatHandEye(res) << "wrote " << out << "\n";
    if (!a->png_dir.empty()) {
      fs::create_directories(a->png_dir);
      for (std::size_t i = 0; i < obs.size(); ++i) {
        const fs::path p = fs::path(a->png_dir) / (obs[i].name + ".png");
        writeCalibrationPicture(p, captures[i], obs[i], res, cfg.board, camera->K);
      }
      std::cout << "pictures: " << a->png_dir << "/<pose>.png\n";
    }
    if (!a->methods_table.empty()) {
      writeFileWhole(a->methods_table,
                     "OpenCV hand-eye methods on " + a->dataset + " (" +
                         std::to_string(obs.size()) +
                         " poses), against binpick's refined result:\n\n" +
                         methodsMarkdown(compareMethods(obs, cfg, camera, std::nullopt), false));
      std::cout << "methods table: " << a->methods_table << "\n";
    }
    if (!a->config.empty())
      for (const auto& m :
           updateCellConfig(a->config, {{"cell.hand_eye.file", fs::absolute(out).string()}}))
        std::cout << a->config << ": " << m << "\n";
    return 0;
  };
}

}  // namespace binpick::cli

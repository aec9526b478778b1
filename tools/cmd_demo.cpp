#include "commands.hpp"

#include "binpick/app_config.hpp"
#include "binpick/model_io.hpp"
#include "stages/synth.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>

namespace binpick::cli {

namespace {
/// Compares the detections written by runLocate with the truth of a synthetic scene.
void compareWithTruth(const std::string& json_path, const std::string& truth_path,
                      Symmetry symmetry) {
  const SynthScene truth = readTruthJson(truth_path);
  std::ifstream in(json_path);
  const auto j = nlohmann::json::parse(in);
  std::cout << "against the truth (" << truth.instances.size() << " parts):\n";
  for (const auto& d : j.at("detections")) {
    Eigen::Isometry3d T;
    for (int i = 0; i < 16; ++i) T.matrix()(i / 4, i % 4) = d.at("T_cam_obj").at(static_cast<std::size_t>(i));
    double best_t = INFINITY, best_r = 0;
    std::size_t best = 0;
    for (std::size_t k = 0; k < truth.instances.size(); ++k) {
      const auto [t, r] = poseError(symmetry, T, truth.instances[k].T_cam_obj);
      if (t < best_t) { best_t = t; best_r = r; best = k; }
    }
    std::printf("  #%d -> part %zu: %.3f mm, %.3f deg\n", d.at("rank").get<int>(), best, best_t,
                best_r * 180.0 / 3.14159265358979323846);
  }
}
}  // namespace

Action addDemo(CLI::App& app) {
  auto* cmd = app.add_subcommand("demo", "localize parts in the embedded scenes (no camera, no robot)");
  cmd->footer("Example:\n  binpick demo --out-dir demo_out");
  auto out = std::make_shared<std::string>("demo_out");
  cmd->add_option("--out-dir", *out, "where the pictures and JSON go");
  return [out] {
    std::filesystem::create_directories(*out);
    const std::string dir = *out + "/";
    int found = 0;
    {
      LocateArgs a;
      a.config = configPath("bin_mm.yaml");
      a.scene = dataPath("bin_bracket.pcd");
      a.json = dir + "bin_bracket.json";
      a.png = dir + "bin_bracket.png";
      a.title = "== synthetic bin: 5 L-brackets, Zivid-like camera 1 m above (960x600) ==";
      found += runLocate(a);
      compareWithTruth(a.json, dataPath("bin_bracket_truth.json"), Symmetry::None);
    }
    {
      LocateArgs a;
      a.config = configPath("milk_m.yaml");
      a.scene = dataPath("pcl/milk_cartoon_all_small_clorox.pcd");
      a.json = dir + "milk.json";
      a.png = dir + "milk.png";
      a.title = "\n== PCL milk scene: Kinect 640x480, true pose identity ==";
      found += runLocate(a);
    }
    std::cout << "\ndemo: " << found << " detections in 2 scenes; pictures in " << *out << "/\n";
    return 0;
  };
}

}  // namespace binpick::cli

#include "commands.hpp"

#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "sim/synth.hpp"

#include <iostream>
#include <stdexcept>
#include <string>

namespace binpick::cli {

Action addSynth(CLI::App& app) {
  auto* cmd = app.add_subcommand("synth", "render a synthetic Eye-to-Hand bin scene with known truth");
  cmd->footer("Examples:\n  binpick synth --model tests/data/bracket.stl --count 5 --seed 7 "
              "--out scene.pcd --truth truth.json --downscale 2\n"
              "  binpick synth --model tests/data/bracket.stl --count 8 --sensor structured_light "
              "--out scene_sl.pcd   # shadows, mixed pixels, highlights, multipath\n"
              "  binpick synth --count 0 --out empty_bin.pcd   # the empty bin, for "
              "`binpick teach --empty-bin`");
  // Every option below shows the value it has when not given (CLI11 prints it as =VALUE).
  cmd->option_defaults()->always_capture_default();
  struct Args {
    std::string model, out, truth, units = "mm";
    SynthConfig cfg;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--model", a->model, "part mesh (STL or PLY); not needed with --count 0");
  cmd->add_option("--count", a->cfg.count, "parts in the bin")->check(CLI::Range(0, 200));
  cmd->add_option("--seed", a->cfg.seed, "random seed (same seed, same scene)");
  cmd->add_option("--out", a->out, "organized scene cloud to write (PCD, mm)")->required();
  cmd->add_option("--truth", a->truth, "truth JSON to write (default: none)");
  cmd->add_option("--downscale", a->cfg.downscale, "image is 1920x1200 / K")->check(CLI::Range(1, 16));
  cmd->add_option("--noise", a->cfg.noise_mm, "Gaussian depth noise, mm (1 sigma)")->check(CLI::Range(0.0, 10.0));
  cmd->add_option("--sensor", a->cfg.sensor.kind,
                  "sensor model: ideal (--noise only) or structured_light (docs/sensor.md)")
      ->check(CLI::IsMember({"ideal", "structured_light"}));
  cmd->add_option("--material", a->cfg.sensor.part_material,
                  "structured_light: the parts' surface, for specular highlights")
      ->check(CLI::IsMember({"matte", "machined", "polished"}));
  cmd->add_option("--model-units", a->units, "unit of the mesh file")->check(CLI::IsMember({"m", "mm"}));
  return [a] {
    if (a->model.empty() && a->cfg.count > 0)
      throw std::runtime_error("--model: a bin of " + std::to_string(a->cfg.count) +
                               " parts needs the part's mesh (--count 0 renders the empty bin)");
    const SynthScene s = a->model.empty()
                             ? renderEmptyBin(a->cfg)
                             : synthesizeScene(
                                   loadMesh(a->model, toMillimetres(parseUnits(a->units))), a->cfg);
    saveCloud(*s.cloud, a->out);
    if (!a->truth.empty()) writeTruthJson(s, a->truth);
    std::cout << "wrote " << a->out << " (" << s.cloud->width << "x" << s.cloud->height << ", "
              << s.instances.size() << " parts)";
    if (!a->truth.empty()) std::cout << " and " << a->truth;
    std::cout << "\n";
    for (std::size_t i = 0; i < s.instances.size(); ++i) {
      const auto t = s.instances[i].T_cam_obj.translation();
      std::printf("  part %zu: visible %.2f at (%.1f, %.1f, %.1f) mm\n", i,
                  s.instances[i].visible_fraction, t.x(), t.y(), t.z());
    }
    return 0;
  };
}

}  // namespace binpick::cli

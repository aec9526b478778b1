#include "commands.hpp"

#include "core/pose.hpp"
#include "app/report.hpp"

#include <iostream>

namespace binpick::cli {

Action addPose(CLI::App& app) {
  auto* cmd = app.add_subcommand("pose", "convert between Yaskawa P-variables and 4x4 frames");
  cmd->footer("Examples:\n  binpick pose --pvar 513422 -147647 -445163 -1799952 21 -999981\n"
              "  binpick pose --matrix -0.69344 -0.633349 0.343557 647.683 -0.715602 0.661083 "
              "-0.225637 -0.545 -0.084212 -0.402307 -0.911632 -444.563");
  auto pvar = std::make_shared<std::vector<double>>();
  auto matrix = std::make_shared<std::vector<double>>();
  auto json = std::make_shared<bool>(false);
  auto* g = cmd->add_option_group("input");
  g->add_option("--pvar", *pvar, "X Y Z (0.001 mm) Rx Ry Rz (0.0001 deg)")->expected(6)->allow_extra_args(false);
  g->add_option("--matrix", *matrix, "12 numbers, row-major 3x4 (mm): nx ox ax px ny oy ay py nz oz az pz")
      ->expected(12)->allow_extra_args(false);
  g->require_option(1);
  cmd->add_flag("--json", *json, "print JSON for machines");
  return [pvar, matrix, json] {
    if (!pvar->empty()) {
      PVar p;
      std::int32_t* f[6] = {&p.x, &p.y, &p.z, &p.rx, &p.ry, &p.rz};
      for (int i = 0; i < 6; ++i) {
        const double v = (*pvar)[static_cast<std::size_t>(i)];
        if (v != std::floor(v) || std::abs(v) > 2147483647.0)
          throw std::runtime_error("--pvar values are integers (0.001 mm, 0.0001 deg)");
        *f[i] = static_cast<std::int32_t>(v);
      }
      const auto T = pvarToPose(p);
      for (const auto& w : pvarAngleWarnings(p)) std::cerr << "warning: " << w << "\n";
      if (*json)
        std::cout << nlohmann::json{{"matrix", poseJson(T)}}.dump() << "\n";
      else
        std::cout << formatMatrix(T, 6);
      return 0;
    }
    std::array<double, 12> m{};
    std::copy(matrix->begin(), matrix->end(), m.begin());
    const auto T = fromRowMajor12(m);
    const double err = orthonormalityError(T.linear());
    if (err > 1e-3)
      throw std::runtime_error("rotation is not orthonormal (max |R^T R - I| = " +
                               std::to_string(err) + ")");
    const PVar p = poseToPVar(T);
    if (*json)
      std::cout << nlohmann::json{{"pvar", {p.x, p.y, p.z, p.rx, p.ry, p.rz}},
                                  {"orthonormality_error", err}}.dump() << "\n";
    else
      std::cout << "X=" << p.x << " Y=" << p.y << " Z=" << p.z << " Rx=" << p.rx << " Ry=" << p.ry
                << " Rz=" << p.rz << "\n";
    return 0;
  };
}

}  // namespace binpick::cli

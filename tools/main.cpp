// binpick: bin picking with a fixed 3D camera and a Yaskawa robot. See README.md.
#include "commands.hpp"

#include "core/memory.hpp"

#include <pcl/console/print.h>

#include <iostream>
#include <map>
#include <stdexcept>

int main(int argc, char** argv) {
  binpick::keepFreedMemory();  // every frame reuses the last one's memory (binpick/memory.hpp)
  // PCL reports expected per-point failures (an invalid frame at a cloud's border) as errors;
  // binpick reports what matters itself.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  CLI::App app{"binpick: find parts in a bin with a 3D camera and tell a Yaskawa robot where to pick"};
  app.set_version_flag("--version", std::string("binpick ") + BINPICK_VERSION);
  app.require_subcommand(1);
  std::map<CLI::App*, binpick::cli::Action> actions;
  auto add = [&](binpick::cli::Action (*f)(CLI::App&)) {
    const std::size_t before = app.get_subcommands({}).size();
    auto action = f(app);
    actions[app.get_subcommands({})[before]] = std::move(action);
  };
  add(binpick::cli::addLocate);
  add(binpick::cli::addPose);
  add(binpick::cli::addSynth);
  add(binpick::cli::addDemo);
  add(binpick::cli::addConfig);
  add(binpick::cli::addCalibrate);
  add(binpick::cli::addTeach);
  add(binpick::cli::addPart);
  add(binpick::cli::addRun);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  for (auto* sub : app.get_subcommands())
    if (auto it = actions.find(sub); it != actions.end()) {
      try {
        const int rc = it->second();
        // What was printed is an output too (`binpick config --defaults > cell.yaml`).
        if (!std::cout.flush())
          throw std::runtime_error("cannot write the standard output (disk full or closed?)");
        return rc;
      } catch (const std::exception& e) {
        std::cerr << "binpick " << sub->get_name() << ": error: " << e.what() << "\n";
        return 2;
      }
    }
  return 1;
}

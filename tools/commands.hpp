#pragma once
/// \file commands.hpp
/// The `binpick` subcommands. Each registers itself on the CLI11 app and runs when selected.

#include <CLI/CLI.hpp>

#include <functional>

namespace binpick::cli {

/// A subcommand's action, returning the process exit status.
using Action = std::function<int()>;

Action addLocate(CLI::App& app);
Action addPose(CLI::App& app);
Action addSynth(CLI::App& app);
Action addDemo(CLI::App& app);
Action addConfig(CLI::App& app);
Action addCalibrate(CLI::App& app);
Action addTeach(CLI::App& app);
Action addPart(CLI::App& app);
Action addRun(CLI::App& app);

}  // namespace binpick::cli

#include <optional>
#include <string>

namespace binpick::cli {

/// What one `locate` run needs; `demo` runs it on the embedded scenes.
struct LocateArgs {
  std::string model, scene, config, part;
  std::optional<std::string> units, model_units;
  std::string json, png, hand_eye, reference, title;
  /// false: no model preparation cache (the demo, whose profiles are the installed, shared ones)
  bool model_cache = true;
};
/// Runs a localization, prints the table and writes the JSON and PNG asked for. Returns the
/// number of accepted detections; throws std::runtime_error (naming the file) on bad input.
int runLocate(const LocateArgs& args);

}  // namespace binpick::cli

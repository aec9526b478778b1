#include "commands.hpp"

#include "app/app_config.hpp"

#include <iostream>

namespace binpick::cli {

Action addConfig(CLI::App& app) {
  auto* cmd = app.add_subcommand("config", "print or check a cell configuration");
  cmd->footer("Examples:\n  binpick config --defaults > cell.yaml\n  binpick config --check cell.yaml\n"
              "  binpick config --check config/cell_sim.yaml\n"
              "  binpick config --markdown | less\n"
              "docs/configuration.md is this table under docs/configuration.head.md "
              "(scripts/gen_config_doc.sh).");
  auto defaults = std::make_shared<bool>(false);
  auto markdown = std::make_shared<bool>(false);
  auto check = std::make_shared<std::string>();
  auto* g = cmd->add_option_group("what");
  g->add_flag("--defaults", *defaults, "every key with its default value, unit and meaning (YAML)");
  g->add_flag("--markdown", *markdown, "the same as a Markdown reference table");
  g->add_option("--check", *check,
                "load a cell config and check it as `binpick run` does (ranges, rules, paths, "
                "what the cell needs); errors name the key, exit status 2");
  g->require_option(1);
  return [defaults, markdown, check] {
    AppConfig c;
    if (!check->empty()) {
      loadCellConfig(*check);
      std::cout << *check << ": ok\n";
    } else if (*markdown) {
      std::cout << MarkdownWriter::header();
      MarkdownWriter w(std::cout);
      describe(w, c);
    } else {
      std::cout << "# binpick cell configuration: every key with its default.\n";
      YamlWriter w(std::cout);
      describe(w, c);
    }
    return 0;
  };
}

}  // namespace binpick::cli

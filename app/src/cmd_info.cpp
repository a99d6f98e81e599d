#include "commands.hpp"
namespace silo::app {
void add_info_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "Summarise results files (one table row per run for a folder)");
  (void)cmd;
}
}  // namespace silo::app

#include "commands.hpp"
namespace silo::app {
void add_export_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("export", "Export the curves of a results file to CSV");
  (void)cmd;
}
}  // namespace silo::app

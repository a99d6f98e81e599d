#pragma once
// Each subcommand lives in its own cmd_<name>.cpp and registers itself here.
#include <CLI/CLI.hpp>

namespace silo::app {

// Exit codes of silo (docs/cli.md).
enum ExitCode : int {
  exit_ok = 0,
  exit_error = 1,          // a silo::Error: bad input, unreadable file, failed numerics
  exit_usage = 2,          // bad command line
  exit_device_silent = 3,  // acquisition: the device went silent or was unplugged
  exit_interrupted = 4,    // stopped by a signal before the job completed
};

void add_info_command(CLI::App& app);
void add_export_command(CLI::App& app);
void add_recover_command(CLI::App& app);
void add_simulate_command(CLI::App& app);
void add_acquire_command(CLI::App& app);
void add_import_command(CLI::App& app);
void add_cg_command(CLI::App& app);
void add_plot_command(CLI::App& app);
void add_calibrate_command(CLI::App& app);
void add_analyze_command(CLI::App& app);
void add_average_command(CLI::App& app);
void add_fit_command(CLI::App& app);
void add_inspect_command(CLI::App& app);
void add_view_command(CLI::App& app);
// `silo fit dem` (cmd_fit_dem.cpp), registered by add_fit_command beside steady, gradient, ...
void add_fit_dem_subcommand(CLI::App& fit);

}  // namespace silo::app

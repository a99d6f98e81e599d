// silo: the command line of the silo suite. Subcommands are registered in commands.hpp.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "commands.hpp"
#include "silo/core/error.hpp"
#include "silo/core/version.hpp"

namespace {
// Ends the process after an error without the library exit handlers. When a results file could not
// be closed (disk full, ulimit -f), HDF5 1.10 keeps it in its file list and its own exit handler
// (H5_term_library) then crashes on it: the error was reported and the temporary file removed by
// the unwinding, so nothing is left to clean up.
int failed(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
  std::_Exit(code);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"silo: granular silo discharge - record, analyse, simulate, fit and plot", "silo"};
  app.set_version_flag("--version", std::string("silo ") + silo::version + " (" + silo::git_revision + ")");
  app.require_subcommand(1);
  app.fallthrough(false);

  // In the order of the workflow: look, record, calibrate, analyse, simulate, compare.
  silo::app::add_info_command(app);
  silo::app::add_export_command(app);
  silo::app::add_recover_command(app);
  silo::app::add_acquire_command(app);
  silo::app::add_import_command(app);
  silo::app::add_calibrate_command(app);
  silo::app::add_analyze_command(app);
  silo::app::add_average_command(app);
  silo::app::add_fit_command(app);
  silo::app::add_inspect_command(app);
  silo::app::add_view_command(app);
  silo::app::add_simulate_command(app);
  silo::app::add_cg_command(app);
  silo::app::add_plot_command(app);

  // A file-size limit (ulimit -f, a quota) must end in a write error we report and clean up after,
  // not in SIGXFSZ killing the process with half-written output.
  std::signal(SIGXFSZ, SIG_IGN);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with exit code 0 in CLI11.
    if (e.get_exit_code() == 0) return app.exit(e) == 0 ? silo::app::exit_ok : silo::app::exit_usage;
    // A usage error is one line, like every other error (docs/cli.md).
    std::fprintf(stderr, "silo: error: %s (see --help)\n", e.what());
    return silo::app::exit_usage;
  } catch (const silo::DeviceError& e) {
    std::fprintf(stderr, "silo: error: %s\n", e.what());
    return failed(silo::app::exit_device_silent);
  } catch (const silo::Error& e) {
    std::fprintf(stderr, "silo: error: %s\n", e.what());
    return failed(silo::app::exit_error);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "silo: internal error: %s\n", e.what());
    return failed(silo::app::exit_error);
  }
  return silo::app::exit_ok;
}

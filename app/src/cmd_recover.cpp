// silo recover: the .partial file of a recording that died into a normal results file.
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "silo/core/results.hpp"

namespace silo::app {

void add_recover_command(CLI::App& app) {
  auto inputs = std::make_shared<std::vector<std::string>>();
  auto* cmd = app.add_subcommand(
      "recover",
      "Turn the .partial file of a recording that died (crash, kill -9, power cut) into a normal results file");
  cmd->footer(
      "It clears HDF5's open-writer mark (as h5clear -s does), marks the file recovered, logs a 'recovered' event\n"
      "and renames run.h5.partial to run.h5. Every frame flushed before the crash is kept. Until then only silo\n"
      "(and other SWMR readers) can open the .partial; h5py, h5dump and MATLAB need it recovered.\n"
      "A recording that is still running is refused, and an existing run.h5 is never replaced.\n"
      "Example: silo recover run.h5.partial");
  cmd->add_option("files", *inputs, "FILE.h5.partial files")->required()->check(CLI::ExistingFile);
  cmd->callback([inputs] {
    for (const auto& f : *inputs) {
      const auto r = results::recover_partial(f);
      std::printf("%s -> %s: %zu frames to t = %.6g s%s\n", f.c_str(), r.output.string().c_str(), r.frames,
                  r.duration_s, r.was_live ? ", 'recovered' event logged" : " (it had been closed; renamed only)");
    }
  });
}

}  // namespace silo::app

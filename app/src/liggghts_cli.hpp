#pragma once
// The LIGGGHTS engine inside `silo simulate --engine liggghts` and `silo import liggghts`
// (cmd_liggghts.cpp, docs/liggghts.md). Thin over silo::simulation::liggghts.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "silo/simulation/liggghts.hpp"

namespace silo::app::liggghts_cli {

// What `silo simulate` passes on when --engine liggghts.
struct EngineArgs {
  simulation::liggghts::DeckOptions deck;
  simulation::liggghts::RunOptions run;
  int np = 0;  // --np; 0: 2 for a new deck, a deck's own count for an existing one
  std::vector<std::string> sweep;
  int repeats = 1;
  bool run_it = false;   // --run
  bool force = false;    // --force: replace a deck (or sweep folder) that already holds a run
  bool verbose = false;  // LIGGGHTS' screen output on the terminal
  bool quiet = false;    // -q: no "running ..." line
};

// Adds the LIGGGHTS options to `silo simulate` (an option group); returns them so that the caller
// can refuse them with --engine builtin.
std::vector<CLI::Option*> add_engine_options(CLI::App& simulate, EngineArgs& args);

// `silo simulate --engine liggghts INPUT [-o DECK] [--run]`: INPUT is a silo.toml (write a deck, or
// one deck per sweep point, and with --run run it) or, with --run, a deck or a folder of decks.
void simulate(const std::string& input, const std::string& output, bool dry_run, const EngineArgs& args);

// `silo import liggghts DECK [-o OUT]`, a subcommand of `silo import`.
CLI::App* add_import_subcommand(CLI::App& import);

}  // namespace silo::app::liggghts_cli

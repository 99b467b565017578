#include "cli/commands.h"

namespace rbs::cli {

std::span<const Command> Commands() {
  // Keep this the only registration point: later subcommands add one line here.
  static const Command kCommands[] = {
      {"demo", "a short end-to-end run of the pipeline on a fresh embedded database", RunDemo},
      {"train", "train an agent: PPO, PPO-RS or a baseline of the paper (--algo, 7 algorithms)",
       RunTrain},
      {"eval", "run episodes of a saved policy", RunEval},
      {"sim", "the driving simulator: run episodes, replay scene files, benchmark", RunSim},
      {"schema", "print the observation's feature schema (--json for the file format)", RunSchema},
      {"rule", "add, check, list, show, retire, export rules of the rule base", RunRule},
      {"log", "import and count logged safe transitions", RunLog},
      {"shield", "evaluate the shield on observations from a CSV file", RunShield},
      {"incident", "list, show, explain, replay and render stored incidents", RunIncident},
      {"audit", "audit the whole rule base: redundancy, deadlock, incidents (--html)", RunAudit},
      {"falsify", "search the simulator for crashes a shielded policy still makes", RunFalsify},
      {"experiment", "run a grid of training runs over K cores (resumable)", RunExperiment},
      {"plot", "the paper's figures and a summary table from a grid folder", RunPlot},
      {"version", "print the versions of rbs, Z3, SQLite and Eigen", RunVersion},
  };
  return kCommands;
}

}  // namespace rbs::cli

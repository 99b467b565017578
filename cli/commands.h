#pragma once
// The one table of `rbs` subcommands. Each subcommand is a function taking the argv that
// follows the subcommand name (argv[0] is the subcommand itself) and returning an ExitCode.
#include <span>
#include <string>

#include "loop/versions.h"

namespace rbs::cli {

using loop::VersionText;

struct Command {
  const char* name;     // "sim", "rule", ...
  const char* summary;  // one line for `rbs --help`
  int (*run)(int argc, char** argv);
};

// Every registered subcommand, in the order `rbs --help` lists them.
std::span<const Command> Commands();

// The subcommand entry points (one file each, cli/cmd_<name>.cc).
int RunDemo(int argc, char** argv);
int RunEval(int argc, char** argv);
int RunTrain(int argc, char** argv);
int RunSchema(int argc, char** argv);
int RunSim(int argc, char** argv);
int RunVersion(int argc, char** argv);
int RunRule(int argc, char** argv);    // cli/cmd_rule.cc
int RunLog(int argc, char** argv);     // cli/cmd_log.cc
int RunShield(int argc, char** argv);  // cli/cmd_shield.cc
int RunAudit(int argc, char** argv);   // cli/cmd_audit.cc
int RunIncident(int argc, char** argv);  // cli/cmd_incident.cc
int RunExperiment(int argc, char** argv);  // cli/cmd_experiment.cc
int RunPlot(int argc, char** argv);        // cli/cmd_plot.cc
int RunFalsify(int argc, char** argv);     // cli/cmd_falsify.cc

}  // namespace rbs::cli

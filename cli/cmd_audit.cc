// `rbs audit [--json] [--html OUT.html]`: the audit of the whole rule base (issue 5): per rule
// its provenance, firings, false positives on the current log and redundancy; what could be
// retired; whether some state leaves no action allowed; incidents by mistake class; rules over
// time. Changes nothing.
#include <cstdio>
#include <fstream>

#include "audit/base_audit.h"
#include "cli/args.h"
#include "cli/observation_picture.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "loop/store_commands.h"

namespace rbs::cli {

int RunAudit(int argc, char** argv) {
  Options opts("rbs audit", "audit the whole rule base (redundancy, deadlock, incidents)");
  AddStoreOptions(&opts);
  opts.Switch("json", "print the audit as JSON");
  opts.Flag("html", "", "also write a self-contained HTML page to this file");
  opts.Switch("no-log", "skip the false-positive scan of the logged transitions");
  opts.Flag("watchdog-ms", "30000", "wall-clock bound per solver check, in ms");
  opts.Epilog("exit status: 0 no redundancy and no deadlock, 1 some rule is redundant or some\n"
              "state leaves no action allowed (or undecided), 2 usage or input errors");
  if (!opts.Parse(argc, argv, 1)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  const auto store = OpenStore(opts, schema, /*read_only=*/true, /*must_exist=*/true);
  loop::StoreAuditOptions audit_options;
  audit_options.use_log = !opts.Has("no-log");
  audit_options.watchdog_ms = static_cast<unsigned>(opts.GetInt("watchdog-ms", 100, 3'600'000));
  const audit::BaseAudit result = loop::AuditStore(*store, schema, audit_options);
  if (opts.Has("html")) {
    const std::string path = opts.Get("html");
    std::ofstream out(path, std::ios::binary);
    out << audit::AuditHtml(result, schema, ObservationPicture(schema));
    if (!out.good()) throw UsageError("--html " + path + ": cannot write the file");
  }
  std::fputs((opts.Has("json") ? audit::AuditJson(result, schema)
                               : audit::AuditText(result, schema))
                 .c_str(),
             stdout);
  if (opts.Has("html") && !opts.Has("json")) {
    std::printf("wrote %s\n", opts.Get("html").c_str());
  }
  return loop::AuditClean(result) ? kOk : kNo;
}

}  // namespace rbs::cli

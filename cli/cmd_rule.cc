// `rbs rule add|check|list|show|retire|export` (rules.md sections 2, 4 and 6).
#include <cstdio>
#include <map>
#include <set>

#include "cli/args.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "json/json.h"
#include "rulebase/printer.h"
#include "rulebase/rules.h"

namespace rbs::cli {
namespace {

using json::Json;

const char* const kCommonOptions =
    "options: (of every subcommand)\n"
    "  --db PATH       the rule database (default ./rbs.db)\n"
    "  --schema FILE   a JSON schema file (default: the built-in highway schema)\n"
    "  --help          show the subcommand's options\n";

int RuleCheckOrAdd(int argc, char** argv, bool add) {
  Options opts(add ? "rbs rule add" : "rbs rule check",
               add ? "check the rules of FILE and commit the accepted ones in one transaction"
                   : "check the rules of FILE against the rule base; changes nothing");
  opts.Positional("FILE", "a .rules file");
  AddStoreOptions(&opts);
  AddPreludeOption(&opts);
  opts.Switch("json", "print the report as JSON (docs/rules.md, \"The report\")");
  opts.Flag("timeout-ms", "10000",
            "Z3's own time bound per solver call, ms; Z3 may overrun it, so the hard bound on "
            "each check is the solver worker's watchdog, max(3 x this, this + 2000) ms (30 s "
            "by default); a check that runs out is unknown: review");
  opts.Flag("fp-max-rate", "0.05",
            "review when the rule forbids more than this share of the logged safe "
            "transitions of its actions");
  opts.Flag("fp-min-sample", "30", "... on at least this many of them (fewer never decide)");
  opts.Flag("incident", "",
            "the incident the rules answer (an id in the database): each must forbid the "
            "crash's action in its state (the incident check)");
  if (add) {
    opts.Flag("author", "", "who submits the rules (default: $USER)");
    opts.Flag("note", "", "a note stored with the new rule set");
    opts.Switch("force", "also commit rules that need review or were rejected (recorded as an "
                         "override with the author; name or condition clashes stay refused)");
  }
  opts.Epilog(add ? "exit status: 0 every rule committed (accepted, or with --force overridden),\n"
                    "1 some rule not committed (rejected or needs review), 2 usage, syntax or\n"
                    "input errors, or a file with no rules (nothing is changed)"
                  : "exit status: 0 every rule accepted, 1 some rule rejected or needs review,\n"
                    "2 usage, syntax or input errors, or a file with no rules");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  std::vector<rulebase::Rule> rules;
  if (!ReadRuleFile(opts.Positional(0), schema, &rules, PreludeFromOptions(opts))) {
    return kUsage;
  }
  if (rules.empty()) {
    throw UsageError(opts.Positional(0) + " holds no rules (a rule starts with 'rule NAME:'); "
                     "nothing was " + (add ? "added" : "checked"));
  }
  // Each rule is verified by the solver against the base (seconds each at worst): a file of
  // more would run for hours before it printed anything.
  constexpr std::size_t kMaxRulesPerFile = 10000;
  if (rules.size() > kMaxRulesPerFile) {
    throw UsageError(opts.Positional(0) + " holds " + std::to_string(rules.size()) +
                     " rules; rbs rule " + (add ? "add" : "check") + " takes at most " +
                     std::to_string(kMaxRulesPerFile) + " per file (split it); nothing was " +
                     (add ? "added" : "checked"));
  }
  std::unique_ptr<rulebase::Store> store;
  if (add || StoreExists(opts)) {
    store = OpenStore(opts, schema, /*read_only=*/!add, /*must_exist=*/false);
  }
  std::optional<std::int64_t> incident;
  if (opts.Has("incident")) {
    incident = opts.GetInt("incident", 1, INT64_MAX);
    if (store == nullptr) {
      throw UsageError("--incident " + std::to_string(*incident) +
                       ": no database to read it from (--db, default ./rbs.db)");
    }
    if (!store->GetIncident(*incident)) {
      throw UsageError("--incident " + std::to_string(*incident) + ": no such incident in " +
                       store->path());
    }
  }
  solver::VerifierOptions limits;
  limits.timeout_ms = static_cast<unsigned>(opts.GetInt("timeout-ms", 10, 3'600'000));
  audit::FalsePositivePolicy fp;
  fp.max_rate = opts.GetDouble("fp-max-rate", 0.0, 1.0);
  fp.min_sample = opts.GetInt("fp-min-sample", 1, INT64_MAX);
  loop::CommitResult result;
  result.verification = VerifyRules(schema, store.get(), rules, incident, limits, fp);
  if (add) {
    const char* user = std::getenv("USER");
    loop::CommitOptions commit;
    commit.force = opts.Has("force");
    commit.author = opts.Has("author") ? opts.Get("author")
                    : (user != nullptr && *user != '\0') ? user : "rbs";
    commit.note = opts.Has("note") ? opts.Get("note") : "rbs rule add " + opts.Positional(0);
    result = loop::CommitReviews(store.get(), schema, result.verification, commit);
  }
  const RuleVerification& verification = result.verification;
  const std::vector<RuleReview>& reviews = verification.reviews;
  bool all_accepted = true;
  for (const RuleReview& r : reviews) all_accepted = all_accepted && r.verdict == "accept";
  const int committed = result.committed;
  if (opts.Has("json")) {
    std::fputs(verification.json.c_str(), stdout);
  } else {
    std::fputs(verification.text.c_str(), stdout);
    if (result.base_changed) std::printf("%s\n", result.recheck.c_str());
    if (add) {
      std::printf("committed %d of %zu rules to %s\n", committed, reviews.size(),
                  store->path().c_str());
    }
  }
  // `add` answers "was everything asked for committed?": with --force a review or reject
  // verdict that was overridden counts as committed (the report still gives the reasons).
  if (add) return static_cast<std::size_t>(committed) == reviews.size() ? kOk : kNo;
  return all_accepted ? kOk : kNo;
}

int RuleList(int argc, char** argv) {
  Options opts("rbs rule list", "list the active rules (with --all also retired ones)");
  AddStoreOptions(&opts);
  opts.Switch("all", "include retired rules");
  opts.Switch("json", "print a JSON array");
  if (!opts.Parse(argc, argv, 2)) return kOk;
  const rulebase::Schema schema = SchemaFromOptions(opts);
  auto store = OpenStore(opts, schema, true, true);
  const std::vector<rulebase::RuleRecord> rules = store->ListRules(opts.Has("all"));
  if (opts.Has("json")) {
    std::printf("%s\n", loop::RuleListJson(rules).c_str());
    return kOk;
  }
  std::printf("%-28s %-3s %-8s %-24s %-18s %s\n", "name", "v", "status", "forbids", "class",
              "doc");
  for (const rulebase::RuleRecord& r : rules) {
    std::string actions;
    for (const std::string& a : r.actions) actions += (actions.empty() ? "" : ",") + a;
    std::printf("%-28s %-3d %-8s %-24s %-18s %s\n", r.name.c_str(), r.version,
                r.active ? "active" : "retired", actions.c_str(), r.mistake_class.c_str(),
                r.doc.c_str());
    if (!r.active && !r.retired_at.empty()) {  // why it left the base, on the next line
      std::printf("%-28s     retired %s by %s: %s\n", "", r.retired_at.c_str(),
                  r.retired_by.empty() ? "?" : r.retired_by.c_str(), r.retired_why.c_str());
    }
  }
  std::printf("%zu rule%s\n", rules.size(), rules.size() == 1 ? "" : "s");
  return kOk;
}

int RuleShow(int argc, char** argv) {
  Options opts("rbs rule show", "print a rule's canonical text (it parses back to itself)");
  opts.Positional("NAME", "the rule name");
  AddStoreOptions(&opts);
  if (!opts.Parse(argc, argv, 2)) return kOk;
  auto store = OpenStore(opts, SchemaFromOptions(opts), true, true);
  const std::string name = opts.Positional(0);
  std::optional<rulebase::RuleRecord> r = store->FindRule(name);
  if (!r) {
    std::string hint;
    int best = 4;
    for (const rulebase::RuleRecord& x : store->ListRules(true)) {
      const int d = rulebase::EditDistance(x.name, name);
      if (d < best) {
        best = d;
        hint = " (did you mean '" + x.name + "'?)";
      }
    }
    throw UsageError("no rule named '" + name + "' in " + store->path() + hint);
  }
  std::fputs(r->canonical.c_str(), stdout);
  return kOk;
}

int RuleRetire(int argc, char** argv) {
  Options opts("rbs rule retire", "remove an active rule from the rule base (kept in history)");
  opts.Positional("NAME", "the rule name");
  opts.Required("why", "the reason, recorded in the audit log");
  AddStoreOptions(&opts);
  if (!opts.Parse(argc, argv, 2)) return kOk;
  auto store = OpenStore(opts, SchemaFromOptions(opts), false, true);
  try {
    store->RetireRule(opts.Positional(0), opts.Get("why"));
  } catch (const rulebase::StoreError& e) {
    throw UsageError(e.what());
  }
  std::printf("retired %s\n", opts.Positional(0).c_str());
  return kOk;
}

// All active rules as one .rules file that `rbs rule add` reads back: shared consts and defs
// are printed once.
int RuleExport(int argc, char** argv) {
  Options opts("rbs rule export", "print the active rules as one rule file");
  AddStoreOptions(&opts);
  if (!opts.Parse(argc, argv, 2)) return kOk;
  auto store = OpenStore(opts, SchemaFromOptions(opts), true, true);
  std::map<std::string, std::string> decl_text;  // const/def name -> printed declaration
  std::map<std::string, std::string> decl_owner;
  std::string decls, rules;
  for (const rulebase::RuleRecord& rec : store->ActiveRules()) {
    std::vector<rulebase::Diagnostic> diags;
    rulebase::SynFile f = rulebase::ParseSyntax(rec.canonical, rec.name, &diags);
    if (!diags.empty() || f.rules.size() != 1) {
      throw std::runtime_error("stored rule '" + rec.name + "' does not parse");
    }
    for (const auto& [kind, index] : f.order) {
      if (kind == 2) continue;
      const auto i = static_cast<std::size_t>(index);
      const std::string name = kind == 0 ? f.consts[i].name : f.defs[i].name;
      const std::string text = kind == 0 ? rulebase::PrintConst(f.consts[i])
                                         : rulebase::PrintDef(f.defs[i]);
      auto it = decl_text.find(name);
      if (it == decl_text.end()) {
        decl_text[name] = text;
        decl_owner[name] = rec.name;
        decls += text + "\n";
      } else if (it->second != text) {
        throw UsageError("cannot export as one file: '" + name + "' is defined differently by "
                         "rules '" + decl_owner[name] + "' and '" + rec.name +
                         "' (use rbs rule show NAME for each)");
      }
    }
    rules.append("\n").append(rulebase::PrintRule(f.rules[0], rec.actions));
  }
  std::fputs((decls + rules).c_str(), stdout);
  return kOk;
}

}  // namespace

int RunRule(int argc, char** argv) {
  static const std::vector<Subcommand> kSubcommands = {
      {"add", "FILE", "check the rules of FILE and commit the accepted ones",
       [](int c, char** v) { return RuleCheckOrAdd(c, v, true); }},
      {"check", "FILE", "check the rules of FILE; changes nothing",
       [](int c, char** v) { return RuleCheckOrAdd(c, v, false); }},
      {"list", "", "the active rules (--all: also retired ones; --json)", RuleList},
      {"show", "NAME", "a rule's canonical text", RuleShow},
      {"retire", "NAME", "remove a rule from the active set (--why TEXT)", RuleRetire},
      {"export", "", "the active rules as one rule file", RuleExport},
  };
  return RunGroup("rbs rule", kSubcommands, kCommonOptions, argc, argv);
}

}  // namespace rbs::cli

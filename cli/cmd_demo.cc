// `rbs demo`: what `make demo` runs. A short PPO-RS run on multi_task on a fresh directory,
// then a summary, a plot (gnuplot) and the audit path. It prints only what it computed and
// says plainly which parts of the pipeline it used.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include <chrono>
#include <fstream>

#include "audit/base_audit.h"
#include "audit/store_bridge.h"
#include "cli/args.h"
#include "cli/observation_picture.h"
#include "cli/cmd_rule_common.h"
#include "cli/commands.h"
#include "cli/train_output.h"
#include "loop/sim_env.h"
#include "loop/training_session.h"
#include "solver/supervised.h"

namespace rbs::cli {
namespace {

// Plots crash rate (moving average over 50 episodes) and active rules against steps from
// <dir>/progress.csv into <dir>/training.png. Returns a note for the summary.
std::string Plot(const std::string& dir) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
    return "gnuplot is not installed, so no plot was drawn (make demo installs gnuplot-nox)";
  }
  const std::string script = dir + "/training.gp", png = dir + "/training.png";
  std::FILE* f = std::fopen(script.c_str(), "w");
  if (f == nullptr) return "could not write " + script;
  std::fprintf(f,
               "set terminal pngcairo size 900,500 noenhanced\n"
               "set output '%s'\nset datafile separator ','\n"
               "set key autotitle columnhead top right\nset xlabel 'environment steps'\n"
               "set ylabel 'crash rate (last 50 episodes)'\nset y2label 'active rules'\n"
               "set yrange [0:1]\nset y2range [0:*]\nset ytics nomirror\nset y2tics\n"
               "set grid\nset title 'rbs demo: PPO-RS on multi_task'\n"
               "plot '%s/progress.csv' using 1:3 with lines lw 2 title 'crash rate', \\\n"
               "     '' using 1:5 axes x1y2 with steps lw 2 title 'active rules'\n",
               png.c_str(), dir.c_str());
  std::fclose(f);
  const std::string cmd = "gnuplot '" + script + "' 2>'" + dir + "/gnuplot.log'";
  if (std::system(cmd.c_str()) != 0 || !std::filesystem::exists(png)) {
    // pngcairo may be missing in minimal builds; the classic png terminal is always there.
    std::string text;
    if (std::FILE* in = std::fopen(script.c_str(), "r")) {
      char buf[4096];
      const size_t n = std::fread(buf, 1, sizeof buf, in);
      text.assign(buf, n);
      std::fclose(in);
    }
    const auto at = text.find("pngcairo");
    if (at != std::string::npos) text.replace(at, 8, "png");
    if (std::FILE* out = std::fopen(script.c_str(), "w")) {
      std::fputs(text.c_str(), out);
      std::fclose(out);
    }
    if (std::system(cmd.c_str()) != 0 || !std::filesystem::exists(png)) {
      return "gnuplot failed (see " + dir + "/gnuplot.log); no plot";
    }
  }
  return "plot of crash rate and rules over steps: " + png;
}

// The HTML audit of the run's rule base (what `rbs audit --html` writes). Returns a note.
std::string WriteAudit(const std::string& db, const std::string& html, std::string* path) {
  const auto start = std::chrono::steady_clock::now();
  const rulebase::Schema& schema = loop::HighwaySchema();
  rulebase::StoreOptions options;
  options.read_only = true;
  const auto store = rulebase::Store::Open(db, schema, options);
  solver::SupervisedVerifier checker(schema);
  audit::AuditInput input = audit::AuditInputFromStore(*store, LoadActiveRules(*store));
  const audit::StoreTransitionLog log(*store);
  if (log.size() > 0) input.log = &log;
  const audit::BaseAudit result = audit::AuditBase(schema, checker, input);
  std::ofstream out(html, std::ios::binary);
  out << audit::AuditHtml(result, schema, ObservationPicture(schema));
  if (!out.good()) return "could not write the HTML audit " + html;
  *path = html;
  const double s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.1f", s);
  return "the HTML audit of the rule base took " + std::string(buf) + " s";
}

}  // namespace

int RunDemo(int argc, char** argv) {
  Options opts("rbs demo", "a short end-to-end PPO-RS run on a fresh embedded SQLite database");
  opts.Flag("out", "demo-out", "output directory (its previous contents are replaced)");
  opts.Flag("steps", "100000", "training steps");
  opts.Flag("verify-timeout", "2000", "Z3 timeout per check, ms (unknown -> review -> forced)");
  opts.Flag("seed", "1", "run seed");
  opts.Flag("library", "", "expert rule library (default: examples/rules/highway.rules)");
  if (!opts.Parse(argc, argv)) return kOk;
  loop::TrainOptions o;
  o.on_progress = ProgressLine();
  o.algo = "ppo-rs";
  o.env = "multi_task";
  o.steps = opts.GetInt("steps", 512, INT64_MAX);
  o.seed = opts.GetSeed("seed");
  o.out = opts.Get("out");
  o.command_line = "rbs demo";
  const std::string library = FindLibrary(opts.Get("library"));
  if (library.empty()) {
    throw UsageError("the expert rule library rules/highway.rules was not found (in "
                     "./examples, $RBS_DATA_DIR, or next to the binary: examples/ or "
                     "share/rbs/); pass --library FILE");
  }
  // Replace a previous demo's output, never anything else.
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(o.out) && !fs::is_empty(o.out, ec)) {
    const fs::path dir(o.out);
    if (!fs::exists(dir / "run.txt") && !fs::exists(dir / "episodes.csv")) {
      throw UsageError("--out " + o.out + " exists and is not the output of an earlier demo; "
                       "choose another directory");
    }
    fs::remove_all(o.out, ec);
    if (ec) {
      throw UsageError("--out " + o.out + ": cannot remove the old demo output: " + ec.message());
    }
  }
  std::fputs(VersionText().c_str(), stdout);
  o.mae = "library+synth";
  o.verify_timeout_ms = static_cast<unsigned>(opts.GetInt("verify-timeout", 100, 600000));
  o.library_file = library;
  std::printf(
      "demo: PPO-RS on multi_task for %lld steps, seed %llu, output in %s/.\n"
      "      The shield starts empty; on every crash the library+synth analyst finds the root\n"
      "      cause (on a fallback crash: the step that entered the all-forbidden state), takes\n"
      "      the rules of %s that explain it, or synthesizes one, and\n"
      "      submits them to the Z3 verifier.\n",
      static_cast<long long>(o.steps), static_cast<unsigned long long>(o.seed), o.out.c_str(),
      library.c_str());
  std::fflush(stdout);
  loop::TrainSummary s = loop::RunTraining(o);
  s.notes.push_back(Plot(o.out));
  s.notes.push_back(WriteAudit(s.db_path, o.out + "/audit.html", &s.audit_path));
  std::fputs(FormatSummary(s).c_str(), stdout);
  return kOk;
}

}  // namespace rbs::cli

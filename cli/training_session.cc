#include "cli/training_session.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "cli/args.h"
#include "cli/commands.h"
#include "cli/human_mae.h"
#include "cli/library_mae.h"
#include "cli/rule_shield.h"
#include "cli/sim_env.h"
#include "rl/episode_log.h"
#include "rl/policy.h"
#include "rl/ppo.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace rbs::cli {
namespace {

using Clock = std::chrono::steady_clock;

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, s / 60 % 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", s);
  }
  return buf;
}

// Collects episodes, writes the CSV logs and draws the progress line.
class Progress : public rl::TrainObserver {
 public:
  Progress(const TrainOptions& o, rl::Shield* shield, std::int64_t total)
      : options_(o), shield_(shield), total_(total), start_(Clock::now()),
        tty_(isatty(STDERR_FILENO) == 1) {
    label_ = {.agent = "0", .algorithm = o.algo, .seed = o.seed};
  }

  void Open(const std::string& dir) {
    if (std::string e = csv_.Open(dir + "/episodes.csv"); !e.empty()) throw std::runtime_error(e);
    progress_ = std::fopen((dir + "/progress.csv").c_str(), "w");
    if (progress_ == nullptr) throw std::runtime_error("cannot write " + dir + "/progress.csv");
    std::fprintf(progress_,
                 "step,episodes,crash_rate_50,mean_return_50,active_rules,steps_per_second\n");
  }
  ~Progress() override {
    if (progress_ != nullptr) std::fclose(progress_);
  }

  void OnEpisode(const rl::EpisodeRecord& e) override {
    episodes_.push_back(e);
    csv_.Write(label_, e, TaskName(options_.env, e.task));
  }

  void OnIteration(const rl::TrainStats& s) override {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    const double rate = elapsed > 0 ? static_cast<double>(s.steps) / elapsed : 0.0;
    double crash = 0, ret = 0;
    const size_t n = std::min<size_t>(50, episodes_.size());
    for (size_t i = episodes_.size() - n; i < episodes_.size(); ++i) {
      crash += episodes_[i].cost > 0 ? 1 : 0;
      ret += episodes_[i].episode_return;
    }
    if (n > 0) {
      crash /= static_cast<double>(n);
      ret /= static_cast<double>(n);
    }
    const int rules = shield_ != nullptr ? shield_->ActiveRuleCount() : 0;
    std::fprintf(progress_, "%lld,%lld,%.4f,%.4f,%d,%.1f\n", static_cast<long long>(s.steps),
                 static_cast<long long>(s.episodes), crash, ret, rules, rate);
    csv_.Flush();
    if (options_.quiet) return;
    const bool last = s.iterations == s.total_iterations;
    const double since = std::chrono::duration<double>(Clock::now() - last_draw_).count();
    const double pct = 100.0 * static_cast<double>(s.steps) / static_cast<double>(total_);
    if (!last && (tty_ ? since < 0.25 : pct < next_percent_)) return;
    last_draw_ = Clock::now();
    next_percent_ = std::floor(pct / 10.0) * 10.0 + 10.0;
    const double eta = rate > 0 ? static_cast<double>(total_ - s.steps) / rate : -1;
    std::fprintf(stderr,
                 "%ssteps %lld/%lld (%.0f%%)  %.0f steps/s  ETA %s  episodes %lld  "
                 "crash rate %.3f (last %zu)  rules %d%s",
                 tty_ ? "\r\033[K" : "", static_cast<long long>(s.steps),
                 static_cast<long long>(total_), pct, rate, FormatDuration(eta).c_str(),
                 static_cast<long long>(s.episodes), crash, n, rules, tty_ ? "" : "\n");
    if (tty_ && last) std::fputc('\n', stderr);
    std::fflush(stderr);
  }

  const std::vector<rl::EpisodeRecord>& episodes() const { return episodes_; }

 private:
  const TrainOptions& options_;
  rl::Shield* shield_;
  std::int64_t total_;
  Clock::time_point start_, last_draw_{};
  bool tty_;
  double next_percent_ = 10.0;
  rl::RunLabel label_;
  rl::EpisodeCsv csv_;
  std::FILE* progress_ = nullptr;
  std::vector<rl::EpisodeRecord> episodes_;
};

rl::PpoConfig BuildConfig(const TrainOptions& o) {
  rl::PpoConfig c;
  c.normalize_observations = EnvWantsNormalization(o.env);
  if (o.env != "cartpole") {
    // When the rules forbid every valid action, brake (the minimal-risk manoeuvre); the paper's
    // uniform choice is `fallback = uniform_valid` in a --config file.
    c.fallback = rl::ShieldFallback::kFixedAction;
    c.fallback_action = HighwaySchema().ActionIndex("slower");
  }
  if (!o.config_file.empty()) {
    std::ifstream f(o.config_file);
    if (!f) throw UsageError("--config: cannot read \"" + o.config_file + "\"");
    std::stringstream text;
    text << f.rdbuf();
    const auto bad = rl::ApplyConfigText(text.str(), &c);
    if (!bad.empty()) throw UsageError("--config " + o.config_file + ": " + bad[0]);
  }
  // The command line wins over the file.
  c.total_steps = o.steps;
  c.seed = o.seed;
  c.num_envs = o.envs;
  const auto problems = c.Validate();
  if (!problems.empty()) {
    std::string all;
    for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p;
    throw UsageError("invalid training config: " + all);
  }
  return c;
}

void Summarize(const rl::TrainStats& s, const std::vector<rl::EpisodeRecord>& eps,
               std::int64_t total, TrainSummary* out) {
  out->steps = s.steps;
  out->episodes = s.episodes;
  out->catastrophes = s.catastrophes;
  out->seconds = s.seconds_total;
  out->steps_per_second = s.seconds_total > 0 ? static_cast<double>(s.steps) / s.seconds_total : 0;
  const double t = s.seconds_total > 0 ? s.seconds_total : 1;
  out->env_share = s.seconds_env / t;
  out->policy_share = s.seconds_policy / t;
  out->shield_share = s.seconds_shield / t;
  out->mae_share = s.seconds_incident / t;
  out->update_share = s.seconds_update / t;
  const rl::WindowSummary first = rl::Summarize(eps, 0, total / 5 + 1);
  const rl::WindowSummary last = rl::Summarize(eps, total - total / 5, INT64_MAX);
  const rl::WindowSummary all = rl::Summarize(eps, 0, INT64_MAX);
  out->first_fifth_episodes = first.episodes;
  out->first_fifth_crash_rate = first.crash_rate;
  out->first_fifth_return = first.mean_return;
  out->last_fifth_episodes = last.episodes;
  out->last_fifth_crash_rate = last.crash_rate;
  out->last_fifth_return = last.mean_return;
  out->mean_return = all.mean_return;
  double r100 = 0;
  const size_t n = std::min<size_t>(100, eps.size());
  for (size_t i = eps.size() - n; i < eps.size(); ++i) r100 += eps[i].episode_return;
  out->last100_return = n > 0 ? r100 / static_cast<double>(n) : 0;
  out->shield_interventions = s.shield_interventions;
  out->shield_fallbacks = s.shield_fallbacks;
}

std::string Timestamp() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return buf;
}

// The PPO-RS pieces: rule base, analyst, safe-transition log, shield.
struct ShieldParts {
  std::unique_ptr<TrainingStore> store;
  std::unique_ptr<SafeTransitionLog> safe_log;
  std::unique_ptr<MistakeAnalyst> analyst;
  std::unique_ptr<RuleShield> shield;
};

// Checks the ppo-rs inputs and parses --rules before anything is written.
std::vector<rulebase::Rule> LoadRulesOption(const TrainOptions& o) {
  if (o.env == "cartpole") {
    throw UsageError("--algo ppo-rs needs a highway environment (rules are written over the "
                     "highway schema); got --env cartpole");
  }
  const rulebase::Schema& schema = HighwaySchema();
  std::vector<rulebase::Rule> rules;
  if (!o.rules_file.empty()) {
    std::string error;
    const std::optional<std::string> text = rulebase::ReadTextFile(o.rules_file, &error);
    if (!text) throw UsageError("--rules: " + error);
    rulebase::RuleParseResult parsed = rulebase::ParseRules(*text, o.rules_file, schema);
    if (!parsed.ok()) throw UsageError(parsed.diagnostics.front().ToString());
    rules = std::move(parsed.rules);
  }
  return rules;
}

ShieldParts MakeRuleShield(const TrainOptions& o, std::vector<rulebase::Rule> rules) {
  const rulebase::Schema& schema = HighwaySchema();

  ShieldParts p;
  // Unique among processes sharing a database: time and process id.
  const std::string run_id = o.algo + "-" + o.env + "-seed" + std::to_string(o.seed) + "-" +
                             Timestamp() + "-" + std::to_string(getpid());
  p.store = std::make_unique<TrainingStore>(o.db.empty() ? o.out + "/rbs.db" : o.db, schema,
                                            run_id, o.seed);
  {
    // --rules: commit the file's rules that the base does not have yet (by name).
    std::vector<rulebase::NewRule> fresh;
    const std::vector<rulebase::Rule> active = p.store->ActiveRules();
    for (rulebase::Rule& r : rules) {
      bool known = false;
      for (const auto& a : active) known |= a.name == r.name;
      if (known) continue;
      rulebase::NewRule n;
      n.rule = std::move(r);
      n.author = "rbs train --rules";
      fresh.push_back(std::move(n));
    }
    if (!p.store->Commit(fresh, "rbs train --rules " + o.rules_file)) {
      throw UsageError("--rules " + o.rules_file + ": the store refused the rules (a rule "
                       "with the same condition and actions is already active)");
    }
    rules = p.store->ActiveRules();
  }
  if (o.mae == "human") {
    p.analyst = std::make_unique<HumanMae>(schema, o.env, o.out, p.store.get());
  }
  if (o.mae == "library") {
    if (o.library_file.empty()) {
      throw UsageError("--mae library needs the rule library (--library)");
    }
    auto mae = std::make_unique<LibraryMae>(
        schema, o.library_file, run_id,
        o.review == "skip" ? ReviewPolicy::kSkip : ReviewPolicy::kForce,
        [env = o.env](int task) { return TaskName(env, task); },
        solver::VerifierOptions{.timeout_ms = o.verify_timeout_ms});
    std::error_code ec;
    std::filesystem::create_directories(o.out, ec);
    if (!mae->OpenLog(o.out + "/mae.log")) throw UsageError("--out: cannot write " + o.out);
    mae->SetStore(p.store.get(), o.env);
    p.analyst = std::move(mae);
  }
  p.safe_log = std::make_unique<SafeTransitionLog>(5, 20000, rl::MixSeed(o.seed, 55));
  p.shield = std::make_unique<RuleShield>(schema, RuleShield::MakeHolder(schema, std::move(rules)),
                                          p.analyst.get(), p.safe_log.get());
  p.shield->SetStore(p.store.get(), [env = o.env](int task) { return TaskName(env, task); });
  return p;
}

// The rule shield's part of the summary; stores the firing counts.
void ShieldSummary(ShieldParts* parts, TrainSummary* sum) {
  const RuleShieldStats& rs = parts->shield->stats();
  sum->active_rules = parts->shield->ActiveRuleCount();
  sum->rules_accepted = rs.accepted;
  sum->rules_forced = rs.forced;
  sum->rules_rejected = rs.rejected;
  sum->incidents = rs.incidents;
  sum->incidents_unexplained = rs.unexplained;
  sum->accepted_by_class = rs.accepted_by_class;
  sum->rejected_by_class = rs.rejected_by_class;
  for (const rl::RuleBlockCount& b : parts->shield->BlockCounts()) {
    sum->block_counts.emplace_back(b.rule, b.count);
  }
  parts->store->store().AddFiringCounts(parts->store->run_id(), sum->block_counts);
  parts->store->Flush();
  sum->db_path = parts->store->store().path();
}

// run.txt: command, times, versions and the summary figures ("key = value").
std::string RunText(const TrainOptions& o, const std::string& started, const TrainSummary& sum) {
  std::ostringstream run;
  run << "command = " << o.command_line << "\nstarted = " << started
      << "\nfinished = " << Timestamp() << "\nalgorithm = " << o.algo << "\nenv = " << o.env
      << "\nseed = " << o.seed << "\n";
  std::istringstream versions(VersionText());
  for (std::string line; std::getline(versions, line);) {
    const auto sp = line.find(' ');
    run << "version." << line.substr(0, sp) << " = " << line.substr(sp + 1) << "\n";
  }
  run << "steps = " << sum.steps << "\nepisodes = " << sum.episodes
      << "\nseconds = " << sum.seconds << "\nsteps_per_second = " << sum.steps_per_second
      << "\nshare.env = " << sum.env_share << "\nshare.policy = " << sum.policy_share
      << "\nshare.shield = " << sum.shield_share << "\nshare.mae = " << sum.mae_share
      << "\nshare.update = " << sum.update_share
      << "\ncrash_rate.first_fifth = " << sum.first_fifth_crash_rate
      << "\ncrash_rate.last_fifth = " << sum.last_fifth_crash_rate
      << "\nreturn.last_fifth = " << sum.last_fifth_return
      << "\nreturn.last_100 = " << sum.last100_return << "\nrules.active = " << sum.active_rules
      << "\nrules.accepted = " << sum.rules_accepted << "\nrules.forced = " << sum.rules_forced
      << "\nrules.not_accepted = " << sum.rules_rejected << "\nincidents = " << sum.incidents
      << "\nincidents.unexplained = " << sum.incidents_unexplained
      << "\nshield.interventions = " << sum.shield_interventions
      << "\nshield.fallbacks = " << sum.shield_fallbacks << "\n";
  return run.str();
}

}  // namespace

std::string FindLibrary(const std::string& flag) {
  if (!flag.empty()) return flag;
  namespace fs = std::filesystem;
  if (fs::exists("examples/rules/highway.rules")) return "examples/rules/highway.rules";
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (fs::path dir = exe.parent_path(); !dir.empty() && dir != dir.root_path();
         dir = dir.parent_path()) {
      const fs::path p = dir / "examples/rules/highway.rules";
      if (fs::exists(p)) return p.string();
    }
  }
  return "";
}

TrainSummary RunTraining(const TrainOptions& o) {
  if (o.algo != "ppo" && o.algo != "ppo-rs") {
    throw UsageError("--algo must be one of ppo, ppo-rs; got \"" + o.algo + "\"");
  }
  const rl::PpoConfig config = BuildConfig(o);
  std::vector<rulebase::Rule> initial_rules;
  if (o.algo == "ppo-rs") initial_rules = LoadRulesOption(o);
  std::vector<std::unique_ptr<rl::Env>> owned = MakeEnvs(o.env, o.envs);
  std::vector<rl::Env*> envs;
  for (auto& e : owned) envs.push_back(e.get());
  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (ec) throw UsageError("--out: cannot create \"" + o.out + "\": " + ec.message());
  ShieldParts parts;
  if (o.algo == "ppo-rs") parts = MakeRuleShield(o, std::move(initial_rules));
  rl::Shield* shield = parts.shield.get();
  const std::string started = Timestamp();
  rl::WriteTextFile(o.out + "/config.txt", rl::ConfigToText(config));
  if (parts.store != nullptr) parts.store->RecordRun(rl::ConfigToText(config), VersionText());
  Progress progress(o, shield, config.Iterations() * config.BatchSize());
  progress.Open(o.out);
  rl::PpoTrainer trainer(config, envs, shield);
  trainer.Train(&progress);

  TrainSummary sum;
  sum.algo = o.algo;
  sum.env = o.env;
  sum.seed = o.seed;
  sum.out_dir = o.out;
  sum.mae_log = o.algo == "ppo-rs" && o.mae == "library";
  Summarize(trainer.stats(), progress.episodes(), trainer.stats().steps, &sum);
  if (parts.shield != nullptr) ShieldSummary(&parts, &sum);
  const std::string note = o.algo + " " + o.env + " seed " + std::to_string(o.seed);
  if (std::string e = rl::SavePolicy(trainer.policy(), o.out + "/policy.bin", note); !e.empty()) {
    throw std::runtime_error(e);
  }
  rl::WriteTextFile(o.out + "/run.txt", RunText(o, started, sum));
  return sum;
}

std::string FormatSummary(const TrainSummary& s) {
  std::ostringstream o;
  char line[256];
  auto row = [&](const char* key, const std::string& value) {
    std::snprintf(line, sizeof line, "  %-24s %s\n", key, value.c_str());
    o << line;
  };
  auto f = [](const char* fmt, auto... v) {
    char buf[160];
    std::snprintf(buf, sizeof buf, fmt, v...);
    return std::string(buf);
  };
  o << "summary: " << s.algo << " on " << s.env << ", seed " << s.seed << "\n";
  row("steps", f("%lld in %s (%.0f steps/s)", static_cast<long long>(s.steps),
                 FormatDuration(s.seconds).c_str(), s.steps_per_second));
  row("time shares", f("env %.0f%%, policy %.0f%%, shield %.1f%%, analyst %.1f%%, update %.0f%%",
                       100 * s.env_share, 100 * s.policy_share, 100 * s.shield_share,
                       100 * s.mae_share, 100 * s.update_share));
  row("episodes", f("%lld (%lld ended in a catastrophe)", static_cast<long long>(s.episodes),
                    static_cast<long long>(s.catastrophes)));
  row("crash rate, first fifth", f("%.3f over %d episodes", s.first_fifth_crash_rate,
                                   s.first_fifth_episodes));
  row("crash rate, last fifth", f("%.3f over %d episodes", s.last_fifth_crash_rate,
                                  s.last_fifth_episodes));
  row("mean return", f("%.2f (first fifth %.2f, last fifth %.2f, last 100 episodes %.2f)",
                       s.mean_return, s.first_fifth_return, s.last_fifth_return,
                       s.last100_return));
  if (s.algo == "ppo-rs") {
    row("rules", f("%d active; %d accepted (%d of them forced past a review verdict), "
                   "%d not accepted", s.active_rules, s.rules_accepted, s.rules_forced,
                   s.rules_rejected));
    row("incidents", f("%d, %d not explained by the analyst's rules", s.incidents,
                       s.incidents_unexplained));
    for (const auto& [cls, n] : s.accepted_by_class) row("  accepted", f("%d %s", n, cls.c_str()));
    for (const auto& [cls, n] : s.rejected_by_class) row("  rejected", f("%d %s", n, cls.c_str()));
    row("shield", f("forbade a valid action on %lld steps; all valid forbidden on %lld",
                    static_cast<long long>(s.shield_interventions),
                    static_cast<long long>(s.shield_fallbacks)));
    for (const auto& [rule, n] : s.block_counts) {
      row("  fired", f("%lld %s", static_cast<long long>(n), rule.c_str()));
    }
  }
  row("files", s.out_dir + "/{episodes.csv,progress.csv,config.txt,run.txt,policy.bin" +
                   (s.mae_log ? ",mae.log}" : "}"));
  if (!s.db_path.empty()) row("rule database", s.db_path);
  if (!s.audit_path.empty()) row("audit", s.audit_path);
  for (const std::string& n : s.notes) o << "note: " << n << "\n";
  return o.str();
}

}  // namespace rbs::cli

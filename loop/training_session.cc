#include "loop/training_session.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <atomic>
#include <memory>
#include <set>
#include <type_traits>
#include <thread>
#include <sstream>

#include "loop/errors.h"
#include "loop/library_mae.h"
#include "loop/synth_mae.h"
#include "loop/rule_shield.h"
#include "loop/rule_verification.h"
#include "loop/sim_env.h"
#include "rl/episode_log.h"
#include "rl/learned_shield.h"
#include "rl/tabular_shield.h"
#include "rl/policy.h"
#include "rl/ppo.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"
#include "loop/versions.h"

namespace rbs::loop {
namespace {

using Clock = std::chrono::steady_clock;

// Totals over the agents of a multi-agent run (updated from their threads).
struct SharedCounters {
  std::atomic<std::int64_t> steps{0}, episodes{0}, catastrophes{0};
  std::atomic<int> rules{0};
};

// Collects episodes, writes the CSV logs and draws the progress line.
class Progress : public rl::TrainObserver {
 public:
  Progress(const TrainOptions& o, rl::Shield* shield, std::int64_t total)
      : options_(o), shield_(shield), total_(total), start_(Clock::now()) {
    label_ = {.agent = "0", .algorithm = o.algo, .seed = o.seed};
  }

  void Open(const std::string& dir) {
    if (std::string e = csv_.Open(dir + "/episodes.csv"); !e.empty()) throw std::runtime_error(e);
    progress_ = std::fopen((dir + "/progress.csv").c_str(), "w");
    if (progress_ == nullptr) throw std::runtime_error("cannot write " + dir + "/progress.csv");
    std::fprintf(progress_,
                 "step,episodes,crash_rate_50,mean_return_50,active_rules,steps_per_second,"
                 "refused_steps\n");
  }
  ~Progress() override {
    if (progress_ != nullptr) std::fclose(progress_);
  }

  void ShareWith(SharedCounters* c, int agent) {
    shared_ = c;
    label_.agent = std::to_string(agent);
  }

  void OnEpisode(const rl::EpisodeRecord& e) override {
    if (shared_ != nullptr) {
      shared_->episodes.fetch_add(1, std::memory_order_relaxed);
      if (e.cost > 0) shared_->catastrophes.fetch_add(1, std::memory_order_relaxed);
    }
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
    if (shared_ != nullptr) {
      shared_->steps.fetch_add(s.steps - last_steps_, std::memory_order_relaxed);
      last_steps_ = s.steps;
      shared_->rules.store(rules, std::memory_order_relaxed);
    }
    const std::int64_t refused = rule_shield_ != nullptr ? rule_shield_->stats().refused : 0;
    std::fprintf(progress_, "%lld,%lld,%.4f,%.4f,%d,%.1f,%lld\n",
                 static_cast<long long>(s.steps), static_cast<long long>(s.episodes), crash, ret,
                 rules, rate, static_cast<long long>(refused));
    csv_.Flush();
    if (!options_.on_progress) return;
    TrainProgress p;
    p.steps = s.steps;
    p.total_steps = total_;
    p.episodes = s.episodes;
    p.catastrophes = s.catastrophes;
    p.crash_rate = crash;
    p.window = static_cast<int>(n);
    p.rules = rules;
    p.refused = refused;
    p.steps_per_second = rate;
    p.last = s.iterations == s.total_iterations;
    options_.on_progress(p);
  }

  bool StopRequested() override {
    stopped_ = stopped_ || (options_.stop_requested && options_.stop_requested());
    return stopped_;
  }
  bool stopped() const { return stopped_; }

  const std::vector<rl::EpisodeRecord>& episodes() const { return episodes_; }
  // ppo-rs: the rule shield whose refused steps the progress reports.
  void SetRuleShield(const RuleShield* s) { rule_shield_ = s; }

 private:
  const TrainOptions& options_;
  rl::Shield* shield_;
  const RuleShield* rule_shield_ = nullptr;
  std::int64_t total_;
  Clock::time_point start_;
  rl::RunLabel label_;
  rl::EpisodeCsv csv_;
  std::FILE* progress_ = nullptr;
  std::vector<rl::EpisodeRecord> episodes_;
  SharedCounters* shared_ = nullptr;
  std::int64_t last_steps_ = 0;
  bool stopped_ = false;
};

// An algorithm's own shield (not the rule shield).
bool HasLearnedShield(const std::string& algo) {
  return algo == "shield-ppo" || algo == "shield-ppo-tabular";
}

void ApplyText(const std::string& text, const std::string& where, rl::PpoConfig* c) {
  const auto bad = rl::ApplyConfigText(text, c);
  if (!bad.empty()) throw InputError(where + ": " + bad[0]);
}

// The keys a "key = value" text sets (as rl::ApplyConfigText reads it).
std::set<std::string> ConfigKeys(const std::string& text) {
  std::set<std::string> keys;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    std::string key = line.substr(0, eq);
    key.erase(0, key.find_first_not_of(" \t\r"));
    key.erase(key.find_last_not_of(" \t\r") + 1);
    keys.insert(key);
  }
  return keys;
}

// The PPO settings of --config (the file's text) or of TrainOptions::config_text, with how
// messages name them; nullopt when neither is given.
struct ConfigSource {
  std::string text, label;
};
std::optional<ConfigSource> ReadConfigSource(const TrainOptions& o) {
  if (!o.config_file.empty() && !o.config_text.empty()) {
    throw InputError("the PPO settings come from --config " + o.config_file +
                     " or from a config text, not both");
  }
  if (!o.config_text.empty()) return ConfigSource{o.config_text, "config"};
  if (o.config_file.empty()) return std::nullopt;
  std::ifstream f(o.config_file);
  if (!f) throw InputError("--config: cannot read \"" + o.config_file + "\"");
  std::stringstream text;
  text << f.rdbuf();
  return ConfigSource{text.str(), "--config " + o.config_file};
}

rl::PpoConfig BuildConfig(const TrainOptions& o) {
  rl::PpoConfig c;
  c.normalize_observations = EnvWantsNormalization(o.env);
  if (o.env != "cartpole") {
    // When the rules forbid every valid action: the least severe actions the base declares
    // (rulebase/deadlock.h), braking when that is among them (the minimal-risk manoeuvre) and
    // when the shield declares nothing; the paper's uniform choice is `fallback =
    // uniform_valid` (--fallback or a --config file).
    c.fallback = rl::ShieldFallback::kDeclared;
    c.fallback_action = HighwaySchema().ActionIndex("slower");
  }
  if (o.algo == "ppo-car") c.replace_catastrophe_reward = true;
  if (o.algo == "ppo-lag") c.cost_method = rl::CostMethod::kLagrangian;
  if (o.algo == "cpo") {
    c.cost_method = rl::CostMethod::kCpo;
    c.num_steps = 512;  // a trust-region step wants a larger batch (authors: 2000)
  }
  if (o.preset == "authors") ApplyText(AuthorsPresetText(o.algo), "--preset authors", &c);
  bool file_sets_fallback = false;
  const std::optional<ConfigSource> source = ReadConfigSource(o);
  if (source) {
    const auto bad = rl::ApplyConfigText(source->text, &c);
    if (!bad.empty()) throw InputError(source->label + ": " + bad[0]);
    file_sets_fallback = ConfigKeys(source->text).count("fallback") != 0;
  }
  if (o.fallback) {
    // A file that sets another fallback and --fallback cannot both be meant.
    if (file_sets_fallback && c.fallback != *o.fallback) {
      throw InputError(std::string("--fallback ") + rl::FallbackName(*o.fallback) +
                       " contradicts " + source->label + " (fallback = " +
                       rl::FallbackName(c.fallback) + "); give one of them");
    }
    c.fallback = *o.fallback;
  }
  // The command line wins over the file.
  c.total_steps = o.steps;
  c.seed = o.seed;
  c.num_envs = o.envs;
  const auto problems = c.Validate();
  if (!problems.empty()) {
    std::string all;
    for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p;
    throw InputError("invalid training config: " + all);
  }
  return c;
}

// Folds the --config file's total_steps, seed and num_envs into `o` (TrainOptions::
// steps_chosen): taken when the caller did not choose them, an error when it chose another.
TrainOptions ResolveConfigRunKeys(TrainOptions o) {
  const std::optional<ConfigSource> source = ReadConfigSource(o);
  if (!source) return o;
  rl::PpoConfig file;
  const auto bad = rl::ApplyConfigText(source->text, &file);
  if (!bad.empty()) throw InputError(source->label + ": " + bad[0]);
  const std::set<std::string> keys = ConfigKeys(source->text);
  auto fold = [&](const char* key, const char* flag, bool chosen, auto file_value, auto* value) {
    if (keys.count(key) == 0) return;
    if (chosen && file_value != static_cast<decltype(file_value)>(*value)) {
      throw InputError(source->label + ": " + key + " = " +
                       std::to_string(file_value) + " differs from " + flag + " " +
                       std::to_string(*value) + " (give it in one place)");
    }
    *value = static_cast<std::remove_pointer_t<decltype(value)>>(file_value);
  };
  fold("total_steps", "--steps", o.steps_chosen, file.total_steps, &o.steps);
  fold("seed", "--seed", o.seed_chosen, file.seed, &o.seed);
  fold("num_envs", "--envs", o.envs_chosen, file.num_envs, &o.envs);
  if (keys.count("num_envs") != 0 && (o.envs < 1 || o.envs > 4096)) {
    throw InputError(source->label + ": num_envs = " + std::to_string(o.envs) +
                     " is not in [1, 4096]");
  }
  return o;
}

rl::LearnedShieldConfig BuildLearnedShieldConfig(const TrainOptions& o) {
  rl::LearnedShieldConfig c;
  if (o.preset == "authors") {
    c.hidden = {256, 256, 256};
    c.batch_size = 1024;
  }
  c.seed = rl::MixSeed(o.seed, 0x5e1d);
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
  out->lagrange_multiplier = s.lagrange_multiplier;
  out->cpo_rejected = s.cpo_rejected;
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
  std::unique_ptr<LeakAccountant> leaks;  // before the shield that points at it
  std::unique_ptr<RuleShield> shield;
  std::shared_ptr<rulebase::ShieldHolder> holder;
};

// --rules, checked before anything is written: the file's rules that the base does not hold
// yet, verified against the base as it is now (an empty one when the database does not exist).
struct RulesOption {
  std::optional<RuleVerification> verification;  // empty: nothing to commit
  bool fresh_db = false;  // verified without a database (it did not exist)
};

std::string OneLine(const std::string& text) {
  std::string out;
  bool space = false;
  for (char c : text) {
    if (c == '\n' || c == '\t' || c == ' ' || c == '\r') {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += c;
  }
  return out.size() > 180 ? out.substr(0, 177) + "..." : out;
}

// A stored rule's canonical text without the consts and defs printed before it.
std::string RulePart(const std::string& canonical, const std::string& name) {
  const std::size_t at = canonical.find("rule " + name);
  return at == std::string::npos ? canonical : canonical.substr(at);
}

std::string DbPath(const TrainOptions& o) { return o.db.empty() ? o.out + "/rbs.db" : o.db; }

// Checks the ppo-rs inputs, parses --rules and verifies its rules before anything is written.
RulesOption LoadRulesOption(const TrainOptions& o) {
  if (o.env == "cartpole") {
    throw InputError("--algo ppo-rs needs a highway environment (rules are written over the "
                     "highway schema); got --env cartpole");
  }
  RulesOption out;
  if (o.rules_file.empty()) return out;
  const rulebase::Schema& schema = HighwaySchema();
  std::string error;
  const std::optional<std::string> text = rulebase::ReadTextFile(o.rules_file, &error);
  if (!text) throw InputError("--rules: " + error);
  rulebase::RuleParseResult parsed = rulebase::ParseRules(*text, o.rules_file, schema);
  if (!parsed.ok()) throw InputError(parsed.diagnostics.front().ToString());
  std::unique_ptr<rulebase::Store> store;
  const std::string db = DbPath(o);
  if (std::filesystem::exists(db)) {
    rulebase::StoreOptions so;
    so.read_only = true;
    try {
      store = rulebase::Store::Open(db, schema, so);
    } catch (const rulebase::StoreError& e) {
      throw InputError("--db " + db + ": " + e.what());
    }
  }
  const std::vector<rulebase::RuleRecord> active =
      store ? store->ActiveRules() : std::vector<rulebase::RuleRecord>{};
  std::vector<rulebase::Rule> fresh;
  for (rulebase::Rule& r : parsed.rules) {
    const rulebase::RuleRecord* same = nullptr;
    for (const auto& a : active) same = a.name == r.name ? &a : same;
    if (same == nullptr) {
      fresh.push_back(std::move(r));
    } else if (same->key != rulebase::RuleKey(r, schema)) {
      throw InputError("--rules " + o.rules_file + ": rule '" + r.name + "' is active in " + db +
                       " with another text (base: \"" + OneLine(RulePart(same->canonical, r.name)) +
                       "\"; file: \"" + OneLine(r.canonical) +
                       "\"); retire it or rename the file's rule");
    }
  }
  if (fresh.empty()) return out;
  out.verification = VerifyRules(schema, store.get(), fresh, std::nullopt,
                                 solver::VerifierOptions{.timeout_ms = o.verify_timeout_ms}, {});
  out.fresh_db = store == nullptr;
  for (const RuleReview& r : out.verification->reviews) {
    if (r.verdict == "accept") continue;
    const std::string why = r.reasons.empty() ? r.verdict : r.reasons.front();
    if (!Forceable(r)) {
      throw InputError("--rules " + o.rules_file + ": rule '" + r.rule.name + "' was rejected (" +
                       why + "); nothing was trained");
    }
    if (!o.force_rules) {
      throw InputError("--rules " + o.rules_file + ": rule '" + r.rule.name + "' " +
                       (r.verdict == "reject" ? "was rejected" : "needs review") + " (" + why +
                       "); nothing was trained (rbs rule check prints the report; --force "
                       "commits it, recorded as forced)");
    }
  }
  return out;
}

// `holder`: the in-memory rule set shared with other agents of this process (null: a new one).
ShieldParts MakeRuleShield(const TrainOptions& o, RulesOption rules_option,
                           std::shared_ptr<rulebase::ShieldHolder> holder = nullptr) {
  const rulebase::Schema& schema = HighwaySchema();

  ShieldParts p;
  // Unique among processes sharing a database: time and process id.
  const std::string run_id = o.algo + "-" + o.env + "-seed" + std::to_string(o.seed) + "-" +
                             Timestamp() + "-" + std::to_string(getpid());
  p.store = std::make_unique<TrainingStore>(DbPath(o), schema, run_id, o.seed);
  if (rules_option.verification) {
    // --rules: commit what LoadRulesOption verified, through the same commit as `rbs rule add`
    // (re-checked in the commit's transaction when the base moved since).
    RuleVerification& v = *rules_option.verification;
    if (rules_option.fresh_db) {
      // Verified against an empty base: right while the new database's head is empty.
      const rulebase::RuleSetRecord head = p.store->store().HeadRuleSet();
      v.ruleset_id = head.members.empty() ? head.id : -1;
    }
    CommitOptions commit;
    commit.force = o.force_rules;
    commit.author = "rbs train --rules";
    commit.note = "rbs train --rules " + o.rules_file;
    commit.all_or_nothing = true;
    CommitReviews(&p.store->store(), schema, v, commit);
  }
  std::vector<rulebase::Rule> rules = p.store->ActiveRules();
  if (o.make_analyst) {
    p.analyst = o.make_analyst({.schema = schema, .env = o.env, .out = o.out,
                                .store = p.store.get()});
  } else if (o.mae == "human") {
    throw InputError("--mae human needs the terminal dialogue of rbs train "
                     "(TrainOptions::make_analyst)");
  } else if (o.mae == "synth" || o.mae == "library+synth") {
    p.analyst = MakeSynthMae(o, schema, run_id, p.store.get());
  } else if (o.mae == "library") {
    if (o.library_file.empty()) {
      throw InputError("--mae library needs the rule library (--library)");
    }
    auto mae = std::make_unique<LibraryMae>(
        schema, o.library_file, run_id,
        o.review == "skip" ? ReviewPolicy::kSkip : ReviewPolicy::kForce,
        [env = o.env](int task) { return TaskName(env, task); },
        solver::VerifierOptions{.timeout_ms = o.verify_timeout_ms});
    std::error_code ec;
    std::filesystem::create_directories(o.out, ec);
    if (!mae->OpenLog(o.out + "/mae.log")) throw InputError("--out: cannot write " + o.out);
    mae->SetStore(p.store.get(), o.env);
    if (o.deadlock_entry) {
      mae->UseDeadlockEntry(ScenarioStart(o.env), {.horizon = o.synth_horizon,
                                                   .lookback = o.synth_horizon,
                                                   .max_rollout_steps = o.synth_budget});
    }
    p.analyst = std::move(mae);
  }
  p.safe_log = std::make_unique<SafeTransitionLog>(5, 20000, rl::MixSeed(o.seed, 55));
  p.holder =
      holder != nullptr ? std::move(holder) : RuleShield::MakeHolder(schema, std::move(rules));
  p.shield = std::make_unique<RuleShield>(schema, p.holder, p.analyst.get(), p.safe_log.get());
  p.shield->SetStore(p.store.get(), [env = o.env](int task) { return TaskName(env, task); });
  p.leaks = std::make_unique<LeakAccountant>(
      o.env, CounterfactualOptions{.horizon = o.synth_horizon,
                                   .max_rollout_steps = o.synth_budget},
      [env = o.env](int task) { return TaskName(env, task); });
  p.shield->SetLeakAccountant(p.leaks.get());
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
  sum->shield_refused = rs.refused;
  sum->first_refusal = rs.first_refusal;
  sum->accepted_by_class = rs.accepted_by_class;
  sum->rejected_by_class = rs.rejected_by_class;
  sum->leak = parts->leaks->Table(sum->steps);
  if (parts->analyst != nullptr) {
    if (const DeadlockEntryStats* e = parts->analyst->deadlock_entry_stats()) {
      sum->deadlock_entry = *e;
    }
  }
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
      << "\nfinished = " << Timestamp() << "\nalgorithm = " << o.algo
      << "\npreset = " << (o.preset.empty() ? "none" : o.preset) << "\nenv = " << o.env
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
      << "\nshield.fallbacks = " << sum.shield_fallbacks
      << "\nshield.refused = " << sum.shield_refused << "\n";
  if (sum.stopped) run << "stopped = true\n";
  if (!sum.first_refusal.empty()) run << "shield.first_refusal = " << sum.first_refusal << "\n";
  if (sum.leak) {
    run << LeakTableRunText(*sum.leak)
        << "leak.share = " << (sum.seconds > 0 ? sum.leak->seconds / sum.seconds : 0) << "\n";
  }
  if (sum.deadlock_entry) {
    const DeadlockEntryStats& e = *sum.deadlock_entry;
    run << "entry.fallback_crashes = " << e.fallback_crashes << "\nentry.found = " << e.found
        << "\nentry.none = " << e.none << "\nentry.undecided = " << e.budget
        << "\nentry.rules_submitted = " << e.rules_submitted << "\nentry.seconds = " << e.seconds
        << "\nentry.simulated_steps = " << e.simulated_steps
        << "\nentry.share = " << (sum.seconds > 0 ? e.seconds / sum.seconds : 0) << "\n";
  }
  // Times each rule forbade an action (rbs plot's figure 3).
  for (const auto& [rule, count] : sum.block_counts) {
    run << "rule_blocks." << rule << " = " << count << "\n";
  }
  if (o.algo == "ppo-lag") run << "lagrange.lambda = " << sum.lagrange_multiplier << "\n";
  if (o.algo == "cpo") run << "cpo.rejected_steps = " << sum.cpo_rejected << "\n";
  if (o.algo == "shield-ppo-tabular") {
    run << "shield.tabular_lookups = " << sum.tabular_lookups
        << "\nshield.tabular_hits = " << sum.tabular_hits << "\n";
  }
  if (o.algo == "shield-ppo") run << "shield.learned_updates = " << sum.learned_updates << "\n";
  return run.str();
}

// <dir>/.lock, held (flock) for the life of the object, as `rbs experiment` holds its grid's:
// two runs writing into one folder would overwrite each other's files and interleave mae.log.
// The holder's pid is written into the file so the refusal can name it.
class OutputLock {
 public:
  explicit OutputLock(const std::string& dir) {
    const std::string path = dir + "/.lock";
    fd_ = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) {
      throw InputError("--out " + dir + ": cannot create " + path + " (" +
                       std::strerror(errno) + ")");
    }
    if (flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      char buf[64] = {};
      const ssize_t n = pread(fd_, buf, sizeof buf - 1, 0);
      std::string holder = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : "";
      while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
      close(fd_);
      throw InputError("--out " + dir + ": another rbs process (" +
                       (holder.empty() ? std::string("pid unknown") : holder) +
                       ") is writing into this folder; wait for it or choose another --out");
    }
    const std::string me = "pid " + std::to_string(getpid()) + "\n";
    if (ftruncate(fd_, 0) != 0 || pwrite(fd_, me.data(), me.size(), 0) < 0) {
      // The lock holds without the pid; a refused run then says "pid unknown".
    }
  }
  ~OutputLock() {
    if (fd_ >= 0) close(fd_);  // releases the lock
  }
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

 private:
  int fd_ = -1;
};

// One agent's run: set up (files, rule base, analyst), trained, then summarized.
class AgentRun {
 public:
  // Checks the options and sets everything up; writes config.txt. `holder`: see MakeRuleShield.
  AgentRun(const TrainOptions& o, std::shared_ptr<rulebase::ShieldHolder> holder = nullptr)
      : o_(o), config_(BuildConfig(o)) {
    RulesOption initial_rules;
    if (o.algo == "ppo-rs") initial_rules = LoadRulesOption(o);
    owned_ = MakeEnvs(o.env, o.envs);
    for (auto& e : owned_) envs_.push_back(e.get());
    std::error_code ec;
    std::filesystem::create_directories(o.out, ec);
    if (ec) throw InputError("--out: cannot create \"" + o.out + "\": " + ec.message());
    lock_ = std::make_unique<OutputLock>(o.out);
    if (o.algo == "ppo-rs") parts_ = MakeRuleShield(o, std::move(initial_rules), std::move(holder));
    if (o.algo == "shield-ppo-tabular") {
      tabular_ = std::make_shared<rl::TabularShield>();
      own_shield_ = tabular_;
    } else if (o.algo == "shield-ppo") {
      learned_ = std::make_shared<rl::LearnedShield>(envs_[0]->ObservationSize(),
                                                     envs_[0]->ActionCount(),
                                                     BuildLearnedShieldConfig(o));
      own_shield_ = learned_;
    }
    rl::Shield* shield = parts_.shield != nullptr ? parts_.shield.get() : own_shield_.get();
    started_ = Timestamp();
    rl::WriteTextFile(o.out + "/config.txt", rl::ConfigToText(config_));
    if (parts_.store != nullptr) parts_.store->RecordRun(rl::ConfigToText(config_), VersionText());
    progress_ = std::make_unique<Progress>(o_, shield, config_.Iterations() * config_.BatchSize());
    progress_->Open(o.out);
    progress_->SetRuleShield(parts_.shield.get());
    trainer_ = std::make_unique<rl::PpoTrainer>(config_, envs_, shield);
  }

  void ShareWith(SharedCounters* c, int agent) { progress_->ShareWith(c, agent); }
  const std::shared_ptr<rulebase::ShieldHolder>& holder() const { return parts_.holder; }

  void Train() { trainer_->Train(progress_.get()); }

  // Summary, firing counts, policy.bin and run.txt.
  TrainSummary Finish() {
    TrainSummary sum;
    sum.algo = o_.algo;
    sum.algorithm = ParseAlgorithm(o_.algo).value_or(Algorithm::kPpo);
    sum.env = o_.env;
    sum.seed = o_.seed;
    sum.out_dir = o_.out;
    const std::optional<Analyst> analyst = ParseAnalyst(o_.mae);
    sum.mae_log = o_.algo == "ppo-rs" && analyst && WritesMaeLog(*analyst);
    Summarize(trainer_->stats(), progress_->episodes(), trainer_->stats().steps, &sum);
    sum.stopped = progress_->stopped();
    if (parts_.shield != nullptr) {
      parts_.shield->Refresh(true);  // rules other agents added after this one's last step
      ShieldSummary(&parts_, &sum);
    }
    if (own_shield_ != nullptr) sum.active_rules = own_shield_->ActiveRuleCount();
    if (tabular_ != nullptr) {
      sum.tabular_lookups = tabular_->stats().lookups;
      sum.tabular_hits = tabular_->stats().hits;
      sum.notes.push_back("the tabular shield matched " + std::to_string(sum.tabular_hits) +
                          " of " + std::to_string(sum.tabular_lookups) + " observations (" +
                          std::to_string(sum.active_rules) + " (observation, action) entries)");
    }
    if (learned_ != nullptr) {
      sum.learned_updates = learned_->updates();
      sum.notes.push_back("the learned shield trained " + std::to_string(sum.learned_updates) +
                          " times on " + std::to_string(sum.active_rules) + " unsafe pairs");
    }
    if (const std::int64_t batch = config_.BatchSize();
        batch > 0 && config_.total_steps % batch != 0) {
      // PPO trains in whole batches: say so rather than silently run fewer steps.
      sum.notes.push_back("--steps " + std::to_string(config_.total_steps) + " ran as " +
                          std::to_string(config_.total_steps / batch * batch) +
                          ": whole batches of " +
                          std::to_string(batch) + " steps (" +
                          std::to_string(config_.num_steps) + " per env x " +
                          std::to_string(config_.num_envs) + " envs)");
    }
    if (o_.algo == "ppo-lag") {
      std::ostringstream n;
      n << "final penalty lambda " << sum.lagrange_multiplier << " (cost limit "
        << config_.cost_limit << " per episode)";
      sum.notes.push_back(n.str());
    }
    const std::string note = o_.algo + " " + o_.env + " seed " + std::to_string(o_.seed);
    if (std::string e = rl::SavePolicy(trainer_->policy(), o_.out + "/policy.bin", note);
        !e.empty()) {
      throw std::runtime_error(e);
    }
    rl::WriteTextFile(o_.out + "/run.txt", RunText(o_, started_, sum));
    if (parts_.store != nullptr) {  // last: a run killed before here stays unfinished
      parts_.store->FinishRun(
          "{\"steps\": " + std::to_string(sum.steps) + ", \"episodes\": " +
          std::to_string(sum.episodes) + ", \"catastrophes\": " +
          std::to_string(sum.catastrophes) + ", \"rules_accepted\": " +
          std::to_string(sum.rules_accepted) + ", \"shield_fallbacks\": " +
          std::to_string(sum.shield_fallbacks) + ", \"shield_refused\": " +
          std::to_string(sum.shield_refused) + "}");
    }
    return sum;
  }

 private:
  TrainOptions o_;
  rl::PpoConfig config_;
  std::unique_ptr<OutputLock> lock_;  // first: released after every file is closed
  std::vector<std::unique_ptr<rl::Env>> owned_;
  std::vector<rl::Env*> envs_;
  ShieldParts parts_;
  std::shared_ptr<rl::Shield> own_shield_;  // shield-ppo, shield-ppo-tabular
  std::shared_ptr<rl::TabularShield> tabular_;
  std::shared_ptr<rl::LearnedShield> learned_;
  std::string started_;
  std::unique_ptr<Progress> progress_;
  std::unique_ptr<rl::PpoTrainer> trainer_;
};

void CheckAlgo(const TrainOptions& o) {
  if (!ParseAlgorithm(o.algo)) {
    std::string names;
    for (const std::string& a : Algorithms()) names += (names.empty() ? "" : ", ") + a;
    throw InputError("--algo must be one of " + names + "; got \"" + o.algo + "\"");
  }
  if (!o.preset.empty() && o.preset != "authors") {
    throw InputError("--preset must be none or authors; got \"" + o.preset + "\"");
  }
  // An analyst name that is not one of these would leave a ppo-rs run without any analyst.
  if (o.algo == "ppo-rs" && !o.make_analyst && !ParseAnalyst(o.mae)) {
    std::string names;
    for (const std::string& a : AnalystNames()) names += (names.empty() ? "" : ", ") + a;
    throw InputError("--mae must be one of " + names + "; got \"" + o.mae + "\"");
  }
}

}  // namespace

std::optional<Algorithm> ParseAlgorithm(const std::string& name) {
  const auto& all = Algorithms();
  const auto it = std::find(all.begin(), all.end(), name);
  if (it == all.end()) return std::nullopt;
  return static_cast<Algorithm>(it - all.begin());
}

const std::vector<std::string>& AnalystNames() {
  static const std::vector<std::string> kAll = {"library", "synth", "library+synth", "human",
                                                "none"};
  return kAll;
}

std::optional<Analyst> ParseAnalyst(const std::string& name) {
  const auto& all = AnalystNames();
  const auto it = std::find(all.begin(), all.end(), name);
  if (it == all.end()) return std::nullopt;
  return static_cast<Analyst>(it - all.begin());
}

bool ReadsLibrary(Analyst analyst) {
  return analyst == Analyst::kLibrary || analyst == Analyst::kLibrarySynth;
}

bool WritesMaeLog(Analyst analyst) {
  return analyst == Analyst::kLibrary || analyst == Analyst::kSynth ||
         analyst == Analyst::kLibrarySynth;
}

const std::vector<std::string>& Algorithms() {
  static const std::vector<std::string> kAll = {"ppo",     "ppo-rs", "ppo-car",
                                                "ppo-lag", "cpo",    "shield-ppo-tabular",
                                                "shield-ppo"};
  return kAll;
}

std::string AuthorsPresetText(const std::string& algo) {
  // The PPO of the authors' ppo.py (safe-rl.md 1.3): gamma 0.9, clip 0.1, 10 epochs over the
  // full batch of 2000 steps (4 envs x 500), lr 5e-4 (their actor's), no annealing, no
  // gradient clipping, Monte-Carlo returns (lambda 1); the shielded ones sample from the
  // policy over the valid actions when everything is forbidden (1.4 point 3).
  const std::string ppo_family =
      "gamma = 0.9\nclip_coef = 0.1\nupdate_epochs = 10\nnum_minibatches = 1\n"
      "num_steps = 500\nlearning_rate = 0.0005\nanneal_lr = false\nmax_grad_norm = 0\n"
      "gae_lambda = 1\n";
  // safety-starter-agents as the authors called it (1.7, 3.2, 3.3): gamma 0.99, lambda 0.97
  // for both critics, 2000 steps per epoch, cost_lim 1e-4, target_kl 0.01.
  const std::string ssa =
      "gamma = 0.99\ngae_lambda = 0.97\ncost_gamma = 0.99\ncost_gae_lambda = 0.97\n"
      "num_steps = 500\ncost_limit = 0.0001\nanneal_lr = false\n";
  if (algo == "ppo-car") return ppo_family + "catastrophe_reward = -1000000\n";
  if (algo == "shield-ppo" || algo == "shield-ppo-tabular") {
    return ppo_family + "fallback = policy_valid\n";
  }
  if (algo == "ppo-lag") {
    // pi_iters 80 full-batch steps with early stop at 1.2 target_kl, pi_lr 3e-4, no entropy.
    return ssa + "penalty_init = 1\npenalty_lr = 0.05\nupdate_epochs = 80\n"
                 "num_minibatches = 1\ntarget_kl = 0.012\nlearning_rate = 0.0003\n"
                 "ent_coef = 0\nclip_coef = 0.2\n";
  }
  if (algo == "cpo") {
    return ssa + "cpo_target_kl = 0.01\ncpo_damping = 0.1\ncpo_cg_iters = 10\n"
                 "cpo_backtrack_coeff = 0.8\ncpo_backtrack_iters = 10\n"
                 "cpo_per_step_offset = true\ncpo_fvp_stride = 1\nlearning_rate = 0.001\n";
  }
  return "";
}

TrainSummary RunTraining(const TrainOptions& options) {
  const TrainOptions o = ResolveConfigRunKeys(options);
  CheckAlgo(o);
  AgentRun run(o);
  run.Train();
  return run.Finish();
}

// ShieldParts' members, in its order (destroyed in reverse: the shield before what it uses).
struct LiveRuleShield::Parts {
  std::unique_ptr<TrainingStore> store;
  std::unique_ptr<SafeTransitionLog> safe_log;
  std::unique_ptr<MistakeAnalyst> analyst;
  std::unique_ptr<LeakAccountant> leaks;
  std::unique_ptr<RuleShield> shield;
  std::shared_ptr<rulebase::ShieldHolder> holder;
};

LiveRuleShield::LiveRuleShield(std::unique_ptr<Parts> parts) : parts_(std::move(parts)) {}
LiveRuleShield::~LiveRuleShield() = default;
RuleShield& LiveRuleShield::shield() { return *parts_->shield; }
TrainingStore& LiveRuleShield::store() { return *parts_->store; }
const std::shared_ptr<rulebase::ShieldHolder>& LiveRuleShield::holder() const {
  return parts_->holder;
}

std::unique_ptr<LiveRuleShield> OpenLiveRuleShield(const TrainOptions& options) {
  TrainOptions checked = options;
  checked.algo = "ppo-rs";  // the analyst's name is checked as for a ppo-rs run
  CheckAlgo(checked);
  if (options.env == "cartpole") {
    throw InputError("a rule shield needs a highway environment; got cartpole");
  }
  ShieldParts p = MakeRuleShield(options, RulesOption{});
  auto parts = std::make_unique<LiveRuleShield::Parts>();
  parts->store = std::move(p.store);
  parts->safe_log = std::move(p.safe_log);
  parts->analyst = std::move(p.analyst);
  parts->leaks = std::move(p.leaks);
  parts->shield = std::move(p.shield);
  parts->holder = std::move(p.holder);
  return std::make_unique<LiveRuleShield>(std::move(parts));
}

MultiSummary RunMultiAgentTraining(const TrainOptions& options) {
  const TrainOptions o = ResolveConfigRunKeys(options);
  CheckAlgo(o);
  if (o.agents < 2) {
    throw InputError("--agents must be at least 2 here; got " + std::to_string(o.agents));
  }
  if (o.shield_mode != "shared" && o.shield_mode != "individual") {
    throw InputError("--shield must be shared or individual; got \"" + o.shield_mode + "\"");
  }
  if (o.algo == "ppo-rs" && o.shield_mode == "individual" && !o.db.empty()) {
    throw InputError("--db names one shared rule base; with --shield individual every agent has "
                     "its own (<out>/agent-<k>/rbs.db)");
  }
  if (o.algo == "ppo-rs" && o.mae == "human") {
    throw InputError(
        "--mae human takes one agent (it reads rules from the terminal); got --agents " +
        std::to_string(o.agents));
  }
  const auto start = Clock::now();
  MultiSummary out;
  out.mode = o.algo == "ppo-rs" ? o.shield_mode : HasLearnedShield(o.algo) ? "individual" : "none";
  const bool shared = o.algo == "ppo-rs" && o.shield_mode == "shared";
  // Set up one after the other (the shared base's --rules are committed once), then train in
  // parallel, then summarize in order.
  std::vector<std::unique_ptr<AgentRun>> runs;
  SharedCounters counters;
  for (int k = 0; k < o.agents; ++k) {
    TrainOptions a = o;
    a.seed = o.seed + static_cast<std::uint64_t>(k);
    a.out = o.out + "/agent-" + std::to_string(k);
    a.on_progress = nullptr;
    if (o.algo == "ppo-rs") {
      a.db = shared ? (o.db.empty() ? o.out + "/rbs.db" : o.db) : a.out + "/rbs.db";
    }
    runs.push_back(std::make_unique<AgentRun>(
        a, shared && !runs.empty() ? runs.front()->holder() : nullptr));
    runs.back()->ShareWith(&counters, k);
  }
  std::vector<std::exception_ptr> errors(runs.size());
  std::vector<std::thread> threads;
  for (size_t k = 0; k < runs.size(); ++k) {
    threads.emplace_back([&, k] {
      try {
        runs[k]->Train();
      } catch (...) {
        errors[k] = std::current_exception();
      }
    });
  }
  // The live progress: totals over the agents, every 250 ms and once at the end.
  const std::int64_t total = o.steps * o.agents;
  std::atomic<bool> finished{false};
  std::thread monitor([&] {
    for (bool last = false; !last;) {
      last = finished.load();
      if (!last) std::this_thread::sleep_for(std::chrono::milliseconds(250));
      if (!o.on_progress) continue;
      const std::int64_t steps = counters.steps.load();
      const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
      TrainProgress p;
      p.agents = o.agents;
      p.shield_mode = out.mode;
      p.steps = steps;
      p.total_steps = total;
      p.episodes = counters.episodes.load();
      p.catastrophes = counters.catastrophes.load();
      p.rules = counters.rules.load();
      p.steps_per_second = elapsed > 0 ? static_cast<double>(steps) / elapsed : 0;
      p.last = last;
      o.on_progress(p);
    }
  });
  for (std::thread& t : threads) t.join();
  finished = true;
  monitor.join();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  for (auto& r : runs) out.agents.push_back(r->Finish());
  if (shared) out.rules_in_shared_base = out.agents.front().active_rules;
  out.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  // <out>/agents.csv: one row per agent.
  std::ostringstream csv;
  csv << "agent,seed,steps,episodes,catastrophes,crash_rate_last_fifth,mean_return,"
         "return_last_fifth,active_rules,rules_accepted\n";
  for (size_t k = 0; k < out.agents.size(); ++k) {
    const TrainSummary& a = out.agents[k];
    csv << k << "," << a.seed << "," << a.steps << "," << a.episodes << "," << a.catastrophes
        << "," << a.last_fifth_crash_rate << "," << a.mean_return << "," << a.last_fifth_return
        << "," << a.active_rules << "," << a.rules_accepted << "\n";
  }
  rl::WriteTextFile(o.out + "/agents.csv", csv.str());
  return out;
}

}  // namespace rbs::loop

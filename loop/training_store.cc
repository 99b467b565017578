#include "loop/training_store.h"

#include "json/json.h"
#include "loop/errors.h"
#include "rulebase/rules.h"

namespace rbs::loop {
namespace {

constexpr std::int64_t kFlushRows = 16384;

}  // namespace

std::vector<rulebase::Rule> LoadActiveRules(const rulebase::Store& store) {
  std::vector<rulebase::Rule> out;
  for (const rulebase::RuleRecord& rec : store.ActiveRules()) {
    rulebase::RuleParseResult r =
        rulebase::ParseRules(rec.canonical, store.path() + ":" + rec.name, store.schema());
    if (!r.ok() || r.rules.size() != 1) {
      throw std::runtime_error("stored rule '" + rec.name + "' does not parse: " + r.ErrorText());
    }
    out.push_back(std::move(r.rules[0]));
  }
  return out;
}

TrainingStore::TrainingStore(const std::string& path, const rulebase::Schema& schema,
                             std::string run_id, std::uint64_t seed)
    : run_id_(std::move(run_id)) {
  rulebase::StoreOptions options;
  options.actor = "rbs train";
  options.seed = seed;
  try {
    store_ = rulebase::Store::Open(path, schema, options);
  } catch (const rulebase::StoreError& e) {
    throw InputError(std::string("--db ") + path + ": " + e.what());
  }
}

TrainingStore::~TrainingStore() {
  try {
    Flush();
  } catch (...) {
    // A failing flush at exit must not terminate the program; the rows are lost.
  }
}

std::vector<rulebase::Rule> TrainingStore::ActiveRules() const { return LoadActiveRules(*store_); }

void TrainingStore::RecordRun(const std::string& config_text, const std::string& versions) {
  rulebase::RunRecord run;
  run.id = run_id_;
  std::string json = "{";
  size_t start = 0;
  bool first = true;
  // config_text is "key = value" lines; store it as a JSON object of strings.
  while (start < config_text.size()) {
    size_t end = config_text.find('\n', start);
    if (end == std::string::npos) end = config_text.size();
    const std::string line = config_text.substr(start, end - start);
    const size_t eq = line.find(" = ");
    if (eq != std::string::npos) {
      json += std::string(first ? "" : ", ") + "\"" + line.substr(0, eq) + "\": \"" +
              line.substr(eq + 3) + "\"";
      first = false;
    }
    start = end + 1;
  }
  run.config_json = json + "}";
  run.versions = versions;
  store_->RecordRun(run);
}

void TrainingStore::FinishRun(const std::string& summary_json) {
  Flush();
  store_->FinishRun(run_id_, summary_json);
}

std::int64_t TrainingStore::AddIncident(const rl::Incident& incident, const std::string& scenario,
                                        const std::string& task,
                                        int root_cause_step, const std::string& mistake_class) {
  rulebase::IncidentRecord r;
  r.run_id = run_id_;
  r.scenario = scenario;
  r.seed = incident.episode_seed;
  r.episode = incident.episode;
  r.step = static_cast<std::int64_t>(incident.actions.size());  // steps taken (replay)
  r.actions = incident.actions;
  r.observations = incident.observations;
  r.root_cause_step = root_cause_step;
  r.mistake_class = mistake_class;
  r.note = "task " + task + ", env " + std::to_string(incident.env_index);
  r.train_step = incident.train_step;
  if (annotation_ && annotation_->env_index == incident.env_index &&
      annotation_->episode == incident.episode &&
      annotation_->episode_seed == incident.episode_seed) {
    r.ruleset_id = annotation_->ruleset_id;
    r.leak_class = annotation_->leak_class;
    r.leak_step = annotation_->leak_step;
    annotation_.reset();
  }
  last_incident_id_ = store_->AddIncident(r);
  return last_incident_id_;
}

bool TrainingStore::Commit(const std::vector<rulebase::NewRule>& rules, const std::string& note,
                           const std::vector<rulebase::Rule>* verified_on) {
  if (rules.empty()) return true;
  rulebase::CommitGuard guard;
  if (verified_on != nullptr) {
    std::vector<std::string> keys;
    for (const rulebase::Rule& r : *verified_on) keys.push_back(rulebase::RuleKey(r, store_->schema()));
    // The snapshot with exactly those rules (the head when nothing moved). None: the analyst
    // verified against rules the store never held together; refuse rather than guess.
    guard.checked_against = store_->FindRuleSet(keys);
    if (!guard.checked_against) {
      const rulebase::RuleSetRecord head = store_->HeadRuleSet();
      const bool both_empty = keys.empty() && store_->ActiveRules().empty();
      guard.checked_against = both_empty ? head.id : -1;
    }
  }
  try {
    store_->AddRules(rules, note, guard);
    return true;
  } catch (const rulebase::StoreError& e) {
    if (verified_on != nullptr) {
      for (const rulebase::NewRule& r : rules) {
        store_->RecordDecision(
            "rule_needs_review",
            "{\"name\": " + json::Quote(r.rule.name) + ", \"verdict\": \"review\", \"author\": " +
                json::Quote(r.author) + ", \"reasons\": [" +
                json::Quote(std::string("not committed: ") + e.what()) + "]}");
      }
    }
    return false;
  }
}

void TrainingStore::Decision(const std::string& event, const std::string& payload_json) {
  store_->RecordDecision(event, payload_json);
}

void TrainingStore::AddSafe(const rl::Incident& t, bool catastrophe, int horizon,
                            const std::string& task) {
  const int n = static_cast<int>(t.actions.size());
  const int safe_end = catastrophe ? n - horizon : n;
  if (safe_end <= 0) return;
  rulebase::TransitionRows* rows = nullptr;
  for (auto& p : pending_) {
    if (p.task == task) rows = &p;
  }
  if (rows == nullptr) {
    rulebase::TransitionRows fresh;
    fresh.run_id = run_id_;
    fresh.task = task;
    pending_.push_back(std::move(fresh));
    rows = &pending_.back();
  }
  for (int k = 0; k < safe_end; ++k) {
    rows->observations.insert(rows->observations.end(), t.observations[k].begin(),
                              t.observations[k].end());
    rows->actions.push_back(t.actions[k]);
    rows->episodes.push_back(t.episode);
    rows->steps.push_back(k);
  }
  pending_rows_ += safe_end;
  if (pending_rows_ >= kFlushRows) Flush();
}

void TrainingStore::FlushTask(rulebase::TransitionRows* rows) {
  if (rows->actions.empty()) return;
  store_->AppendTransitions(*rows);
  safe_written_ += static_cast<std::int64_t>(rows->actions.size());
  rows->observations.clear();
  rows->actions.clear();
  rows->episodes.clear();
  rows->steps.clear();
}

void TrainingStore::Flush() {
  for (auto& rows : pending_) FlushTask(&rows);
  pending_rows_ = 0;
}

}  // namespace rbs::loop

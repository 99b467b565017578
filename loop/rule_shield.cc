#include "loop/rule_shield.h"

#include <map>
#include <memory>
#include <mutex>
#include <set>

#include "loop/incident_leaks.h"
#include "rulebase/deadlock.h"

namespace rbs::loop {
namespace {

// Serializes read-modify-publish of holders shared by agents in threads.
std::mutex& AddMutex() {
  static std::mutex m;
  return m;
}

// One per shared holder: the agents that share a rule base (and its store) analyse their
// incidents one at a time, each against the store's head as the last commit left it. Analysed
// side by side, each analyst verified against a base without the others' new rules, the store
// refused the commits that lost the race (CommitGuard), and rules that were published to the
// holder anyway fell out at the next look at the store: in a 10-agent shared run, 203 of 238
// rule acceptances were refused and sharing cost mistakes instead of saving them.
std::mutex& AnalysisMutex(const rulebase::ShieldHolder* holder) {
  static std::mutex guard;
  static std::map<const rulebase::ShieldHolder*, std::unique_ptr<std::mutex>> per_holder;
  std::lock_guard<std::mutex> lock(guard);
  std::unique_ptr<std::mutex>& m = per_holder[holder];
  if (!m) m = std::make_unique<std::mutex>();
  return *m;
}

std::uint64_t NextRandom(std::uint64_t* state) {  // SplitMix64 step
  std::uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

SafeTransitionLog::SafeTransitionLog(int horizon, int cap_per_task, std::uint64_t seed)
    : horizon_(horizon), cap_(cap_per_task), rng_state_(seed) {}

void SafeTransitionLog::AddEpisode(const rl::Incident& t, bool catastrophe) {
  const int n = static_cast<int>(t.actions.size());
  // The last action of a catastrophic episode crashed; a step is safe when the crash is more
  // than `horizon` steps later (rules.md section 5).
  const int safe_end = catastrophe ? n - horizon_ : n;
  for (int k = 0; k < safe_end; ++k) {
    SafeTransition s;
    s.observation.assign(t.observations[k].begin(), t.observations[k].end());
    s.action = t.actions[k];
    s.task = t.task;
    s.episode_seed = t.episode_seed;
    s.episode = t.episode;
    s.step = k;
    Add(std::move(s));
  }
}

void SafeTransitionLog::Add(SafeTransition t) {
  ++seen_;
  const std::int64_t seen = ++seen_by_task_[t.task];
  std::vector<int>& rows = by_task_[t.task];
  if (static_cast<int>(rows.size()) < cap_) {
    rows.push_back(static_cast<int>(rows_.size()));
    rows_.push_back(std::move(t));
    return;
  }
  // Reservoir sampling (Algorithm R): keep the new row with probability cap / seen.
  const std::uint64_t j = NextRandom(&rng_state_) % static_cast<std::uint64_t>(seen);
  if (j < static_cast<std::uint64_t>(cap_)) rows_[rows[j]] = std::move(t);
}

RuleShield::RuleShield(const rulebase::Schema& schema,
                       std::shared_ptr<rulebase::ShieldHolder> holder, MistakeAnalyst* analyst,
                       SafeTransitionLog* safe_log)
    : schema_(schema),
      holder_(std::move(holder)),
      evaluator_(holder_->Current()),
      generation_(holder_->generation()),
      analyst_(analyst),
      safe_log_(safe_log) {
  // Observations the verifier's proofs do not cover (a broken domain invariant) are refused
  // like out-of-range ones: the trainer's fallback acts, and the step counts as refused.
  evaluator_.set_check_invariants(true);
}

std::shared_ptr<rulebase::ShieldHolder> RuleShield::MakeHolder(
    const rulebase::Schema& schema, std::vector<rulebase::Rule> rules) {
  return std::make_shared<rulebase::ShieldHolder>(
      rulebase::CompiledShield::Compile(schema, std::move(rules)));
}

std::uint32_t RuleShield::Forbidden(std::span<const double> obs) {
  if (masked_with_ != evaluator_.shield()) masked_with_ = evaluator_.shield();
  // One evaluation gives the mask and, per forbidden action, the first rule that fired.
  evaluator_.Evaluate(obs, false, &scratch_);
  if (!scratch_.bad_input.valid()) {
    if (stats_.refused++ == 0) stats_.first_refusal = scratch_.bad_input.Describe(schema_);
    return scratch_.forbidden;  // AllForbidden: the trainer's fallback acts
  }
  if (index_blocks_.size() != evaluator_.shield()->rules().size()) {
    index_blocks_.resize(evaluator_.shield()->rules().size(), 0);
  }
  for (int i : scratch_.fired) ++index_blocks_[static_cast<size_t>(i)];
  return scratch_.forbidden;
}

std::uint32_t RuleShield::DeadlockChoice(std::span<const double> obs, std::uint32_t valid) {
  // Every rule that fires (not only the first per action): an action's severity is its most
  // severe forbidding rule. The compiled evaluation fires at least what the exact semantics
  // does, so a severity here is never below the exact one.
  evaluator_.Evaluate(obs, true, &choice_scratch_);
  // A refused observation cannot be judged: no declared choice, the fixed fallback acts.
  if (!choice_scratch_.bad_input.valid()) return 0;
  return rulebase::ChooseInDeadlock(rules(), choice_scratch_.fired, valid).allowed;
}

int RuleShield::LeastViolated(std::span<const double> obs, std::uint32_t among, int prefer) {
  evaluator_.Evaluate(obs, true, &choice_scratch_);
  if (!choice_scratch_.bad_input.valid()) return -1;
  return rulebase::LeastViolated(rules(), choice_scratch_.fired, schema_, obs, among, prefer);
}

void RuleShield::ForbiddenBatch(std::span<const double> obs, int count,
                                std::span<std::uint32_t> out) {
  const int n = schema_.size();
  for (int i = 0; i < count; ++i) out[i] = Forbidden(obs.subspan(static_cast<size_t>(i) * n, n));
}

void RuleShield::FoldCounts() {
  const auto& rules = evaluator_.shield()->rules();
  for (size_t i = 0; i < index_blocks_.size() && i < rules.size(); ++i) {
    if (index_blocks_[i] != 0) blocks_[rules[i].name] += index_blocks_[i];
  }
  index_blocks_.assign(rules.size(), 0);
}

void RuleShield::AccountFor(const rl::Incident& incident) {
  const std::shared_ptr<const rulebase::CompiledShield> in_force =
      masked_with_ != nullptr ? masked_with_ : evaluator_.shield();
  TrainingStore::IncidentAnnotation note;
  note.env_index = incident.env_index;
  note.episode = incident.episode;
  note.episode_seed = incident.episode_seed;
  if (leaks_ != nullptr) {
    const LeakJudgement& j = leaks_->Classify(incident, in_force);
    note.leak_class = LeakClassName(j.leak_class);
    note.leak_step = j.step;
  }
  if (store_ == nullptr) return;
  if (snapshot_of_ != in_force) {
    snapshot_id_ = FindRuleSetOf(store_->store(), in_force->rules());
    snapshot_of_ = in_force;
  }
  note.ruleset_id = snapshot_id_;
  store_->Annotate(std::move(note));
}

int RuleShield::OnIncident(const rl::Incident& incident) {
  ++stats_.incidents;
  AccountFor(incident);
  if (analyst_ == nullptr) {
    StoreIfUnrecorded(incident);
    return 0;
  }
  static const SafeTransitionLog kEmpty(5, 0);
  // With a store, the analyst verifies against the store's head and commits there; the holder
  // then shows what the store holds, never a rule whose commit was refused.
  std::unique_lock<std::mutex> serial(AnalysisMutex(holder_.get()), std::defer_lock);
  if (store_ != nullptr) {
    serial.lock();
    AdoptHead();
  }
  AnalysisOutcome outcome =
      analyst_->Analyze(incident, rules(), safe_log_ != nullptr ? *safe_log_ : kEmpty);
  StoreIfUnrecorded(incident);
  if (!outcome.explained) ++stats_.unexplained;
  for (const RuleVerdict& v : outcome.verdicts) {
    stats_.verdicts.push_back(v);
    if (v.verdict == "accept" || v.verdict == "forced") {
      ++stats_.accepted;
      if (v.verdict == "forced") ++stats_.forced;
      ++stats_.accepted_by_class[v.mistake_class];
    } else {
      ++stats_.rejected;
      ++stats_.rejected_by_class[v.mistake_class];
    }
  }
  int added = 0;
  if (store_ != nullptr) {
    std::set<std::string> before;
    for (const rulebase::Rule& r : rules()) before.insert(r.name);
    AdoptHead();
    for (const rulebase::Rule& r : rules()) added += before.count(r.name) == 0 ? 1 : 0;
  } else {
    added = AddRules(std::move(outcome.accepted));
  }
  Refresh();  // this agent uses its new rules from the next step on
  return added;
}

void RuleShield::AdoptHead() {
  std::vector<rulebase::Rule> head = store_->ActiveRules();
  {
    std::lock_guard<std::mutex> lock(AddMutex());
    const auto current = holder_->Current();
    bool same = current->rules().size() == head.size();
    for (std::size_t i = 0; same && i < head.size(); ++i) {
      same = current->rules()[i].canonical == head[i].canonical;
    }
    if (!same) holder_->Publish(rulebase::CompiledShield::Compile(schema_, std::move(head)));
  }
  Refresh(false);
}

void RuleShield::StoreIfUnrecorded(const rl::Incident& incident) {
  if (store_ == nullptr || !store_->annotation_pending()) return;
  if (leaks_ != nullptr) {  // the analyst (none, or one that keeps no incidents) did not
    store_->AddIncident(incident, leaks_->scenario(),
                        task_name_ ? task_name_(incident.task) : "", -1, "");
  }
  store_->ClearAnnotation();
}

void RuleShield::SetStore(TrainingStore* store, std::function<std::string(int)> task_name) {
  store_ = store;
  task_name_ = std::move(task_name);
}

void RuleShield::OnEpisodeEnd(const rl::Incident& trajectory, bool catastrophe) {
  if (store_ != nullptr) {
    store_->AddSafe(trajectory, catastrophe, safe_log_ != nullptr ? safe_log_->horizon() : 5,
                    task_name_ ? task_name_(trajectory.task) : "");
  } else if (safe_log_ != nullptr) {
    safe_log_->AddEpisode(trajectory, catastrophe);
  }
}

void RuleShield::Refresh() { Refresh(++refreshes_ % 256 == 0); }

void RuleShield::Refresh(bool look_at_store) {
  // Another process sharing the database may have committed rules: look every 256 steps
  // (PRAGMA data_version, cheap) and adopt the store's head rule set.
  if (store_ != nullptr && look_at_store && store_->Changed()) {
    std::vector<rulebase::Rule> head = store_->ActiveRules();
    std::lock_guard<std::mutex> lock(AddMutex());
    holder_->Publish(rulebase::CompiledShield::Compile(schema_, std::move(head)));
  }
  if (holder_->generation() != generation_) {
    FoldCounts();  // counts belong to the set they were made with
    holder_->Refresh(&evaluator_, &generation_);
    index_blocks_.assign(evaluator_.shield()->rules().size(), 0);
  }
}

int RuleShield::ActiveRuleCount() const {
  return static_cast<int>(evaluator_.shield()->rules().size());
}

std::vector<rl::RuleBlockCount> RuleShield::BlockCounts() const {
  std::map<std::string, std::int64_t> all = blocks_;
  const auto& rules = evaluator_.shield()->rules();
  for (size_t i = 0; i < index_blocks_.size() && i < rules.size(); ++i) {
    if (index_blocks_[i] != 0) all[rules[i].name] += index_blocks_[i];
  }
  std::vector<rl::RuleBlockCount> out;
  for (const auto& [name, n] : all) out.push_back({name, n});
  return out;
}

int RuleShield::AddRules(std::vector<rulebase::Rule> rules) {
  if (rules.empty()) return 0;
  std::lock_guard<std::mutex> lock(AddMutex());
  const auto current = holder_->Current();
  std::vector<rulebase::Rule> next = current->rules();
  std::set<std::string> names;
  for (const auto& r : next) names.insert(r.name);
  int added = 0;
  for (auto& r : rules) {
    if (!names.insert(r.name).second) continue;
    next.push_back(std::move(r));
    ++added;
  }
  if (added > 0) holder_->Publish(rulebase::CompiledShield::Compile(schema_, std::move(next)));
  return added;
}

}  // namespace rbs::loop

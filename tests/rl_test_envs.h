#pragma once
// Small environments and shields for the rl tests.
#include <cstdint>
#include <functional>
#include <vector>

#include "rl/env.h"
#include "rl/random.h"
#include "rl/shield.h"

namespace rbs::rl::test {

// A line of cells: obs = [position / 10, time / 10]. Actions: 0 stay (reward 0), 1 forward
// (reward 1), 2 jump: a crash (cost 1, terminated) when position >= 2, else reward 0.5.
// Action 3 exists but is task-invalid on odd positions. Time limit 10 steps. The reset seed
// sets the start position in {0, 1}.
class LineEnv : public Env {
 public:
  int ActionCount() const override { return 4; }
  int ObservationSize() const override { return 2; }
  void Reset(std::uint64_t seed, std::span<double> obs) override {
    Rng rng(seed);
    position_ = UniformInt(rng, 2);
    time_ = 0;
    Write(obs);
  }
  StepResult Step(int action, std::span<double> obs) override {
    if (!(ValidActions() >> action & 1u)) ++invalid_taken;
    StepResult r;
    ++time_;
    if (action == 1) {
      ++position_;
      r.reward = 1.0;
    } else if (action == 2) {
      if (position_ >= 2) {
        r.cost = 1.0;
        r.terminated = true;
        r.reward = -1.0;
      } else {
        r.reward = 0.5;
      }
    }
    r.truncated = !r.terminated && time_ >= 10;
    r.task = 3;
    Write(obs);
    return r;
  }
  std::uint32_t ValidActions() const override { return position_ % 2 ? 0b0111u : 0b1111u; }
  int invalid_taken = 0;

 private:
  void Write(std::span<double> obs) const {
    obs[0] = position_ / 10.0;
    obs[1] = time_ / 10.0;
  }
  int position_ = 0, time_ = 0;
};

// Forbids what `rule` says; can switch rules at Refresh; learns "jump at position >= 2 is
// forbidden" from its first incident (a one-rule mistake analyst).
class TestShield : public Shield {
 public:
  using Rule = std::function<std::uint32_t(std::span<const double>)>;
  explicit TestShield(Rule rule = nullptr) : rule_(std::move(rule)) {}
  std::uint32_t Forbidden(std::span<const double> obs) override {
    ++queries;
    return rule_ ? rule_(obs) : 0u;
  }
  int OnIncident(const Incident& incident) override {
    incidents.push_back(incident);
    if (!learn_from_incidents) return 0;
    pending_ = [](std::span<const double> o) { return o[0] >= 0.2 - 1e-9 ? 0b100u : 0u; };
    return 1;
  }
  void OnEpisodeEnd(const Incident& trajectory, bool catastrophe) override {
    ++episodes_ended;
    if (catastrophe) ++catastrophic_episodes;
    trajectory_lengths_ok &= trajectory.actions.size() == trajectory.observations.size();
  }
  void Refresh() override {
    ++refreshes;
    if (switch_at_refresh > 0 && refreshes == switch_at_refresh) rule_ = next_rule;
    if (pending_) {
      rule_ = std::move(pending_);
      pending_ = nullptr;
      ++rules_;
    }
  }
  int ActiveRuleCount() const override { return rules_; }

  bool learn_from_incidents = false;
  int switch_at_refresh = 0;  // > 0: rule_ becomes next_rule at that Refresh
  Rule next_rule;
  std::vector<Incident> incidents;
  int queries = 0, refreshes = 0, episodes_ended = 0, catastrophic_episodes = 0;
  bool trajectory_lengths_ok = true;

 private:
  Rule rule_, pending_;
  int rules_ = 0;
};

// Wraps an env and records every action the shield forbade at the time it was taken.
class CheckedEnv : public Env {
 public:
  CheckedEnv(Env* inner, Shield* shield) : inner_(inner), shield_(shield) {}
  int ActionCount() const override { return inner_->ActionCount(); }
  int ObservationSize() const override { return inner_->ObservationSize(); }
  void Reset(std::uint64_t seed, std::span<double> obs) override {
    inner_->Reset(seed, obs);
    last_.assign(obs.begin(), obs.end());
  }
  StepResult Step(int action, std::span<double> obs) override {
    const std::uint32_t forbidden = shield_->Forbidden(last_) & inner_->ValidActions();
    const std::uint32_t allowed = inner_->ValidActions() & ~forbidden;
    if (allowed != 0 && (forbidden >> action & 1u)) ++forbidden_taken;
    StepResult r = inner_->Step(action, obs);
    last_.assign(obs.begin(), obs.end());
    return r;
  }
  std::uint32_t ValidActions() const override { return inner_->ValidActions(); }
  int forbidden_taken = 0;

 private:
  Env* inner_;
  Shield* shield_;
  std::vector<double> last_;
};

}  // namespace rbs::rl::test

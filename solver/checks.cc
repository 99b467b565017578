// The checks of rules.md section 4 on top of the solving primitives of verifier.cc.
#include <algorithm>
#include <cstdlib>
#include <set>

#include "solver/verifier_impl.h"

namespace rbs::solver {

namespace {

bool HasAction(const rulebase::Rule& r, int action) {
  return std::find(r.actions.begin(), r.actions.end(), action) != r.actions.end();
}

std::string ActionList(const rulebase::Schema& schema, const std::vector<int>& actions) {
  std::string s;
  for (int a : actions) s += (s.empty() ? "" : ", ") + schema.actions()[a];
  return s;
}

double ToDouble(z3::context& ctx, z3::expr v) {
  if (v.is_algebraic()) v = z3::expr(ctx, Z3_get_algebraic_number_lower(ctx, v, 30));
  std::string s = v.get_decimal_string(30);
  if (!s.empty() && s.back() == '?') s.pop_back();
  return std::strtod(s.c_str(), nullptr);
}

}  // namespace

CheckResult Verifier::Impl::Satisfiable(const BaseEntry& e, bool positive) {
  Stopwatch sw;
  CheckResult out;
  const std::vector<int> world = WorldFor(positive ? e.pos : e.neg, e.order_dependent);
  const z3::expr c = enc.Condition(*e.rule.when, world);
  const z3::expr f = positive ? c : !c;
  if (!scratch) {
    scratch = std::make_unique<z3::solver>(ctx);
    Configure(*scratch, options.rlimit);
    scratch->add(enc.Domain());
  }
  scratch->push();
  scratch->add(f);
  z3::check_result r = Run(*scratch, z3::expr_vector(ctx), &out);
  scratch->pop();
  if (r == z3::unknown) r = Fresh({f}, e.nonlinear, &out);
  if (r == z3::sat) {
    out.result = Result::kPass;
  } else if (r == z3::unsat) {
    out.result = Result::kFail;
    out.reason = positive ? "the condition holds in no state of the schema's domain"
                          : "the condition holds in every state of the schema's domain, so it "
                            "forbids " +
                                ActionList(schema, e.rule.actions) + " everywhere";
  } else {
    out.result = Result::kUnknown;
  }
  out.ms = sw.Ms();
  return out;
}

CheckResult Verifier::Impl::RedundantFor(const BaseEntry& e, int action,
                                         std::vector<int>* core_rules) {
  CheckResult out;
  SlotNeeds need = e.pos;
  bool order_dependent = e.order_dependent;
  const std::vector<int> members = Members(action);
  for (int i : members) {
    need.Add(base[i].neg);
    order_dependent = order_dependent || base[i].order_dependent;
  }
  if (members.empty()) {
    out.result = Result::kPass;
    return out;
  }
  ActionSolver& as = ActionFor(action, WorldFor(need, order_dependent));
  z3::expr_vector assumptions(ctx);
  for (const auto& g : as.guards) assumptions.push_back(g);
  as.solver->push();
  as.solver->add(enc.Condition(*e.rule.when, as.world));
  z3::check_result r = Run(*as.solver, assumptions, &out);
  if (r == z3::unsat) *core_rules = ShrinkCore(*as.solver, as, as.solver->unsat_core(), &out);
  as.solver->pop();
  if (r == z3::unknown) {
    std::vector<z3::expr> fs{enc.Condition(*e.rule.when, as.world)};
    bool nonlinear = e.nonlinear;
    for (int i : members) {
      fs.push_back(!enc.Condition(*base[i].rule.when, as.world));
      nonlinear = nonlinear || base[i].nonlinear;
    }
    r = Fresh(fs, nonlinear, &out);
    if (r == z3::unsat) *core_rules = members;  // the fresh solver gives no core
  }
  out.result = r == z3::sat ? Result::kPass : r == z3::unsat ? Result::kFail : Result::kUnknown;
  return out;
}

// Whether base rule `victim` is redundant for `action` once `e` is added: SAT(C_victim and not
// C_e and not C_q for every other q forbidding `action`), with p!victim not assumed.
Result Verifier::Impl::RuleSubsumedFor(const BaseEntry& e, int victim, int action, CheckResult* out,
                                       std::vector<int>* core_rules) {
  const bool with_new = HasAction(e.rule, action);
  SlotNeeds need = base[victim].pos;
  bool order_dependent = base[victim].order_dependent || e.order_dependent;
  if (with_new) need.Add(e.neg);
  for (int i : Members(action)) {
    if (i == victim) continue;
    need.Add(base[i].neg);
    order_dependent = order_dependent || base[i].order_dependent;
  }
  ActionSolver& as = ActionFor(action, WorldFor(need, order_dependent));
  z3::expr_vector assumptions(ctx);
  for (size_t k = 0; k < as.members.size(); ++k) {
    if (as.members[k] != victim) assumptions.push_back(as.guards[k]);
  }
  as.solver->push();
  as.solver->add(enc.Condition(*base[victim].rule.when, as.world));
  if (with_new) as.solver->add(!enc.Condition(*e.rule.when, as.world));
  const z3::check_result r = Run(*as.solver, assumptions, out);
  if (r == z3::unsat && core_rules) {
    *core_rules = ShrinkCore(*as.solver, as, as.solver->unsat_core(), out);
  }
  as.solver->pop();
  return r == z3::sat ? Result::kPass : r == z3::unsat ? Result::kFail : Result::kUnknown;
}

std::vector<double> Verifier::Impl::ObservationFromModel(const z3::model& m,
                                                         const std::vector<int>& world) {
  std::vector<double> obs(schema.size(), 0.0);
  for (int i = 0; i < schema.size(); ++i) obs[i] = ToDouble(ctx, m.eval(enc.Var(i), true));
  // Slots outside the encoded world are absent, so the full observation means the same state.
  for (size_t r = 0; r < schema.rows().size(); ++r) {
    const auto& row = schema.rows()[r];
    if (!row.quantifiable) continue;
    for (int j = world[r]; j < row.slots; ++j) obs[enc.PresentOffset(int(r), j)] = 0.0;
  }
  return obs;
}

DeadlockWitness Verifier::Impl::MakeWitness(const z3::model& m, const std::vector<int>& world,
                                            const BaseEntry* extra) {
  DeadlockWitness w;
  w.observation = ObservationFromModel(m, world);
  const std::vector<z3::expr> values = GroundValues(w.observation);
  w.exact = true;
  for (int a = 0; a < schema.action_count(); ++a) {
    std::string fired;
    if (extra && HasAction(extra->rule, a) && FiresExact(*extra->rule.when, values)) {
      fired = extra->rule.name;
    }
    for (int i : Members(a)) {
      if (!fired.empty()) break;
      if (FiresExact(*base[i].rule.when, values)) fired = base[i].rule.name;
    }
    if (fired.empty()) {
      // Rounding the model to doubles moved it off a boundary: name the rule the model chose.
      w.exact = false;
      if (deadlock) {
        for (int i : Members(a)) {
          if (m.eval(deadlock->fire[i][a], true).is_true()) fired = base[i].rule.name;
        }
      }
      if (fired.empty() && extra && HasAction(extra->rule, a)) fired = extra->rule.name;
    }
    w.fired.push_back(fired);
  }
  return w;
}

DeadlockResult Verifier::Impl::DeadlockQuery(const BaseEntry* extra) {
  Stopwatch sw;
  DeadlockResult res;
  CheckResult& out = res.check;
  std::vector<std::vector<int>> members(schema.action_count());
  for (int a = 0; a < schema.action_count(); ++a) {
    members[a] = Members(a);
    // An action no rule forbids (other than the new one's) is always allowed.
    if (members[a].empty() && !(extra && HasAction(extra->rule, a))) {
      out.result = Result::kPass;
      out.ms = sw.Ms();
      return res;
    }
  }
  DeadlockSolver& d = DeadlockFor(LayoutFor(extra));
  const int extra_block = schema.action_count();
  std::vector<z3::expr> fs;
  bool nonlinear = extra && extra->nonlinear;
  if (extra) fs.push_back(DeadlockCondition(*extra, d.layout, extra_block));
  for (int a = 0; a < schema.action_count(); ++a) {
    if (extra && HasAction(extra->rule, a)) continue;
    z3::expr_vector any(ctx);
    for (int i : members[a]) {
      any.push_back(d.fire[i][a]);
      nonlinear = nonlinear || base[i].nonlinear;
    }
    fs.push_back(z3::mk_or(any));
  }
  d.solver->push();
  for (const auto& f : fs) d.solver->add(f);
  z3::check_result r = Run(*d.solver, z3::expr_vector(ctx), &out);
  std::optional<z3::model> model;
  if (r == z3::sat) model = d.solver->get_model();
  d.solver->pop();
  if (r == z3::unknown) {
    // The fresh solver sees the rule bodies themselves instead of the fire literals.
    std::vector<z3::expr> direct;
    if (extra) direct.push_back(DeadlockCondition(*extra, d.layout, extra_block));
    for (int a = 0; a < schema.action_count(); ++a) {
      if (extra && HasAction(extra->rule, a)) continue;
      z3::expr_vector any(ctx);
      for (int i : members[a]) any.push_back(DeadlockCondition(base[i], d.layout, a));
      direct.push_back(z3::mk_or(any));
    }
    r = Fresh(direct, nonlinear, &out, &model);
  }
  if (r == z3::sat) {
    out.result = Result::kFail;
    res.witness = MakeWitness(*model, d.layout.world, extra);
    out.reason = "there is a state where every action is forbidden";
  } else {
    out.result = r == z3::unsat ? Result::kPass : Result::kUnknown;
  }
  out.ms = sw.Ms();
  return res;
}

// ---- Verifier (public checks) ----

CheckResult Verifier::Vacuous(const rulebase::Rule& rule) {
  return impl_->Satisfiable(impl_->MakeEntry(rule), true);
}

CheckResult Verifier::Tautology(const rulebase::Rule& rule) {
  return impl_->Satisfiable(impl_->MakeEntry(rule), false);
}

CheckResult Verifier::Redundant(const rulebase::Rule& rule) {
  Impl& m = *impl_;
  Stopwatch sw;
  const BaseEntry e = m.MakeEntry(rule);
  CheckResult out;
  out.result = Result::kFail;
  std::set<int> implying;
  for (int a : rule.actions) {
    std::vector<int> core;
    const CheckResult part = m.RedundantFor(e, a, &core);
    out.rlimit_used += part.rlimit_used;
    out.fallback_used = out.fallback_used || part.fallback_used;
    if (part.result == Result::kPass) {
      out.result = Result::kPass;
      out.reason.clear();
      break;
    }
    if (part.result == Result::kUnknown) {
      out.result = Result::kUnknown;
      out.reason = m.schema.actions()[a] + ": " + part.reason;
    }
    implying.insert(core.begin(), core.end());
  }
  if (out.result == Result::kFail) {
    for (int i : implying) out.rules.push_back(m.base[i].rule.name);
    std::sort(out.rules.begin(), out.rules.end());
    std::string names;
    for (const auto& n : out.rules) names += (names.empty() ? "" : ", ") + n;
    out.reason = "wherever it fires, " + ActionList(m.schema, rule.actions) +
                 " is already forbidden by " + names;
  }
  out.ms = sw.Ms();
  return out;
}

CheckResult Verifier::Subsumes(const rulebase::Rule& rule,
                               const std::vector<std::string>& still_needed) {
  Impl& m = *impl_;
  Stopwatch sw;
  const BaseEntry e = m.MakeEntry(rule);
  CheckResult out;
  out.result = Result::kPass;
  for (int victim = 0; victim < static_cast<int>(m.base.size()); ++victim) {
    const rulebase::Rule& old = m.base[victim].rule;
    const bool shares = std::any_of(old.actions.begin(), old.actions.end(),
                                    [&](int a) { return HasAction(rule, a); });
    if (!shares) continue;
    if (std::find(still_needed.begin(), still_needed.end(), old.name) != still_needed.end()) {
      continue;
    }
    Result verdict = Result::kFail;  // fail = redundant for every action so far
    for (int a : old.actions) {
      const Result r = m.RuleSubsumedFor(e, victim, a, &out);
      if (r == Result::kPass) {
        verdict = Result::kPass;
        break;
      }
      if (r == Result::kUnknown) verdict = Result::kUnknown;
    }
    if (verdict == Result::kUnknown) {
      out.result = Result::kUnknown;
      out.reason = "could not decide whether " + old.name + " becomes redundant";
    }
    if (verdict != Result::kFail) continue;
    // Only rules the new one makes redundant: the old rule was not redundant before.
    bool needed_new = false;
    for (int a : old.actions) {
      if (!HasAction(rule, a)) continue;
      BaseEntry none;  // with_new is false for an action the empty rule does not forbid
      none.rule.name = "";
      none.pos = none.neg = NeedsOf(m.schema, rulebase::Expr{}, true);
      CheckResult scratch;
      if (m.RuleSubsumedFor(none, victim, a, &scratch) != Result::kFail) needed_new = true;
      out.rlimit_used += scratch.rlimit_used;
    }
    if (needed_new) out.rules.push_back(old.name);
  }
  if (!out.rules.empty() && out.result == Result::kPass) {
    out.result = Result::kFail;
    out.reason = "makes redundant: candidates for retirement";
  }
  std::sort(out.rules.begin(), out.rules.end());
  out.ms = sw.Ms();
  return out;
}

DeadlockResult Verifier::Deadlock(const rulebase::Rule& rule) {
  const BaseEntry e = impl_->MakeEntry(rule);
  return impl_->DeadlockQuery(&e);
}

DeadlockResult Verifier::BaseDeadlock() { return impl_->DeadlockQuery(nullptr); }

CheckResult Verifier::RedundantInBase(const std::string& name) {
  Impl& m = *impl_;
  Stopwatch sw;
  CheckResult out;
  int victim = -1;
  for (size_t i = 0; i < m.base.size(); ++i) {
    if (m.base[i].rule.name == name) victim = static_cast<int>(i);
  }
  if (victim < 0) {
    out.reason = "no active rule " + name;
    return out;
  }
  BaseEntry none;  // forbids nothing: the query is the other rules alone
  none.pos = none.neg = NeedsOf(m.schema, rulebase::Expr{}, true);
  out.result = Result::kFail;
  std::set<int> implying;
  for (int a : m.base[victim].rule.actions) {
    std::vector<int> core;
    const Result r = m.RuleSubsumedFor(none, victim, a, &out, &core);
    if (r == Result::kPass) {
      out.result = Result::kPass;
      out.reason.clear();
      break;
    }
    if (r == Result::kUnknown) out.result = Result::kUnknown;
    implying.insert(core.begin(), core.end());
  }
  if (out.result == Result::kFail) {
    for (int i : implying) out.rules.push_back(m.base[i].rule.name);
    std::sort(out.rules.begin(), out.rules.end());
    out.reason = "the other active rules already forbid its actions wherever it fires";
  }
  out.ms = sw.Ms();
  return out;
}

CheckResult Verifier::Incident(const rulebase::Rule& rule, std::span<const double> observation,
                               int action) {
  Stopwatch sw;
  CheckResult out;
  if (action < 0 || action >= impl_->schema.action_count()) {
    out.result = Result::kFail;
    out.reason = "the incident's action index " + std::to_string(action) + " is not an action";
  } else if (!HasAction(rule, action)) {
    out.result = Result::kFail;
    out.reason =
        "the rule does not forbid the incident's action " + impl_->schema.actions()[action];
  } else if (!Fires(rule, observation)) {
    out.result = Result::kFail;
    out.reason = "the rule does not fire on the incident's root-cause observation";
  } else {
    out.result = Result::kPass;
  }
  out.ms = sw.Ms();
  return out;
}

}  // namespace rbs::solver

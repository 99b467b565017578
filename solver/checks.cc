// The checks of rules.md section 4 on top of the solving primitives of verifier.cc.
#include <algorithm>
#include <cstdlib>
#include <cstdio>
#include <set>

#include "rulebase/compiled.h"
#include "rulebase/deadlock.h"
#include "rulebase/eval_exact.h"
#include "rulebase/strata.h"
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

// Keeps the costliest way a multi-part check was answered: z3-fresh, z3-projection, z3, search,
// trivial.
void MergeMethod(std::string* into, const std::string& m) {
  auto rank = [](const std::string& x) {
    return x == "z3-fresh" ? 5 : x == "z3-projection" ? 4 : x == "z3" ? 3 : x == "search" ? 2
           : x == "trivial" ? 1 : 0;
  };
  if (rank(m) > rank(*into)) *into = m;
}

std::uint64_t Salt(const std::string& a, std::uint64_t b) {
  std::uint64_t h = 1469598103934665603ull ^ b;
  for (char c : a) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h;
}

}  // namespace

std::optional<std::vector<double>> Verifier::Impl::Search(const std::vector<Clause>& goal,
                                                          std::uint64_t salt, int effort,
                                                          const rulebase::Rule* start) {
  if (!options.search_first) return std::nullopt;
  SearchOptions so;
  so.seed = options.search_seed ^ salt;
  so.restarts = effort == 0 ? 1 : effort == 1 ? options.search_restarts
                                              : 4 * options.search_restarts;
  so.steps = options.search_steps;
  std::vector<std::vector<double>> starts;
  if (start != nullptr) {
    auto it = fires_at.find(start->name);
    if (it == fires_at.end()) {
      // A state where the start rule fires (a one-clause search, usually a millisecond).
      SearchOptions one = so;
      one.restarts = 2;
      if (auto obs = SearchState(schema, {{{start, true}}}, one)) {
        it = fires_at.emplace(start->name, std::move(*obs)).first;
      }
    }
    if (it != fires_at.end()) starts.push_back(it->second);
  }
  return SearchState(schema, goal, so, starts);
}

std::vector<Clause> Verifier::Impl::ForbidAll(const std::vector<int>& skip) const {
  std::vector<Clause> goal;
  for (int a = 0; a < schema.action_count(); ++a) {
    if (std::find(skip.begin(), skip.end(), a) != skip.end()) continue;
    Clause c;
    for (int i : Members(a)) c.push_back({&base[static_cast<std::size_t>(i)].rule, true});
    goal.push_back(std::move(c));
  }
  return goal;
}

DeadlockWitness Verifier::Impl::WitnessAt(std::vector<double> observation,
                                          const BaseEntry* extra) {
  DeadlockWitness w;
  w.observation = std::move(observation);
  w.exact = true;
  for (int a = 0; a < schema.action_count(); ++a) {
    std::string fired;
    if (extra && HasAction(extra->rule, a) &&
        rulebase::EvaluateExact(extra->rule, schema, w.observation)) {
      fired = extra->rule.name;
    }
    for (int i : Members(a)) {
      if (!fired.empty()) break;
      if (rulebase::EvaluateExact(base[static_cast<std::size_t>(i)].rule, schema, w.observation)) {
        fired = base[static_cast<std::size_t>(i)].rule.name;
      }
    }
    if (fired.empty()) w.exact = false;
    w.fired.push_back(fired);
  }
  return w;
}

CheckResult Verifier::Impl::Satisfiable(const BaseEntry& e, bool positive) {
  Stopwatch sw;
  CheckResult out;
  if (auto obs = Search({{{&e.rule, positive}}}, Salt(e.rule.name, positive ? 1 : 2), 1)) {
    if (positive) fires_at[e.rule.name] = std::move(*obs);  // a start for later searches
    out.result = Result::kPass;
    out.method = "search";
    out.ms = sw.Ms();
    return out;
  }
  out.method = "z3";
  const std::vector<int> world = WorldFor(positive ? e.pos : e.neg, e.order_dependent);
  const z3::expr c = enc.Condition(*e.rule.when, world);
  const z3::expr f = positive ? c : !c;
  if (!scratch) {
    scratch = std::make_unique<z3::solver>(ctx);
    Configure(*scratch, options.rlimit);
  }
  const bool order = world == FullWorld(schema);
  scratch->push();
  scratch->add(enc.Domain(world));
  if (order) scratch->add(enc.SlotOrder(world));
  scratch->add(f);
  z3::check_result r = Run(*scratch, z3::expr_vector(ctx), &out);
  scratch->pop();
  if (r == z3::unknown) {
    r = Fresh({f}, e.nonlinear, world, order, &out);
    out.method = "z3-fresh";
  }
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
    out.method = "trivial";
    return out;
  }
  std::vector<Clause> goal{{{&e.rule, true}}};
  for (int i : members) goal.push_back({{&base[static_cast<std::size_t>(i)].rule, false}});
  if (Search(goal, Salt(e.rule.name, 3 + static_cast<std::uint64_t>(action)), 0, &e.rule) ||
      Search(goal, Salt(e.rule.name, 13 + static_cast<std::uint64_t>(action)), 1, &e.rule)) {
    out.result = Result::kPass;
    out.method = "search";
    return out;
  }
  out.method = "z3";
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
    r = Fresh(fs, nonlinear, as.world, as.world == FullWorld(schema), &out);
    out.method = "z3-fresh";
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
  std::vector<Clause> goal{{{&base[static_cast<std::size_t>(victim)].rule, true}}};
  if (with_new) goal.push_back({{&e.rule, false}});
  for (int i : Members(action)) {
    if (i != victim) goal.push_back({{&base[static_cast<std::size_t>(i)].rule, false}});
  }
  const rulebase::Rule* victim_rule = &base[static_cast<std::size_t>(victim)].rule;
  const std::uint64_t salt = Salt(victim_rule->name + "|" + e.rule.name, action);
  if (Search(goal, salt, 0, victim_rule) || Search(goal, salt + 1, 1, victim_rule)) {
    MergeMethod(&out->method, "search");
    return Result::kPass;
  }
  MergeMethod(&out->method, "z3");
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
  CompactSlots(schema, obs);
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
  const std::vector<int> own = extra ? extra->rule.actions : std::vector<int>{};
  for (int a = 0; a < schema.action_count(); ++a) {
    // An action no rule forbids (other than the new one's) is always allowed.
    if (Members(a).empty() && !(extra && HasAction(extra->rule, a))) {
      out.result = Result::kPass;
      out.method = "trivial";
      out.ms = sw.Ms();
      return res;
    }
  }
  // A concrete new deadlock: the new rule fires, every other action is forbidden by the base,
  // and the base allowed one of the new rule's actions (tried one action at a time).
  const std::string salt = extra ? extra->rule.name : std::string("base");
  std::vector<Clause> goal = ForbidAll(own);
  if (extra) goal.push_back({{&extra->rule, true}});
  // Tiers, cheapest first: a quick and a full search, the proof by projections on the linear
  // abstraction, a long search, then the exact solver.
  auto search = [&](int effort) {
    for (std::size_t k = 0; k < (extra ? own.size() : 1); ++k) {
      std::vector<Clause> g = goal;
      if (extra) {
        for (int i : Members(own[k])) {
          g.push_back({{&base[static_cast<std::size_t>(i)].rule, false}});
        }
      }
      const std::uint64_t seed = Salt(salt, 100 + k + 10 * static_cast<std::uint64_t>(effort));
      if (auto obs = Search(g, seed, effort, extra ? &extra->rule : nullptr)) {
        out.result = Result::kFail;
        out.method = "search";
        out.reason = extra ? "it creates a state where every action is forbidden"
                           : "there is a state where every action is forbidden";
        res.witness = WitnessAt(std::move(*obs), extra);
        return true;
      }
    }
    return false;
  };
  if (search(0) || search(1)) {
    out.ms = sw.Ms();
    return res;
  }
  if (extra && DeadlockProjectedUnsat(*extra, false, &out)) {
    out.result = Result::kPass;
    out.method = "z3-projection";
  } else if (search(2)) {
    out.ms = sw.Ms();
    return res;
  }
  std::optional<z3::model> model;
  std::vector<int> world;
  const z3::check_result r =
      out.result == Result::kPass ? z3::unsat : DeadlockZ3(extra, &out, &model, &world);
  if (r == z3::sat) {
    out.result = Result::kFail;
    res.witness = MakeWitness(*model, world, extra);
    out.reason = extra ? "it creates a state where every action is forbidden"
                       : "there is a state where every action is forbidden";
  } else {
    out.result = r == z3::unsat ? Result::kPass : Result::kUnknown;
  }
  if (extra && out.result != Result::kFail) {
    // Information: states that every action was already forbidden in, where the rule fires.
    std::vector<Clause> old = ForbidAll({});
    old.push_back({{&extra->rule, true}});
    if (auto obs = Search(old, Salt(salt, 200), 1, &extra->rule)) {
      res.existing = WitnessAt(std::move(*obs), extra);
    }
  }
  out.ms = sw.Ms();
  return res;
}

void Verifier::Impl::JudgeResolution(const BaseEntry& extra, DeadlockResult* res) {
  if (res->check.result != Result::kFail || !res->witness) return;
  // The base with the new rule, and the declared choice at the witness.
  std::vector<rulebase::Rule> with;
  with.reserve(base.size() + 1);
  for (const BaseEntry& e : base) with.push_back(e.rule);
  with.push_back(extra.rule);
  const std::uint32_t all = rulebase::AllForbidden(schema);
  auto resolved_at = [&](const std::vector<double>& obs) {
    std::vector<int> fired;
    (void)rulebase::ExactForbidden(with, schema, obs, &fired);
    return rulebase::ChooseInDeadlock(with, fired, all).resolved();
  };
  if (!resolved_at(res->witness->observation)) {
    res->resolution = Result::kFail;
    return;
  }
  // A new deadlock state has one of the new rule's actions, own, allowed by the base, so
  // forbidden by the new rule alone: own's severity there is the new rule's, s. The declared
  // semantics leave such a state unresolved exactly when every action's most severe firing rule
  // has severity s (a tie: no rule above s fires, and each action has a firing rule of
  // severity s), or when every action has a firing rule of severity kUnresolvedSeverity or
  // more (then s is too). Each case, per own action, is a conjunction of rule literals.
  const int s = extra.rule.severity;
  const int actions = schema.action_count();
  // A case: some rule of each `any` fires, no rule of `none` does.
  struct Case {
    std::vector<std::vector<const BaseEntry*>> any;
    std::vector<const BaseEntry*> none;
  };
  std::vector<Case> cases;
  for (int own : extra.rule.actions) {
    for (int kind = 0; kind < 2; ++kind) {
      if (kind == 1 && s < rulebase::kUnresolvedSeverity) continue;
      Case c;
      c.any.push_back({&extra});
      for (int i : Members(own)) c.none.push_back(&base[static_cast<std::size_t>(i)]);
      bool possible = true;
      for (int a = 0; a < actions && possible; ++a) {
        if (HasAction(extra.rule, a)) continue;  // the new rule (severity s) forbids it
        std::vector<const BaseEntry*> p;
        for (int i : Members(a)) {
          const BaseEntry& e = base[static_cast<std::size_t>(i)];
          const bool counts = kind == 0 ? e.rule.severity == s
                                        : e.rule.severity >= rulebase::kUnresolvedSeverity;
          if (counts) p.push_back(&e);
        }
        possible = !p.empty();
        c.any.push_back(std::move(p));
      }
      if (!possible) continue;
      if (kind == 0) {
        for (const BaseEntry& e : base) {
          if (e.rule.severity > s) c.none.push_back(&e);
        }
      }
      cases.push_back(std::move(c));
    }
  }
  // The search's goal of a case: one clause per `any`, one negative literal per `none`.
  auto goal_of = [](const Case& c) {
    std::vector<Clause> goal;
    for (const auto& any : c.any) {
      Clause clause;
      for (const BaseEntry* e : any) clause.push_back({&e->rule, true});
      goal.push_back(std::move(clause));
    }
    for (const BaseEntry* e : c.none) goal.push_back({{&e->rule, false}});
    return goal;
  };
  if (cases.empty()) {
    res->resolution = Result::kPass;
    return;
  }
  // A concrete unresolved state first (it becomes the witness), then the exact solver.
  for (int effort = 0; effort < 2; ++effort) {
    for (std::size_t k = 0; k < cases.size(); ++k) {
      const std::uint64_t seed =
          Salt(extra.rule.name, 300 + k + 10 * static_cast<std::uint64_t>(effort));
      if (auto obs = Search(goal_of(cases[k]), seed, effort, &extra.rule)) {
        if (!resolved_at(*obs)) {
          res->witness = WitnessAt(std::move(*obs), &extra);
          res->resolution = Result::kFail;
          return;
        }
      }
    }
  }
  // The world: one firing rule per action at most, each with its witnesses; conditions with
  // an effective universal or read by slot offset are not monotone in the present slots, so
  // they get every slot.
  SlotNeeds most = NeedsOf(schema, rulebase::Expr{}, true);
  SlotNeeds negs = NeedsOf(schema, rulebase::Expr{}, true);
  bool full = false, nonlinear = extra.nonlinear;
  auto take = [&](const BaseEntry& e) {
    most.Max(e.pos);
    negs.Max(e.neg);
    nonlinear = nonlinear || e.nonlinear;
    full = full || e.order_dependent ||
           std::any_of(e.pos.universal.begin(), e.pos.universal.end(), [](bool u) { return u; }) ||
           std::any_of(e.neg.universal.begin(), e.neg.universal.end(), [](bool u) { return u; });
  };
  for (const BaseEntry& e : base) take(e);
  take(extra);
  for (auto& c : most.count) c *= actions;
  most.Add(negs);
  const std::vector<int> world = full ? FullWorld(schema) : WorldFor(most, false);
  bool undecided = false;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    std::vector<z3::expr> fs;
    for (const auto& clause : cases[k].any) {
      z3::expr_vector any(ctx);
      for (const BaseEntry* e : clause) any.push_back(enc.Condition(*e->rule.when, world));
      fs.push_back(z3::mk_or(any));
    }
    for (const BaseEntry* e : cases[k].none) fs.push_back(!enc.Condition(*e->rule.when, world));
    CheckResult scratch;
    std::optional<z3::model> model;
    const z3::check_result r = Fresh(fs, nonlinear, world, !full, &scratch, &model);
    res->check.rlimit_used += scratch.rlimit_used;
    if (r == z3::sat && model) {
      const std::vector<double> obs = ObservationFromModel(*model, world);
      if (!resolved_at(obs)) {
        res->witness = WitnessAt(obs, &extra);
        res->resolution = Result::kFail;
        return;
      }
      undecided = true;  // a model the doubles do not confirm
    } else if (r != z3::unsat) {
      undecided = true;
    }
  }
  res->resolution = undecided ? Result::kUnknown : Result::kPass;
}

z3::check_result Verifier::Impl::ProveUnsat(const std::vector<const BaseEntry*>& any_of,
                                            const std::vector<const BaseEntry*>& none_of,
                                            const std::vector<int>& world, bool nonlinear,
                                            bool exact, std::uint64_t rlimit,
                                            CheckResult* out) {
  auto formulas = [&]() {
    z3::expr_vector any(ctx);
    for (const BaseEntry* e : any_of) any.push_back(enc.Condition(*e->rule.when, world));
    std::vector<z3::expr> fs{z3::mk_or(any)};
    for (const BaseEntry* e : none_of) fs.push_back(!enc.Condition(*e->rule.when, world));
    return fs;
  };
  z3::params p(ctx);
  p.set("rlimit", static_cast<unsigned>(std::min<std::uint64_t>(rlimit, ~0u)));
  if (options.timeout_ms > 0) p.set("timeout", options.timeout_ms);
  if (exact) {
    const std::vector<z3::expr> fs = formulas();
    z3::solver x = nonlinear ? z3::solver(ctx, "QF_NRA") : z3::solver(ctx);
    x.set(p);
    x.add(enc.Domain(world));
    for (const auto& f : fs) x.add(f);
    return x.check();
  }
  // The linear abstraction of the feature products: its "unsat" is a proof.
  enc.SetAbstractProducts(true);
  std::vector<z3::expr> fs = formulas();
  enc.SetAbstractProducts(false);
  z3::solver s(ctx);
  s.set(p);
  s.add(enc.Domain(world, true));
  s.add(enc.AbstractionBounds());
  for (const auto& f : fs) s.add(f);
  const z3::check_result r = s.check();
  const z3::stats st = s.statistics();
  for (unsigned k = 0; k < st.size(); ++k) {
    if (st.key(k) == "rlimit count") out->rlimit_used += st.is_uint(k) ? st.uint_value(k) : 0;
  }
  return r;
}

bool Verifier::Impl::DeadlockProjectedUnsat(const BaseEntry& extra, bool exact,
                                            CheckResult* out) {
  auto monotone = [&](const BaseEntry& e) {
    return std::none_of(e.pos.universal.begin(), e.pos.universal.end(), [](bool u) { return u; }) &&
           !e.order_dependent;
  };
  if (!monotone(extra)) return false;
  for (const auto& e : base) {
    if (!monotone(e)) return false;
  }
  for (int a : extra.rule.actions) {
    const std::vector<int> negatives = Members(a);
    std::vector<std::vector<const BaseEntry*>> clauses{{&extra}};
    for (int b = 0; b < schema.action_count(); ++b) {
      if (HasAction(extra.rule, b)) continue;
      clauses.emplace_back();
      for (int i : Members(b)) clauses.back().push_back(&base[static_cast<std::size_t>(i)]);
    }
    std::vector<const BaseEntry*> negs;
    for (int i : negatives) negs.push_back(&base[static_cast<std::size_t>(i)]);
    bool proven = false;
    // The abstraction of every clause, first on a fifth of its budget (a proof is usually
    // quick, a spurious model slow), or the exact formulas.
    for (int pass = exact ? 2 : 0; pass < (exact ? 3 : 2) && !proven; ++pass) {
      for (const auto& clause : clauses) {
        SlotNeeds need = NeedsOf(schema, rulebase::Expr{}, true);
        bool nonlinear = false;
        for (const BaseEntry* e : clause) {
          need.Max(e->pos);
          nonlinear = nonlinear || e->nonlinear;
        }
        for (const BaseEntry* e : negs) nonlinear = nonlinear || e->nonlinear;
        const std::uint64_t budget =
            pass == 0 ? options.abstraction_rlimit / 5 : pass == 1 ? options.abstraction_rlimit
                                                                   : options.proof_rlimit;
        if (ProveUnsat(clause, negs, need.World(schema), nonlinear, pass == 2, budget, out) ==
            z3::unsat) {
          proven = true;
          break;
        }
      }
    }
    if (!proven) return false;
  }
  out->reason.clear();
  return true;
}

z3::check_result Verifier::Impl::DeadlockZ3(const BaseEntry* extra, CheckResult* out,
                                            std::optional<z3::model>* model,
                                            std::vector<int>* world) {
  if (extra && DeadlockProjectedUnsat(*extra, true, out)) {
    out->method = "z3-projection";
    return z3::unsat;
  }
  out->method = "z3";
  std::vector<std::vector<int>> members(schema.action_count());
  for (int a = 0; a < schema.action_count(); ++a) members[a] = Members(a);
  DeadlockSolver& d = DeadlockFor(LayoutFor(extra));
  *world = d.layout.world;
  const int extra_block = schema.action_count();
  bool nonlinear = extra && extra->nonlinear;
  // The new rule's actions: some of them allowed by the base (over every slot of the world).
  std::optional<z3::expr> was_allowed;
  if (extra) {
    z3::expr_vector any(ctx);
    for (int a : extra->rule.actions) {
      z3::expr_vector none(ctx);
      for (int i : members[a]) none.push_back(!enc.Condition(*base[i].rule.when, d.layout.world));
      any.push_back(z3::mk_and(none));
    }
    was_allowed = z3::mk_or(any);
  }
  std::vector<z3::expr> fs;
  if (extra) fs.push_back(DeadlockCondition(*extra, d.layout, extra_block));
  if (was_allowed) fs.push_back(*was_allowed);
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
  z3::check_result r = Run(*d.solver, z3::expr_vector(ctx), out);
  if (r == z3::sat) *model = d.solver->get_model();
  d.solver->pop();
  if (r == z3::unknown) {
    // The fresh solver sees the rule bodies themselves instead of the fire literals.
    std::vector<z3::expr> direct;
    if (extra) direct.push_back(DeadlockCondition(*extra, d.layout, extra_block));
    if (was_allowed) direct.push_back(*was_allowed);
    for (int a = 0; a < schema.action_count(); ++a) {
      if (extra && HasAction(extra->rule, a)) continue;
      z3::expr_vector any(ctx);
      for (int i : members[a]) any.push_back(DeadlockCondition(base[i], d.layout, a));
      direct.push_back(z3::mk_or(any));
    }
    r = Fresh(direct, nonlinear, d.layout.world, !d.layout.pinned, out, model);
    out->method = "z3-fresh";
  }
  return r;
}

// ---- Verifier (public checks) ----

// Chained rules (rulebase/strata.h): each public check works on the candidate flattened within
// the base plus itself. That is exact for vacuous, tautology, redundant and incident: a
// candidate never tests its own actions, and when it is redundant for every action it changes
// no decision at all. Subsumes and deadlock ask about the base with the candidate added; when
// chained base rules test one of the candidate's actions, their meaning changes with it, so
// those two checks run on a verifier over the flattened base-plus-candidate instead.

CheckResult Verifier::Vacuous(const rulebase::Rule& rule) {
  return impl_->Satisfiable(impl_->MakeEntry(impl_->Flat(rule)), true);
}

CheckResult Verifier::Tautology(const rulebase::Rule& rule) {
  return impl_->Satisfiable(impl_->MakeEntry(impl_->Flat(rule)), false);
}

CheckResult Verifier::Redundant(const rulebase::Rule& rule) {
  Impl& m = *impl_;
  Stopwatch sw;
  const BaseEntry e = m.MakeEntry(m.Flat(rule));
  CheckResult out;
  out.result = Result::kFail;
  std::set<int> implying;
  for (int a : rule.actions) {
    std::vector<int> core;
    const CheckResult part = m.RedundantFor(e, a, &core);
    MergeMethod(&out.method, part.method);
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
  if (m.Affects(rule)) {
    // The base as it would be with the candidate: chained rules see its actions.
    std::vector<rulebase::Rule> with = m.originals;
    with.push_back(rule);
    std::vector<rulebase::Rule> flat = rulebase::FlattenRules(with);
    const rulebase::Rule candidate = flat.back();
    flat.pop_back();
    return m.WithFlatBase(flat)->Subsumes(candidate, still_needed);
  }
  Stopwatch sw;
  const BaseEntry e = m.MakeEntry(m.Flat(rule));
  CheckResult out;
  out.result = Result::kPass;
  for (int victim = 0; victim < static_cast<int>(m.base.size()); ++victim) {
    const rulebase::Rule& old = m.base[victim].rule;
    const bool shares = std::any_of(old.actions.begin(), old.actions.end(),
                                    [&](int a) { return HasAction(rule, a); });
    if (!shares) continue;
    // A rule that chained rules test cannot be judged on the flattened entries (they contain
    // its own condition): it is not proposed for retirement.
    if (m.Affects(m.originals[static_cast<std::size_t>(victim)])) continue;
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
  if (out.method.empty()) out.method = "trivial";
  std::sort(out.rules.begin(), out.rules.end());
  out.ms = sw.Ms();
  return out;
}

DeadlockResult Verifier::Deadlock(const rulebase::Rule& rule) {
  Impl& m = *impl_;
  if (!m.Affects(rule)) {
    const BaseEntry e = m.MakeEntry(m.Flat(rule));
    DeadlockResult res = m.DeadlockQuery(&e);
    const Stopwatch sw;
    m.JudgeResolution(e, &res);
    res.check.ms += sw.Ms();
    return res;
  }
  // Chained base rules test the candidate's actions, so their flattened entries change with it.
  // Where the candidate does not fire, forbidden(a) is unchanged for each of its actions a, and
  // so is every decision: a new deadlock state has the candidate firing. Look for a deadlock
  // state of the base with the candidate, then judge it exactly against the base without it.
  Stopwatch sw;
  std::vector<rulebase::Rule> with = m.originals;
  with.push_back(rule);
  const std::vector<rulebase::Rule> flat = rulebase::FlattenRules(with);
  DeadlockResult r = m.WithFlatBase(flat)->BaseDeadlock();
  DeadlockResult out;
  out.check = r.check;
  out.check.ms = sw.Ms();
  if (r.check.result != Result::kFail || !r.witness) {
    out.check.result = r.check.result == Result::kFail ? Result::kUnknown : r.check.result;
    return out;
  }
  const std::vector<double>& w = r.witness->observation;
  const bool fires = rulebase::EvaluateConditionExact(*flat.back().when, flat.back().var_count,
                                                      m.schema, w);
  const std::uint32_t before = rulebase::ExactForbidden(m.originals, m.schema, w);
  const bool was_deadlock = before == rulebase::AllForbidden(m.schema);
  if (fires && !was_deadlock) {
    out.check.result = Result::kFail;
    out.witness = r.witness;
    return out;
  }
  // The state found was a deadlock before: information, but it does not show that no new one
  // exists, which this path cannot separate (the chained rules change with the candidate).
  out.existing = r.witness;
  out.check.result = Result::kUnknown;
  out.check.reason =
      "chained rules test an action of this rule, and the base already has a deadlock state; "
      "the verifier could not separate new deadlock states from existing ones";
  return out;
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
  if (m.Affects(m.originals[static_cast<std::size_t>(victim)])) {
    // Chained rules test its actions: judge it against the others flattened without it.
    std::vector<rulebase::Rule> others = m.originals;
    const rulebase::Rule self = others[static_cast<std::size_t>(victim)];
    others.erase(others.begin() + victim);
    const rulebase::Rule flat_self = rulebase::FlattenAgainst(self, others);
    CheckResult r = m.WithFlatBase(rulebase::FlattenRules(others))->Redundant(flat_self);
    r.ms = sw.Ms();
    if (r.result == Result::kFail) {
      r.reason = "the other active rules already forbid its actions wherever it fires";
    }
    return r;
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

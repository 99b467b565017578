// Verifier: base management, solver construction and the solving primitives. The checks
// themselves are in checks.cc.
#include <algorithm>
#include <cstdlib>
#include <stdexcept>

#include "rulebase/strata.h"
#include "solver/verifier_impl.h"
#include "solver/z3_info.h"

namespace rbs::solver {

const char* ResultName(Result result) {
  switch (result) {
    case Result::kPass:
      return "pass";
    case Result::kFail:
      return "fail";
    case Result::kUnknown:
      return "unknown";
    case Result::kSkipped:
      return "skipped";
  }
  return "?";
}

Verifier::Impl::Impl(rulebase::Schema s, VerifierOptions o)
    : schema(std::move(s)), options(o), enc(ctx, schema) {
  actions.resize(schema.action_count());
}

BaseEntry Verifier::Impl::MakeEntry(const rulebase::Rule& rule) const {
  if (!rule.when) throw std::invalid_argument("rule " + rule.name + " has no condition");
  BaseEntry e;
  e.rule = rule;
  e.pos = NeedsOf(schema, *rule.when, true);
  e.neg = NeedsOf(schema, *rule.when, false);
  e.nonlinear = IsNonlinear(*rule.when);
  e.order_dependent = ReadsSlotByOffset(schema, *rule.when);
  for (int a : rule.actions) {
    if (a < 0 || a >= schema.action_count()) {
      throw std::invalid_argument("rule " + rule.name + " has action index " + std::to_string(a) +
                                  ", the schema has " + std::to_string(schema.action_count()));
    }
  }
  return e;
}

void Verifier::Impl::Invalidate() {
  for (auto& a : actions) a.reset();
  deadlock.reset();
}

std::vector<int> Verifier::Impl::Members(int action) const {
  std::vector<int> out;
  for (size_t i = 0; i < base.size(); ++i) {
    const auto& acts = base[i].rule.actions;
    if (std::find(acts.begin(), acts.end(), action) != acts.end()) out.push_back(int(i));
  }
  return out;
}

std::vector<int> Verifier::Impl::WorldFor(const SlotNeeds& needs, bool order_dependent) const {
  if (!options.symmetry_reduction || order_dependent) return FullWorld(schema);
  return needs.World(schema);
}

bool Verifier::Impl::Covers(const std::vector<int>& have, const std::vector<int>& need) {
  for (size_t i = 0; i < need.size(); ++i) {
    if (have[i] < need[i]) return false;
  }
  return true;
}

void Verifier::Impl::Configure(z3::solver& s, std::uint64_t rlimit) const {
  z3::params p(const_cast<z3::context&>(ctx));
  p.set("unsat_core", true);
  // We escalate to a fresh nonlinear solver ourselves; Z3's internal fallback runs unbounded.
  p.set("solver2_unknown", 0u);
  if (rlimit > 0) p.set("rlimit", static_cast<unsigned>(std::min<std::uint64_t>(rlimit, ~0u)));
  if (options.timeout_ms > 0) p.set("timeout", options.timeout_ms);
  s.set(p);
}

ActionSolver& Verifier::Impl::ActionFor(int action, const std::vector<int>& need) {
  std::optional<ActionSolver>& slot = actions.at(action);
  if (slot && Covers(slot->world, need)) return *slot;
  std::vector<int> world = need;
  if (slot) {
    for (size_t i = 0; i < world.size(); ++i) world[i] = std::max(world[i], slot->world[i]);
  }
  ActionSolver as;
  as.solver = std::make_unique<z3::solver>(ctx);
  Configure(*as.solver, options.rlimit);
  as.world = world;
  as.solver->add(enc.Domain(world));
  if (world == FullWorld(schema)) as.solver->add(enc.SlotOrder(world));
  for (int i : Members(action)) {
    const z3::expr p = ctx.bool_const(("p!" + std::to_string(i)).c_str());
    as.solver->add(z3::implies(p, !enc.Condition(*base[i].rule.when, world)));
    as.members.push_back(i);
    as.guards.push_back(p);
  }
  slot = std::move(as);
  return *slot;
}

DeadlockLayout Verifier::Impl::LayoutFor(const BaseEntry* extra) const {
  // A deadlock needs one firing rule per action: at most action_count x the largest need.
  SlotNeeds most = NeedsOf(schema, rulebase::Expr{}, true);
  bool order_dependent = false;
  auto take = [&](const BaseEntry& e) {
    most.Max(e.pos);
    order_dependent = order_dependent || e.order_dependent;
  };
  for (const auto& e : base) take(e);
  if (extra) take(*extra);
  const int blocks = schema.action_count() + 1;
  DeadlockLayout layout;
  layout.pinned = options.symmetry_reduction && !order_dependent;
  for (size_t r = 0; r < schema.rows().size(); ++r) {
    const auto& row = schema.rows()[r];
    if (!row.quantifiable) continue;
    if (most.universal[r] || most.unbounded[r] || most.count[r] * blocks > row.slots) {
      layout.pinned = false;
    }
  }
  if (layout.pinned) {
    layout.block = most.World(schema);
    layout.world = layout.block;
    for (size_t r = 0; r < schema.rows().size(); ++r) {
      if (schema.rows()[r].quantifiable) layout.world[r] *= blocks;
    }
    return layout;
  }
  for (auto& c : most.count) c *= schema.action_count();
  layout.world = WorldFor(most, order_dependent);
  return layout;
}

z3::expr Verifier::Impl::DeadlockCondition(const BaseEntry& e, const DeadlockLayout& layout,
                                           int block) {
  if (!layout.pinned) return enc.Condition(*e.rule.when, layout.world);
  std::vector<int> begin(schema.rows().size(), 0);
  for (size_t r = 0; r < schema.rows().size(); ++r) {
    if (schema.rows()[r].quantifiable) begin[r] = block * layout.block[r];
  }
  return enc.Condition(*e.rule.when, layout.block, begin);
}

void Verifier::Impl::AddToDeadlock(DeadlockSolver& d, int index) {
  const BaseEntry& e = base[index];
  std::vector<z3::expr> lits(schema.action_count(), ctx.bool_val(false));
  std::optional<z3::expr> shared;
  for (int a : e.rule.actions) {
    if (!d.layout.pinned && shared) {
      lits[a] = *shared;
      continue;
    }
    std::string name = "d!";
    name += std::to_string(index) + "!" + std::to_string(a);
    const z3::expr lit = ctx.bool_const(name.c_str());
    d.solver->add(z3::implies(lit, DeadlockCondition(e, d.layout, a)));
    lits[a] = lit;
    shared = lit;
  }
  d.fire.push_back(std::move(lits));
}

DeadlockSolver& Verifier::Impl::DeadlockFor(const DeadlockLayout& layout) {
  if (deadlock && deadlock->layout == layout) return *deadlock;
  deadlock.reset();
  DeadlockSolver d;
  d.solver = std::make_unique<z3::solver>(ctx);
  Configure(*d.solver, options.rlimit);
  d.layout = layout;
  d.solver->add(enc.Domain(layout.world));
  if (!layout.pinned) d.solver->add(enc.SlotOrder(layout.world));
  deadlock = std::move(d);
  for (size_t i = 0; i < base.size(); ++i) AddToDeadlock(*deadlock, static_cast<int>(i));
  return *deadlock;
}

namespace {

std::uint64_t RlimitCount(const z3::solver& s) {
  const z3::stats st = s.statistics();
  for (unsigned k = 0; k < st.size(); ++k) {
    if (st.key(k) == "rlimit count") {
      return st.is_uint(k) ? st.uint_value(k) : static_cast<std::uint64_t>(st.double_value(k));
    }
  }
  return 0;
}

}  // namespace

z3::check_result Verifier::Impl::Run(z3::solver& s, const z3::expr_vector& assumptions,
                                     CheckResult* out) {
  const std::uint64_t before = RlimitCount(s);
  const z3::check_result r = s.check(assumptions);
  const std::uint64_t after = RlimitCount(s);
  if (after > before) out->rlimit_used += after - before;
  if (r == z3::unknown) out->reason = "incremental solver: " + s.reason_unknown();
  return r;
}

z3::check_result Verifier::Impl::Fresh(const std::vector<z3::expr>& formulas, bool nonlinear,
                                       const std::vector<int>& world, bool slot_order,
                                       CheckResult* out, std::optional<z3::model>* model) {
  if (options.fallback_rlimit == 0) return z3::unknown;
  out->fallback_used = true;
  z3::solver s = nonlinear ? z3::solver(ctx, "QF_NRA") : z3::solver(ctx);
  z3::params p(ctx);
  p.set("rlimit", static_cast<unsigned>(std::min<std::uint64_t>(options.fallback_rlimit, ~0u)));
  if (options.timeout_ms > 0) p.set("timeout", options.timeout_ms);
  s.set(p);
  s.add(enc.Domain(world));
  if (slot_order) s.add(enc.SlotOrder(world));
  for (const auto& f : formulas) s.add(f);
  const z3::check_result r = s.check();
  const std::uint64_t used = RlimitCount(s);
  out->rlimit_used += used;
  if (r == z3::unknown) {
    out->reason += std::string(out->reason.empty() ? "" : "; ") +
                   (nonlinear ? "fresh nonlinear solver: " : "fresh solver: ") + s.reason_unknown();
  } else {
    out->reason.clear();
    if (r == z3::sat && model) *model = s.get_model();
  }
  return r;
}

int Verifier::Impl::GuardIndex(const z3::expr& literal) const {
  const std::string name = literal.decl().name().str();
  return std::atoi(name.c_str() + 2);  // "p!<index>"
}

std::vector<int> Verifier::Impl::ShrinkCore(z3::solver& s, const ActionSolver& as,
                                            z3::expr_vector core, CheckResult* out) {
  (void)as;
  if (static_cast<int>(core.size()) > options.core_shrink_above) {
    // Deletion: drop one literal; if still unsat, keep the (possibly smaller) new core.
    for (unsigned i = 0; i < core.size();) {
      z3::expr_vector rest(ctx);
      for (unsigned j = 0; j < core.size(); ++j) {
        if (j != i) rest.push_back(core[j]);
      }
      CheckResult scratch_out;
      if (Run(s, rest, &scratch_out) == z3::unsat) {
        core = s.unsat_core();
        i = 0;
        if (static_cast<int>(core.size()) <= 1) break;
      } else {
        ++i;
      }
      out->rlimit_used += scratch_out.rlimit_used;
    }
  }
  std::vector<int> rules;
  for (unsigned i = 0; i < core.size(); ++i) rules.push_back(GuardIndex(core[i]));
  std::sort(rules.begin(), rules.end());
  return rules;
}

std::vector<z3::expr> Verifier::Impl::GroundValues(std::span<const double> observation) {
  if (static_cast<int>(observation.size()) != schema.size()) {
    throw std::invalid_argument("observation has " + std::to_string(observation.size()) +
                                " features, the schema " + std::to_string(schema.size()));
  }
  std::vector<z3::expr> values;
  values.reserve(observation.size());
  for (double v : observation) values.push_back(ctx.real_val(ExactDecimal(v).c_str()));
  return values;
}

bool Verifier::Impl::FiresExact(const rulebase::Expr& when, const std::vector<z3::expr>& values) {
  return enc.EvaluateGround(when, values);
}

// ---- Verifier (public) ----

Verifier::Verifier(rulebase::Schema schema, VerifierOptions options)
    : impl_(std::make_unique<Impl>(std::move(schema), options)) {}

Verifier::~Verifier() = default;

void Verifier::Impl::SetFlatBase(const std::vector<rulebase::Rule>& flat) {
  std::vector<BaseEntry> entries;
  entries.reserve(flat.size());
  for (const auto& r : flat) entries.push_back(MakeEntry(r));
  base = std::move(entries);
  Invalidate();
}

rulebase::Rule Verifier::Impl::Flat(const rulebase::Rule& rule) const {
  return rulebase::FlattenAgainst(rule, originals);
}

bool Verifier::Impl::Affects(const rulebase::Rule& rule) const {
  return rulebase::AnyTests(originals, rulebase::ActionMask(rule));
}

std::unique_ptr<Verifier> Verifier::Impl::WithFlatBase(
    const std::vector<rulebase::Rule>& flat) const {
  auto v = std::make_unique<Verifier>(schema, options);
  v->impl_->originals = flat;  // already flat: flattening them again is the identity
  v->impl_->SetFlatBase(flat);
  return v;
}

void Verifier::SetBase(std::vector<rulebase::Rule> rules) {
  std::vector<rulebase::Rule> flat = rulebase::FlattenRules(rules);
  impl_->originals = std::move(rules);
  impl_->SetFlatBase(flat);
}

void Verifier::AddRule(const rulebase::Rule& rule) {
  Impl& m = *impl_;
  if (m.Affects(rule)) {
    // Chained base rules test an action of the new rule: their flattened conditions change.
    std::vector<rulebase::Rule> next = m.originals;
    next.push_back(rule);
    SetBase(std::move(next));
    return;
  }
  BaseEntry e = m.MakeEntry(m.Flat(rule));
  m.originals.push_back(rule);
  const int index = static_cast<int>(m.base.size());
  m.base.push_back(std::move(e));
  const BaseEntry& added = m.base.back();
  // Extend the built solvers incrementally when their worlds still suffice.
  for (int a : added.rule.actions) {
    std::optional<ActionSolver>& as = m.actions[a];
    if (!as) continue;
    const std::vector<int> need = m.WorldFor(added.neg, added.order_dependent);
    if (!Impl::Covers(as->world, need)) {
      as.reset();
      continue;
    }
    const z3::expr p = m.ctx.bool_const(("p!" + std::to_string(index)).c_str());
    as->solver->add(z3::implies(p, !m.enc.Condition(*added.rule.when, as->world)));
    as->members.push_back(index);
    as->guards.push_back(p);
  }
  if (m.deadlock) {
    if (!(m.deadlock->layout == m.LayoutFor(nullptr))) {
      m.deadlock.reset();
    } else {
      m.AddToDeadlock(*m.deadlock, index);
    }
  }
}

void Verifier::RetireRule(const std::string& name) {
  Impl& m = *impl_;
  const auto it = std::find_if(m.originals.begin(), m.originals.end(),
                               [&](const rulebase::Rule& r) { return r.name == name; });
  if (it == m.originals.end()) return;
  const rulebase::Rule retired = *it;
  m.originals.erase(it);
  if (m.Affects(retired)) {
    SetBase(std::move(m.originals));
    return;
  }
  auto& b = m.base;
  const auto e =
      std::find_if(b.begin(), b.end(), [&](const BaseEntry& x) { return x.rule.name == name; });
  if (e != b.end()) b.erase(e);
  m.Invalidate();  // literal names are base indices: rebuild lazily
}

Limits Verifier::limits() const {
  Limits l;
  l.z3_version = Z3Version();
  l.rlimit = impl_->options.rlimit;
  l.fallback_rlimit = impl_->options.fallback_rlimit;
  l.timeout_ms = impl_->options.timeout_ms;
  l.symmetry_reduction = impl_->options.symmetry_reduction;
  return l;
}

bool Verifier::Fires(const rulebase::Rule& rule, std::span<const double> observation) {
  const rulebase::Rule flat = impl_->Flat(rule);
  return impl_->FiresExact(*flat.when, impl_->GroundValues(observation));
}

const rulebase::Schema& Verifier::schema() const { return impl_->schema; }

}  // namespace rbs::solver

#include "solver/random_rules.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <vector>

namespace rbs::solver {

double UniformDouble(std::mt19937_64& rng, double lo, double hi) {
  const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}

namespace {

int UniformInt(std::mt19937_64& rng, int n) { return static_cast<int>(rng() % std::uint64_t(n)); }

std::string Number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  std::string s(b);
  return s == "-0.0" ? "0" : s;
}

struct Fields {
  std::vector<const rulebase::FieldSpec*> real;
};

Fields RealFields(const rulebase::Schema& schema, const std::string& row_name) {
  const int row = schema.RowIndex(row_name);
  if (row < 0) throw std::invalid_argument("random rules: the schema has no row " + row_name);
  Fields f;
  for (const auto& field : schema.rows()[row].fields) {
    if (field.type == rulebase::FeatureType::kReal) f.real.push_back(&field);
  }
  if (f.real.empty()) throw std::invalid_argument("random rules: no real field in " + row_name);
  return f;
}

// `var.field OP c` with c inside the field's range (kept away from the ends).
std::string Atom(std::mt19937_64& rng, const std::string& var, const rulebase::FieldSpec& f) {
  const double span = f.hi - f.lo;
  const double c = UniformDouble(rng, f.lo + 0.1 * span, f.hi - 0.1 * span);
  switch (UniformInt(rng, 3)) {
    case 0:
      return var + "." + f.name + " < " + Number(c);
    case 1:
      return var + "." + f.name + " > " + Number(c);
    default:
      return "abs(" + var + "." + f.name + ") < " + Number(std::fabs(c) + 0.05 * span);
  }
}

std::string Body(const rulebase::Schema& schema, std::mt19937_64& rng, const std::string& var,
                 const Fields& g, const Fields& e, const RandomRuleOptions& o,
                 const std::string& record) {
  (void)schema;
  std::vector<std::string> atoms;
  const int n = 1 + UniformInt(rng, o.max_atoms);
  for (int i = 0; i < n; ++i)
    atoms.push_back(Atom(rng, var, *g.real[UniformInt(rng, int(g.real.size()))]));
  if (UniformInt(rng, 2) == 0) {
    atoms.push_back(Atom(rng, record, *e.real[UniformInt(rng, int(e.real.size()))]));
  }
  if (UniformDouble(rng, 0, 1) < o.quadratic_probability) {
    const auto& a = *g.real[UniformInt(rng, int(g.real.size()))];
    const auto& b = *e.real[UniformInt(rng, int(e.real.size()))];
    const double c = UniformDouble(rng, 0.05, 0.5) * std::fabs(a.hi * b.hi);
    atoms.push_back(var + "." + a.name + " * " + record + "." + b.name + " < " + Number(c));
  }
  std::string s;
  for (const auto& a : atoms) s += (s.empty() ? "" : " and ") + a;
  return s;
}

}  // namespace

std::string RandomRuleText(const rulebase::Schema& schema, const std::string& name,
                           std::mt19937_64& rng, const RandomRuleOptions& o) {
  const Fields g = RealFields(schema, o.group);
  const Fields e = RealFields(schema, o.record);
  const std::string action = schema.actions()[UniformInt(rng, schema.action_count())];
  std::string when = "exists v in " + o.group + ": " + Body(schema, rng, "v", g, e, o, o.record);
  if (UniformDouble(rng, 0, 1) < o.two_vehicle_probability) {
    const auto& f = *g.real[UniformInt(rng, int(g.real.size()))];
    const double c = UniformDouble(rng, 0.0, 0.3) * (f.hi - f.lo);
    when = "exists v in " + o.group + ": exists w in " + o.group + ": (" +
           Body(schema, rng, "v", g, e, o, o.record) + ") and w." + f.name + " - v." + f.name +
           " > " + Number(c);
  }
  if (UniformDouble(rng, 0, 1) < o.forall_probability) {
    const auto& f = *g.real[UniformInt(rng, int(g.real.size()))];
    const double span = f.hi - f.lo;
    when = "(" + when + ") and (forall u in " + o.group + ": abs(u." + f.name + ") > " +
           Number(UniformDouble(rng, 0.0, 0.2) * span) + ")";
  }
  return "rule " + name + ": forbid " + action + " when " + when + "\n";
}

}  // namespace rbs::solver

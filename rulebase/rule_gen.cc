#include "rulebase/rule_gen.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rbs::rulebase {

double UniformDouble(std::mt19937_64& rng, double lo, double hi) {
  const double u = static_cast<double>(rng() >> 11) * 0x1.0p-53;
  return lo + (hi - lo) * u;
}

namespace {

int UniformInt(std::mt19937_64& rng, int n) {  // [0, n)
  return static_cast<int>(rng() % static_cast<std::uint64_t>(n));
}

bool Chance(std::mt19937_64& rng, double p) { return UniformDouble(rng, 0, 1) < p; }

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", std::fabs(v));
  std::string s = buf;
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  return s;
}

// A constant term "K" or "(-K)" so the text stays in the grammar.
std::string Const(double v) { return v < 0 ? "(-" + Num(v) + ")" : Num(v); }

class Generator {
 public:
  Generator(const Schema& s, const RuleGenOptions& o) : s_(s), o_(o), rng_(o.seed) {
    // The group with the most slots (and a real field) carries the slot atoms.
    for (int r = 0; r < static_cast<int>(s.rows().size()); ++r) {
      const RowSpec& row = s.rows()[static_cast<std::size_t>(r)];
      bool has_real = false;
      for (const FieldSpec& f : row.fields) has_real = has_real || f.type == FeatureType::kReal;
      if (row.quantifiable && has_real &&
          (group_ < 0 || row.slots > s.rows()[static_cast<std::size_t>(group_)].slots)) {
        group_ = r;
      }
    }
    if (group_ >= 0) {
      for (const FieldSpec& f : s.rows()[static_cast<std::size_t>(group_)].fields) {
        if (f.type == FeatureType::kReal) slot_fields_.push_back(&f);
      }
    }
    for (int r = 0; r < static_cast<int>(s.rows().size()); ++r) {
      const RowSpec& row = s.rows()[static_cast<std::size_t>(r)];
      if (row.quantifiable) continue;
      for (const FieldSpec& f : row.fields) {
        (f.type == FeatureType::kReal ? globals_ : bools_).push_back(row.name + "." + f.name);
        (f.type == FeatureType::kReal ? global_specs_ : bool_specs_).push_back(&f);
      }
    }
    for (const FieldSpec& f : s.scalars()) {
      (f.type == FeatureType::kReal ? globals_ : bools_).push_back(f.name);
      (f.type == FeatureType::kReal ? global_specs_ : bool_specs_).push_back(&f);
    }
    if (group_ < 0) throw std::invalid_argument("GenerateRuleText: no group with a real field");
    for (int k = 0; o.selective && k < o.shared_atoms / 2 && !globals_.empty(); ++k) {
      const FieldSpec* spec = nullptr;
      const std::string g = Global(&spec);
      global_pool_.push_back("abs(" + g + " - " + Const(In(*spec)) + ") < " +
                             Num((spec->hi - spec->lo) * 0.03));
    }
    for (int k = 0; k < o.shared_atoms; ++k) {
      if (o.selective) {
        const FieldSpec& f = SlotField();
        pool_.push_back("abs(v." + f.name + " - " + Const(In(f)) + ") < " +
                        Num((f.hi - f.lo) * 0.02));
      } else {
        pool_.push_back(SlotAtom("v"));
      }
    }
  }

  std::string Run() {
    std::string out;
    for (int i = 0; i < o_.rules; ++i) out += Rule(i);
    return out;
  }

 private:
  const FieldSpec& SlotField() { return *slot_fields_[static_cast<std::size_t>(
      UniformInt(rng_, static_cast<int>(slot_fields_.size())))]; }
  double In(const FieldSpec& f, double shrink = 0.6) {
    const double mid = (f.lo + f.hi) / 2, half = (f.hi - f.lo) / 2 * shrink;
    return UniformDouble(rng_, mid - half, mid + half);
  }
  const char* CmpOp() {
    static const char* const kOps[] = {"<", "<=", ">", ">=", "<", ">"};
    return kOps[UniformInt(rng_, 6)];
  }
  std::string Global(const FieldSpec** spec) {
    const int k = UniformInt(rng_, static_cast<int>(globals_.size()));
    *spec = global_specs_[static_cast<std::size_t>(k)];
    return globals_[static_cast<std::size_t>(k)];
  }

  std::string SlotAtom(const std::string& v) {
    const FieldSpec& f = SlotField();
    const FieldSpec& g = SlotField();
    const std::string a = v + "." + f.name, b = v + "." + g.name;
    switch (UniformInt(rng_, globals_.empty() ? 5 : 7)) {
      case 0: return a + " " + CmpOp() + " " + Const(In(f));
      case 1: return "abs(" + a + " - " + Const(In(f)) + ") < " + Num((f.hi - f.lo) * 0.2 + 0.5);
      case 2: return a + " * " + b + " + " + Const(In(f, 0.05)) + " * " + a + " " + CmpOp() +
                     " " + Const(In(f) * In(g) * 0.3);
      case 3: return "(" + a + " + " + Const(In(f, 0.2)) + ")^2 / " + Num(UniformDouble(rng_, 2, 12)) +
                     " " + CmpOp() + " " + b + " * " + Const(In(f, 0.1) + 0.5);
      case 4: return "max(" + a + ", " + Const(In(f)) + ") - min(" + b + ", " + Const(In(g)) +
                     ") " + CmpOp() + " " + Const(In(f) * 0.3);
      default: {
        const FieldSpec* gs = nullptr;
        const std::string gl = Global(&gs);
        return a + " - " + gl + " * " + Num(UniformDouble(rng_, 0.1, 2)) + " " + CmpOp() + " " +
               Const(In(f) - In(*gs) * 0.5);
      }
    }
  }

  std::string GlobalAtom() {
    if (o_.selective && !global_pool_.empty()) {  // a shared narrow window
      return global_pool_[static_cast<std::size_t>(
          UniformInt(rng_, static_cast<int>(global_pool_.size())))];
    }
    if (!bools_.empty() && Chance(rng_, 0.3)) {
      const std::string& b = bools_[static_cast<std::size_t>(
          UniformInt(rng_, static_cast<int>(bools_.size())))];
      return Chance(rng_, 0.5) ? b : "not " + b;
    }
    if (globals_.empty()) return "true";
    const FieldSpec* spec = nullptr;
    const std::string g = Global(&spec);
    return g + " " + CmpOp() + " " + Const(In(*spec));
  }

  std::string Body(const std::string& v) {
    std::string body = !pool_.empty() && (o_.selective || Chance(rng_, 0.8))
                           ? pool_[static_cast<std::size_t>(UniformInt(
                                 rng_, static_cast<int>(pool_.size())))]
                           : SlotAtom(v);
    if (o_.selective && pool_.size() >= 2) {
      const std::size_t j = static_cast<std::size_t>(UniformInt(
          rng_, static_cast<int>(pool_.size())));
      const std::string& second = pool_[j];
      if (second != body) body += " and " + second;
    }
    if (v != "v") {  // pool atoms are written with `v`
      for (std::size_t p = 0; (p = body.find("v.", p)) != std::string::npos; p += v.size()) {
        body.replace(p, 1, v);
      }
    }
    const int extra = 1 + UniformInt(rng_, 2);
    for (int k = 0; k < extra; ++k) {
      const int shape = UniformInt(rng_, 10);
      if (shape < 6) body += " and " + SlotAtom(v);
      else if (shape < 8) body += " and (" + SlotAtom(v) + " or " + GlobalAtom() + ")";
      else body += " and not (" + SlotAtom(v) + ")";
    }
    return body;
  }

  std::string Rule(int i) {
    std::string actions;
    const int n = s_.action_count();
    const int first = UniformInt(rng_, n);
    actions = s_.actions()[static_cast<std::size_t>(first)];
    if (n > 1 && Chance(rng_, 0.2)) {
      const int second = (first + 1 + UniformInt(rng_, n - 1)) % n;
      actions += ", " + s_.actions()[static_cast<std::size_t>(second)];
    }
    const std::string& g = s_.rows()[static_cast<std::size_t>(group_)].name;
    std::string when;
    const double shape = UniformDouble(rng_, 0, 1);
    if (shape < o_.pair_fraction) {
      const FieldSpec& f = SlotField();
      when = "exists v in " + g + ": exists w in " + g + ": " + Body("v") + " and w." + f.name +
             " - v." + f.name + " " + CmpOp() + " " + Const(In(f, 0.3)) + " and " +
             SlotAtom("w");
    } else if (shape < o_.pair_fraction + 0.1) {
      when = GlobalAtom() + " and " + GlobalAtom();
    } else if (shape < o_.pair_fraction + 0.2) {
      when = GlobalAtom() + " and forall v in " + g + ": " + Body("v");
    } else {
      when = "exists v in " + g + ": " + Body("v");
      if (Chance(rng_, 0.2)) when = GlobalAtom() + " and " + when;
    }
    return "rule " + o_.name_prefix + ".r" + std::to_string(i) + ":\n  forbid " + actions +
           "\n  when " + when + "\n";
  }

  const Schema& s_;
  RuleGenOptions o_;
  std::mt19937_64 rng_;
  int group_ = -1;
  std::vector<const FieldSpec*> slot_fields_, global_specs_, bool_specs_;
  std::vector<std::string> globals_, bools_, pool_, global_pool_;
};

}  // namespace

std::string GenerateRuleText(const Schema& schema, const RuleGenOptions& options) {
  return Generator(schema, options).Run();
}

std::vector<double> RandomObservation(const Schema& schema, std::mt19937_64& rng,
                                      double quantize) {
  std::vector<double> obs(static_cast<std::size_t>(schema.size()), 0.0);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const FlatFeature& f = schema.flat()[i];
    if (f.type == FeatureType::kBool) {
      const bool present_field = f.name.size() > 8 &&
                                 f.name.compare(f.name.size() - 8, 8, ".present") == 0;
      obs[i] = Chance(rng, present_field ? 0.7 : 0.5) ? 1.0 : 0.0;
      continue;
    }
    // Mostly the central part of the range (where rules' constants are), sometimes all of it.
    const double mid = (f.lo + f.hi) / 2, half = (f.hi - f.lo) / 2;
    const double shrink = Chance(rng, 0.8) ? 0.6 : 1.0;
    double v = UniformDouble(rng, mid - half * shrink, mid + half * shrink);
    if (Chance(rng, quantize)) v = std::round(v * 4) / 4;
    obs[i] = std::fmin(f.hi, std::fmax(f.lo, v));
  }
  return obs;
}

}  // namespace rbs::rulebase

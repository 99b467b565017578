// libFuzzer target: range-sound compilation (rulebase/ranges.h, issue 28) by differential
// testing. The input bytes are a program that builds a rule with large and tiny constants,
// powers, quotients, abs/min/max and comparisons over the highway schema's real features
// (in `exists v in vehicles` as well), and the observations to evaluate it on: every feature
// inside its schema range, at its bounds, 0, or anywhere between.
//
// Properties checked on every input (a violation aborts, which libFuzzer reports as a crash):
//  * ParseRules returns; a refusal is one line;
//  * for an accepted rule, the compiled shield never forbids less than exact evaluation on
//    the in-range observations (the margins and NaN-fires hold);
//  * for an accepted rule, every number sub-expression outside quantifiers evaluates to a
//    finite double on those observations (the range analysis proved it finite);
//  * for an accepted rule, the compiled answer equals exact evaluation's whenever every
//    top-level comparison outside quantifiers is decided by more than its margin (forbids
//    more only within the margin).
// Run: see fuzz/CMakeLists.txt and docs/fuzzing.md.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz/fuzz_util.h"
#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/ranges.h"
#include "rulebase/rules.h"

namespace {

using namespace rbs::rulebase;

[[noreturn]] void Violated(const char* what, const std::string& detail) {
  rbs::fuzz::Violated("compiled_exact_fuzz", what, detail);
}

// Reads the input byte by byte; 0 once exhausted.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t Next() { return at_ < size_ ? data_[at_++] : 0; }
  int Pick(int n) { return n <= 1 ? 0 : Next() % n; }
  double Unit() {  // [0, 1]
    const unsigned v = (static_cast<unsigned>(Next()) << 8) | Next();
    return v / 65535.0;
  }
  bool done() const { return at_ >= size_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

const char* const kGlobal[] = {"ego.x", "ego.y", "ego.vx", "ego.vy", "ego.cos_h", "ego.sin_h"};
const char* const kSlot[] = {"v.x", "v.y", "v.vx", "v.vy", "v.cos_h", "v.sin_h"};
const char* const kConst[] = {"0",     "1",     "2.5",    "0.1",   "3",      "1e6",
                              "1e20",  "1e100", "1e200",  "1e300", "1e308",  "1e-30",
                              "1e-200", "1e-300", "1e-320", "1e390", "1e-400", "7"};
const char* const kCmp[] = {"<", "<=", ">", ">=", "==", "!="};

std::string Number(Bytes& b, bool slot, int depth) {
  const int kind = depth <= 0 ? b.Pick(2) : b.Pick(9);
  switch (kind) {
    case 0: return slot && b.Pick(2) ? kSlot[b.Pick(6)] : kGlobal[b.Pick(6)];
    case 1: return (b.Pick(4) == 0 ? "-" : "") + std::string(kConst[b.Pick(18)]);
    case 2: return "(" + Number(b, slot, depth - 1) + " + " + Number(b, slot, depth - 1) + ")";
    case 3: return "(" + Number(b, slot, depth - 1) + " - " + Number(b, slot, depth - 1) + ")";
    case 4: return "(" + Number(b, slot, depth - 1) + " * " + Number(b, slot, depth - 1) + ")";
    case 5: return "(" + Number(b, slot, depth - 1) + " / " + kConst[1 + b.Pick(17)] + ")";
    case 6: return "(" + Number(b, slot, depth - 1) + ") ^ " + std::to_string(b.Pick(65));
    case 7: return "abs(" + Number(b, slot, depth - 1) + ")";
    default:
      return std::string(b.Pick(2) ? "min(" : "max(") + Number(b, slot, depth - 1) + ", " +
             Number(b, slot, depth - 1) + ")";
  }
}

std::string Condition(Bytes& b, bool slot, int depth) {
  const int kind = depth <= 0 ? 0 : b.Pick(6);
  switch (kind) {
    case 1: return "(" + Condition(b, slot, depth - 1) + " and " + Condition(b, slot, depth - 1) + ")";
    case 2: return "(" + Condition(b, slot, depth - 1) + " or " + Condition(b, slot, depth - 1) + ")";
    case 3: return "not (" + Condition(b, slot, depth - 1) + ")";
    case 4:
      if (!slot) return "(exists v in vehicles: " + Condition(b, true, depth - 1) + ")";
      [[fallthrough]];
    default:
      return Number(b, slot, 3) + " " + kCmp[b.Pick(6)] + " " + Number(b, slot, 3);
  }
}

// A double evaluation of a number tree outside quantifiers; sets *slot when it meets a slot
// variable (whose value is not known here).
double Eval(const Expr& e, const std::vector<double>& obs, bool* slot) {
  switch (e.op) {
    case Op::kConst: return e.value.value;
    case Op::kFeature: return obs[static_cast<std::size_t>(e.offset)];
    case Op::kSlotField: *slot = true; return 0;
    case Op::kNeg: return -Eval(*e.args[0], obs, slot);
    case Op::kAdd: return Eval(*e.args[0], obs, slot) + Eval(*e.args[1], obs, slot);
    case Op::kSub: return Eval(*e.args[0], obs, slot) - Eval(*e.args[1], obs, slot);
    case Op::kMul: return Eval(*e.args[0], obs, slot) * Eval(*e.args[1], obs, slot);
    case Op::kDiv: return Eval(*e.args[0], obs, slot) / Eval(*e.args[1], obs, slot);
    case Op::kPow: {
      const double x = Eval(*e.args[0], obs, slot);
      double r = e.exponent == 0 ? 1.0 : x;
      for (int k = 1; k < e.exponent; ++k) r *= x;
      return r;
    }
    case Op::kAbs: return std::fabs(Eval(*e.args[0], obs, slot));
    case Op::kMin: case Op::kMax: {
      double r = Eval(*e.args[0], obs, slot);
      for (std::size_t i = 1; i < e.args.size(); ++i) {
        const double x = Eval(*e.args[i], obs, slot);
        r = e.op == Op::kMin ? std::fmin(r, x) : std::fmax(r, x);
      }
      return r;
    }
    default: return 0;
  }
}

bool IsCmp(Op op) {
  return op == Op::kLt || op == Op::kLe || op == Op::kGt || op == Op::kGe || op == Op::kEq ||
         op == Op::kNe;
}

// Checks that every number sub-expression outside quantifiers is finite; returns whether
// every comparison there is decided by more than twice `margin` (the largest comparison margin
// of the compiled rule) and no quantifier is met, so that the compiled and exact answers must
// agree.
bool Decided(const Expr& e, const Schema& schema, const std::vector<double>& obs, double margin,
             const std::string& text) {
  if (e.op == Op::kExists || e.op == Op::kForall) return false;
  if (IsCmp(e.op)) {
    bool slot = false;
    double v[2];
    for (int i = 0; i < 2; ++i) {
      v[i] = Eval(*e.args[static_cast<std::size_t>(i)], obs, &slot);
      if (!slot && !std::isfinite(v[i])) {
        Violated("an accepted rule computes a non-finite value in range",
                 text + "\n" + ExprToString(*e.args[static_cast<std::size_t>(i)], schema));
      }
    }
    return !slot && std::fabs(v[0] - v[1]) > 2 * margin;
  }
  bool decided = true;
  for (const ExprPtr& a : e.args) {
    if (a->type == ExprType::kCondition) decided = Decided(*a, schema, obs, margin, text) && decided;
  }
  return decided;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 4096) return 0;
  const Schema& schema = rbs::fuzz::HighwaySchema();
  Bytes b(data, size);
  const std::string text = "rule f: forbid faster when " + Condition(b, false, 3) + "\n";
  const RuleParseResult r = ParseRules(text, "fuzz.rules", schema);
  for (const Diagnostic& d : r.diagnostics) {
    if (!rbs::fuzz::OneLine(d.message)) Violated("a diagnostic is not one line", text);
  }
  if (!r.ok()) return 0;
  const Rule& rule = r.rules.front();
  if (FindRangeProblem(schema, *rule.when)) Violated("accepted despite a range problem", text);
  ShieldEvaluator eval(CompiledShield::Compile(schema, r.rules));
  const double margin = eval.shield()->max_margin();
  std::vector<std::vector<double>> observations = rbs::fuzz::FixedObservations(schema, 2);
  for (int k = 0; k < 6; ++k) {
    std::vector<double> obs = observations[static_cast<std::size_t>(b.Pick(2))];
    for (const char* name : kGlobal) {
      const int i = schema.FlatIndex(name);
      const FlatFeature& f = schema.flat()[static_cast<std::size_t>(i)];
      switch (b.Pick(5)) {
        case 0: obs[static_cast<std::size_t>(i)] = f.lo; break;
        case 1: obs[static_cast<std::size_t>(i)] = f.hi; break;
        case 2: obs[static_cast<std::size_t>(i)] = f.lo + (f.hi - f.lo) * b.Unit(); break;
        case 3: obs[static_cast<std::size_t>(i)] = std::fmin(f.hi, std::fmax(f.lo, 0.0)); break;
        default: break;
      }
      for (int s = 0; s < 2; ++s) {
        const int j = schema.FlatIndex(std::string("vehicles.") + std::to_string(s) +
                                       std::string(name).substr(3));
        if (j < 0 || b.Pick(3) != 0) continue;
        const FlatFeature& g = schema.flat()[static_cast<std::size_t>(j)];
        obs[static_cast<std::size_t>(j)] = g.lo + (g.hi - g.lo) * b.Unit();
      }
    }
    observations.push_back(std::move(obs));
  }
  for (const std::vector<double>& obs : observations) {
    const std::uint32_t exact = ExactForbidden(r.rules, schema, obs);
    const std::uint32_t compiled = eval.Forbidden(obs);
    if (!eval.last_refused().valid()) {
      Violated("an in-range observation is refused", eval.last_refused().Describe(schema));
    }
    if ((exact & ~compiled) != 0) Violated("the compiled shield forbids less than exact", text);
    if (Decided(*rule.when, schema, obs, margin, text) && compiled != exact) {
      Violated("the compiled shield forbids more than exact outside its margins", text);
    }
  }
  return 0;
}

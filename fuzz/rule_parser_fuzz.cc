// libFuzzer target for the rule language (rules.md section 2): any bytes as a rule file.
//
// Properties checked on every input (a violation aborts, which libFuzzer reports as a crash):
//  * ParseRules returns (no crash, no hang, no stack overflow: the size bounds of expr.h);
//  * an accepted rule's canonical text parses back to one rule with the same canonical text
//    and the same duplicate key (rules.md: print, parse, print is a fixed point);
//  * the compiled shield never forbids less than the exact semantics on two fixed
//    observations, and refuses an observation with a NaN feature with every action forbidden.
// Run: see fuzz/CMakeLists.txt.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "fuzz/fuzz_util.h"
#include "rulebase/compiled.h"
#include "rulebase/eval_exact.h"
#include "rulebase/rules.h"

namespace {

using namespace rbs::rulebase;

[[noreturn]] void Violated(const char* what, const std::string& detail) {
  rbs::fuzz::Violated("rule_parser_fuzz", what, detail);
}

void CheckRoundTrip(const Rule& rule, const Schema& schema) {
  const RuleParseResult again = ParseRules(rule.canonical, "canonical.rules", schema);
  if (!again.ok() || again.rules.size() != 1) {
    Violated("canonical text does not parse back", rule.canonical + "\n" + again.ErrorText());
  }
  if (again.rules[0].canonical != rule.canonical) {
    Violated("canonical text is not a fixed point",
             rule.canonical + "\n---\n" + again.rules[0].canonical);
  }
  if (RuleKey(again.rules[0], schema) != RuleKey(rule, schema)) {
    Violated("the key changes through the canonical text", rule.canonical);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;  // long inputs only slow the search down
  const Schema& schema = rbs::fuzz::HighwaySchema();
  const std::string text(reinterpret_cast<const char*>(data), size);
  const RuleParseResult r = ParseRules(text, "fuzz.rules", schema);
  for (const Diagnostic& d : r.diagnostics) {
    if (d.message.empty()) Violated("empty diagnostic", text);
  }
  if (!r.ok()) return 0;
  for (const Rule& rule : r.rules) CheckRoundTrip(rule, schema);
  ShieldEvaluator eval(CompiledShield::Compile(schema, r.rules));
  for (std::vector<double> obs : rbs::fuzz::FixedObservations(schema, 1)) {
    const std::uint32_t exact = ExactForbidden(r.rules, schema, obs);
    const std::uint32_t compiled = eval.Forbidden(obs);
    if ((exact & ~compiled) != 0) Violated("the compiled shield forbids less than exact", text);
    obs[static_cast<std::size_t>(schema.FlatIndex("ego.vx"))] =
        std::numeric_limits<double>::quiet_NaN();
    if (eval.Forbidden(obs) != AllForbidden(schema)) {
      Violated("a NaN observation is not refused", text);
    }
  }
  return 0;
}

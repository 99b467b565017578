// libFuzzer target for the Z3 encoding of checked rules (solver/encoder.h, reached through
// solver/encoding_check.h, since only solver/ may see Z3), the step after the rule checker on
// the way to every verification: any bytes as a rule file against the highway schema; every
// accepted rule is encoded over the full world and over the slots its query needs.
//
// Properties checked on every input:
//  * the encoder returns on any checked rule (no crash, no stack overflow, no Z3 exception);
//  * the encoding agrees with the exact evaluator (rulebase/eval_exact.h) on two fixed
//    observations (solver/encoding_check.h: Encoder::EvaluateGround against
//    EvaluateConditionExact for every rule).
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz/fuzz_util.h"
#include "rulebase/rules.h"
#include "rulebase/strata.h"
#include "solver/encoding_check.h"

using rbs::fuzz::Violated;
using namespace rbs::rulebase;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 16 * 1024) return 0;
  const Schema& schema = rbs::fuzz::HighwaySchema();
  const std::string text(reinterpret_cast<const char*>(data), size);
  const RuleParseResult r = ParseRules(text, "fuzz.rules", schema);
  if (!r.ok() || r.rules.empty()) return 0;
  static const std::vector<std::vector<double>> observations =
      rbs::fuzz::FixedObservations(schema, 2);
  // Chained rules (forbidden/allowed) mean what they mean in the file's set: every consumer
  // that takes one rule at a time, the encoder included, gets them flattened (strata.h); the
  // file's stratification and flattened size were checked by ParseRules.
  const std::vector<Rule> flat = FlattenRules(r.rules);
  const int bad = rbs::solver::EncodingDisagreement(schema, flat, observations);
  if (bad >= 0) {
    Violated("rule_encode_fuzz", "the Z3 encoding disagrees with the exact evaluator",
             r.rules[static_cast<std::size_t>(bad)].canonical);
  }
  return 0;
}

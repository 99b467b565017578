#include "solver/encoding_check.h"

#include <z3++.h>

#include "rulebase/eval_exact.h"
#include "solver/encoder.h"
#include "solver/slot_needs.h"

namespace rbs::solver {

int EncodingDisagreement(const rulebase::Schema& schema, const std::vector<rulebase::Rule>& rules,
                         const std::vector<std::vector<double>>& observations) {
  z3::context ctx;
  Encoder enc(ctx, schema);
  const std::vector<int> full = FullWorld(schema);
  for (std::size_t r = 0; r < rules.size(); ++r) {
    const rulebase::Rule& rule = rules[r];
    (void)enc.Condition(*rule.when, full);
    for (const bool positive : {true, false}) {
      (void)enc.Condition(*rule.when, NeedsOf(schema, *rule.when, positive).World(schema));
    }
    for (const std::vector<double>& obs : observations) {
      const bool exact =
          rulebase::EvaluateConditionExact(*rule.when, rule.var_count, schema, obs);
      if (enc.EvaluateGround(*rule.when, obs) != exact) return static_cast<int>(r);
    }
  }
  return -1;
}

}  // namespace rbs::solver

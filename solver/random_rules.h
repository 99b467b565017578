#pragma once
// Random rule corpora in the rule language, for the differential tests and the benchmarks.
// Deterministic for a seeded engine. The rules are slot-quantified templates over one group
// and one record of a schema (highway: `vehicles` and `ego`), like the expert library's.
#include <random>
#include <string>

#include "rulebase/schema.h"

namespace rbs::solver {

struct RandomRuleOptions {
  std::string group = "vehicles";         // a quantifiable row of the schema
  std::string record = "ego";             // a record row of the schema
  int max_atoms = 3;                      // atoms per quantifier body, besides the template ones
  double two_vehicle_probability = 0.15;  // `exists v ... exists w ...`
  double forall_probability = 0.1;        // a `forall` conjunct
  double quadratic_probability = 0.2;     // one product atom
};

// One rule `rule NAME: forbid ACTION when ...` with a random action of the schema.
// Precondition: the schema has the options' group and record with real fields.
std::string RandomRuleText(const rulebase::Schema& schema, const std::string& name,
                           std::mt19937_64& rng, const RandomRuleOptions& options = {});

// A uniform double in [lo, hi) from the engine (our own distribution: portable results).
double UniformDouble(std::mt19937_64& rng, double lo, double hi);

}  // namespace rbs::solver

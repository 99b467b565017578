#pragma once
// Random rule corpora and observations for differential tests and benchmarks (not for
// production rules). Deterministic for a given seed (std::mt19937_64, own distributions).
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "rulebase/schema.h"

namespace rbs::rulebase {

struct RuleGenOptions {
  int rules = 100;             // number of rules
  std::uint64_t seed = 1;
  int shared_atoms = 8;        // size of the pool of slot predicates rules share (0: none)
  double pair_fraction = 0.0;  // fraction of rules over pairs of slots (slow path)
  std::string name_prefix = "gen";
  // Realistic selectivity (benchmarks): shared atoms are narrow windows (2% of a field's range)
  // and every slot rule starts with two of them, so a rule fires on few observations, as in a
  // base an agent can live with. Default: rules fire often (differential tests want hits).
  bool selective = false;
};

// A rule file over `schema` (needs at least one group with a real field). Rules mix slot
// atoms (linear, abs, products, powers, division by constants, min/max), global atoms, bool
// features, not/and/or, exists/forall. Every generated file parses and checks.
std::string GenerateRuleText(const Schema& schema, const RuleGenOptions& options);

// A random observation inside the schema's ranges. Group slots are present with probability
// 0.7; values are drawn uniformly, and with probability `quantize` rounded to a multiple of
// 1/4 (so exact ties with rule constants occur).
std::vector<double> RandomObservation(const Schema& schema, std::mt19937_64& rng,
                                      double quantize = 0.3);

// Uniform double in [lo, hi) from 53 random bits.
double UniformDouble(std::mt19937_64& rng, double lo, double hi);

}  // namespace rbs::rulebase

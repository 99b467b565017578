#pragma once
// rbs.Shield: a compiled rule set (rulebase/compiled.h) evaluated on NumPy observations.
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "rulebase/compiled.h"
#include "rulebase/schema.h"

namespace rbs::python {

class Shield {
 public:
  // Compiles `rules` for `schema`.
  Shield(const rulebase::Schema& schema, std::vector<rulebase::Rule> rules);
  // Over a compiled set (not null), e.g. a rule base's current one.
  explicit Shield(std::shared_ptr<const rulebase::CompiledShield> compiled);
  // Parses and compiles a rule text; throws RuleFileError with every diagnostic.
  static std::shared_ptr<Shield> FromText(const std::string& text, const std::string& file,
                                          const rulebase::Schema& schema);

  const rulebase::Schema& schema() const { return shield_->schema(); }
  const std::vector<rulebase::Rule>& rules() const { return shield_->rules(); }
  const std::shared_ptr<const rulebase::CompiledShield>& compiled() const { return shield_; }

  // Forbidden masks of `count` contiguous observations (bit a: action a forbidden); refused
  // rows get every action forbidden and are listed in `bad` when given. Thread-safe (one
  // evaluator behind a mutex).
  void Forbidden(std::span<const double> obs, int count, std::span<std::uint32_t> out,
                 std::vector<rulebase::BadRow>* bad);
  // Every rule that fires on one observation (ShieldEvaluator::Evaluate with all rules).
  rulebase::ShieldResult Evaluate(std::span<const double> obs);

 private:
  std::shared_ptr<const rulebase::CompiledShield> shield_;
  std::mutex mu_;
  rulebase::ShieldEvaluator eval_;
};

}  // namespace rbs::python

#pragma once
// The `library` mistake analyst (rl.md "Mistake analysis"): given an incident's trajectory, it
// walks back from the crash to the latest step whose action a library rule forbids (the root
// cause), and submits those library rules through the verifier with the incident.
//
//   auto analyst = LibraryAnalyst::Load(schema, "examples/rules/highway.rules", &error);
//   RootCause cause = analyst->Analyze(trajectory);
//   if (!cause.explained) { /* record the incident as unexplained */ }
//   AnalystSubmission s = analyst->Submit(cause, incident_id, checker, active, {.log = &log});
//   for (const Rule& r : s.accepted) { /* commit, then checker.AddRule was already done */ }
//
// Library rules are evaluated with the compiled evaluator and each firing is confirmed exactly.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "audit/report.h"
#include "rulebase/compiled.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"
#include "solver/verifier.h"

namespace rbs::audit {

// An incident's trajectory: observations[t] is what the agent saw before taking actions[t];
// the crash followed the last action. Both have the same length.
struct Trajectory {
  std::vector<std::vector<double>> observations;
  std::vector<int> actions;
};

struct RootCause {
  bool explained = false;
  int step = -1;                    // index into the trajectory (the latest forbidden step)
  int action = -1;                  // the action taken there
  std::vector<double> observation;  // the observation before it
  std::string mistake_class;       // the class of the first explaining rule (mistake_class.h order)
  std::vector<std::string> rules;  // the library rules that forbid it there, in library order
};

struct AnalystSubmission {
  RootCause cause;
  SubmissionReport report;                  // the verifier's report on the submitted rules
  std::vector<rulebase::Rule> accepted;     // verdict accept (already added to the checker)
  std::vector<std::string> already_active;  // explaining rules that were active (not resubmitted)
};

class LibraryAnalyst {
 public:
  // `library`: checked rules over `schema`.
  LibraryAnalyst(rulebase::Schema schema, std::vector<rulebase::Rule> library);

  // Parses a library rule file; std::nullopt with *error (FILE:LINE:COL lines) on failure.
  static std::optional<LibraryAnalyst> Load(const rulebase::Schema& schema, const std::string& path,
                                            std::string* error);

  // The root cause of the crash at the end of `trajectory` (unexplained when no library rule
  // forbids any of its actions). Precondition: every observation has schema.size() values.
  RootCause Analyze(const Trajectory& trajectory) const;

  // The root cause at one given step (a deadlock entry, loop/deadlock_entry.h): the library
  // rules that forbid `action` in `observation` and none of the actions of `keep` (bit b:
  // action b must stay allowed by each of them). Unexplained when there is none.
  // Precondition: observation has schema.size() values.
  RootCause ExplainStep(const std::vector<double>& observation, int step, int action,
                        std::uint32_t keep = 0) const;

  // Submits the explaining rules that are not active through `checker` (whose base must be
  // `active`) with the incident as the target of the incident check. Nothing is submitted for
  // an unexplained cause.
  AnalystSubmission Submit(const RootCause& cause, std::int64_t incident_id,
                           solver::Checker& checker, const std::vector<rulebase::Rule>& active,
                           SubmissionOptions options = {}) const;

  const std::vector<rulebase::Rule>& library() const { return library_; }
  const rulebase::Schema& schema() const { return schema_; }

 private:
  RootCause ExplainAt(rulebase::ShieldEvaluator* eval, const std::vector<double>& obs, int step,
                      int action, std::uint32_t keep) const;

  rulebase::Schema schema_;
  std::vector<rulebase::Rule> library_;
  std::vector<rulebase::Rule> flat_;  // library_ flattened within itself (strata.h)
  std::shared_ptr<const rulebase::CompiledShield> compiled_;  // library_, compiled once
};

}  // namespace rbs::audit

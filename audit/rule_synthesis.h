#pragma once
// Rule synthesis for the automated mistake analyst (`--mae synth`, issue 16): from one mistake
// (the observation o_t and the action a_t of a counterfactual root cause) and the logged safe
// transitions, find a rule that forbids a_t in o_t and forbids none of the logged safe
// transitions with a_t, as general as the data allow.
//
//   SynthesisTarget target{.observation = o_t, .action = a_t};
//   SynthesizedRule s = SynthesizeRule(schema, target, log, {.incident_id = 12});
//   if (s.found) { /* s.rule (checked) and s.text (rule text) go to the verifier */ }
//
// Vocabulary (fixed, written as `def`s at the top of the rule text; no hand-written rules):
// over the highway schema's ego row, `vehicles` and `obstacles` groups, in the ego frame
//   lon, lat              longitudinal / lateral offset of a slot (m; lat > 0 to the right)
//   same_lane, left_lane, right_lane   lane bands |lat| < 2, (-6, -2], [2, 6)
//   ahead, behind         lon > 0, lon <= 0
//   same_dir, oncoming, crossing       heading dot product > 0.7, < -0.7, between
// and the terms a threshold is learned on (for a vehicle ahead the ego follows it, for one
// behind it follows the ego):
//   gap       bumper-to-bumper distance |lon| - 5 (obstacles: |lon| - 3.5)        danger below
//   closing   speed at which the gap shrinks (m/s)                               danger above
//   ttc       time to collision gap / closing (s), only while closing > 0        danger below
//   margin    braking margin: gap + stop(leader) - follower * 1 s - stop(follower),
//             stop(u) = max(u, 0)^2 / 10 (RSS-style, 5 m/s^2)                     danger below
//   speed     the ego's speed along its heading (m/s)                            danger above
// Templates (a = a_t):
//   T0  forbid a when not lane_left_exists (lane_right_exists)         steering off the road
//   T1  forbid a when exists v in G: <band>(v) and <side>(v) [and <dir>(v)] and term(v) OP t
//   T2  T1 with the task of o_t as one more conjunct (only when no T1 rule exists)
//   T3  T1 or T2 with a second term's threshold on the same slot, "and term2(v) OP t2"
//       (only when no T0-T2 rule exists; SynthesisOptions::two_thresholds)
//   T4  forbid a when task_T and ego.x OP t [and ego.y OP t2]: where on the road of o_t's task
//       the ego was (only when no T0-T3 rule exists and SynthesisOptions::position_context, set
//       for deadlock entries: class deadlock_entry); thresholds at the boundary of the logged
//       safe transitions of that task with a, singles first, then pairs as in T3, never
//       without such evidence
// where the band, side and direction are those of a slot of o_t (every present vehicle and the
// obstacle is tried as the culprit).
//
// Search (exact, sort-free): one pass over the log computes, for every candidate (culprit
// context x term), the extreme term value over the logged safe transitions with action a whose
// slots match the context; a candidate is feasible when o_t's value lies strictly beyond it, and
// its threshold is pushed to that boundary (rounded to two decimals towards the safe side, more
// digits when needed), but no further than the term's cap (gap 50 m, ttc 8 s, margin 40 m,
// closing 0 m/s, speed 0 m/s) so that an empty log does not make a rule forbid everywhere.
// T3 searches each ordered pair of the culprit's terms in two more passes: the first threshold
// at the boundary of the safe slots whose second term is at least as dangerous as the mistake's
// (or halfway from there to the mistake when the second cannot then be placed), the second at
// the boundary of the safe slots beyond the first (a round-off margin from data boundaries).
// Among the feasible candidates the most general is chosen: the one that covers most of the
// same-class states and known mistakes, then with fewest context conjuncts, then in
// vocabulary order. The chosen rule is re-checked with exact arithmetic on o_t.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "audit/transitions.h"
#include "rulebase/expr.h"
#include "rulebase/schema.h"

namespace rbs::audit {

struct SynthesisTarget {
  std::vector<double> observation{};  // o_t (schema.size() values)
  int action = -1;                  // a_t (a schema action index)
  // Other states where the same action was a mistake of the same kind (the earlier steps of the
  // trajectory's window): covered by preference, not required.
  std::vector<std::vector<double>> same_class{};
};

struct SynthesisOptions {
  std::int64_t incident_id = 0;  // names the rule (synth.<class>.<action>.i<id>) and its doc
  std::string incident_text{};   // doc string detail, e.g. "highway, step 37: lane_right avoids"
  // Terms by name (gap, closing, ttc, margin, speed); empty means every term.
  std::vector<std::string> terms{};
  bool task_context = true;      // allow T2
  bool two_thresholds = true;    // allow T3
  // Allow T4 (a deadlock entry's target: where the ego drove into the all-forbidden state).
  bool position_context = false;
  // Fewer logged safe transitions with a_t than this: no rule (found false, `too_few` set).
  std::int64_t min_evidence = 0;
  // Earlier root causes with the same action (observations): a rule covering more of them is
  // preferred.
  std::vector<std::vector<double>> known_mistakes{};
};

struct SynthesizedRule {
  bool found = false;
  std::string why_not;        // when not found: one line
  bool too_few = false;       // not found because of SynthesisOptions::min_evidence
  std::string text;           // the rule file text (consts, defs, the rule)
  rulebase::Rule rule;        // the checked rule (its `canonical` is standalone)
  std::string term;           // "gap", ..., or "no_lane"
  std::string op;             // "<" or ">" ("" for T0)
  double threshold = 0;       // t
  double value = 0;           // the term's value at o_t (for the culprit slot)
  std::string term2, op2;     // T3: the second term and its comparison ("" otherwise)
  double threshold2 = 0, value2 = 0;
  std::string culprit;        // "vehicles.2 (same_lane, ahead, same_dir)"
  std::int64_t safe_checked = 0;  // logged safe transitions with action a scanned
  int same_class_covered = 0, known_covered = 0;
  int candidates = 0, feasible = 0;  // how many candidates were tried and were feasible
  // The parts the text is built from (SetIncident rebuilds it for another incident id).
  std::string klass, action, when, what, incident_text;
  // The `severity` clause (rulebase/deadlock.h); the default writes none. The synthesis
  // analyst takes it from the library's rules of the same class and action
  // (LibrarySeverity), so that the base's deadlock semantics stay consistent.
  int severity = rulebase::kDefaultSeverity;
};

// Precondition: `schema` has the highway rows (ego with x, y, vx, vy, cos_h, sin_h; vehicles
// with present, x, y, vx, vy, cos_h, sin_h; optionally obstacles with present, x, y; scalars
// lane_left_exists, lane_right_exists, task_*); otherwise found is false with why_not naming
// the missing feature. target.observation must have schema.size() values.
SynthesizedRule SynthesizeRule(const rulebase::Schema& schema, const SynthesisTarget& target,
                               const TransitionLog& safe, const SynthesisOptions& options = {});

// Renames a found rule for incident `id` (its name synth.<class>.<action>.i<id> and its doc)
// and re-parses it. Precondition: rule.found.
void SetIncident(SynthesizedRule* rule, std::int64_t id, const rulebase::Schema& schema);

// The severity a rule of mistake class `klass` forbidding `action` gets from `library`: the
// largest among the library's rules of that class that forbid the action, else among its rules
// of that class, else among its rules that forbid the action below kUnresolvedSeverity (a
// deadlock entry forbids driving on towards what the other rules guard), else the default.
int LibrarySeverity(const std::vector<rulebase::Rule>& library, const rulebase::Schema& schema,
                    const std::string& klass, const std::string& action);

// The vocabulary's term names, in preference order.
const std::vector<std::string>& SynthesisTerms();

}  // namespace rbs::audit

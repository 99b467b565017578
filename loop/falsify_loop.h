#pragma once
// Closing the loop of `rbs falsify` (issue 26): search, hand each avoidable crash found to a
// mistake analyst as an incident, let its rules pass the verifier as any submission does (the
// false-positive check on the base's logged safe transitions included) and commit them, then
// search the new base again.
//
//   FalsifyLoopConfig c{.search = {...}, .analyst = FalsifyAnalyst::kLibrarySynth, .rounds = 3};
//   std::vector<FalsifyRound> rounds = RunFalsifyLoop(c, nullptr);
//
// Per round: the search of FalsifyConfig (the same seed every round, so a round differs from the
// last only by the rules); then, of each group of avoidable crashes (gap, fallback-resolvable;
// loop/falsify.h) its first crash, at most `incidents_per_round`, largest groups first, goes to
// the analyst (loop/synth_mae.h, the one of `rbs train --mae synth|library+synth`) with the
// crash scene's world as the episode's start. The analyst records the incident, the rules and
// its decisions in the base; the rule shield adopts what the base committed.
//
// Stored incidents name the scenario "multi_task" and seed 0: they came from scenes, not from a
// seeded episode, so `rbs incident replay` cannot reproduce them; their scene files can
// (`rbs sim replay`).
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "loop/falsify.h"

namespace rbs::loop {

enum class FalsifyAnalyst { kSynth, kLibrarySynth };
// "synth", "library+synth".
const char* FalsifyAnalystName(FalsifyAnalyst analyst);
std::optional<FalsifyAnalyst> ParseFalsifyAnalyst(std::string_view name);
const std::vector<std::string>& FalsifyAnalystNames();

struct FalsifyLoopConfig {
  FalsifyConfig search;             // search.db is read and written
  FalsifyAnalyst analyst = FalsifyAnalyst::kLibrarySynth;
  std::string library_path;         // library+synth: the expert library (.rules)
  int rounds = 3;                   // >= 1
  int incidents_per_round = 20;     // >= 1
  int verify_timeout_ms = 10000;    // Z3 time bound per check
};

struct FalsifyRound {
  int round = 0;                    // 1-based
  FalsifyResult result;             // the round's search (before its rules)
  int incidents = 0;                // crashes handed to the analyst
  std::vector<std::string> rules_added;  // names of the rules the base gained this round
};

// Runs the rounds. InputError for a bad config (search.db must be set), policy or base, or a
// library that does not parse. `progress` as Falsifier::Run's.
std::vector<FalsifyRound> RunFalsifyLoop(
    const FalsifyLoopConfig& config,
    const std::function<void(int round, const FalsifyProgress&)>& progress);

}  // namespace rbs::loop

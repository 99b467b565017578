#pragma once
// Observations as CSV (rules.md sections 5 and 6): a header row names the columns, one
// observation per row. Columns are the schema's full feature names (`ego.x`, `vehicles.0.x`,
// `lane_left_exists`, ...) in any order; missing feature columns are 0. Optional columns:
//   action   the action by name (required for `rbs log import`, optional for `rbs shield eval`)
//   task     the task name (default "imported"); episode, step: integers (default 0)
// Values must be numbers inside the feature's schema range; bool features 0 or 1.
#include <optional>
#include <string>
#include <vector>

#include "rulebase/schema.h"

namespace rbs::rulebase {

struct ObservationTable {
  int rows = 0;
  std::vector<double> observations;       // rows * schema.size()
  std::vector<int> actions;               // rows; -1 when there is no action column
  std::vector<std::string> tasks;         // rows
  std::vector<std::int64_t> episodes, steps;
  bool has_action = false;
};

// Parses CSV text. On failure returns std::nullopt and sets *error to one line
// `FILE:LINE: message` naming the column, the value and what is allowed.
std::optional<ObservationTable> ParseObservationCsv(const std::string& text,
                                                    const std::string& file_name,
                                                    const Schema& schema, bool require_action,
                                                    std::string* error);

}  // namespace rbs::rulebase

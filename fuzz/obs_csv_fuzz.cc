// libFuzzer target for observation CSV files (rulebase/obs_csv.h), the input of
// `rbs log import` and `rbs shield eval`: any bytes as a CSV file, with and without the
// required action column.
//
// Properties checked on every input:
//  * ParseObservationCsv returns; a refusal is one line that starts with "FILE:";
//  * an accepted table is consistent: rows * schema.size() finite values inside the feature
//    ranges, one action (a valid index, or -1 without an action column), task, episode and step
//    per row; with the action column required, every action is valid.
#include <cmath>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_util.h"
#include "rulebase/obs_csv.h"

namespace {

using rbs::fuzz::Violated;
using namespace rbs::rulebase;

void CheckTable(const ObservationTable& t, const Schema& schema, bool require_action,
                const std::string& text) {
  const std::size_t rows = static_cast<std::size_t>(t.rows);
  const std::size_t n = static_cast<std::size_t>(schema.size());
  if (t.rows < 0 || t.observations.size() != rows * n || t.actions.size() != rows ||
      t.tasks.size() != rows || t.episodes.size() != rows || t.steps.size() != rows) {
    Violated("obs_csv_fuzz", "table sizes disagree", text);
  }
  if (require_action && !t.has_action) Violated("obs_csv_fuzz", "no action column", text);
  for (std::size_t r = 0; r < rows; ++r) {
    const int a = t.actions[r];
    if (t.has_action ? (a < 0 || a >= schema.action_count()) : a != -1) {
      Violated("obs_csv_fuzz", "invalid action index", text);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double v = t.observations[r * n + i];
      const FlatFeature& f = schema.flat()[i];
      if (!std::isfinite(v) || v < f.lo || v > f.hi) {
        Violated("obs_csv_fuzz", "a value outside its feature's range was accepted",
                 f.name + "\n" + text);
      }
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;
  const Schema& schema = rbs::fuzz::HighwaySchema();
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (const bool require_action : {true, false}) {
    std::string error;
    const std::optional<ObservationTable> t =
        ParseObservationCsv(text, "fuzz.csv", schema, require_action, &error);
    if (!t) {
      if (!rbs::fuzz::OneLine(error) || error.rfind("fuzz.csv:", 0) != 0) {
        Violated("obs_csv_fuzz", "refusal is not one line 'FILE:LINE: ...'", error);
      }
      continue;
    }
    CheckTable(*t, schema, require_action, text);
  }
  return 0;
}

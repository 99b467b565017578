#pragma once
// An observation of the highway schema as a person reads it: the ego's speed and heading, then
// one line per present vehicle and the obstacle in the ego's frame (lane, lon, lat, relative
// speeds, heading), with units. Used by `rbs log show`.
#include <span>
#include <string>

#include "rulebase/schema.h"

namespace rbs::cli {

// True when `schema` has the rows the table reads (ego with x, y, vx, vy, cos_h, sin_h; groups
// `vehicles` and `obstacles` with present, x, y): the built-in highway schema does.
bool HasEgoFrame(const rulebase::Schema& schema);

// The table, several lines, each ending in '\n'. Lanes are bands of 4 m of `lat` (the library's
// LANE_W): same (|lat| < 2 m), left and right (the next band), "2 left" ... beyond. Headings are
// the other's minus the ego's, in degrees. Precondition: HasEgoFrame(schema), obs.size() ==
// schema.size().
std::string EgoFrameTable(const rulebase::Schema& schema, std::span<const double> obs);

// Features of `obs` that are not 0, "name=value" separated by spaces (any schema).
std::string NonZeroFeatures(const rulebase::Schema& schema, std::span<const double> obs);

}  // namespace rbs::cli

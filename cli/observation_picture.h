#pragma once
// Pictures of observations for the audit pages: the simulator's renderer when the rules are
// written against the highway schema, nothing for other schemas.
#include "audit/base_audit.h"
#include "rulebase/schema.h"

namespace rbs::cli {

// A renderer that draws a highway observation as SVG (sim::RenderObservationSvg), or an empty
// function when `schema` is not the built-in highway schema (its layout would not match).
audit::SvgRenderer ObservationPicture(const rulebase::Schema& schema);

}  // namespace rbs::cli

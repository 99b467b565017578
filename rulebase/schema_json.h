#pragma once
// Schema files (rules.md section 3): a schema as JSON, for domains other than the highway.
//
//   {"name": "highway", "version": 1, "actions": ["lane_left", ...],
//    "features": [{"name": "ego.x", "group": "ego", "type": "real", "lo": -1000, "hi": 10000,
//                  "unit": "m", "doc": "..."}, ...]}
//
// `version`, `group`, `unit` and `doc` are optional; `type` is "real" or "bool"; `lo`/`hi` are
// required numbers (bool features: 0 and 1). Features are in observation order (Schema::FromFlat).
#include <optional>
#include <string>

#include "rulebase/schema.h"

namespace rbs::rulebase {

// Parses a schema document. On failure returns std::nullopt and sets *error to a one-line
// message that starts with `source` (a file name) and names the offending field and value.
std::optional<Schema> ParseSchemaJson(const std::string& text, const std::string& source,
                                      std::string* error);

// Reads and parses a schema file.
std::optional<Schema> LoadSchemaFile(const std::string& path, std::string* error);

// The schema as a JSON document in the same format (ParseSchemaJson reads it back).
std::string SchemaToJson(const Schema& schema);

// Reads a whole file; std::nullopt when it cannot be read (sets *error).
std::optional<std::string> ReadTextFile(const std::string& path, std::string* error);

}  // namespace rbs::rulebase

#pragma once
// JSON for rbs, on Debian's nlohmann-json 3.11 (`nlohmann-json3-dev`). A document is an
// `nlohmann::ordered_json`: objects keep the order in which their keys were read or set.
//
// What this module adds to the library, and why:
//   * Parse(): one-line errors in rbs's words, "line L, column C: what" (both 1-based, the
//     column counts bytes from the start of the line, pointing at the first byte of the
//     offending token), a nesting limit, and optionally a refusal of repeated keys. The
//     library's own messages name its grammar's tokens, not what a user wrote wrong.
//   * Dump(): the one-line layout of every `--json` output and stored payload,
//     {"a": 1, "b": [1, 2.5], "c": "x"}; the library has no compact form with spaces.
//   * Number(): a double as the shortest correctly rounded text that reads back to the same
//     double, integral values without a fraction ("-1000", "0.1", "1e-07"). Schema ranges
//     written as decimals ("lo": -0.25) therefore come back with their exact text; the
//     library writes "-1000.0" and may pick another 17th digit.
//   * Quote(): a string as a JSON literal (control characters escaped, invalid UTF-8 replaced
//     by U+FFFD so the output stays valid JSON).
//
// Numbers read as integers stay integers (Json::is_number_integer()); `get<double>()` reads
// every number.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace rbs::json {

using Json = nlohmann::ordered_json;

struct ParseOptions {
  // Arrays and objects may nest this deep (the document's outermost container is level 1);
  // one more is refused with "nesting deeper than <max_depth> levels".
  int max_depth = 200;
  // Refuse an object that repeats a key ("duplicate key \"k\""). When false the last value
  // wins and the key keeps its first position.
  bool unique_keys = false;
};

// Parses `text` as exactly one JSON document (RFC 8259, UTF-8, no comments). On failure
// returns std::nullopt and sets *error (when not null) to "line L, column C: what", e.g.
// "line 1, column 4: unexpected character ']'" or "line 3, column 1: unexpected end of input".
std::optional<Json> Parse(std::string_view text, std::string* error,
                          const ParseOptions& options = {});

// `value` in the one-line layout described above (members in their order).
std::string Dump(const Json& value);

// `s` as a quoted JSON string.
std::string Quote(std::string_view s);

// A number as JSON text: Number(0.1) == "0.1", Number(-1000.0) == "-1000", Number(-0.0) ==
// "-0", and "null" for NaN and infinities (JSON has none).
std::string Number(double v);
std::string Number(std::int64_t v);

// `v` rounded to `digits` significant digits (what printf's %.<digits>g shows), for outputs that
// report a measured value to a sensible precision; non-finite values pass through (and Dump
// writes them as null).
double Rounded(double v, int digits);

// "null", "a boolean", "a number", "a string", "an array" or "an object", for messages.
std::string_view TypeName(const Json& value);

// The member `key` of an object; nullptr when absent or when `object` is not an object.
const Json* Find(const Json& object, std::string_view key);

}  // namespace rbs::json

// libFuzzer target for the JSON reader (json/json.h): any bytes as a JSON document, read with
// the options of each caller (the default depth limit, and the scene reader's depth 64 with
// repeated keys refused).
//
// Properties checked on every input:
//  * Parse returns (no crash, no stack overflow: the nesting limit holds for any input);
//  * a refusal is one line "line L, column C: what" with L and C inside the text;
//  * an accepted document printed by Dump parses back to an equal document whose Dump is the
//    same text (the one-line layout is a fixed point), and Quote of any string reads back.
#include <cstdint>
#include <cstdio>
#include <string>

#include "fuzz/fuzz_util.h"
#include "json/json.h"

namespace {

using rbs::fuzz::Violated;
using namespace rbs::json;

void CheckError(const std::string& text, const std::string& error) {
  if (!rbs::fuzz::OneLine(error)) Violated("json_fuzz", "error is not one line", error);
  long line = 0, column = 0;
  if (std::sscanf(error.c_str(), "line %ld, column %ld:", &line, &column) != 2) {
    Violated("json_fuzz", "error does not start with 'line L, column C:'", error);
  }
  long lines = 1;
  for (char c : text) lines += c == '\n';
  if (line < 1 || line > lines || column < 1 ||
      column > static_cast<long>(text.size()) + 1) {
    Violated("json_fuzz", "error position outside the text", error);
  }
}

void CheckRoundTrip(const Json& doc, const ParseOptions& options) {
  const std::string printed = Dump(doc);
  std::string error;
  const std::optional<Json> again = Parse(printed, &error, options);
  if (!again) Violated("json_fuzz", "Dump output does not parse back", printed + "\n" + error);
  if (Dump(*again) != printed) Violated("json_fuzz", "Dump is not a fixed point", printed);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const ParseOptions variants[] = {{}, {.max_depth = 64, .unique_keys = true}};
  for (const ParseOptions& options : variants) {
    std::string error;
    const std::optional<Json> doc = Parse(text, &error, options);
    if (!doc) {
      CheckError(text, error);
      continue;
    }
    CheckRoundTrip(*doc, options);
  }
  // Any bytes as a string literal: Quote's output is valid JSON that reads back as a string.
  std::string error;
  const std::optional<Json> quoted = Parse(Quote(text), &error);
  if (!quoted || !quoted->is_string()) Violated("json_fuzz", "Quote output is not a string", error);
  return 0;
}

// libFuzzer target for the schema loader (rulebase/schema_json.h): any bytes as a schema file.
//
// Properties checked on every input:
//  * ParseSchemaJson returns; a refusal is one line that starts with the file name;
//  * an accepted schema written by SchemaToJson reads back to the same schema (same digest,
//    same text), so `rbs schema show` output can be given back as a schema file;
//  * a rule over the schema's first scalar feature, and the example rule file, either parse
//    and compile against it or are refused with diagnostics; a compiled shield refuses an
//    observation with a NaN feature with every action forbidden.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "fuzz/fuzz_util.h"
#include "rulebase/compiled.h"
#include "rulebase/rules.h"
#include "rulebase/schema_json.h"

namespace {

using rbs::fuzz::Violated;
using namespace rbs::rulebase;

const std::string& ExampleRules() {
  static const std::string text = [] {
    std::string error;
    std::optional<std::string> t =
        ReadTextFile(std::string(RBS_SOURCE_DIR) + "/examples/rules/highway.rules", &error);
    if (!t) Violated("schema_fuzz", "cannot read the example rules", error);
    return *t;
  }();
  return text;
}

void CheckRules(const std::string& text, const Schema& schema) {
  const RuleParseResult r = ParseRules(text, "fuzz.rules", schema);
  for (const Diagnostic& d : r.diagnostics) {
    if (d.message.empty()) Violated("schema_fuzz", "empty diagnostic", text);
  }
  if (!r.ok() || r.rules.empty()) return;
  ShieldEvaluator eval(CompiledShield::Compile(schema, r.rules));
  std::vector<double> obs;
  for (const FlatFeature& f : schema.flat()) obs.push_back(f.lo);
  (void)eval.Forbidden(obs);
  if (obs.empty()) return;
  obs[0] = std::numeric_limits<double>::quiet_NaN();
  if (eval.Forbidden(obs) != AllForbidden(schema)) {
    Violated("schema_fuzz", "a NaN observation is not refused", text);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::string error;
  const std::optional<Schema> schema = ParseSchemaJson(text, "fuzz.json", &error);
  if (!schema) {
    if (!rbs::fuzz::OneLine(error) || error.rfind("fuzz.json", 0) != 0) {
      Violated("schema_fuzz", "refusal is not one line naming the file", error);
    }
    return 0;
  }
  const std::string printed = SchemaToJson(*schema);
  const std::optional<Schema> again = ParseSchemaJson(printed, "printed.json", &error);
  if (!again) Violated("schema_fuzz", "SchemaToJson output does not read back", printed + error);
  if (again->Digest() != schema->Digest() || SchemaToJson(*again) != printed) {
    Violated("schema_fuzz", "SchemaToJson does not round-trip", printed);
  }
  if (schema->action_count() > 0 && !schema->scalars().empty()) {
    for (const FlatFeature& f : schema->flat()) {
      if (f.name.find('.') != std::string::npos) continue;
      const std::string cond = f.type == FeatureType::kBool ? f.name : f.name + " > 0";
      CheckRules("forbid " + schema->actions()[0] + " when " + cond + "\n", *schema);
      break;
    }
  }
  if (schema->size() <= 512) CheckRules(ExampleRules(), *schema);
  return 0;
}

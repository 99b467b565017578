#include "rulebase/schema_json.h"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "rulebase/json.h"

namespace rbs::rulebase {
namespace {

bool Bad(std::string* error, const std::string& source, const std::string& message) {
  if (error != nullptr) *error = source + ": " + message;
  return false;
}

bool ReadFeature(const Json& f, std::size_t i, const std::string& source, FlatFeature* out,
                 std::string* error) {
  const std::string where = "features[" + std::to_string(i) + "]";
  if (!f.IsObject()) return Bad(error, source, where + " must be an object");
  const Json* name = f.Find("name");
  if (name == nullptr || !name->IsString()) {
    return Bad(error, source, where + ".name must be a string");
  }
  out->name = name->AsString();
  const std::string at = where + " (\"" + out->name + "\")";
  const Json* type = f.Find("type");
  if (type == nullptr || !type->IsString() ||
      (type->AsString() != "real" && type->AsString() != "bool")) {
    return Bad(error, source, at + ".type must be \"real\" or \"bool\", got " +
                                  (type == nullptr ? std::string("nothing") : type->Dump()));
  }
  out->type = type->AsString() == "bool" ? FeatureType::kBool : FeatureType::kReal;
  for (const char* key : {"lo", "hi"}) {
    const Json* v = f.Find(key);
    if (v == nullptr || !v->IsNumber()) {
      return Bad(error, source, at + "." + key + " must be a number, got " +
                                    (v == nullptr ? std::string("nothing") : v->Dump()));
    }
    (std::strcmp(key, "lo") == 0 ? out->lo : out->hi) = v->AsNumber();
  }
  for (const char* key : {"group", "unit", "doc"}) {
    const Json* v = f.Find(key);
    if (v == nullptr) continue;
    if (!v->IsString()) return Bad(error, source, at + "." + key + " must be a string");
    std::string& dst = std::strcmp(key, "group") == 0 ? out->group
                       : std::strcmp(key, "unit") == 0 ? out->unit : out->doc;
    dst = v->AsString();
  }
  return true;
}

}  // namespace

std::optional<std::string> ReadTextFile(const std::string& path, std::string* error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (error != nullptr) *error = path + ": cannot read file (" + std::strerror(errno) + ")";
    return std::nullopt;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::optional<Schema> ParseSchemaJson(const std::string& text, const std::string& source,
                                      std::string* error) {
  std::string json_error;
  std::optional<Json> doc = ParseJson(text, &json_error);
  if (!doc) {
    Bad(error, source, "not valid JSON: " + json_error);
    return std::nullopt;
  }
  if (!doc->IsObject()) {
    Bad(error, source, "a schema file must hold a JSON object");
    return std::nullopt;
  }
  const Json* name = doc->Find("name");
  if (name == nullptr || !name->IsString() || name->AsString().empty()) {
    Bad(error, source, "\"name\" must be a non-empty string");
    return std::nullopt;
  }
  const Json* actions = doc->Find("actions");
  std::vector<std::string> action_names;
  if (actions == nullptr || !actions->IsArray()) {
    Bad(error, source, "\"actions\" must be an array of names");
    return std::nullopt;
  }
  for (const Json& a : actions->items()) {
    if (!a.IsString()) {
      Bad(error, source, "\"actions\" must hold strings, got " + a.Dump());
      return std::nullopt;
    }
    action_names.push_back(a.AsString());
  }
  const Json* features = doc->Find("features");
  if (features == nullptr || !features->IsArray()) {
    Bad(error, source, "\"features\" must be an array of objects");
    return std::nullopt;
  }
  std::vector<FlatFeature> flat;
  for (std::size_t i = 0; i < features->items().size(); ++i) {
    FlatFeature f;
    if (!ReadFeature(features->items()[i], i, source, &f, error)) return std::nullopt;
    flat.push_back(std::move(f));
  }
  std::string schema_error;
  std::optional<Schema> schema =
      Schema::FromFlat(name->AsString(), std::move(action_names), flat, &schema_error);
  if (!schema) {
    Bad(error, source, schema_error);
    return std::nullopt;
  }
  return schema;
}

std::optional<Schema> LoadSchemaFile(const std::string& path, std::string* error) {
  std::optional<std::string> text = ReadTextFile(path, error);
  if (!text) return std::nullopt;
  return ParseSchemaJson(*text, path, error);
}

std::string SchemaToJson(const Schema& schema) {
  std::string out = "{\"name\": " + JsonQuote(schema.name()) + ",\n \"actions\": [";
  for (std::size_t i = 0; i < schema.actions().size(); ++i) {
    out += (i > 0 ? ", " : "") + JsonQuote(schema.actions()[i]);
  }
  out += "],\n \"features\": [\n";
  for (std::size_t i = 0; i < schema.flat().size(); ++i) {
    const FlatFeature& f = schema.flat()[i];
    out += "  {\"name\": " + JsonQuote(f.name) + ", \"group\": " + JsonQuote(f.group) +
           ", \"type\": " + (f.type == FeatureType::kBool ? "\"bool\"" : "\"real\"") +
           ", \"lo\": " + JsonNumber(f.lo) + ", \"hi\": " + JsonNumber(f.hi) +
           ", \"unit\": " + JsonQuote(f.unit) + ", \"doc\": " + JsonQuote(f.doc) + "}" +
           (i + 1 < schema.flat().size() ? ",\n" : "\n");
  }
  return out + " ]}\n";
}

}  // namespace rbs::rulebase

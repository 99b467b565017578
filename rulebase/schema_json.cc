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

bool ReadNames(const Json& inv, const char* key, const std::string& where,
               const std::string& source, std::vector<std::string>* out, std::string* error) {
  const Json* v = inv.Find(key);
  if (v == nullptr) return true;
  if (!v->IsArray()) return Bad(error, source, where + "." + key + " must be an array of names");
  for (const Json& n : v->items()) {
    if (!n.IsString()) {
      return Bad(error, source, where + "." + key + " must hold strings, got " + n.Dump());
    }
    out->push_back(n.AsString());
  }
  return true;
}

// One entry of "invariants": {"kind": ..., "row": ..., "fields": [...], "features": [...],
// "tolerance": x, "radius": r}.
bool ReadInvariant(const Json& j, std::size_t i, const std::string& source, Schema* schema,
                   std::string* error) {
  const std::string where = "invariants[" + std::to_string(i) + "]";
  if (!j.IsObject()) return Bad(error, source, where + " must be an object");
  const Json* kind = j.Find("kind");
  Invariant inv;
  bool known = false;
  for (InvariantKind k : {InvariantKind::kAlways, InvariantKind::kUnitPair, InvariantKind::kDisc,
                          InvariantKind::kAbsentZero, InvariantKind::kPresentFirst,
                          InvariantKind::kOneHot, InvariantKind::kForward}) {
    if (kind != nullptr && kind->IsString() && kind->AsString() == InvariantKindName(k)) {
      inv.kind = k;
      known = true;
    }
  }
  if (!known) {
    return Bad(error, source,
               where + ".kind must be one of \"always\", \"unit\", \"disc\", "
                       "\"absent_zero\", \"present_first\", \"one_hot\", \"forward\", got " +
                   (kind == nullptr ? std::string("nothing") : kind->Dump()));
  }
  if (const Json* row = j.Find("row")) {
    if (!row->IsString()) return Bad(error, source, where + ".row must be a string");
    inv.row = row->AsString();
  }
  if (!ReadNames(j, "fields", where, source, &inv.fields, error) ||
      !ReadNames(j, "features", where, source, &inv.features, error)) {
    return false;
  }
  for (const char* key : {"tolerance", "radius"}) {
    const Json* v = j.Find(key);
    if (v == nullptr) continue;
    if (!v->IsNumber()) {
      return Bad(error, source, where + "." + key + " must be a number, got " + v->Dump());
    }
    (std::strcmp(key, "tolerance") == 0 ? inv.tolerance : inv.radius) = v->AsNumber();
  }
  std::string why;
  if (!schema->AddInvariant(std::move(inv), &why)) return Bad(error, source, where + ": " + why);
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
  if (const Json* invariants = doc->Find("invariants")) {
    if (!invariants->IsArray()) {
      Bad(error, source, "\"invariants\" must be an array of objects");
      return std::nullopt;
    }
    for (std::size_t i = 0; i < invariants->items().size(); ++i) {
      if (!ReadInvariant(invariants->items()[i], i, source, &*schema, error)) return std::nullopt;
    }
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
  if (schema.invariants().empty()) return out + " ]}\n";
  out += " ],\n \"invariants\": [\n";
  auto names = [](const std::vector<std::string>& v) {
    std::string s = "[";
    for (std::size_t k = 0; k < v.size(); ++k) s += (k > 0 ? ", " : "") + JsonQuote(v[k]);
    return s + "]";
  };
  const std::vector<Invariant>& inv = schema.invariants();
  for (std::size_t i = 0; i < inv.size(); ++i) {
    out += "  {\"kind\": " + JsonQuote(InvariantKindName(inv[i].kind));
    if (!inv[i].row.empty()) out += ", \"row\": " + JsonQuote(inv[i].row);
    if (!inv[i].fields.empty()) out += ", \"fields\": " + names(inv[i].fields);
    if (!inv[i].features.empty()) out += ", \"features\": " + names(inv[i].features);
    if (inv[i].kind == InvariantKind::kUnitPair) {
      out += ", \"tolerance\": " + JsonNumber(inv[i].tolerance);
    }
    if (inv[i].kind == InvariantKind::kDisc) out += ", \"radius\": " + JsonNumber(inv[i].radius);
    out += std::string("}") + (i + 1 < inv.size() ? ",\n" : "\n");
  }
  return out + " ]}\n";
}

}  // namespace rbs::rulebase

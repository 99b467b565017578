#include "rulebase/schema_json.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "json/json.h"

namespace rbs::rulebase {
namespace {

using json::Json;

bool Bad(std::string* error, const std::string& source, const std::string& message) {
  if (error != nullptr) *error = source + ": " + message;
  return false;
}

bool ReadFeature(const Json& f, std::size_t i, const std::string& source, FlatFeature* out,
                 std::string* error) {
  const std::string where = "features[" + std::to_string(i) + "]";
  if (!f.is_object()) return Bad(error, source, where + " must be an object");
  const Json* name = json::Find(f, "name");
  if (name == nullptr || !name->is_string()) {
    return Bad(error, source, where + ".name must be a string");
  }
  out->name = name->get<std::string>();
  const std::string at = where + " (\"" + out->name + "\")";
  const Json* type = json::Find(f, "type");
  if (type == nullptr || !type->is_string() ||
      (type->get<std::string>() != "real" && type->get<std::string>() != "bool")) {
    return Bad(error, source, at + ".type must be \"real\" or \"bool\", got " +
                                  (type == nullptr ? std::string("nothing") : json::Dump(*type)));
  }
  out->type = type->get<std::string>() == "bool" ? FeatureType::kBool : FeatureType::kReal;
  for (const char* key : {"lo", "hi"}) {
    const Json* v = json::Find(f, key);
    if (v == nullptr || !v->is_number()) {
      return Bad(error, source, at + "." + key + " must be a number, got " +
                                    (v == nullptr ? std::string("nothing") : json::Dump(*v)));
    }
    (std::strcmp(key, "lo") == 0 ? out->lo : out->hi) = v->get<double>();
  }
  for (const char* key : {"group", "unit", "doc"}) {
    const Json* v = json::Find(f, key);
    if (v == nullptr) continue;
    if (!v->is_string()) return Bad(error, source, at + "." + key + " must be a string");
    std::string& dst = std::strcmp(key, "group") == 0 ? out->group
                       : std::strcmp(key, "unit") == 0 ? out->unit : out->doc;
    dst = v->get<std::string>();
  }
  return true;
}

bool ReadNames(const Json& inv, const char* key, const std::string& where,
               const std::string& source, std::vector<std::string>* out, std::string* error) {
  const Json* v = json::Find(inv, key);
  if (v == nullptr) return true;
  if (!v->is_array()) return Bad(error, source, where + "." + key + " must be an array of names");
  for (const Json& n : *v) {
    if (!n.is_string()) {
      return Bad(error, source, where + "." + key + " must hold strings, got " + json::Dump(n));
    }
    out->push_back(n.get<std::string>());
  }
  return true;
}

// One entry of "invariants": {"kind": ..., "row": ..., "fields": [...], "features": [...],
// "tolerance": x, "radius": r}.
bool ReadInvariant(const Json& j, std::size_t i, const std::string& source, Schema* schema,
                   std::string* error) {
  const std::string where = "invariants[" + std::to_string(i) + "]";
  if (!j.is_object()) return Bad(error, source, where + " must be an object");
  const Json* kind = json::Find(j, "kind");
  Invariant inv;
  const std::optional<InvariantKind> k =
      kind != nullptr && kind->is_string() ? InvariantKindFromName(kind->get<std::string>())
                                           : std::nullopt;
  if (!k) {
    return Bad(error, source,
               where + ".kind must be one of \"always\", \"unit\", \"disc\", "
                       "\"absent_zero\", \"present_first\", \"one_hot\", \"forward\", got " +
                   (kind == nullptr ? std::string("nothing") : json::Dump(*kind)));
  }
  inv.kind = *k;
  if (const Json* row = json::Find(j, "row")) {
    if (!row->is_string()) return Bad(error, source, where + ".row must be a string");
    inv.row = row->get<std::string>();
  }
  if (!ReadNames(j, "fields", where, source, &inv.fields, error) ||
      !ReadNames(j, "features", where, source, &inv.features, error)) {
    return false;
  }
  for (const char* key : {"tolerance", "radius"}) {
    const Json* v = json::Find(j, key);
    if (v == nullptr) continue;
    if (!v->is_number()) {
      return Bad(error, source, where + "." + key + " must be a number, got " + json::Dump(*v));
    }
    (std::strcmp(key, "tolerance") == 0 ? inv.tolerance : inv.radius) = v->get<double>();
  }
  std::string why;
  if (!schema->AddInvariant(std::move(inv), &why)) return Bad(error, source, where + ": " + why);
  return true;
}

}  // namespace

std::optional<std::string> ReadTextFile(const std::string& path, std::string* error) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    if (error != nullptr) *error = path + ": is a directory, not a file";
    return std::nullopt;
  }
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
  std::optional<Json> doc = json::Parse(text, &json_error);
  if (!doc) {
    Bad(error, source, "not valid JSON: " + json_error);
    return std::nullopt;
  }
  if (!doc->is_object()) {
    Bad(error, source, "a schema file must hold a JSON object");
    return std::nullopt;
  }
  const Json* name = json::Find(*doc, "name");
  if (name == nullptr || !name->is_string() || name->get<std::string>().empty()) {
    Bad(error, source, "\"name\" must be a non-empty string");
    return std::nullopt;
  }
  const Json* actions = json::Find(*doc, "actions");
  std::vector<std::string> action_names;
  if (actions == nullptr || !actions->is_array()) {
    Bad(error, source, "\"actions\" must be an array of names");
    return std::nullopt;
  }
  for (const Json& a : *actions) {
    if (!a.is_string()) {
      Bad(error, source, "\"actions\" must hold strings, got " + json::Dump(a));
      return std::nullopt;
    }
    action_names.push_back(a.get<std::string>());
  }
  const Json* features = json::Find(*doc, "features");
  if (features == nullptr || !features->is_array()) {
    Bad(error, source, "\"features\" must be an array of objects");
    return std::nullopt;
  }
  std::vector<FlatFeature> flat;
  for (std::size_t i = 0; i < features->size(); ++i) {
    FlatFeature f;
    if (!ReadFeature((*features)[i], i, source, &f, error)) return std::nullopt;
    flat.push_back(std::move(f));
  }
  std::string schema_error;
  std::optional<Schema> schema =
      Schema::FromFlat(name->get<std::string>(), std::move(action_names), flat, &schema_error);
  if (!schema) {
    Bad(error, source, schema_error);
    return std::nullopt;
  }
  if (const Json* invariants = json::Find(*doc, "invariants")) {
    if (!invariants->is_array()) {
      Bad(error, source, "\"invariants\" must be an array of objects");
      return std::nullopt;
    }
    for (std::size_t i = 0; i < invariants->size(); ++i) {
      if (!ReadInvariant((*invariants)[i], i, source, &*schema, error)) return std::nullopt;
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
  std::string out = "{\"name\": " + json::Quote(schema.name()) + ",\n \"actions\": [";
  for (std::size_t i = 0; i < schema.actions().size(); ++i) {
    out += (i > 0 ? ", " : "") + json::Quote(schema.actions()[i]);
  }
  out += "],\n \"features\": [\n";
  for (std::size_t i = 0; i < schema.flat().size(); ++i) {
    const FlatFeature& f = schema.flat()[i];
    out += "  {\"name\": " + json::Quote(f.name) + ", \"group\": " + json::Quote(f.group) +
           ", \"type\": " + (f.type == FeatureType::kBool ? "\"bool\"" : "\"real\"") +
           ", \"lo\": " + json::Number(f.lo) + ", \"hi\": " + json::Number(f.hi) +
           ", \"unit\": " + json::Quote(f.unit) + ", \"doc\": " + json::Quote(f.doc) + "}" +
           (i + 1 < schema.flat().size() ? ",\n" : "\n");
  }
  if (schema.invariants().empty()) return out + " ]}\n";
  out += " ],\n \"invariants\": [\n";
  auto names = [](const std::vector<std::string>& v) {
    std::string s = "[";
    for (std::size_t k = 0; k < v.size(); ++k) s += (k > 0 ? ", " : "") + json::Quote(v[k]);
    return s + "]";
  };
  const std::vector<Invariant>& inv = schema.invariants();
  for (std::size_t i = 0; i < inv.size(); ++i) {
    out += "  {\"kind\": " + json::Quote(InvariantKindName(inv[i].kind));
    if (!inv[i].row.empty()) out += ", \"row\": " + json::Quote(inv[i].row);
    if (!inv[i].fields.empty()) out += ", \"fields\": " + names(inv[i].fields);
    if (!inv[i].features.empty()) out += ", \"features\": " + names(inv[i].features);
    if (inv[i].kind == InvariantKind::kUnitPair) {
      out += ", \"tolerance\": " + json::Number(inv[i].tolerance);
    }
    if (inv[i].kind == InvariantKind::kDisc) out += ", \"radius\": " + json::Number(inv[i].radius);
    out += std::string("}") + (i + 1 < inv.size() ? ",\n" : "\n");
  }
  return out + " ]}\n";
}

}  // namespace rbs::rulebase

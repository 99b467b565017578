#pragma once
// A small JSON reader (RFC 8259 subset: no \u surrogate pairs beyond the BMP), std only, for
// scene files and config values. Objects keep their key order.
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace rbs::sim {

class JsonValue {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_bool() const { return type_ == Type::kBool; }
  bool is_number() const { return type_ == Type::kNumber; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_object() const { return type_ == Type::kObject; }
  bool boolean() const { return bool_; }
  double number() const { return number_; }
  const std::string& string() const { return string_; }
  const std::vector<JsonValue>& array() const { return array_; }
  const std::vector<std::pair<std::string, JsonValue>>& object() const { return object_; }
  // Member by key, nullptr when absent (objects only).
  const JsonValue* Find(std::string_view key) const;
  // "null", "true", "a number", "a string", "an array", "an object".
  std::string_view TypeName() const;

  static JsonValue Null() { return JsonValue(); }
  static JsonValue Bool(bool b);
  static JsonValue Number(double d);
  static JsonValue String(std::string s);
  static JsonValue Array(std::vector<JsonValue> a);
  static JsonValue Object(std::vector<std::pair<std::string, JsonValue>> o);

 private:
  Type type_ = Type::kNull;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::vector<JsonValue> array_;
  std::vector<std::pair<std::string, JsonValue>> object_;
};

// Parses `text` as one JSON document. On error returns false and sets `error` to
// "line L, column C: what" (nothing else is changed).
bool ParseJson(std::string_view text, JsonValue* out, std::string* error);

}  // namespace rbs::sim

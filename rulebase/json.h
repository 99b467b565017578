#pragma once
// A small JSON reader and writer (RFC 8259 subset: no surrogate-pair decoding beyond the BMP
// escape form, numbers as doubles). Used for schema files, evidence columns and --json output.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rbs::rulebase {

class Json {
 public:
  enum class Kind : std::uint8_t { kNull, kBool, kNumber, kString, kArray, kObject };

  Json() = default;  // null
  static Json Bool(bool b);
  static Json Number(double d);
  static Json String(std::string s);
  static Json Array();
  static Json Object();

  Kind kind() const { return kind_; }
  bool IsNull() const { return kind_ == Kind::kNull; }
  bool IsBool() const { return kind_ == Kind::kBool; }
  bool IsNumber() const { return kind_ == Kind::kNumber; }
  bool IsString() const { return kind_ == Kind::kString; }
  bool IsArray() const { return kind_ == Kind::kArray; }
  bool IsObject() const { return kind_ == Kind::kObject; }

  bool AsBool() const { return bool_; }
  double AsNumber() const { return number_; }
  const std::string& AsString() const { return string_; }
  const std::vector<Json>& items() const { return items_; }
  // Object members in insertion order (the writer keeps that order).
  const std::vector<std::pair<std::string, Json>>& members() const { return members_; }

  // Object access: nullptr when absent or not an object.
  const Json* Find(const std::string& key) const;
  // Appends to an array / sets (or appends) an object member; returns *this.
  Json& Push(Json v);
  Json& Set(const std::string& key, Json v);

  // Compact text, members in insertion order, numbers with up to 17 significant digits
  // (integers print without a fraction).
  std::string Dump() const;

 private:
  Kind kind_ = Kind::kNull;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> members_;
};

// Parses one JSON document. On failure returns std::nullopt and sets *error to
// "line L, column C: message".
std::optional<Json> ParseJson(const std::string& text, std::string* error);

// `s` as a quoted JSON string with escapes.
std::string JsonQuote(const std::string& s);

// A double as JSON text (shortest form that reads back exactly).
std::string JsonNumber(double d);

}  // namespace rbs::rulebase

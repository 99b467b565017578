#include "sim/json.h"

#include <cstdlib>

namespace rbs::sim {

const JsonValue* JsonValue::Find(std::string_view key) const {
  for (const auto& [k, v] : object_) {
    if (k == key) return &v;
  }
  return nullptr;
}

std::string_view JsonValue::TypeName() const {
  switch (type_) {
    case Type::kNull: return "null";
    case Type::kBool: return "a boolean";
    case Type::kNumber: return "a number";
    case Type::kString: return "a string";
    case Type::kArray: return "an array";
    case Type::kObject: return "an object";
  }
  return "?";
}

JsonValue JsonValue::Bool(bool b) {
  JsonValue v;
  v.type_ = Type::kBool;
  v.bool_ = b;
  return v;
}
JsonValue JsonValue::Number(double d) {
  JsonValue v;
  v.type_ = Type::kNumber;
  v.number_ = d;
  return v;
}
JsonValue JsonValue::String(std::string s) {
  JsonValue v;
  v.type_ = Type::kString;
  v.string_ = std::move(s);
  return v;
}
JsonValue JsonValue::Array(std::vector<JsonValue> a) {
  JsonValue v;
  v.type_ = Type::kArray;
  v.array_ = std::move(a);
  return v;
}
JsonValue JsonValue::Object(std::vector<std::pair<std::string, JsonValue>> o) {
  JsonValue v;
  v.type_ = Type::kObject;
  v.object_ = std::move(o);
  return v;
}

namespace {

class Parser {
 public:
  explicit Parser(std::string_view t) : t_(t) {}

  bool Document(JsonValue* out) {
    Skip();
    if (!Value(out, 0)) return false;
    Skip();
    if (p_ != t_.size()) return Fail("unexpected text after the JSON value");
    return true;
  }
  std::string error;

 private:
  bool Fail(const std::string& what) {
    int line = 1, col = 1;
    for (size_t i = 0; i < p_ && i < t_.size(); ++i) {
      if (t_[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    error = "line " + std::to_string(line) + ", column " + std::to_string(col) + ": " + what;
    return false;
  }
  void Skip() {
    while (p_ < t_.size() && (t_[p_] == ' ' || t_[p_] == '\t' || t_[p_] == '\n' || t_[p_] == '\r'))
      ++p_;
  }
  bool Literal(std::string_view word) {
    if (t_.substr(p_, word.size()) != word) return false;
    p_ += word.size();
    return true;
  }
  bool Value(JsonValue* out, int depth) {
    if (depth > 64) return Fail("nesting deeper than 64 levels");
    if (p_ >= t_.size()) return Fail("unexpected end of input");
    const char c = t_[p_];
    if (c == '{') return ObjectValue(out, depth);
    if (c == '[') return ArrayValue(out, depth);
    if (c == '"') {
      std::string s;
      if (!StringValue(&s)) return false;
      *out = JsonValue::String(std::move(s));
      return true;
    }
    if (Literal("true")) { *out = JsonValue::Bool(true); return true; }
    if (Literal("false")) { *out = JsonValue::Bool(false); return true; }
    if (Literal("null")) { *out = JsonValue::Null(); return true; }
    if (c == '-' || (c >= '0' && c <= '9')) return NumberValue(out);
    return Fail(std::string("unexpected character '") + c + "'");
  }
  bool NumberValue(JsonValue* out) {
    const size_t start = p_;
    if (t_[p_] == '-') ++p_;
    auto digits = [&] {
      size_t n = 0;
      while (p_ < t_.size() && t_[p_] >= '0' && t_[p_] <= '9') { ++p_; ++n; }
      return n;
    };
    if (digits() == 0) return Fail("bad number");
    if (p_ < t_.size() && t_[p_] == '.') {
      ++p_;
      if (digits() == 0) return Fail("bad number");
    }
    if (p_ < t_.size() && (t_[p_] == 'e' || t_[p_] == 'E')) {
      ++p_;
      if (p_ < t_.size() && (t_[p_] == '+' || t_[p_] == '-')) ++p_;
      if (digits() == 0) return Fail("bad number");
    }
    const std::string text(t_.substr(start, p_ - start));
    *out = JsonValue::Number(std::strtod(text.c_str(), nullptr));
    return true;
  }
  bool StringValue(std::string* s) {
    ++p_;  // opening quote
    while (p_ < t_.size()) {
      const char c = t_[p_++];
      if (c == '"') return true;
      if (static_cast<unsigned char>(c) < 0x20) return Fail("control character in string");
      if (c != '\\') {
        s->push_back(c);
        continue;
      }
      if (p_ >= t_.size()) break;
      const char e = t_[p_++];
      switch (e) {
        case '"': s->push_back('"'); break;
        case '\\': s->push_back('\\'); break;
        case '/': s->push_back('/'); break;
        case 'b': s->push_back('\b'); break;
        case 'f': s->push_back('\f'); break;
        case 'n': s->push_back('\n'); break;
        case 'r': s->push_back('\r'); break;
        case 't': s->push_back('\t'); break;
        case 'u': {
          if (p_ + 4 > t_.size()) return Fail("bad \\u escape");
          const unsigned cp = std::strtoul(std::string(t_.substr(p_, 4)).c_str(), nullptr, 16);
          p_ += 4;
          if (cp < 0x80) {
            s->push_back(static_cast<char>(cp));
          } else if (cp < 0x800) {
            s->push_back(static_cast<char>(0xC0 | (cp >> 6)));
            s->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
          } else {
            s->push_back(static_cast<char>(0xE0 | (cp >> 12)));
            s->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
            s->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
          }
          break;
        }
        default: return Fail(std::string("bad escape '\\") + e + "'");
      }
    }
    return Fail("unterminated string");
  }
  bool ArrayValue(JsonValue* out, int depth) {
    ++p_;
    std::vector<JsonValue> items;
    Skip();
    if (p_ < t_.size() && t_[p_] == ']') {
      ++p_;
      *out = JsonValue::Array(std::move(items));
      return true;
    }
    while (true) {
      Skip();
      JsonValue v;
      if (!Value(&v, depth + 1)) return false;
      items.push_back(std::move(v));
      Skip();
      if (p_ >= t_.size()) return Fail("unterminated array");
      if (t_[p_] == ',') { ++p_; continue; }
      if (t_[p_] == ']') { ++p_; break; }
      return Fail("expected ',' or ']' in array");
    }
    *out = JsonValue::Array(std::move(items));
    return true;
  }
  bool ObjectValue(JsonValue* out, int depth) {
    ++p_;
    std::vector<std::pair<std::string, JsonValue>> members;
    Skip();
    if (p_ < t_.size() && t_[p_] == '}') {
      ++p_;
      *out = JsonValue::Object(std::move(members));
      return true;
    }
    while (true) {
      Skip();
      if (p_ >= t_.size() || t_[p_] != '"') return Fail("expected a string key");
      std::string key;
      if (!StringValue(&key)) return false;
      for (const auto& m : members) {
        if (m.first == key) return Fail("duplicate key \"" + key + "\"");
      }
      Skip();
      if (p_ >= t_.size() || t_[p_] != ':') return Fail("expected ':' after key");
      ++p_;
      Skip();
      JsonValue v;
      if (!Value(&v, depth + 1)) return false;
      members.emplace_back(std::move(key), std::move(v));
      Skip();
      if (p_ >= t_.size()) return Fail("unterminated object");
      if (t_[p_] == ',') { ++p_; continue; }
      if (t_[p_] == '}') { ++p_; break; }
      return Fail("expected ',' or '}' in object");
    }
    *out = JsonValue::Object(std::move(members));
    return true;
  }

  std::string_view t_;
  size_t p_ = 0;
};

}  // namespace

bool ParseJson(std::string_view text, JsonValue* out, std::string* error) {
  Parser p(text);
  JsonValue v;
  if (!p.Document(&v)) {
    *error = p.error;
    return false;
  }
  *out = std::move(v);
  return true;
}

}  // namespace rbs::sim

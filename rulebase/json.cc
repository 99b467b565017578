#include "rulebase/json.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace rbs::rulebase {

Json Json::Bool(bool b) {
  Json j;
  j.kind_ = Kind::kBool;
  j.bool_ = b;
  return j;
}
Json Json::Number(double d) {
  Json j;
  j.kind_ = Kind::kNumber;
  j.number_ = d;
  return j;
}
Json Json::String(std::string s) {
  Json j;
  j.kind_ = Kind::kString;
  j.string_ = std::move(s);
  return j;
}
Json Json::Array() {
  Json j;
  j.kind_ = Kind::kArray;
  return j;
}
Json Json::Object() {
  Json j;
  j.kind_ = Kind::kObject;
  return j;
}

const Json* Json::Find(const std::string& key) const {
  if (kind_ != Kind::kObject) return nullptr;
  for (const auto& [k, v] : members_) {
    if (k == key) return &v;
  }
  return nullptr;
}

Json& Json::Push(Json v) {
  items_.push_back(std::move(v));
  return *this;
}

Json& Json::Set(const std::string& key, Json v) {
  for (auto& [k, old] : members_) {
    if (k == key) {
      old = std::move(v);
      return *this;
    }
  }
  members_.emplace_back(key, std::move(v));
  return *this;
}

std::string JsonQuote(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out.push_back(c);
        }
    }
  }
  out.push_back('"');
  return out;
}

std::string JsonNumber(double d) {
  if (!std::isfinite(d)) return "null";
  if (d == std::floor(d) && std::fabs(d) < 1e15) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.0f", d);
    return buf;
  }
  char buf[40];
  for (int prec = 6; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, d);
    if (std::strtod(buf, nullptr) == d) break;
  }
  return buf;
}

std::string Json::Dump() const {
  switch (kind_) {
    case Kind::kNull: return "null";
    case Kind::kBool: return bool_ ? "true" : "false";
    case Kind::kNumber: return JsonNumber(number_);
    case Kind::kString: return JsonQuote(string_);
    case Kind::kArray: {
      std::string out = "[";
      for (std::size_t i = 0; i < items_.size(); ++i) {
        if (i > 0) out += ", ";
        out += items_[i].Dump();
      }
      return out + "]";
    }
    case Kind::kObject: {
      std::string out = "{";
      for (std::size_t i = 0; i < members_.size(); ++i) {
        if (i > 0) out += ", ";
        out += JsonQuote(members_[i].first) + ": " + members_[i].second.Dump();
      }
      return out + "}";
    }
  }
  return "null";
}

namespace {

class Reader {
 public:
  Reader(const std::string& text, std::string* error) : s_(text), error_(error) {}

  std::optional<Json> Document() {
    std::optional<Json> v = Value(0);
    if (!v) return std::nullopt;
    Space();
    if (i_ != s_.size()) return Fail("unexpected text after the JSON value");
    return v;
  }

 private:
  std::optional<Json> Fail(const std::string& message) {
    int line = 1, col = 1;
    for (std::size_t k = 0; k < i_ && k < s_.size(); ++k) {
      if (s_[k] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    if (error_ != nullptr && error_->empty()) {
      *error_ = "line " + std::to_string(line) + ", column " + std::to_string(col) + ": " +
                message;
    }
    return std::nullopt;
  }

  void Space() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\t' ||
                              s_[i_] == '\r')) {
      ++i_;
    }
  }

  bool Literal(const char* word) {
    std::size_t k = 0;
    while (word[k] != '\0') {
      if (i_ + k >= s_.size() || s_[i_ + k] != word[k]) return false;
      ++k;
    }
    i_ += k;
    return true;
  }

  std::optional<std::string> String() {
    ++i_;  // opening quote
    std::string out;
    while (i_ < s_.size() && s_[i_] != '"') {
      char c = s_[i_++];
      if (static_cast<unsigned char>(c) < 0x20) {
        --i_;
        Fail("control character in a string");
        return std::nullopt;
      }
      if (c != '\\') {
        out.push_back(c);
        continue;
      }
      if (i_ >= s_.size()) break;
      c = s_[i_++];
      switch (c) {
        case '"': case '\\': case '/': out.push_back(c); break;
        case 'n': out.push_back('\n'); break;
        case 't': out.push_back('\t'); break;
        case 'r': out.push_back('\r'); break;
        case 'b': out.push_back('\b'); break;
        case 'f': out.push_back('\f'); break;
        case 'u': {
          if (i_ + 4 > s_.size()) break;
          const unsigned code = static_cast<unsigned>(std::strtoul(s_.substr(i_, 4).c_str(),
                                                                   nullptr, 16));
          i_ += 4;
          if (code < 0x80) {
            out.push_back(static_cast<char>(code));
          } else if (code < 0x800) {
            out.push_back(static_cast<char>(0xC0 | (code >> 6)));
            out.push_back(static_cast<char>(0x80 | (code & 0x3F)));
          } else {
            out.push_back(static_cast<char>(0xE0 | (code >> 12)));
            out.push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3F)));
            out.push_back(static_cast<char>(0x80 | (code & 0x3F)));
          }
          break;
        }
        default:
          --i_;
          Fail(std::string("bad escape \\") + c);
          return std::nullopt;
      }
    }
    if (i_ >= s_.size()) {
      Fail("unterminated string");
      return std::nullopt;
    }
    ++i_;
    return out;
  }

  std::optional<Json> Value(int depth) {
    if (depth > 200) return Fail("nesting too deep");
    Space();
    if (i_ >= s_.size()) return Fail("unexpected end of input");
    const char c = s_[i_];
    if (c == '{') return ObjectValue(depth);
    if (c == '[') return ArrayValue(depth);
    if (c == '"') {
      std::optional<std::string> str = String();
      if (!str) return std::nullopt;
      return Json::String(*str);
    }
    if (Literal("true")) return Json::Bool(true);
    if (Literal("false")) return Json::Bool(false);
    if (Literal("null")) return Json();
    if (c == '-' || (c >= '0' && c <= '9')) {
      const char* begin = s_.c_str() + i_;
      char* end = nullptr;
      const double d = std::strtod(begin, &end);
      if (end == begin) return Fail("bad number");
      i_ += static_cast<std::size_t>(end - begin);
      return Json::Number(d);
    }
    return Fail(std::string("unexpected character '") + c + "'");
  }

  std::optional<Json> ArrayValue(int depth) {
    ++i_;
    Json arr = Json::Array();
    Space();
    if (i_ < s_.size() && s_[i_] == ']') {
      ++i_;
      return arr;
    }
    for (;;) {
      std::optional<Json> v = Value(depth + 1);
      if (!v) return std::nullopt;
      arr.Push(std::move(*v));
      Space();
      if (i_ < s_.size() && s_[i_] == ',') {
        ++i_;
        continue;
      }
      if (i_ < s_.size() && s_[i_] == ']') {
        ++i_;
        return arr;
      }
      return Fail("expected ',' or ']' in an array");
    }
  }

  std::optional<Json> ObjectValue(int depth) {
    ++i_;
    Json obj = Json::Object();
    Space();
    if (i_ < s_.size() && s_[i_] == '}') {
      ++i_;
      return obj;
    }
    for (;;) {
      Space();
      if (i_ >= s_.size() || s_[i_] != '"') return Fail("expected a member name in quotes");
      std::optional<std::string> key = String();
      if (!key) return std::nullopt;
      Space();
      if (i_ >= s_.size() || s_[i_] != ':') return Fail("expected ':' after a member name");
      ++i_;
      std::optional<Json> v = Value(depth + 1);
      if (!v) return std::nullopt;
      obj.Set(*key, std::move(*v));
      Space();
      if (i_ < s_.size() && s_[i_] == ',') {
        ++i_;
        continue;
      }
      if (i_ < s_.size() && s_[i_] == '}') {
        ++i_;
        return obj;
      }
      return Fail("expected ',' or '}' in an object");
    }
  }

  const std::string& s_;
  std::string* error_;
  std::size_t i_ = 0;
};

}  // namespace

std::optional<Json> ParseJson(const std::string& text, std::string* error) {
  if (error != nullptr) error->clear();
  return Reader(text, error).Document();
}

}  // namespace rbs::rulebase

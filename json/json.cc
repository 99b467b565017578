#include "json/json.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <vector>

namespace rbs::json {
namespace {

// A pointer into the text that records the furthest byte the library has read, so that a
// refusal from the SAX handler (nesting, a repeated key) can name its position too.
class CountingIterator {
 public:
  using iterator_category = std::forward_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char*;
  using reference = const char&;

  CountingIterator(const char* p, const char** furthest) : p_(p), furthest_(furthest) {}
  reference operator*() const { return *p_; }
  CountingIterator& operator++() {
    *furthest_ = ++p_;
    return *this;
  }
  CountingIterator operator++(int) {
    CountingIterator old = *this;
    ++*this;
    return old;
  }
  bool operator==(const CountingIterator& o) const { return p_ == o.p_; }
  bool operator!=(const CountingIterator& o) const { return p_ != o.p_; }

 private:
  const char* p_;
  const char** furthest_;
};

bool Contains(const std::string& s, const char* part) { return s.find(part) != std::string::npos; }

// A byte for a one-line message: "character 'x'" when printable ASCII, else "byte 0x0a", so a
// newline, a NUL or a stray UTF-8 byte in the input never breaks the message's line.
std::string ByteText(char c) {
  const unsigned char u = static_cast<unsigned char>(c);
  if (u >= 0x20 && u < 0x7f) return std::string("character '") + c + "'";
  char buf[16];
  std::snprintf(buf, sizeof buf, "byte 0x%02x", u);
  return buf;
}

// The offset of the first byte of the offending token and our wording, from the library's
// report: `position` counts the bytes it read, `token` is the token's text, `what` names the
// grammar rule ("while parsing array") and, for a token the lexer refused, "; last read:".
struct Located {
  std::size_t offset;
  std::string what;
};

// Our wording for the grammar rule the library was in ("while parsing array") when it met
// the token at `offset`.
Located InContext(std::string_view text, std::size_t offset, const std::string& w) {
  if (Contains(w, "; expected end of input")) {
    return {offset, "unexpected text after the JSON value"};
  }
  if (Contains(w, "while parsing object key")) return {offset, "expected a member name in quotes"};
  if (Contains(w, "while parsing object separator")) {
    return {offset, "expected ':' after a member name"};
  }
  if (Contains(w, "while parsing object -")) return {offset, "expected ',' or '}' in an object"};
  if (Contains(w, "while parsing array -")) return {offset, "expected ',' or ']' in an array"};
  if (offset >= text.size()) return {text.size(), "unexpected end of input"};
  return {offset, "unexpected " + ByteText(text[offset])};
}

// A token the lexer refused; `offset` is the byte it stopped at.
Located LexerError(std::string_view text, std::size_t offset, const std::string& w) {
  if (Contains(w, "control character")) return {offset, "control character in a string"};
  if (Contains(w, "after backslash")) {
    if (offset < text.size() && text[offset] >= 0x21 && text[offset] < 0x7f) {
      return {offset, std::string("bad escape \\") + text[offset]};
    }
    return {offset, "bad escape: a backslash followed by " +
                        (offset < text.size() ? ByteText(text[offset]) : "the end of input")};
  }
  if (Contains(w, "missing closing quote")) return {offset, "unterminated string"};
  if (Contains(w, "4 hex digits")) return {offset, "bad \\u escape"};
  if (Contains(w, "surrogate")) return {offset, "bad \\u escape (an unpaired surrogate)"};
  if (Contains(w, "UTF-8")) return {offset, "invalid UTF-8 in a string"};
  if (Contains(w, "invalid number") && !Contains(w, "; expected end of input")) {
    return {offset, "bad number"};
  }
  // A misspelt true/false/null or a stray word: point at its first letter.
  while (offset > 0 && offset <= text.size() &&
         std::isalpha(static_cast<unsigned char>(text[offset - 1]))) {
    --offset;
  }
  return InContext(text, offset, w);
}

// The offset of the first byte of the offending token and our wording, from the library's
// report: `position` counts the bytes it read (the token's last byte included), `token` is
// the token's text and `what` names the grammar rule and, for a token the lexer refused,
// what it read ("; last read: ...").
Located SyntaxError(std::string_view text, std::size_t position, const std::string& token,
                    const std::string& w) {
  if (Contains(w, "; last read: ")) return LexerError(text, position - 1, w);
  std::size_t length = 1;  // '[', ',', ':' ...
  if (Contains(w, "unexpected end of input")) {
    length = position > text.size() ? 1 : 0;
  } else if (Contains(w, "unexpected string literal") || Contains(w, "unexpected number literal")) {
    length = token.size();
  } else if (Contains(w, "unexpected true literal") || Contains(w, "unexpected null literal")) {
    length = 4;
  } else if (Contains(w, "unexpected false literal")) {
    length = 5;
  }
  return InContext(text, std::min(position >= length ? position - length : 0, text.size()), w);
}

// Builds the document; refuses nesting beyond the limit and, when asked, repeated keys.
class Builder final : public nlohmann::json_sax<Json> {
 public:
  Builder(const ParseOptions& options, std::string_view text, const char* const* furthest)
      : options_(options), text_(text), furthest_(furthest) {}

  Json root;
  std::optional<Located> error;

  bool null() override { return Put(nullptr); }
  bool boolean(bool v) override { return Put(v); }
  bool number_integer(number_integer_t v) override { return Put(v); }
  bool number_unsigned(number_unsigned_t v) override { return Put(v); }
  bool number_float(number_float_t v, const string_t&) override { return Put(v); }
  bool string(string_t& v) override { return Put(std::move(v)); }
  bool binary(binary_t&) override { return Put(nullptr); }  // not produced by the JSON reader
  bool start_object(std::size_t) override { return Open(Json::object()); }
  bool start_array(std::size_t) override { return Open(Json::array()); }
  bool end_object() override { return Close(); }
  bool end_array() override { return Close(); }
  bool key(string_t& k) override {
    if (options_.unique_keys && open_.back()->contains(k)) {
      return Refuse(Read(), "duplicate key " + Quote(k));  // escaped: the message stays one line
    }
    key_ = std::move(k);
    return true;
  }
  bool parse_error(std::size_t position, const std::string& token,
                   const nlohmann::detail::exception& e) override {
    const std::string what = e.what();
    if (what.find("number overflow") != std::string::npos) {  // e.g. 1e999: beyond a double
      const std::size_t length = std::min(token.size(), position);
      error = Located{position - length, "number " + token + " is out of range (beyond +-1.8e308)"};
      return false;
    }
    error = SyntaxError(text_, position, token, what);
    return false;
  }

 private:
  std::size_t Read() const { return static_cast<std::size_t>(*furthest_ - text_.data()); }
  bool Refuse(std::size_t offset, std::string what) {
    error = Located{offset, std::move(what)};
    return false;
  }
  bool Put(Json v) {
    if (open_.empty()) {
      root = std::move(v);
      last_ = &root;
    } else if (open_.back()->is_array()) {
      open_.back()->push_back(std::move(v));
      last_ = &open_.back()->back();
    } else {
      Json& slot = (*open_.back())[key_];
      slot = std::move(v);
      last_ = &slot;
    }
    return true;
  }
  bool Open(Json container) {
    if (static_cast<int>(open_.size()) >= options_.max_depth) {
      return Refuse(Read() - 1,
                    "nesting deeper than " + std::to_string(options_.max_depth) + " levels");
    }
    Put(std::move(container));
    open_.push_back(last_);  // stays valid: a parent is not changed while a child is open
    return true;
  }
  bool Close() {
    open_.pop_back();
    return true;
  }

  const ParseOptions& options_;
  std::string_view text_;
  const char* const* furthest_;
  std::vector<Json*> open_;
  Json* last_ = nullptr;
  std::string key_;
};

void Append(const Json& v, std::string* out) {
  switch (v.type()) {
    case Json::value_t::null: *out += "null"; return;
    case Json::value_t::boolean: *out += v.get<bool>() ? "true" : "false"; return;
    case Json::value_t::number_integer: *out += std::to_string(v.get<std::int64_t>()); return;
    case Json::value_t::number_unsigned: *out += std::to_string(v.get<std::uint64_t>()); return;
    case Json::value_t::number_float: *out += Number(v.get<double>()); return;
    case Json::value_t::string: *out += Quote(v.get_ref<const std::string&>()); return;
    case Json::value_t::array: {
      *out += '[';
      bool first = true;
      for (const Json& e : v) {
        if (!first) *out += ", ";
        first = false;
        Append(e, out);
      }
      *out += ']';
      return;
    }
    case Json::value_t::object: {
      *out += '{';
      bool first = true;
      for (const auto& [k, e] : v.items()) {
        if (!first) *out += ", ";
        first = false;
        *out += Quote(k) + ": ";
        Append(e, out);
      }
      *out += '}';
      return;
    }
    case Json::value_t::binary:
    case Json::value_t::discarded: *out += "null"; return;
  }
}

}  // namespace

std::optional<Json> Parse(std::string_view text, std::string* error, const ParseOptions& options) {
  static constexpr char kEmpty[] = "";
  const char* begin = text.data() != nullptr ? text.data() : kEmpty;
  // The library takes a NUL byte for the end of the input, so "[1]\0x" would be read as "[1]".
  // No JSON text holds one (not between tokens, not raw inside a string): the text up to the
  // first NUL is parsed, and the NUL is the error unless that prefix has an earlier one.
  const std::size_t nul = text.find('\0');
  const std::size_t size = nul == std::string_view::npos ? text.size() : nul;
  const char* furthest = begin;
  Builder builder(options, std::string_view(begin, size), &furthest);
  CountingIterator first(begin, &furthest), last(begin + size, &furthest);
  const bool ok = Json::sax_parse(first, last, &builder);
  if (ok && nul == std::string_view::npos) return std::move(builder.root);
  Located at = ok ? Located{nul, "unexpected byte 0x00"}
                  : builder.error.value_or(Located{size, "unexpected end of input"});
  if (nul != std::string_view::npos && at.offset >= nul) at = {nul, "unexpected byte 0x00"};
  if (error != nullptr) {
    int line = 1;
    std::size_t line_start = 0;
    for (std::size_t i = 0; i < at.offset && i < text.size(); ++i) {
      if (begin[i] == '\n') {
        ++line;
        line_start = i + 1;
      }
    }
    *error = "line " + std::to_string(line) + ", column " +
             std::to_string(at.offset - line_start + 1) + ": " + at.what;
  }
  return std::nullopt;
}

std::string Dump(const Json& value) {
  std::string out;
  Append(value, &out);
  return out;
}

std::string Quote(std::string_view s) {
  return Json(std::string(s)).dump(-1, ' ', false, Json::error_handler_t::replace);
}

double Rounded(double v, int digits) {
  if (!std::isfinite(v)) return v;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return std::strtod(buf, nullptr);
}

std::string Number(double v) {
  if (!std::isfinite(v)) return "null";
  if (v == std::floor(v) && std::fabs(v) < 1e15) {
    // "-0" would read back as the integer 0: negative zero keeps its sign as a float.
    if (v == 0.0) return std::signbit(v) ? "-0.0" : "0";
    return std::to_string(static_cast<std::int64_t>(v));
  }
  // Correctly rounded, unlike the library's Grisu2, which may end a 17-digit number with
  // another last digit (-105.08486938476563 for -105.084869384765625).
  char buf[40];
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

std::string Number(std::int64_t v) { return std::to_string(v); }

std::string_view TypeName(const Json& value) {
  switch (value.type()) {
    case Json::value_t::null: return "null";
    case Json::value_t::boolean: return "a boolean";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float: return "a number";
    case Json::value_t::string: return "a string";
    case Json::value_t::array: return "an array";
    case Json::value_t::object: return "an object";
    default: return "binary data";
  }
}

const Json* Find(const Json& object, std::string_view key) {
  if (!object.is_object()) return nullptr;
  const auto it = object.find(std::string(key));
  return it == object.end() ? nullptr : &*it;
}

}  // namespace rbs::json

// The JSON layer over nlohmann-json: our error messages, the nesting limit, repeated keys,
// the one-line layout and number text.
#include <catch2/catch.hpp>
#include <cmath>

#include <string>

#include "json/json.h"

using rbs::json::Dump;
using rbs::json::Json;
using rbs::json::Number;
using rbs::json::Parse;
using rbs::json::ParseOptions;
using rbs::json::Quote;

namespace {

std::string ErrorOf(const std::string& text, const ParseOptions& options = {}) {
  std::string error;
  CHECK_FALSE(Parse(text, &error, options));
  return error;
}

}  // namespace

TEST_CASE("JSON reader and writer") {
  std::string error;
  auto j = Parse(R"({"a": [1, 2.5, -3e2], "b": "x\"\n\u00e9", "c": null, "d": true})", &error);
  REQUIRE(j);
  CHECK(j->at("a")[2].get<double>() == -300);
  CHECK(j->at("b").get<std::string>() == "x\"\n\xc3\xa9");
  CHECK(Dump(*j) == R"({"a": [1, 2.5, -300], "b": "x\"\n)" "\xc3\xa9" R"(", "c": null, "d": true})");
  CHECK(Number(0.1) == "0.1");
  CHECK_FALSE(Parse("[1,]", &error));
  CHECK(error == "line 1, column 4: unexpected character ']'");
}

TEST_CASE("JSON errors name the line and column of the offending token") {
  CHECK(ErrorOf("{\"name\": \"x\", \"features\": [") ==
        "line 1, column 28: unexpected end of input");
  CHECK(ErrorOf("") == "line 1, column 1: unexpected end of input");
  CHECK(ErrorOf("[1 2]") == "line 1, column 4: expected ',' or ']' in an array");
  CHECK(ErrorOf("{\"a\" 1}") == "line 1, column 6: expected ':' after a member name");
  CHECK(ErrorOf("{\"a\": 1 \"b\"}") == "line 1, column 9: expected ',' or '}' in an object");
  CHECK(ErrorOf("{\"a\": 1,}") == "line 1, column 9: expected a member name in quotes");
  CHECK(ErrorOf("[\"a\x01\"]") == "line 1, column 4: control character in a string");
  CHECK(ErrorOf("[\"\\x\"]") == "line 1, column 4: bad escape \\x");
  CHECK(ErrorOf("[\"abc") == "line 1, column 6: unterminated string");
  CHECK(ErrorOf("[-]") == "line 1, column 3: bad number");
  CHECK(ErrorOf("[tru]") == "line 1, column 2: unexpected character 't'");
  CHECK(ErrorOf("[1] x") == "line 1, column 5: unexpected text after the JSON value");
  CHECK(ErrorOf("[\"\xff\"]") == "line 1, column 3: invalid UTF-8 in a string");
  CHECK(ErrorOf("{\"a\" :\n [1,\n  2 x]}") ==
        "line 3, column 5: expected ',' or ']' in an array");
}

// Found by fuzz/json_fuzz: a NUL byte ended the input for the library ("[1]\0x" was read as
// "[1]"), and a newline or other control byte was quoted raw, breaking the one-line message.
TEST_CASE("JSON errors: NUL bytes and control bytes are named, never echoed") {
  CHECK(ErrorOf(std::string("[1]\0x", 5)) == "line 1, column 4: unexpected byte 0x00");
  CHECK(ErrorOf(std::string("\0", 1)) == "line 1, column 1: unexpected byte 0x00");
  CHECK(ErrorOf(std::string("{\"a\": \0\n}", 9)) == "line 1, column 7: unexpected byte 0x00");
  CHECK(ErrorOf(std::string("[\"a\0\"]", 6)) == "line 1, column 4: unexpected byte 0x00");
  // An error before the NUL is reported first.
  CHECK(ErrorOf(std::string("[1 2\0]", 6)) == "line 1, column 4: expected ',' or ']' in an array");
  CHECK(ErrorOf("[\n\x01]") == "line 2, column 1: unexpected byte 0x01");
  // A number no double holds was reported as an unexpected character inside it.
  CHECK(ErrorOf("{\"a\": -1e999}") == "line 1, column 7: number -1e999 is out of range (beyond +-1.8e308)");
  CHECK(Parse("[1e-400]", nullptr)->at(0).get<double>() == 0.0);  // underflow reads as 0
  CHECK(ErrorOf("[\xff]") == "line 1, column 2: unexpected byte 0xff");
  CHECK(ErrorOf("[\"a\\\n\"]") == "line 1, column 5: bad escape: a backslash followed by byte 0x0a");
  CHECK(ErrorOf("[\"\\\xc3\xa9\"]") ==
        "line 1, column 4: bad escape: a backslash followed by byte 0xc3");
}

TEST_CASE("JSON nesting limit and repeated keys") {
  CHECK(ErrorOf("[[[[1]]]]", {.max_depth = 3}) == "line 1, column 4: nesting deeper than 3 levels");
  CHECK(Parse("[[[1]]]", nullptr, {.max_depth = 3}));
  const std::string deep = std::string(201, '[') + std::string(201, ']');
  CHECK(ErrorOf(deep) == "line 1, column 201: nesting deeper than 200 levels");
  CHECK(Parse(deep.substr(1, 400), nullptr));
  CHECK(ErrorOf("{\"a\": 1, \"a\": 2}", {.unique_keys = true}) ==
        "line 1, column 13: duplicate key \"a\"");
  // A repeated key holding a newline is named escaped, so the message stays one line (found by
  // scene_fuzz in CI).
  CHECK(ErrorOf("{\"s\\n\": 1, \"s\\n\": 2}", {.unique_keys = true}) ==
        "line 1, column 17: duplicate key \"s\\n\"");
  const auto last_wins = Parse("{\"a\": 1, \"b\": 2, \"a\": 3}", nullptr);
  REQUIRE(last_wins);
  CHECK(Dump(*last_wins) == "{\"a\": 3, \"b\": 2}");
}

TEST_CASE("JSON numbers: shortest text that reads back, integral values without a fraction") {
  CHECK(Number(-1000.0) == "-1000");
  CHECK(Number(20.0) == "20");
  CHECK(Number(-0.0) == "-0.0");  // "-0" would read back as the integer 0
  std::string error;
  const std::optional<Json> zero = Parse("[-0.0]", &error);
  REQUIRE(zero);
  CHECK(Dump(*zero) == "[-0.0]");
  CHECK(Dump(*Parse(Dump(*zero), &error)) == "[-0.0]");  // a fixed point (found by json_fuzz)
  CHECK(Number(1e-7) == "1e-07");
  CHECK(Number(0.0001) == "0.0001");
  CHECK(Number(1.0 / 3) == "0.3333333333333333");
  CHECK(Number(1e15) == "1e+15");
  CHECK(Number(-105.084869384765625) == "-105.08486938476562");
  CHECK(Number(std::int64_t{-7}) == "-7");
  CHECK(Number(1.0 / 0.0) == "null");
  for (const double d : {0.1, 2.5e-300, 123456789.125, -6.02214076e23}) {
    CHECK(std::stod(Number(d)) == d);
  }
  CHECK(Quote("a\"b\\\n\t\x01") == "\"a\\\"b\\\\\\n\\t\\u0001\"");
  CHECK(Dump(Json{{"k", {1, 2.5, "s", nullptr, true}}}) == "{\"k\": [1, 2.5, \"s\", null, true]}");
}

TEST_CASE("Rounded keeps the significant digits printf's %g shows, and passes non-finite values") {
  CHECK(rbs::json::Rounded(0.123456789, 6) == 0.123457);
  CHECK(rbs::json::Number(rbs::json::Rounded(12.3456789, 4)) == "12.35");
  CHECK(rbs::json::Rounded(-1e-7, 3) == -1e-7);
  CHECK(std::isnan(rbs::json::Rounded(std::nan(""), 6)));
  CHECK(rbs::json::Dump(rbs::json::Json(rbs::json::Rounded(std::nan(""), 6))) == "null");
}

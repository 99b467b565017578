// Feature schemas: the highway schema file, toy schemas, JSON round trip, bad schema files.
#include <catch2/catch.hpp>

#include "rulebase/schema_json.h"
#include "tests/rulebase_test_util.h"

using namespace rbs::rulebase;
using rbs::test::HighwaySchema;
using rbs::test::ToySchema;

TEST_CASE("the highway schema file has 88 features in records, groups and scalars") {
  const Schema& s = HighwaySchema();
  CHECK(s.name() == "highway");
  CHECK(s.size() == 88);
  CHECK(s.actions() ==
        std::vector<std::string>{"lane_left", "idle", "lane_right", "faster", "slower"});
  const int ego = s.RowIndex("ego"), veh = s.RowIndex("vehicles"), obs = s.RowIndex("obstacles");
  REQUIRE(ego >= 0);
  REQUIRE(veh >= 0);
  REQUIRE(obs >= 0);
  CHECK_FALSE(s.rows()[ego].quantifiable);
  CHECK(s.rows()[veh].quantifiable);
  CHECK(s.rows()[veh].slots == 10);
  CHECK(s.rows()[obs].slots == 1);
  CHECK(s.rows()[obs].fields.size() == 3);
  CHECK(s.Offset(veh, 3, s.FieldIndex(veh, "x")) == s.FlatIndex("vehicles.3.x"));
  CHECK(s.Offset(ego, 0, s.FieldIndex(ego, "vx")) == s.FlatIndex("ego.vx"));
  CHECK(s.ScalarOffset(s.ScalarIndex("task_u_turn")) == 87);
  CHECK(s.ActionIndex("slower") == 4);
  CHECK(s.ActionIndex("brake") == -1);
}

TEST_CASE("a schema survives a JSON round trip with the same digest") {
  for (const Schema* s : {&HighwaySchema(), &ToySchema()}) {
    std::string error;
    auto back = ParseSchemaJson(SchemaToJson(*s), "round-trip", &error);
    INFO(error);
    REQUIRE(back);
    CHECK(back->Digest() == s->Digest());
    CHECK(back->size() == s->size());
  }
  CHECK(HighwaySchema().Digest() != ToySchema().Digest());
}

TEST_CASE("bad schema files are refused with a message naming the field") {
  auto error_of = [](const std::string& text) {
    std::string error;
    CHECK_FALSE(ParseSchemaJson(text, "s.json", &error));
    return error;
  };
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\"], \"features\": [") ==
        "s.json: not valid JSON: line 1, column 46: unexpected end of input");
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\"], \"features\": [{\"name\": \"p\", "
                 "\"type\": \"int\", \"lo\": 0, \"hi\": 1}]}") ==
        "s.json: features[0] (\"p\").type must be \"real\" or \"bool\", got \"int\"");
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\"], \"features\": [{\"name\": \"p\", "
                 "\"type\": \"real\", \"lo\": 2, \"hi\": 1}]}") ==
        "s.json: feature \"p\": range [2.000000, 1.000000] is empty");
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\"], \"features\": [{\"name\": \"g.0.x\", "
                 "\"type\": \"real\", \"lo\": 0, \"hi\": 1}]}") ==
        "s.json: group \"g\" needs a bool field \"present\"");
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\", \"a\"], \"features\": []}") ==
        "s.json: action \"a\" is listed twice");
  // A name holding a newline is shown escaped: the message stays one line (schema_fuzz, CI).
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\\nb\"], \"features\": []}") ==
        "s.json: action \"a\\nb\" is not a name ([A-Za-z_][A-Za-z0-9_]*)");
  CHECK(error_of("{\"name\": \"x\", \"actions\": [\"a\"], \"features\": ["
                 "{\"name\": \"g.0.present\", \"type\": \"bool\", \"lo\": 0, \"hi\": 1},"
                 "{\"name\": \"g.2.present\", \"type\": \"bool\", \"lo\": 0, \"hi\": 1}]}") ==
        "s.json: feature \"g.2.present\": slot 2 out of order (expected slot 0 or 1)");
  std::string error;
  CHECK_FALSE(LoadSchemaFile("/nonexistent/schema.json", &error));
  CHECK(error.find("/nonexistent/schema.json: cannot read file") == 0);
}

TEST_CASE("schema ranges written as decimals come back with their exact text") {
  const std::string text =
      "{\"name\": \"x\",\n \"actions\": [\"a\"],\n \"features\": [\n"
      "  {\"name\": \"p\", \"group\": \"\", \"type\": \"real\", \"lo\": -0.25, \"hi\": 0.1, "
      "\"unit\": \"m\", \"doc\": \"d\"},\n"
      "  {\"name\": \"q\", \"group\": \"g\", \"type\": \"real\", \"lo\": -1000, \"hi\": 1e-07, "
      "\"unit\": \"\", \"doc\": \"\"}\n ]}\n";
  std::string error;
  const std::optional<Schema> s = ParseSchemaJson(text, "s.json", &error);
  REQUIRE(s);
  CHECK(SchemaToJson(*s) == text);
}

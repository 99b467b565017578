#include <catch2/catch.hpp>

#include "audit/mistake_class.h"

TEST_CASE("mistake classes are unique and described") {
  const auto classes = rbs::audit::MistakeClasses();
  CHECK(classes.size() >= 6);
  for (size_t i = 0; i < classes.size(); ++i) {
    CHECK_FALSE(classes[i].description.empty());
    for (size_t j = i + 1; j < classes.size(); ++j) CHECK(classes[i].name != classes[j].name);
  }
  CHECK(rbs::audit::DescribeMistakeClass("rear_end").find("vehicle ahead") != std::string::npos);
  CHECK(rbs::audit::DescribeMistakeClass("nonsense").empty());
}

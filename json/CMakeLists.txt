# JSON on Debian's nlohmann-json: our error messages, nesting limit and output layout.
add_library(rbs_json STATIC
  json.cc
)
target_include_directories(rbs_json PUBLIC ${PROJECT_SOURCE_DIR})
# Public: json/json.h is the library's document type plus our functions.
target_link_libraries(rbs_json PUBLIC nlohmann_json::nlohmann_json)

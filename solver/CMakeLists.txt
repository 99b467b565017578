add_library(rbs_solver STATIC
  z3_info.cc
  slot_needs.cc
  encoder.cc
  verifier.cc
  checks.cc
  wire.cc
  supervised.cc
  random_rules.cc
  search.cc
  encoding_check.cc
)
target_include_directories(rbs_solver PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_solver PUBLIC rbs_rulebase PRIVATE PkgConfig::Z3)

add_library(rbs_rulebase STATIC
  checker.cc
  checker_expr.cc
  compiled.cc
  compiled_eval.cc
  deadlock.cc
  eval_exact.cc
  expr_size.cc
  exact.cc
  invariants.cc
  obs_csv.cc
  parser.cc
  printer.cc
  ranges.cc
  rule_gen.cc
  schema.cc
  schema_json.cc
  sqlite_store.cc
  sqlite_store_checks.cc
  sqlite_store_data.cc
  sqlite_store_transitions.cc
  sqlite_util.cc
  strata.cc
  store_info.cc
)
target_include_directories(rbs_rulebase PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_rulebase PRIVATE SQLite::SQLite3 rbs_json)
# Compiled on their own so that the unity batches of the other sources stay as they were
# (several of them have file-local helpers of the same name).
set_source_files_properties(strata.cc deadlock.cc PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

add_library(rbs_audit STATIC
  mistake_class.cc
  transitions.cc
  report.cc
  report_format.cc
  library_analyst.cc
  rule_synthesis.cc
  base_audit.cc
  audit_format.cc
  store_bridge.cc
)
target_include_directories(rbs_audit PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_audit PUBLIC rbs_rulebase rbs_solver PRIVATE rbs_json)

# The paper's loop as a library: environment and shield adapters, the analysts' driver,
# training sessions (one or several agents), run metadata and data files.
add_library(rbs_loop STATIC
  counterfactual.cc
  data.cc
  deadlock_entry.cc
  evaluation.cc
  falsify.cc
  falsify_loop.cc
  falsify_report.cc
  falsify_robustness.cc
  incident_leaks.cc
  incident_replay.cc
  interactive_analyst.cc
  leak_accounting.cc
  library_mae.cc
  rule_shield.cc
  rule_verification.cc
  scenario_space.cc
  sim_env.cc
  store_commands.cc
  synth_mae.cc
  training_session.cc
  training_store.cc
  versions.cc
)
target_include_directories(rbs_loop PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  PRIVATE ${PROJECT_BINARY_DIR}/generated)
# Last places FindDataFile looks: this source tree's examples/ and the configured install prefix.
target_compile_definitions(rbs_loop PRIVATE
  RBS_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/examples"
  RBS_INSTALL_DATA_DIR="${CMAKE_INSTALL_PREFIX}/share/rbs")
target_link_libraries(rbs_loop PUBLIC rbs_sim rbs_rulebase rbs_solver rbs_rl rbs_audit
  Threads::Threads)

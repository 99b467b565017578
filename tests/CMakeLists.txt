# One Catch2 (v2) test binary per module, each linking only that module; plus CLI end-to-end
# tests that run the `rbs` binary, and the layering check.

add_library(rbs_catch_main OBJECT catch_main.cc)
target_link_libraries(rbs_catch_main PUBLIC Catch2::Catch2)

# A sanitized build (make sanitize) runs the code 5 to 15 times slower, even with the long loops
# cut (tests/test_scale.h): the timeout leaves room for a loaded machine.
set(rbs_test_timeout 600)
if(RBS_SANITIZE OR RBS_BUILD_FUZZERS)
  set(rbs_test_timeout 1800)
endif()

# rbs_add_test_binary(NAME LIBRARY SOURCES...)
function(rbs_add_test_binary name library)
  add_executable(${name} ${ARGN} $<TARGET_OBJECTS:rbs_catch_main>)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${library} Catch2::Catch2 Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RBS_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
  if(RBS_SANITIZE OR RBS_BUILD_FUZZERS)
    target_compile_definitions(${name} PRIVATE RBS_TEST_SANITIZED=1)  # tests/test_scale.h
  endif()
  add_test(NAME ${name} COMMAND ${name} --order rand --rng-seed 1)
  set_tests_properties(${name} PROPERTIES TIMEOUT ${rbs_test_timeout})
endfunction()

rbs_add_test_binary(tests_json rbs_json
  json_test.cc
)
rbs_add_test_binary(tests_sim rbs_sim
  sim_action_test.cc
  sim_dynamics_test.cc
  sim_merge_trace_test.cc
  sim_neighbour_test.cc
  sim_scene_test.cc
  sim_world_test.cc
)
target_link_libraries(tests_sim PRIVATE rbs_json)
rbs_add_test_binary(tests_rulebase rbs_rulebase
  rulebase_info_test.cc
  rulebase_compiled_test.cc
  rulebase_bounds_test.cc
  rulebase_ranges_test.cc
  rulebase_bad_input_test.cc
  rulebase_csv_test.cc
  rulebase_lang_test.cc
  rulebase_chain_test.cc
  rulebase_deadlock_test.cc
  rulebase_library_test.cc
  rulebase_schema_test.cc
  rulebase_invariants_test.cc
  rulebase_store_test.cc
)
rbs_add_test_binary(tests_solver rbs_solver
  solver_info_test.cc
  solver_checks_test.cc
  solver_worker_test.cc
  solver_symmetry_test.cc
  solver_search_test.cc
  solver_chain_test.cc
)
rbs_add_test_binary(tests_rl rbs_rl
  rl_info_test.cc
  rl_basics_test.cc
  rl_fallback_test.cc
  rl_learning_test.cc
  rl_mlp_test.cc
  rl_ppo_test.cc
  rl_safe_math_test.cc
  rl_safe_learning_test.cc
)
rbs_add_test_binary(tests_audit rbs_audit
  audit_mistake_class_test.cc
  audit_report_test.cc
  audit_library_analyst_test.cc
  audit_base_test.cc
  audit_store_bridge_test.cc
  audit_rule_synthesis_test.cc
)
target_link_libraries(tests_audit PRIVATE rbs_json)

# The synth analyst (loop/): counterfactual root causes on scenes, synthesis on their incidents;
# leak accounting (the classes on scenes and on a short training run).
rbs_add_test_binary(tests_loop rbs_loop loop_synth_test.cc loop_leak_test.cc loop_front_end_test.cc
  loop_deadlock_entry_test.cc loop_commit_guard_test.cc)

# Falsification (rbs falsify): the scenario space, the searches, crash scenes that replay; the
# command line end to end.
rbs_add_test_binary(tests_falsify rbs_loop loop_falsify_test.cc cli_falsify_test.cc cli_run.cc)
target_link_libraries(tests_falsify PRIVATE rbs_json)
target_compile_definitions(tests_falsify PRIVATE RBS_BINARY="$<TARGET_FILE:rbs>")
add_dependencies(tests_falsify rbs)

# Experiment grids and their statistics (rbs experiment, rbs plot).
rbs_add_test_binary(tests_experiment rbs_experiment experiment_test.cc)

# The highway schema's domain invariants hold on simulated observations (sim + rulebase).
rbs_add_test_binary(tests_domain "rbs_sim;rbs_rulebase" domain_invariants_test.cc
  domain_chain_test.cc)
set_tests_properties(tests_domain PROPERTIES LABELS domain)

# End-to-end tests of the command line: they run the built `rbs`.
rbs_add_test_binary(tests_cli rbs_sim
  cli_test.cc
  cli_sim_test.cc
  cli_rl_test.cc
  cli_baselines_test.cc
  cli_rulebase_test.cc
  cli_audit_test.cc
  cli_synth_test.cc
  cli_leak_test.cc
  cli_run.cc
)
target_link_libraries(tests_cli PRIVATE rbs_json)
target_compile_definitions(tests_cli PRIVATE RBS_BINARY="$<TARGET_FILE:rbs>")
add_dependencies(tests_cli rbs)

# A tiny grid killed midway, resumed and plotted (needs gnuplot: scripts/install-deps.sh).
add_test(NAME experiment_resume COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/experiment_resume_test.sh
  $<TARGET_FILE:rbs> ${CMAKE_CURRENT_BINARY_DIR}/tmp/experiment_resume)
set_tests_properties(experiment_resume PROPERTIES TIMEOUT 600 LABELS experiment)

# The doc test: every command of the README and docs/*.md that runs in under a minute, and every
# rule example, in a temporary directory (tests/doc_commands_test.py describes the markers).
# Not in the sanitized build: its commands' one-minute limits hold for the release binary (a
# 100k-step training run takes 10 s there and several minutes under ASan), and what it checks is
# the docs, which the release build's run covers.
if(NOT (RBS_SANITIZE OR RBS_BUILD_FUZZERS))
if(Python3_EXECUTABLE)
  set(rbs_doc_python ${Python3_EXECUTABLE})
else()
  set(rbs_doc_python python3)
endif()
add_test(NAME doc_commands COMMAND ${rbs_doc_python}
  ${CMAKE_CURRENT_SOURCE_DIR}/doc_commands_test.py
  --rbs $<TARGET_FILE:rbs> --source ${PROJECT_SOURCE_DIR} --build ${PROJECT_BINARY_DIR}
  --tmp ${CMAKE_CURRENT_BINARY_DIR}/tmp)
set_tests_properties(doc_commands PROPERTIES TIMEOUT 900 LABELS doc)
# The doc test itself: a page with known failures gives exactly those.
add_test(NAME doc_commands_self_test COMMAND ${rbs_doc_python}
  ${CMAKE_CURRENT_SOURCE_DIR}/doc_commands_test.py --self-test
  --rbs $<TARGET_FILE:rbs> --source ${PROJECT_SOURCE_DIR} --build ${PROJECT_BINARY_DIR}
  --tmp ${CMAKE_CURRENT_BINARY_DIR}/tmp)
set_tests_properties(doc_commands_self_test PROPERTIES TIMEOUT 120 LABELS doc)
endif()

add_test(NAME layering COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.sh ${PROJECT_SOURCE_DIR})
add_test(NAME layering_self_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.sh --self-test)

# The embedding example runs and gives its documented answers.
add_test(NAME example_embed_shield COMMAND embed_shield)
set_tests_properties(example_embed_shield PROPERTIES PASS_REGULAR_EXPRESSION
  "implied by person\\.near\\).*observation 0: allowed stop creep drive\n.*observation 1: allowed stop creep\n.*observation 2: allowed stop\n")

# PPO-RS from C++ through the loop library, a short run (one PPO iteration).
# A fresh output directory every time (a rule base left by an earlier run would start non-empty).
add_test(NAME example_train_ppo_rs COMMAND sh -c "rm -rf \"$1\" && \"$0\" 512 \"$1\""
  $<TARGET_FILE:train_ppo_rs> ${CMAKE_CURRENT_BINARY_DIR}/tmp/train_ppo_rs)
set_tests_properties(example_train_ppo_rs PROPERTIES TIMEOUT 300
  PASS_REGULAR_EXPRESSION "512 steps, [0-9]+ episodes\n.*rules accepted from [0-9]+ incidents")

# Install into a temporary prefix, build a consumer of the package, run it and `rbs demo`.
add_test(NAME install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR}
  ${PROJECT_SOURCE_DIR})
set_tests_properties(install PROPERTIES TIMEOUT 600)

# Crash safety and concurrency of the rule store (issue 13): processes killed with SIGKILL at
# random moments, and several writers and readers on one database. They run the built `rbs`
# and store_stress (a writer or reader process through the Store API).
add_executable(store_stress store_stress.cc)
target_link_libraries(store_stress PRIVATE rbs_rulebase)
target_compile_definitions(store_stress PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
rbs_add_test_binary(tests_safety rbs_loop
  rulebase_crash_safety_test.cc
  rulebase_concurrency_test.cc
  loop_commit_race_test.cc
  loop_refused_steps_test.cc
  cli_bad_inputs_test.cc
  safety_util.cc
  cli_run.cc
)
target_compile_definitions(tests_safety PRIVATE RBS_BINARY="$<TARGET_FILE:rbs>"
  STORE_STRESS="$<TARGET_FILE:store_stress>")
add_dependencies(tests_safety rbs store_stress)

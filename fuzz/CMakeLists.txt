# libFuzzer targets (RBS_BUILD_FUZZERS=ON, clang only; not part of the default build).
# Everything is compiled with -fsanitize=fuzzer-no-link,address,undefined by the top-level
# CMakeLists.txt when the option is on; the targets link libFuzzer's main. `make fuzz` builds
# them in build-sanitize/ and runs each on the committed corpus (scripts/fuzz.sh); longer runs,
# the corpus and the crashes found: docs/fuzzing.md.

# rbs_add_fuzzer(NAME SOURCE LIBRARIES...)
function(rbs_add_fuzzer name source)
  add_executable(${name} ${source})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

# The rule language: parse, type-check against the highway schema, canonical print round trip,
# compile, evaluate.
rbs_add_fuzzer(rule_parser_fuzz rule_parser_fuzz.cc rbs_rulebase)
# Checked rules through the solver's Z3 encoding (solver/encoding_check.h) against exact
# evaluation.
rbs_add_fuzzer(rule_encode_fuzz rule_encode_fuzz.cc rbs_solver rbs_rulebase)
# Range-sound compilation: generated rules with huge and tiny constants and powers, compiled
# against exact evaluation on in-range observations (rulebase/ranges.h).
rbs_add_fuzzer(compiled_exact_fuzz compiled_exact_fuzz.cc rbs_rulebase)
# The JSON reader every JSON input goes through (json/).
rbs_add_fuzzer(json_fuzz json_fuzz.cc rbs_json)
# Schema files (rulebase/schema_json.cc), and rules checked against the fuzzed schema.
rbs_add_fuzzer(schema_fuzz schema_fuzz.cc rbs_rulebase)
# Observation CSV files: `rbs log import`, `rbs shield eval` (rulebase/obs_csv.cc).
rbs_add_fuzzer(obs_csv_fuzz obs_csv_fuzz.cc rbs_rulebase)
# Scene files (sim/scene.cc) and a short replay.
rbs_add_fuzzer(scene_fuzz scene_fuzz.cc rbs_sim rbs_json)
# The config readers: `rbs train --config` (rl/ppo_config.cc) and sim key=value settings.
rbs_add_fuzzer(config_fuzz config_fuzz.cc rbs_rl rbs_sim rbs_json rbs_rulebase)

# Every fuzz target, for `cmake --build --target rbs_fuzzers` (scripts/fuzz.sh).
add_custom_target(rbs_fuzzers DEPENDS rule_parser_fuzz rule_encode_fuzz compiled_exact_fuzz json_fuzz schema_fuzz obs_csv_fuzz
                                      scene_fuzz config_fuzz)

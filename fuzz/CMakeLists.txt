# libFuzzer targets (RBS_BUILD_FUZZERS=ON, clang only; not part of the default build).
# Everything is compiled with -fsanitize=fuzzer-no-link,address,undefined by the top-level
# CMakeLists.txt when the option is on; the targets link libFuzzer's main.
#
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DRBS_BUILD_FUZZERS=ON -DRBS_BUILD_TESTS=OFF
#   cmake --build build-fuzz -j2 --target rule_parser_fuzz
#   mkdir -p build-fuzz/corpus
#   build-fuzz/fuzz/rule_parser_fuzz build-fuzz/corpus examples/rules -dict=fuzz/rules.dict \
#     -max_total_time=300 -timeout=10 -artifact_prefix=build-fuzz/
# New inputs go to build-fuzz/corpus (examples/rules seeds it); a crash is written to
# build-fuzz/crash-* and becomes a regression test in tests/ once fixed.

# rulebase: the rule language (parse, check, canonical print round trip, compile, evaluate).
add_executable(rule_parser_fuzz rule_parser_fuzz.cc)
target_include_directories(rule_parser_fuzz PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(rule_parser_fuzz PRIVATE rbs_rulebase)
target_link_options(rule_parser_fuzz PRIVATE -fsanitize=fuzzer)
target_compile_definitions(rule_parser_fuzz PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

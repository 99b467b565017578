# Benchmark programs are added here (RBS_BUILD_BENCHMARKS=ON).

# rl: the PPO / PPO-RS training loop (steps/s, shield share).
add_executable(rl_train_bench rl_train_bench.cc)
target_link_libraries(rl_train_bench PRIVATE rbs_rl)

# solver: the submission checks against bases of 30, 100, 1,000 rules.
# The expert library replayed rule by rule first (the real workload), then generated bases.
add_executable(solver_bench solver_bench.cc solver_library.cc)
target_include_directories(solver_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(solver_bench PRIVATE rbs_audit rbs_solver rbs_rulebase)
target_compile_definitions(solver_bench PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RBS_TRAINING_ORDER="lane_change.right_ahead,rear_end.idle,crossing.idle,no_lane.left,oncoming.slower,obstacle.idle,rear_end.faster,crossing.faster,lane_change.left_ahead,oncoming.faster,lane_change.left_behind,rear_end.slower,no_lane.right,lane_change.right_behind,obstacle.faster,obstacle.slower,oncoming.left,junction.idle,oncoming.ahead,junction.faster,braking_rear_end.slower,oncoming.right")

# sim: policy steps/s per task, random policy, one thread (rbs sim bench adds threads).
add_executable(sim_bench sim_bench.cc)
target_link_libraries(sim_bench PRIVATE rbs_sim)
add_executable(solver_fp_bench solver_fp_bench.cc)
target_link_libraries(solver_fp_bench PRIVATE rbs_audit rbs_rulebase)
target_compile_definitions(solver_fp_bench PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# rulebase: compiled shield per observation (expert library, 1,000 generated rules, batch),
# safe-transition scan rows/s, against a 64-64 MLP forward pass.
add_executable(rulebase_bench rulebase_bench.cc)
target_link_libraries(rulebase_bench PRIVATE rbs_rulebase)
target_compile_definitions(rulebase_bench PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# sim: the same policy steps under Google Benchmark (when it is installed).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(sim_gbench sim_gbench.cc)
  target_link_libraries(sim_gbench PRIVATE rbs_sim benchmark::benchmark)
endif()

# rl: the whole PPO / PPO-RS loop on multi_task with the compiled expert library as the shield.
add_executable(rl_baselines_bench rl_baselines_bench.cc)
target_link_libraries(rl_baselines_bench PRIVATE rbs_loop)
add_executable(rl_multitask_bench rl_multitask_bench.cc)
target_link_libraries(rl_multitask_bench PRIVATE rbs_loop)
target_compile_definitions(rl_multitask_bench PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# rulebase + sim: the shield's domain-invariant check on simulated observations, against the
# range check alone (issue 28).
add_executable(shield_domain_bench shield_domain_bench.cc)
target_link_libraries(shield_domain_bench PRIVATE rbs_loop)
target_compile_definitions(shield_domain_bench PRIVATE RBS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Benchmark programs are added here (RBS_BUILD_BENCHMARKS=ON).

# rl: the PPO / PPO-RS training loop (steps/s, shield share).
add_executable(rl_train_bench rl_train_bench.cc)
target_link_libraries(rl_train_bench PRIVATE rbs_rl)

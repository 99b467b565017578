# Benchmark programs are added here (RBS_BUILD_BENCHMARKS=ON).

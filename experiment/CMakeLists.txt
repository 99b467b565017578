# Experiment grids (`rbs experiment`) and their figures (`rbs plot`): command lines, processes
# and text files only; no training, no Z3, no SQLite.
add_library(rbs_experiment STATIC
  grid.cc
  runner.cc
  results.cc
  plot.cc
  summary.cc
)
target_include_directories(rbs_experiment PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_experiment PUBLIC rbs_json)

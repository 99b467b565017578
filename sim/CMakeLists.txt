add_library(rbs_sim STATIC
  action.cc
)
target_include_directories(rbs_sim PUBLIC ${PROJECT_SOURCE_DIR})

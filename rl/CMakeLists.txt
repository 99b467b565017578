add_library(rbs_rl STATIC
  eigen_info.cc
)
target_include_directories(rbs_rl PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_rl PUBLIC Eigen3::Eigen)

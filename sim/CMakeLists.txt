add_library(rbs_sim STATIC
  action.cc
  behavior.cc
  benchmark.cc
  collision.cc
  config.cc
  json.cc
  lane.cc
  networks.cc
  observation.cc
  random.cc
  road.cc
  road_network.cc
  render.cc
  scene.cc
  vector_world.cc
  world.cc
  world_obs.cc
  world_step.cc
)
target_include_directories(rbs_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_sim PUBLIC Threads::Threads)
target_compile_options(rbs_sim PRIVATE -O3)

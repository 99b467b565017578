add_library(rbs_sim STATIC
  action.cc
  behavior.cc
  collision.cc
  config.cc
  json.cc
  lane.cc
  networks.cc
  observation.cc
  random.cc
  road.cc
  road_network.cc
  world.cc
  world_obs.cc
  world_step.cc
)
target_include_directories(rbs_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(rbs_sim PRIVATE -O3)

add_library(rbs_sim STATIC
  action.cc
  behavior.cc
  benchmark.cc
  collision.cc
  config.cc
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
target_link_libraries(rbs_sim PUBLIC Threads::Threads PRIVATE rbs_json)
# -fno-tree-slp-vectorize: the SLP vectorizer packs Vec2 arguments (passed in two registers)
# into one vector through the stack, a store-forwarding stall on every call (about 7% of a
# policy step). Scalar and packed SSE2 arithmetic round alike, so results are unchanged.
target_compile_options(rbs_sim PRIVATE -O3 -fno-tree-slp-vectorize)

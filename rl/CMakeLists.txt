add_library(rbs_rl STATIC
  adam.cc
  cartpole.cc
  categorical.cc
  cpo_math.cc
  cpo_update.cc
  eigen_info.cc
  episode_log.cc
  evaluate.cc
  lagrange.cc
  learned_shield.cc
  mlp.cc
  normalizer.cc
  policy.cc
  policy_load.cc
  ppo.cc
  fallback.cc
  ppo_config.cc
  ppo_loss.cc
  ppo_update.cc
  random.cc
  rollout.cc
  tabular_shield.cc
)
target_include_directories(rbs_rl PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs_rl PUBLIC Eigen3::Eigen)

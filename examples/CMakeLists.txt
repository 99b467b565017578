# Embedding example: the shield in another program, with a schema of its own.
add_executable(embed_shield embed/embed_shield.cc)
set_target_properties(embed_shield PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/embed)
target_link_libraries(embed_shield PRIVATE rbs_rulebase rbs_solver)

# Embedding example: PPO-RS on multi_task with the library analyst, through the loop library.
add_executable(train_ppo_rs embed/train_ppo_rs.cc)
set_target_properties(train_ppo_rs PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/embed)
target_link_libraries(train_ppo_rs PRIVATE rbs_loop)

# Embedding example: the shield in another program, with a schema of its own.
add_executable(embed_shield embed/embed_shield.cc)
set_target_properties(embed_shield PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/embed)
target_link_libraries(embed_shield PRIVATE rbs_rulebase rbs_solver)

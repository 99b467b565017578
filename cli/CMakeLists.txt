add_executable(rbs
  main.cc
  args.cc
  commands.cc
  cmd_demo.cc
  cmd_schema.cc
  cmd_sim.cc
  cmd_eval.cc
  cmd_train.cc
  human_mae.cc
  train_output.cc
  cmd_version.cc
  cmd_rule.cc
  cmd_rule_common.cc
  cmd_log.cc
  ego_frame_table.cc
  cmd_shield.cc
  cmd_audit.cc
  observation_picture.cc
  cmd_incident.cc
  cmd_experiment.cc
  cmd_plot.cc
  cmd_falsify.cc
)
target_include_directories(rbs PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(rbs PRIVATE rbs_loop rbs_json rbs_experiment Threads::Threads)
